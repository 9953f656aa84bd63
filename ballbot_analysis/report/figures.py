"""Figures of a report: log beside simulation."""

from __future__ import annotations

from collections.abc import Collection
from typing import Any

import numpy as np
import pandas as pd

from ..errors import ConfigError
from ..gains import gain_columns, gain_stretches
from ..identify.momentum import estimate_force
from ..identify.result import IdentificationResult
from ..profiles import Profile
from . import plotspec as P

#: every figure a report can draw, in the order it shows them
FIGURES = ("lean", "gains", "lean_spectrum", "torque", "position", "displacement",
           "push_force", "fidelity")


def figure_selection(figures: Collection[str] | None) -> tuple[str, ...] | None:
    """``figures`` checked against :data:`FIGURES` (None: all of them; empty: none)."""
    if figures is None:
        return None
    if isinstance(figures, str):
        raise ConfigError(f"figures: expected a list of figure names, found the string "
                          f"{figures!r}")
    bad = [f for f in figures if f not in FIGURES]
    if bad:
        raise ConfigError(f"figures: expected names among {', '.join(FIGURES)}, found "
                          f"{', '.join(repr(b) for b in bad)}")
    return tuple(dict.fromkeys(figures))


GREEN, PURPLE, RED, GREY = "#2ca02c", "#9467bd", "#d62728", "#999999"


def report_figures(log: pd.DataFrame, sim_log: pd.DataFrame | None, profile: Profile,
                   pos: pd.DataFrame | None, calibration: Any = None,
                   params: IdentificationResult | None = None,
                   station: dict[str, Any] | None = None, eps: list[Any] | None = None,
                   only: Collection[str] | None = None) -> dict[str, dict[str, Any]]:
    """Lean (log and simulation), lean spectrum, torque, position, displacement over
    time (``pos``: the log's reconstructed position, if any) and, for station keeping,
    the push force with the detected pushes, as figure descriptions
    (:mod:`.plotspec`: drawn interactive in the page, by matplotlib for a PNG);
    ``only``: just these of :data:`FIGURES` (each made only when asked)."""
    from ..episodes import episodes
    from . import metrics as M

    def want(name: str) -> bool:
        return only is None or name in only

    figs: dict[str, dict[str, Any]] = {}
    if only is not None and not only:
        return figs
    eps = episodes(log, profile) if eps is None else eps
    t = log["t"].to_numpy(float)
    t0 = float(sim_log.attrs.get("t0_log_s", t[0])) if sim_log is not None and t.size else 0.0
    if want("lean"):
        figs["lean"] = _lean_figure(log, sim_log, eps, t0)
    stretches = gain_stretches(log) if want("gains") else []
    if len(stretches) > 1:  # the gains changed: which lean went with which gains
        kinds = [k for k in ("kp", "ki", "kd") if any(c.startswith(k) for c in
                                                      gain_columns(log))]
        spans = [{"x0": g["start_s"], "x1": g["end_s"], "color": PURPLE if i % 2 else GREY,
                  "alpha": 0.10} for i, g in enumerate(stretches)]
        panels = []
        if {"lean_x", "lean_y"} <= set(log.columns):
            panels.append(P.panel([P.series(None, t, np.rad2deg(np.hypot(
                log["lean_x"], log["lean_y"])), color="#4d4d4d")], ylabel="tilt [°]",
                title=f"stretches of constant gains (shaded), {len(stretches) - 1} changes",
                spans=spans, height=200))
        for k in kinds:
            panels.append(P.panel(
                [P.series(c, t, log[c], "step", dash=c.endswith("y") or None)
                 for c in (f"{k}_x", f"{k}_y") if c in log.columns],
                ylabel=f"{k} ({profile.controller.gain_unit})", spans=[dict(s) for s in spans],
                height=160))
        panels[-1]["xlabel"] = "t [s]"
        figs["gains"] = P.figure("gains", panels, link_x=True)
    if {"lean_x", "lean_y"} <= set(log.columns) and t.size > 64 and want("lean_spectrum"):
        lines = []
        for name, src in (("log", log), ("simulation", sim_log)):
            if src is None or "lean_x" not in src or len(src) < 8:
                continue
            fs = 1.0 / float(np.median(np.diff(src["t"])))
            for col in ("lean_x", "lean_y"):
                f, pxx = M.lean_psd(np.rad2deg(src[col].to_numpy(float)), fs)
                lines.append(P.series(f"{col} {name}", f[1:], pxx[1:],
                                      dash=col == "lean_y" or None))
        figs["lean_spectrum"] = P.figure("lean_spectrum", [P.panel(
            lines, xlabel="frequency [Hz]", ylabel="PSD [deg²/Hz]", title="lean spectrum",
            xlog=True, ylog=True, height=320)], width=720)
    if {"tau_x", "tau_y"} <= set(log.columns) and want("torque"):
        unit = "command" if log.attrs.get("torque_unit") == "command" else "N m"
        lim = M.torque_limit(log, profile)  # torque_max, or the command's cap
        figs["torque"] = P.figure("torque", [P.panel(
            [P.series("tau_x", t, log["tau_x"]), P.series("tau_y", t, log["tau_y"])],
            xlabel="t [s]", ylabel=f"torque [{unit}]",
            hlines=[{"y": lim, "color": GREY}, {"y": -lim, "color": GREY}])])
    has_truth = sim_log is not None and {"true_x", "true_y"} <= set(sim_log.columns)
    if pos is not None and want("position"):
        ps = pos if len(pos) <= P.MAX_POINTS else pos.iloc[::-(-len(pos) // P.MAX_POINTS)]
        pts = [P.series("log", ps["x"], ps["y"], "points", c=ps["t"], c_label="s")]
        if has_truth:
            assert sim_log is not None
            pts.append(P.series("simulation", sim_log["true_x"], sim_log["true_y"],
                                color=RED))
        figs["position"] = P.figure("position", [P.panel(
            pts, xlabel="x [m]", ylabel="y [m]", title="position (colour: time)",
            equal=True, height=520)], width=620)
    if pos is not None and want("displacement"):
        lines = [P.series("log", pos["t"], np.hypot(pos["x"] - pos["x"].iloc[0],
                                                    pos["y"] - pos["y"].iloc[0]))]
        if has_truth:
            assert sim_log is not None
            lines.append(P.series("simulation", sim_log["t"] + t0, np.hypot(
                sim_log["true_x"] - sim_log["true_x"].iloc[0],
                sim_log["true_y"] - sim_log["true_y"].iloc[0])))
        figs["displacement"] = P.figure("displacement", [P.panel(
            lines, xlabel="t [s]", ylabel="distance from start [m]")])
    if station is not None and want("push_force"):
        figs.update(_push_figure(log, profile, calibration, params, station))
    return figs


def _lean_figure(log: pd.DataFrame, sim_log: pd.DataFrame | None, eps: list[Any],
                 t0: float) -> dict[str, Any]:
    """Both leans, log and simulation, with the episodes' settled parts and ends."""
    spans = [{"x0": e.settled_from_s, "x1": e.settled_to_s, "color": GREEN, "alpha": 0.08}
             for e in eps if e.settled_from_s is not None and e.settled_to_s is not None]
    ends = [{"x": e.end_s, "color": RED if e.end_reason in ("fall", "abort") else GREY}
            for e in eps]
    panels = []
    for col in ("lean_x", "lean_y"):
        lines = []
        if col in log:
            lines.append(P.series("log", log["t"], np.rad2deg(log[col])))
        if sim_log is not None and col in sim_log:
            lines.append(P.series("simulation", sim_log["t"] + t0, np.rad2deg(sim_log[col])))
        panels.append(P.panel(lines, ylabel=f"{col} [°]", spans=[dict(s) for s in spans],
                              vlines=[dict(v) for v in ends]))
    if eps:
        panels[0]["title"] = ("lean (shaded: settled parts of the episodes; dotted: "
                              "episode ends)")
    off = log.attrs.get("time_offset_s")
    panels[-1]["xlabel"] = (f"t [s] (file time = t + {off:.6g} s)" if isinstance(off, float)
                            and off != 0.0 else "t [s]")
    return P.figure("lean", panels, link_x=True)


def _push_figure(log: pd.DataFrame, profile: Profile, calibration: Any,
                 params: IdentificationResult | None, station: dict[str, Any]
                 ) -> dict[str, dict[str, Any]]:
    from ..errors import BallbotError

    source = station.get("push_source", "none")
    if source == "force sensor":
        f = log[["t", "force_x", "force_y"]]
    elif source.endswith("momentum balance"):
        try:
            f = estimate_force(log, profile, params, calibration,
                                 equation=source.split()[0])
        except BallbotError:
            return {}
    else:
        return {}
    spans = [{"x0": p["t"], "x1": p["t"] + p["duration_s"], "color": GREY, "alpha": 0.25}
             for p in station.get("pushes", []) if p.get("duration_s")]
    return {"push_force": P.figure("push_force", [P.panel(
        [P.series("force x", f["t"], f["force_x"]), P.series("force y", f["t"], f["force_y"])],
        xlabel="t [s]", ylabel="push force [N]",
        title=f"pushes ({source}; shaded: detected)", spans=spans)])}

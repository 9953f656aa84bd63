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


def report_figures(log: pd.DataFrame, sim_log: pd.DataFrame | None, profile: Profile,
                   pos: pd.DataFrame | None, calibration: Any = None,
                   params: IdentificationResult | None = None,
                   station: dict[str, Any] | None = None, eps: list[Any] | None = None,
                   only: Collection[str] | None = None) -> dict[str, Any]:
    """Lean (log and simulation), lean spectrum, torque, position, displacement over
    time (``pos``: the log's reconstructed position, if any) and, for station keeping,
    the push force with the detected pushes; ``only``: just these of :data:`FIGURES`
    (each drawn only when asked: a batch run that needs none draws none)."""
    if only is not None and not only:
        return {}  # not even matplotlib is loaded
    from matplotlib.figure import Figure

    from ..episodes import episodes
    from . import metrics as M

    def want(name: str) -> bool:
        return only is None or name in only

    figs: dict[str, Any] = {}
    eps = episodes(log, profile) if eps is None else eps
    if want("lean"):
        figs["lean"] = _lean_figure(log, sim_log, eps)
    stretches = gain_stretches(log) if want("gains") else []
    if len(stretches) > 1:  # the gains changed: which lean went with which gains
        kinds = [k for k in ("kp", "ki", "kd") if any(c.startswith(k) for c in
                                                      gain_columns(log))]
        fig = Figure(figsize=(10, 2.0 + 1.6 * len(kinds)), layout="constrained")
        axes = fig.subplots(1 + len(kinds), 1, sharex=True)
        for i, g in enumerate(stretches):
            for ax in axes:
                ax.axvspan(g["start_s"], g["end_s"], color="tab:purple" if i % 2 else "0.5",
                           alpha=0.10, lw=0)
        if {"lean_x", "lean_y"} <= set(log.columns):
            axes[0].plot(log["t"], np.rad2deg(np.hypot(log["lean_x"], log["lean_y"])),
                         lw=0.6, color="0.3")
        axes[0].set(ylabel="tilt [°]", title="stretches of constant gains (shaded), "
                    f"{len(stretches) - 1} changes")
        for ax, k in zip(axes[1:], kinds, strict=True):
            for c in (f"{k}_x", f"{k}_y"):
                if c in log.columns:
                    ax.step(log["t"], log[c], where="post", lw=0.9, label=c,
                            ls="-" if c.endswith("x") else "--")
            ax.set(ylabel=f"{k} ({profile.controller.gain_unit})")
            ax.legend(fontsize=7, loc="upper right")
        axes[-1].set(xlabel="t [s]")
        figs["gains"] = fig
    t = log["t"].to_numpy(float)
    if {"lean_x", "lean_y"} <= set(log.columns) and t.size > 64 and want("lean_spectrum"):
        fig = Figure(figsize=(7, 4), layout="constrained")
        ax = fig.subplots()
        for name, src in (("log", log), ("simulation", sim_log)):
            if src is None or "lean_x" not in src or len(src) < 8:
                continue
            fs = 1.0 / float(np.median(np.diff(src["t"])))
            for col, ls in (("lean_x", "-"), ("lean_y", "--")):
                f, pxx = M.lean_psd(np.rad2deg(src[col].to_numpy(float)), fs)
                ax.loglog(f[1:], pxx[1:], ls, lw=0.8, label=f"{col} {name}")
        ax.set(xlabel="frequency [Hz]", ylabel="PSD [deg²/Hz]", title="lean spectrum")
        ax.legend(fontsize=8)
        figs["lean_spectrum"] = fig
    if {"tau_x", "tau_y"} <= set(log.columns) and want("torque"):
        fig = Figure(figsize=(10, 3), layout="constrained")
        ax = fig.subplots()
        ax.plot(log["t"], log["tau_x"], lw=0.6, label="tau_x")
        ax.plot(log["t"], log["tau_y"], lw=0.6, label="tau_y")
        unit = "command" if log.attrs.get("torque_unit") == "command" else "N m"
        lim = M.torque_limit(log, profile)  # torque_max, or the command's cap
        ax.axhline(lim, color="0.5", ls="--", lw=0.6)
        ax.axhline(-lim, color="0.5", ls="--", lw=0.6)
        ax.set(xlabel="t [s]", ylabel=f"torque [{unit}]")
        ax.legend(fontsize=8)
        figs["torque"] = fig
    if pos is not None and want("position"):
        fig = Figure(figsize=(6, 5.5), layout="constrained")
        ax = fig.subplots()
        sc = ax.scatter(pos["x"], pos["y"], c=pos["t"], s=2, cmap="viridis", label="log")
        fig.colorbar(sc, ax=ax, label="t [s]")
        if sim_log is not None and {"true_x", "true_y"} <= set(sim_log.columns):
            ax.plot(sim_log["true_x"], sim_log["true_y"], "r-", lw=0.7, label="simulation")
        ax.set(xlabel="x [m]", ylabel="y [m]", title="position")
        ax.set_aspect("equal", adjustable="datalim")
        ax.legend(fontsize=8)
        figs["position"] = fig
    if pos is not None and want("displacement"):
        fig = Figure(figsize=(10, 3), layout="constrained")
        ax = fig.subplots()
        ax.plot(pos["t"], np.hypot(pos["x"] - pos["x"].iloc[0], pos["y"] - pos["y"].iloc[0]),
                lw=0.8, label="log")
        if sim_log is not None and {"true_x", "true_y"} <= set(sim_log.columns):
            t0 = float(sim_log.attrs.get("t0_log_s", t[0]))
            ax.plot(sim_log["t"] + t0, np.hypot(sim_log["true_x"] - sim_log["true_x"].iloc[0],
                                                sim_log["true_y"] - sim_log["true_y"].iloc[0]),
                    lw=0.8, label="simulation")
        ax.set(xlabel="t [s]", ylabel="distance from start [m]")
        ax.legend(fontsize=8)
        figs["displacement"] = fig
    if station is not None and want("push_force"):
        figs.update(_push_figure(log, profile, calibration, params, station))
    return figs


def _lean_figure(log: pd.DataFrame, sim_log: pd.DataFrame | None, eps: list[Any]) -> Any:
    """Both leans, log and simulation, with the episodes' settled parts and ends."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 5), layout="constrained")
    axes = fig.subplots(2, 1, sharex=True)
    for ax in axes:  # settled parts shaded, ends of episodes marked with why
        for e in eps:
            if e.settled_from_s is not None and e.settled_to_s is not None:
                ax.axvspan(e.settled_from_s, e.settled_to_s, color="tab:green", alpha=0.08,
                           lw=0)
            ax.axvline(e.end_s, color="tab:red" if e.end_reason in ("fall", "abort")
                       else "0.6", lw=0.6, ls=":")
    if eps:
        axes[0].set_title("lean (shaded: settled parts of the episodes; dotted: episode ends)",
                          fontsize=9)
    for ax, col in zip(axes, ("lean_x", "lean_y"), strict=True):
        if col in log:
            ax.plot(log["t"], np.rad2deg(log[col]), lw=0.7, label="log")
        if sim_log is not None and col in sim_log:
            t0 = float(sim_log.attrs.get("t0_log_s", log["t"].iloc[0]))
            ax.plot(sim_log["t"] + t0, np.rad2deg(sim_log[col]), lw=0.7, label="simulation")
        ax.set(ylabel=f"{col} [°]")
        ax.legend(fontsize=8, loc="upper right")
    off = log.attrs.get("time_offset_s")
    axes[-1].set_xlabel(f"t [s] (file time = t + {off:.6g} s)" if isinstance(off, float)
                        and off != 0.0 else "t [s]")
    return fig


def _push_figure(log: pd.DataFrame, profile: Profile, calibration: Any,
                 params: IdentificationResult | None, station: dict[str, Any]) -> dict[str, Any]:
    from matplotlib.figure import Figure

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
    fig = Figure(figsize=(10, 3), layout="constrained")
    ax = fig.subplots()
    ax.plot(f["t"], f["force_x"], lw=0.6, label="force x")
    ax.plot(f["t"], f["force_y"], lw=0.6, label="force y")
    for p in station.get("pushes", []):
        if p.get("duration_s"):
            ax.axvspan(p["t"], p["t"] + p["duration_s"], color="0.85", zorder=0)
    ax.set(xlabel="t [s]", ylabel="push force [N]", title=f"pushes ({source}; shaded: "
           "detected)")
    ax.legend(fontsize=8)
    return {"push_force": fig}

"""Reports: metrics of a log beside the same scenario re-simulated.

``build_report`` computes the metrics of the log (``ballbot.metrics/1``), re-simulates
the scenario on the plant with the identified parameters (or the profile's), the
profile's controller and the detected pushes, computes the same metrics there, and makes
the figures. ``write_report`` writes ``report.html`` (self-contained, figures
embedded), ``metrics.json`` and the PNGs, atomically.
"""

from __future__ import annotations

import html
import json
import math
import operator
import re
import warnings
from collections.abc import Collection
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast, get_args

import numpy as np
import pandas as pd

from ..consistency import frame_consistency
from ..control.runtime import Kind
from ..episodes import Episode, episodes
from ..errors import BallbotWarning, ConfigError
from ..gains import gain_stretches, gains_at
from ..identify.result import logs_truth
from ..io.ingest.logs import rate_differs
from ..profiles import Profile
from . import fidelity as F
from . import metrics as M
from .result import CheckOutcome, Report

if TYPE_CHECKING:
    from ..identify.result import IdentificationResult

#: the report kinds
KINDS = ("balancing", "station-keeping", "trajectory")
#: the file of a report's figures as data (what its page draws), and its schema
FIGURES_FILE, FIGURES_SCHEMA = "figures.json", "ballbot.figures/1"
_OPS = {"<=": operator.le, ">=": operator.ge, "<": operator.lt, ">": operator.gt,
        "==": operator.eq}


def detect_kind(log: pd.DataFrame, profile: Profile | None = None,
                params: IdentificationResult | None = None, calibration: Any = None,
                eps: list[Episode] | None = None) -> str:
    """Pushes on the force sensor, a moving reference, the controller mode, or (with
    a profile) pushes found from the momentum balance; balancing otherwise."""
    if M.detect_pushes(log):
        return "station-keeping"
    if {"x_ref", "y_ref"} <= set(log.columns) and (np.ptp(log["x_ref"]) > 0.05
                                                   or np.ptp(log["y_ref"]) > 0.05):
        return "trajectory"
    if "mode" in log.columns and len(log):
        mode = str(pd.Series(log["mode"]).astype(str).mode().iloc[0])
        if mode == "station_keeping":
            return "station-keeping"
        if mode in ("trajectory", "balancing"):
            return mode
    if profile is not None and M.find_pushes(log, profile, params, calibration, eps)[0]:
        return "station-keeping"
    return "balancing"


def compute_metrics(log: pd.DataFrame, profile: Profile, kind: str,
                    calibration: Any = None, params: IdentificationResult | None = None,
                    position: tuple[pd.DataFrame | None, str | None] | None = None,
                    eps: list[Episode] | None = None) -> dict[str, Any]:
    """The metrics of ``kind``; ``position`` is :func:`metrics.position` of the log when
    the caller has it already, ``eps`` the log's episodes likewise."""
    pos, why = position if position is not None else M.position(log, profile, calibration)
    eps = episodes(log, profile) if eps is None else eps
    out = {"balancing": M.balancing(log, profile, pos, eps=eps)}
    frames: dict[str, Any] = {"checks": {}, "warnings": []}
    if eps:  # the frames are checked on the control law: no balancing, nothing to check
        frames = frame_consistency(log, profile, calibration, position=pos, eps=eps)
    out["balancing"]["frames"] = {k: v["result"] for k, v in frames["checks"].items()}
    if frames["warnings"]:
        out["balancing"]["missing"]["frames"] = "; ".join(frames["warnings"])
        for w in frames["warnings"]:
            warnings.warn(f"{log.attrs.get('source', 'the log')}: {w}", BallbotWarning,
                          stacklevel=2)
    if why:
        out["balancing"]["missing"]["position"] = why
    if kind == "station-keeping":
        out["station_keeping"] = M.station_keeping(log, pos, profile, params, calibration,
                                                   eps=eps)
    if kind == "trajectory":
        out["trajectory"] = M.trajectory_metrics(log, pos)
    return out


def flat(metrics: dict[str, Any]) -> dict[str, Any]:
    """Scalar metrics by name (the names ``--check`` uses)."""
    out: dict[str, Any] = {}
    for group in metrics.values():
        for k, v in group.items():
            if isinstance(v, int | float | bool) or v is None:
                out[k] = v
    return out


def parse_check(expr: str) -> tuple[str, str, float]:
    m = re.fullmatch(r"\s*([A-Za-z0-9_]+)\s*(<=|>=|==|<|>)\s*(\S+)\s*", expr)
    limit = None
    if m:
        try:
            limit = float(m.group(3))
        except ValueError:
            limit = None
    if m is None or limit is None or not math.isfinite(limit):
        raise ConfigError(f"check {expr!r}: expected NAME<=NUMBER (or <, >=, >, ==) "
                          "with a finite number, e.g. lean_max_deg<=0.15")
    return m.group(1), m.group(2), limit


def parse_checks(checks: list[str]) -> list[tuple[str, str, float]]:
    """Every ``--check`` parsed (so a malformed one fails before any work)."""
    return [parse_check(c) for c in checks]


def evaluate_checks(checks: list[str], metrics: dict[str, Any]) -> tuple[CheckOutcome, ...]:
    """Each ``NAME<=NUMBER`` / ``NAME>=NUMBER`` check against the flattened metrics: the
    check, the metric's value, whether it passed. In a log without balancing (no
    episode) no check is evaluated, and none passes."""
    values = flat(metrics)
    idle = (metrics.get("balancing") or {}).get("balancing_found") is False
    out = []
    for expr in checks:
        name, op, limit = parse_check(expr)
        if name not in values:
            raise ConfigError(f"check {expr!r}: no metric '{name}' in this report "
                              f"(have: {', '.join(sorted(values))})")
        v = values[name]
        if idle:
            out.append(CheckOutcome(expr, v, False, "no balancing found in the log"))
            continue
        ok = v is not None and bool(_OPS[op](v, limit))
        out.append(CheckOutcome(expr, v, ok))
    return tuple(out)


CONTROLLERS = get_args(Kind)


def _initial_state(log: pd.DataFrame) -> dict[str, list[float]]:
    """The log's first lean and lean rate (gyro, plane convention), for the simulator."""
    out: dict[str, list[float]] = {}
    first = log.iloc[0]
    if {"lean_x", "lean_y"} <= set(log.columns):
        lean = [float(np.rad2deg(first["lean_x"])), float(np.rad2deg(first["lean_y"]))]
        if np.all(np.isfinite(lean)):
            out["lean_deg"] = lean
    derived = log.attrs.get("derived") or {}
    if {"rate_x", "rate_y"} <= set(derived) and "lean_deg" in out and len(log) >= 5:
        # rates differentiated from the angles: from the episode's own first samples (a
        # window reaching back before the engagement would mix in the hand-held start)
        from ..signals import smooth_derivative

        head = log.iloc[:max(5, int(np.searchsorted(log["t"], log["t"].iloc[0] + 0.05)))]
        rate = [float(np.rad2deg(smooth_derivative(head["t"].to_numpy(float),
                                                   head[c].to_numpy(float))[0][0]))
                for c in ("lean_x", "lean_y")]
        if np.all(np.isfinite(rate)):
            out["lean_rate_deg_s"] = rate
    elif {"rate_x", "rate_y"} <= set(log.columns):
        rate = [float(np.rad2deg(first["rate_y"])), float(np.rad2deg(-first["rate_x"]))]
        if np.all(np.isfinite(rate)):
            out["lean_rate_deg_s"] = rate
    return out


def _resimulate(log: pd.DataFrame, profile: Profile, kind: str,
                params: IdentificationResult | None, metrics: dict[str, Any],
                eps: list[Episode]) -> tuple[pd.DataFrame | None, dict[str, Any]]:
    """The log's scenario on the plant: identified body (or the profile's), the
    controller type the log records (canonical logs carry no gains: those are the
    profile's), the detected pushes. Returns the log and how it was set up."""
    from .. import sim

    # a real log holds an idle start, launches and falls: re-simulate its first
    # episode, from that episode's first state, for its duration
    t_log = log["t"].to_numpy(float)
    if eps and (eps[0].start_s > t_log[0] or eps[0].end_s < t_log[-1]):
        keep = (t_log >= eps[0].start_s) & (t_log <= eps[0].end_s)
        window = log[keep].reset_index(drop=True)
        window.attrs = dict(log.attrs)
        log = window
    duration = float(log["t"].iloc[-1] - log["t"].iloc[0])
    rate = log.attrs.get("measured_rate_hz")
    rate_from = "profile"
    if rate_differs(rate, profile.controller.rate) and 1.0 <= rate <= 20_000.0:
        # the firmware's loop runs slower than the profile asks: simulate the loop it ran
        profile = _with_controller(profile, rate=rate)
        rate_from = "log (measured)"
    logged_gains = gains_at(log, float(log["t"].iloc[0]))
    if logged_gains and {"kp_x", "ki_x", "kd_x"} <= set(logged_gains):
        # the gains the firmware ran at the episode's start, not the profile's
        profile = _with_controller(profile, pid={k: logged_gains[f"{k}_x"]
                                                 for k in ("kp", "ki", "kd")})
    logged = str(log.attrs.get("controller", ""))
    controller = logged if logged in CONTROLLERS else profile.controller.type
    setup: dict[str, Any] = {
        "plant": "identified" if params is not None else "profile",
        "controller": controller,
        "controller_from": "log" if logged in CONTROLLERS else "profile",
        "gains_from": "log (at the episode's start)" if logged_gains else "profile",
        "duration_s": duration,
        "rate_hz": float(profile.controller.rate), "rate_from": rate_from,
        "start_s": float(log["t"].iloc[0])}
    if params is not None and not params.trustworthy:
        setup["plant_warning"] = ("the identified constants failed their verdict ("
                                  + "; ".join(params.verdict.reasons) + "); the "
                                  "re-simulation uses them all the same: read it with care")
    if duration <= 0.1:
        return None, setup
    command = log.attrs.get("torque_unit") == "command"
    scale_entry = params.physical.torque_scale if command and params is not None else None
    scale = scale_entry.value if scale_entry is not None else None
    plant = params.plant_values() if params is not None else None
    unstable = _unstable_controller(profile, controller, scale,
                                    "the log's" if logged_gains else "the profile's", plant)
    if unstable:
        setup["skipped"] = unstable
        return None, setup
    if profile.controller.command_gains and controller == "pid":
        setup["gains_from"] = (setup["gains_from"] + ", in command units × " + (
            f"the identified scale {scale:.4g} N·m per unit" if scale is not None else
            f"the profile's scale {profile.source.command_scale:g} N·m per unit"))
    if command:
        setup["torque"] = (f"the log's torque is a command: the simulation's torque is shown "
                           f"in command units, divided by the identified scale {scale:.4g} "
                           "N·m per unit" if scale is not None else
                           "the log's torque is a command of unknown scale: the simulation's "
                           "torque is in N·m, compare shapes only (identify the log and pass "
                           "its parameters to use the scale)")
    phys = None
    if params is not None:
        phys = params.physical.values()
        setup["body"] = phys
        truth = logs_truth([log])
        if truth is not None:  # a synthetic log: how far the identified constants are off
            setup["constants_against_truth"] = {
                n: {"error_pct": None if c["relative_error"] is None else
                    100 * c["relative_error"], "z": c["z"]}
                for n, c in params.against_truth(truth).items()}
    opts: dict[str, Any] = {}
    scenario = {"balancing": "balancing", "station-keeping": "station-keeping",
                "trajectory": "trajectory"}[kind]
    opts["initial_state"] = _initial_state(log)
    setup["initial_state"] = opts["initial_state"]
    if kind == "station-keeping":
        opts["pushes"] = [{"t": p["t"] - float(log["t"].iloc[0]), "duration": p["duration_s"],
                           "force": p["mean_force_n"], "direction_deg": p["direction_deg"]}
                          for p in metrics["station_keeping"]["pushes"]
                          if p["mean_force_n"] is not None]
        setup["pushes_replayed"] = len(opts["pushes"])
    if kind == "trajectory":
        goal = log[["x_ref", "y_ref"]].iloc[-1].to_numpy(float)
        moving = np.nonzero(np.hypot(log["x_ref"].to_numpy(), log["y_ref"].to_numpy())
                            > 1e-9)[0]
        opts.update({"goal": goal.tolist(), "t_start": float(log["t"].iloc[moving[0]]) if
                     moving.size else 1.0})
    if plant and "mu_v" in plant:  # a voltage drive: its back-EMF damps the rolling too
        setup["back_emf"] = plant["mu_v"]
    out = sim.simulate(scenario, profile, seed=0, duration=duration, noise=True,
                       params=plant, controller=cast(Kind, controller), torque_scale=scale,
                       **opts)
    out.attrs["t0_log_s"] = float(log["t"].iloc[0])
    stretches = gain_stretches(log)
    if controller == "pid" and len(stretches) > 1:
        setup["gain_stretches"] = _resimulate_stretches(log, stretches, profile, plant,
                                                        scale, eps[0])
    if command and scale is not None:  # compare torques in the log's unit
        for c in ("tau_x", "tau_y", "tau_z"):
            if c in out:
                out[c] = out[c] / scale
        out.attrs["torque_unit"] = "command"
    setup["noise"] = "the profile's IMU and odometry noise"
    settle = (eps[0].settled_from_s - eps[0].start_s
              if eps and eps[0].settled_from_s is not None else None)
    settled_to = (eps[0].settled_to_s - eps[0].start_s
                  if eps and eps[0].settled_to_s is not None else None)
    setup["fidelity"] = F.fidelity(log, out, settle,
                                   same_torque_unit=not command or scale is not None,
                                   settled_to_s=settled_to)
    fall = (out.attrs.get("truth") or {}).get("fall")
    log_falls = bool(eps) and eps[0].end_reason == "fall"
    if fall and (not log_falls or fall["time"] < 0.5 * duration):
        setup["fidelity"]["verdict"] = "poor"
        when = f"the log only at {duration:.2f} s" if log_falls else "while the log balances"
        setup["fall"] = (f"the simulation falls at {fall['time']:.2f} s, {when}: the "
                         "profile's controller or plant is not what the log shows; do not "
                         "read the comparison")
    return out, setup


def _with_controller(profile: Profile, rate: float | None = None,
                     pid: dict[str, float] | None = None) -> Profile:
    """The profile with the loop rate or the PID gains the log ran (a new profile; the
    given one is not changed)."""
    c = profile.controller
    update: dict[str, Any] = {}
    if rate is not None:
        update["rate"] = rate
    if pid is not None:
        update["pid"] = c.pid.model_copy(update=pid)
    return profile.model_copy(update={"controller": c.model_copy(update=update)})


STRETCH_MIN_S = 1.0    # shorter stretches of constant gains are not re-simulated
STRETCHES_MAX = 100


def _resimulate_stretches(log: pd.DataFrame, stretches: list[dict[str, Any]],
                          profile: Profile, phys: dict[str, Any] | None, scale: float | None,
                          episode: Episode) -> list[dict[str, Any]]:
    """Each of the log's ``stretches`` of constant gains inside the episode's settled part
    re-simulated with its own gains, from the log's state at its start, for its length:
    the simulated lean RMS beside the log's, and whether the model falls with them."""
    from .. import sim

    if episode.settled_from_s is None or episode.settled_to_s is None:
        return []
    t = log["t"].to_numpy(float)
    out: list[dict[str, Any]] = []
    for g in stretches:
        a, b = max(g["start_s"], episode.settled_from_s), min(g["end_s"], episode.settled_to_s)
        if b - a < STRETCH_MIN_S or len(out) >= STRETCHES_MAX or not {
                "kp_x", "ki_x", "kd_x"} <= set(g):
            continue
        part = log[(t >= a) & (t <= b)].reset_index(drop=True)
        pid = {k: g[f"{k}_x"] for k in ("kp", "ki", "kd")}
        prof = _with_controller(profile, pid=pid)
        row: dict[str, Any] = {"start_s": a, "end_s": b, **pid}
        try:
            run = sim.simulate("balancing", prof, seed=0, duration=b - a, noise=True,
                               params=phys, controller="pid", torque_scale=scale,
                               initial_state=_initial_state(part))
        except ConfigError as err:
            row["skipped"] = str(err)
            out.append(row)
            continue
        fall = (run.attrs.get("truth") or {}).get("fall")
        row["sim_falls"] = bool(fall)
        for c in ("lean_x", "lean_y"):
            row[f"log_{c}_rms_deg"] = float(np.rad2deg(np.sqrt(np.nanmean(
                part[c].to_numpy(float) ** 2))))
            row[f"sim_{c}_rms_deg"] = float(np.rad2deg(np.sqrt(np.nanmean(
                run[c].to_numpy(float) ** 2))))
        out.append(row)
    return out


def _file_times(metrics: dict[str, Any], offset: Any) -> None:
    """The file's own time beside the zero-based ``t`` (``t = 0`` is file time
    ``offset``): in the balancing group and each episode."""
    bal = metrics.get("balancing")
    if bal is None or not isinstance(offset, int | float) or not math.isfinite(offset):
        return
    bal["time_offset_s"] = float(offset)
    if (date := M.file_date(offset, seconds=True)) is not None:
        bal["start_date"] = date
    for e in bal.get("episodes", []):
        e["start_file_s"] = e["start_s"] + offset
        e["end_file_s"] = e["end_s"] + offset


def _unstable_controller(profile: Profile, controller: str, torque_scale: float | None = None,
                         whose: str = "the profile's", plant: dict[str, float] | None = None
                         ) -> str | None:
    """Why the profile's controller would not balance its own model (with ``plant``'s
    identified values, e.g. a voltage drive's back-EMF damping as ``mu_v``), or None."""
    from dataclasses import replace

    from ..control import CascadeGains, is_stable
    from ..model import PlanarParams

    if controller != "pid":
        return None  # LQR designs are stable by construction
    c = profile.controller
    try:
        gains = CascadeGains.from_profile(profile, torque_scale)
    except ConfigError as err:
        return str(err)
    if is_stable(replace(PlanarParams.from_profile(profile), **(plant or {})), gains,
                 dt=1.0 / c.rate):
        return None
    return (f"{whose} PID gains do not stabilise the profile's planar model at "
            f"{c.rate:g} Hz (ballbot profile show lists the poles): a re-simulation would "
            "only fall; check the gains' units, or the torque's scale")


def build_report(log: pd.DataFrame, profile: Profile, kind: str = "auto",
                 calibration: Any = None, params: IdentificationResult | None = None,
                 checks: list[str] | None = None, simulate: bool = True,
                 source: str | None = None, figures: Collection[str] | None = None) -> Report:
    """Metrics, figures and checks of one log: the kind detected (or given), the log
    re-simulated beside it (``simulate``) on the identified plant (``params``, the result of
    :class:`~ballbot_analysis.identify.PlanarIdentifier`) or the profile's, the checks
    evaluated. ``source`` names the log in the report (default: its ``attrs["source"]``).
    ``figures``: which of :data:`~ballbot_analysis.report.figures.FIGURES` to draw
    (default all, those the log has data for; empty: none, the fastest for batch runs).
    """
    from .figures import figure_selection, report_figures

    if kind != "auto" and kind not in KINDS:
        raise ConfigError(f"kind: expected auto or one of {', '.join(KINDS)}, found {kind!r}")
    only = figure_selection(figures)
    eps = episodes(log, profile)
    if kind == "auto":  # nothing balanced: no pushes to find either
        kind = detect_kind(log, profile, params, calibration, eps) if eps else "balancing"
    position = M.position(log, profile, calibration)
    metrics = compute_metrics(log, profile, kind, calibration, params, position, eps)
    _file_times(metrics, log.attrs.get("time_offset_s"))
    sim_log: pd.DataFrame | None = None
    setup: dict[str, Any] | None = None
    found = bool(metrics["balancing"].get("balancing_found", bool(eps)))
    if simulate and found:
        sim_log, setup = _resimulate(log, profile, kind, params, metrics, eps)
    elif simulate:
        setup = {"skipped": "no balancing found in the log"}
    sim_metrics = compute_metrics(sim_log, profile, kind) if sim_log is not None else None
    drawn = report_figures(log, sim_log, profile, position[0], calibration, params,
                           metrics.get("station_keeping"), eps=eps, only=only)
    if setup and setup.get("fidelity") and (only is None or "fidelity" in only):
        drawn["fidelity"] = F.figure(setup["fidelity"])
    return Report(kind, metrics, sim_metrics, evaluate_checks(checks or [], metrics),
                  simulation_setup=setup,
                  source=str(log.attrs.get("source", "")) if source is None else source,
                  figures=drawn)


def _table(rows: dict[str, Any], sim_rows: dict[str, Any] | None) -> str:
    head = "<tr><th>metric</th><th>log</th>" + ("<th>simulation</th>" if sim_rows else "") \
        + "</tr>"
    body = []
    for k, v in rows.items():
        s = "" if sim_rows is None else f"<td>{_fmt(sim_rows.get(k))}</td>"
        body.append(f"<tr><td>{html.escape(k)}</td><td>{_fmt(v)}</td>{s}</tr>")
    return f"<table>{head}{''.join(body)}</table>"


def _rows_table(rows: list[dict[str, Any]]) -> str:
    """One row per item (e.g. per push), the union of their keys as columns."""
    cols = list(dict.fromkeys(k for r in rows for k in r))
    head = "".join(f"<th>{html.escape(c)}</th>" for c in cols)
    body = "".join("<tr>" + "".join(f"<td>{_fmt(r.get(c))}</td>" for c in cols) + "</tr>"
                   for r in rows)
    return f"<div class='wide'><table><tr>{head}</tr>{body}</table></div>"


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return html.escape("-" if v is None else str(v))


def write_report(rep: Report, out: str | Path, manifest: dict[str, Any] | None = None,
                 overwrite: bool = False, png: bool = False) -> list[str]:
    """report.html (its figures interactive: zoom, pan, values on hover), metrics.json,
    with ``png`` one PNG per figure, and manifest.json listing them, in the folder
    ``out``, together; the manifest is ``manifest``
    (:func:`ballbot_analysis.io.provenance.manifest.manifest`), else the report's own, else
    a minimal one naming the log."""
    from ..io.provenance.atomic import staged_outputs
    from ..io.provenance.manifest import input_entry
    from ..io.provenance.manifest import manifest as make_manifest

    if manifest is None:
        manifest = rep.manifest or make_manifest(
            "report", [input_entry(rep.source)] if rep.source else [])
    with staged_outputs("report", folder=out, overwrite=overwrite,
                        inputs=[rep.source] if rep.source else []) as stage:
        return write_report_files(rep, stage.dir, manifest, png=png)


CAPTIONS = {
    "lean": "Lean per plane, log and re-simulation; shaded: the settled parts of the balancing "
            "episodes (the metrics' range), dotted: where each episode ended.",
    "lean_spectrum": "Welch spectrum of the lean, log and re-simulation.",
    "gains": "The controller's gains as the log records them; shaded, the stretches of "
             "constant gains (the table gives each one's settled lean).",
    "torque": "Commanded torque per axis, dashed: its limit (the profile's torque_max, or "
              "for a command the source.command_limit).",
    "position": "Reconstructed ball path.",
    "displacement": "Distance from the start, log and re-simulation.",
    "push_force": "Push force (sensor or momentum-balance estimate), detected pushes shaded.",
    "fidelity": "How closely the re-simulation stands in for the log: blue, the simulated "
                "over the logged RMS of the lean (and of the torque, in the same unit) over "
                "the settled part, green band 1/1.5 to 1.5; orange, the lean's NRMSE over the "
                "first second from the shared initial state, when the log starts with a "
                "transient (0.25 or less is good).",
}


def _fidelity_table(f: dict[str, Any] | None) -> str:
    if not f:
        return ""
    rows = [("verdict", f["verdict"]),
            ("transient NRMSE of the lean", f.get("transient_nrmse")),
            ("over the first", f"{f['transient_s']:.2f} s"),
            ("spectral distance of the lean", None if f.get("spectrum_distance_db") is None
             else f"{f['spectrum_distance_db']:.2f} dB"),
            *((f"RMS ratio sim/log, {k}", v) for k, v in f["rms_ratio"].items())]
    return ("<h3>fidelity of the re-simulation</h3><table>" + "".join(
        f"<tr><th>{html.escape(k)}</th><td>{_fmt(v)}</td></tr>" for k, v in rows)
        + "</table>")


def _setup_value(v: Any) -> str:
    if isinstance(v, dict):
        return ", ".join(f"{k} {_setup_value(x)}" for k, x in v.items())
    if isinstance(v, list):
        return ", ".join(_setup_value(x) for x in v)
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def headline(rep: Report) -> list[str]:
    """The few sentences a reader wants first: what the log is, its episodes, the key
    numbers with units, the checks, and whether the comparison with the simulation is
    worth reading."""
    bal = rep.metrics.get("balancing", {})
    if bal.get("balancing_found") is False:
        why = bal.get("missing", {}).get("episodes", "no balancing found")
        out = [why[0].upper() + why[1:] + "."]
        if rep.checks:
            out.append("Checks NOT EVALUATED (no balancing to check): "
                       + ", ".join(c.check for c in rep.checks) + ".")
        return out
    out = [f"{rep.kind} log, {bal.get('episodes_count', 0)} balancing episode(s) "
           f"({', '.join(e['end_reason'] for e in bal.get('episodes', [])) or 'none'}), "
           f"{bal.get('settled_duration_s', 0.0):.1f} s settled."]
    nums = [f"{label} {bal[k]:.3g}{unit}" for k, label, unit in (
        ("lean_x_rms_deg", "lean x RMS", "°"), ("lean_y_rms_deg", "lean y RMS", "°"),
        ("lean_max_deg", "lean max", "°"), ("patch_radius_m", "patch radius", " m"))
        if isinstance(bal.get(k), int | float)]
    if nums:
        out.append("Over the settled parts: " + ", ".join(nums) + ".")
    if isinstance(bal.get("time_offset_s"), float) and bal["time_offset_s"] != 0.0:
        when = bal.get("start_date") or f"{bal['time_offset_s']:.6g} s"
        out.append(f"Times are from the log's first row: t = 0 is the file's time "
                   f"{when} (the episodes table gives both).")
    sk = rep.metrics.get("station_keeping")
    if sk:
        out.append(f"{sk.get('pushes_detected', 0)} push(es) found ({sk.get('push_source')}).")
    if rep.checks:
        failed = [c.check for c in rep.checks if not c.passed]
        out.append("Checks: all passed." if not failed else f"Checks FAILED: {', '.join(failed)}.")
    setup = rep.simulation_setup or {}
    if setup.get("skipped"):
        out.append(f"No re-simulation: {setup['skipped']}")
    elif setup.get("fall"):
        out.append(f"Re-simulation: {setup['fall']}")
    elif setup.get("fidelity"):
        line = F.summary(setup["fidelity"])
        out.append(line[0].upper() + line[1:] + ".")
    if setup.get("plant_warning"):
        out.append(f"Plant: {setup['plant_warning']}.")
    if bal.get("missing", {}).get("frames"):
        out.append(f"Frames: {bal['missing']['frames']}")
    return out


def write_report_files(rep: Report, out: Path, manifest: dict[str, Any] | None = None,
                       png: bool = False) -> list[str]:
    """The report's files, written into the existing folder ``out`` (a staging folder:
    :func:`write_report` publishes them together); the manifest is ``manifest`` or the
    report's own (none when both are None), its ``outputs`` the files written; with
    ``png``, each figure also as ``NAME.png``."""
    from ..io import write_json
    from ..io.writers.figures import png_bytes
    from .plotspec import html_figure, page_assets, to_matplotlib

    names = []
    for name, spec in rep.figures.items() if png else ():
        (out / f"{name}.png").write_bytes(png_bytes(to_matplotlib(spec)))
        names.append(f"{name}.png")
    imgs = [html_figure(spec, CAPTIONS.get(name, name)) for name, spec in rep.figures.items()]
    sections = []
    for group, vals in rep.metrics.items():
        scalars = {k: v for k, v in vals.items() if not isinstance(v, dict | list)}
        sim_vals = (rep.simulated or {}).get(group) if rep.simulated else None
        sections.append(f"<h2>{html.escape(group)}</h2>" + _table(scalars, sim_vals))
        if vals.get("episodes"):
            sections.append("<h3>episodes</h3>" + _rows_table(vals["episodes"]))
        if vals.get("pushes"):
            sections.append("<h3>pushes</h3>" + _rows_table(vals["pushes"]))
        if vals.get("gain_stretches"):
            sections.append("<h3>stretches of constant gains (from the log)</h3>"
                            + _rows_table(vals["gain_stretches"]))
        if vals.get("missing"):
            sections.append("<p class='missing'>not computed: " + "; ".join(
                f"{html.escape(k)} ({html.escape(v)})" for k, v in vals["missing"].items())
                + "</p>")
    checks = "".join(f"<li class='{'ok' if c.passed else 'fail'}'>{html.escape(c.check)}"
                     f": {_fmt(c.value)} — {'pass' if c.passed else 'FAIL'}</li>"
                     for c in rep.checks)
    page = ("<!doctype html><html><head><meta charset='utf-8'><title>ballbot report</title>"
            "<style>body{font-family:sans-serif;max-width:1100px;margin:auto}"
            "td,th{padding:2px 10px;border-bottom:1px solid #ddd}.fail{color:#b00}"
            ".ok{color:#070}.missing{color:#666}img{max-width:100%}.wide{overflow-x:auto}"
            ".headline{background:#f4f6f8;padding:4px 14px;border-left:4px solid #468}"
            "figcaption{color:#444;font-size:90%}</style>"
            + (page_assets() if imgs else "") + "</head><body>"
            f"<h1>{html.escape(rep.kind)} report</h1><p>{html.escape(rep.source)} — "
            f"ballbot-analysis {rep.package_version}</p>"
            + "<div class='headline'>" + "".join(f"<p>{html.escape(x)}</p>"
                                                  for x in headline(rep)) + "</div>"
            + (f"<h2>checks</h2><ul>{checks}</ul>" if rep.checks else "")
            + (("<h2>re-simulation</h2><table>" + "".join(
                f"<tr><th>{html.escape(str(k).replace('_', ' '))}</th>"
                f"<td>{html.escape(_setup_value(v))}</td></tr>"
                for k, v in rep.simulation_setup.items()
                if k not in ("fidelity", "gain_stretches")) + "</table>")
               if rep.simulation_setup else "")
            + _fidelity_table((rep.simulation_setup or {}).get("fidelity"))
            + (("<h3>each stretch of constant gains re-simulated with its own gains</h3>"
                + _rows_table((rep.simulation_setup or {})["gain_stretches"]))
               if (rep.simulation_setup or {}).get("gain_stretches") else "")
            + "".join(sections)
            + ("<h2>figures</h2><p class='missing'>Wheel: zoom (Shift: the y axis too); "
               "drag: pan; double click: reset; hover: values.</p>" if imgs else "")
            + "".join(imgs) + "</body></html>")
    (out / "report.html").write_text(page, encoding="utf-8")
    write_json(out / "metrics.json", rep.to_dict())
    files = ["report.html", "metrics.json", *names]
    if rep.figures:  # the figures' data, for ballbot compare and other plots
        (out / FIGURES_FILE).write_text(json.dumps(  # compact: long lists of numbers
            {"schema": FIGURES_SCHEMA, "figures": rep.figures}, sort_keys=True,
            separators=(",", ":"), allow_nan=False), encoding="utf-8")
        files.append(FIGURES_FILE)
    manifest = rep.manifest if manifest is None else manifest
    if manifest is not None:
        write_json(out / "manifest.json", {**manifest, "outputs": [*files, "manifest.json"]})
        files.append("manifest.json")
    return files

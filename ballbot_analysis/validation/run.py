"""``ballbot validate-model``: the three models side by side, open and closed loop.

:func:`validate_model` runs the open-loop scenarios (:mod:`.openloop`) and the closed
loop: each controller (cascaded PID, LQR, reduced LQR) balances, keeps station after
a push and follows a point-to-point move, once on the planar simulator and once on the
3-D model, through the simulator's own sensing and control loop (noise off, the same
seed). It returns a :class:`Validation` whose :meth:`~Validation.save` writes
``validation.json`` (schema ``ballbot.validation/1``), ``validation.html``, the figures,
the MJCF when asked, and ``manifest.json``, all together.
"""

from __future__ import annotations

import html
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import __version__
from ..model import PlanarParams
from .openloop import CROSSINGS, compare

if TYPE_CHECKING:
    import pandas as pd

    from ..profiles import Profile

SCHEMA = "ballbot.validation/1"
CONTROLLERS = ("pid", "lqr", "lqr_reduced")
SETTLE_BAND_M = 0.02    # settled: within 2 cm of the reference from then on
SETTLE_LEAN_DEG = 0.1   # balancing settled: within 0.1° of upright from then on
RELATIVE_FROM_DEG = 1.0  # relative lean errors are compared from 1° of lean on
TOLERANCE_PCT = 0.1     # single-plane open loop, MuJoCo vs the nonlinear lean, 1° to 10°


@dataclass(frozen=True)
class ClosedLoopCase:
    scenario: str
    duration: float
    options: dict[str, Any]
    event_end: float  # when the disturbance or the move ends (settling counts from here)


def closed_loop_cases(profile: Profile, duration_scale: float = 1.0
                      ) -> dict[str, ClosedLoopCase]:
    """Balancing from a 2° lean, a push of a quarter of the body's weight in newtons for
    1 s at its centre of mass, and a 0.7-m point-to-point move."""
    p = PlanarParams.from_profile(profile)
    force = round(0.25 * p.m_b, 2)
    push = [{"t": 1.0, "duration": 1.0, "force": force, "direction_deg": 30.0,
             "height": round(p.l_b, 4)}]
    s = duration_scale
    return {
        "balance": ClosedLoopCase("balancing", 5.0 * s, {"initial_lean_deg": 2.0}, 0.0),
        "push": ClosedLoopCase("station-keeping", 25.0 * s, {"pushes": push}, 2.0),
        "move": ClosedLoopCase("trajectory", 20.0 * s, {"goal": (0.7, 0.0)}, float("nan")),
    }


def run_metrics(log: pd.DataFrame, event_end: float, on_lean: bool = False
                ) -> dict[str, Any]:
    """Peak lean (deg), largest distance from the reference (m), settling time (s after
    the event: from then on within :data:`SETTLE_BAND_M` of the reference, or with
    ``on_lean`` within :data:`SETTLE_LEAN_DEG` of upright; None when it never settles)
    and whether it fell."""
    t = log["t"].to_numpy(float)
    lean = np.rad2deg(np.abs(log[["true_lean_x", "true_lean_y"]].to_numpy(float)))
    ref = (log[["x_ref", "y_ref"]].to_numpy(float) if {"x_ref", "y_ref"} <= set(log.columns)
           else np.zeros((t.size, 2)))
    err = np.hypot(log["true_x"].to_numpy(float) - ref[:, 0],
                   log["true_y"].to_numpy(float) - ref[:, 1])
    fell = log.attrs.get("truth", {}).get("fall") is not None
    if not np.isfinite(event_end):  # a move: it ends when the reference stops moving
        moving = np.nonzero(np.any(np.abs(np.diff(ref, axis=0)) > 1e-9, axis=1))[0]
        event_end = float(t[moving[-1] + 1]) if moving.size else 0.0
    outside = np.nonzero(lean.max(1) > SETTLE_LEAN_DEG if on_lean else err > SETTLE_BAND_M)[0]
    if fell:
        settle = None
    elif outside.size == 0:
        settle = 0.0
    elif outside[-1] == t.size - 1:
        settle = None  # still outside at the end
    else:
        settle = max(0.0, float(t[outside[-1] + 1]) - event_end)
    return {"peak_lean_deg": float(lean.max()), "max_error_m": float(err.max()),
            "settling_s": settle, "fell": fell, "final_lean_deg": float(lean[-1].max()),
            "final_error_m": float(err[-1])}


def closed_loop(profile: Profile, controllers: tuple[str, ...] = CONTROLLERS,
                duration_scale: float = 1.0, seed: int = 1,
                progress: Callable[[str], None] | None = None
                ) -> tuple[dict[str, Any], dict[tuple[str, str], tuple[Any, Any]]]:
    """Every controller on every case, planar and 3-D: the metrics and the logs."""
    from .. import sim
    from .plant import MujocoPlant

    dt = 1.0 / profile.controller.rate
    metrics: dict[str, Any] = {}
    logs: dict[tuple[str, str], tuple[Any, Any]] = {}
    for ctl in controllers:
        metrics[ctl] = {}
        for name, case in closed_loop_cases(profile, duration_scale).items():
            if progress is not None:
                progress(f"closed loop: {ctl}, {name}")
            kw: dict[str, Any] = dict(seed=seed, duration=case.duration, controller=ctl,
                                      noise=False, cpi_true=_nominal_cpi(profile),
                                      **case.options)
            planar = sim.simulate(case.scenario, profile, **kw)
            plant = MujocoPlant(profile)
            mujoco = sim.simulate(case.scenario, profile, plant_step=plant.stepper(dt), **kw)
            lean_only = case.scenario == "balancing"
            a, b = (run_metrics(log, case.event_end, lean_only) for log in (planar, mujoco))
            diff = {k: (None if a[k] is None or b[k] is None else b[k] - a[k])
                    for k in ("peak_lean_deg", "max_error_m", "settling_s")}
            metrics[ctl][name] = {"scenario": case.scenario, "planar": a, "mujoco": b,
                                  "difference": diff}
            logs[(ctl, name)] = (planar, mujoco)
    return metrics, logs


def _nominal_cpi(profile: Profile) -> Any:
    return profile.odometry.cpi() if profile.odometry.type == "mouse" else None


@dataclass
class Validation:
    """What ``validate-model`` found: the open-loop comparison and the closed loop."""

    profile: Profile
    open_loop: dict[str, dict[str, Any]]
    closed: dict[str, Any] = field(default_factory=dict)
    logs: dict[tuple[str, str], tuple[Any, Any]] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """The ``ballbot.validation/1`` JSON."""
        import mujoco

        from .mjcf_model import CONTACT_SOLREF, FRICTION, TIMESTEP

        scen: dict[str, Any] = {}
        for name, r in self.open_loop.items():
            t, nl = r["t"], r["nonlinear"]
            upto = (np.abs(nl) <= np.deg2rad(10.0)) & (np.abs(nl) >= np.deg2rad(
                RELATIVE_FROM_DEG))
            rel = {m: 100.0 * np.abs((r[m][upto] - nl[upto]) / nl[upto])
                   for m in ("linear", "mujoco")}
            scen[name] = {
                "description": r["scenario"].description,
                "crossings": [{k: _num(v) for k, v in row.items()} for row in r["crossings"]],
                "max_err_linear_pct_1_to_10deg": _num(np.nanmax(rel["linear"])),
                "max_err_mujoco_pct_1_to_10deg": _num(np.nanmax(rel["mujoco"])),
                "duration_s": _num(t[-1]),
            }
        return {
            "schema": SCHEMA, "robot": self.profile.name,
            "robot_version": self.profile.version, "package_version": __version__,
            "models": {
                "control_rate_hz": self.profile.controller.rate,
                "linear": "the planar model linearised about upright, inputs held over "
                          "each control tick (zero-order hold)",
                "nonlinear": "the planar model, DOP853 (rtol 1e-11) with events at the "
                             "crossings",
                "mujoco": {"version": mujoco.__version__, "timestep_s": TIMESTEP,
                           "integrator": "RK4", "contact_solref": list(CONTACT_SOLREF),
                           "friction": FRICTION, "noslip_iterations": 10},
                "crossings_deg": list(CROSSINGS),
            },
            "tolerance": {"single_plane_mujoco_pct_1_to_10deg": TOLERANCE_PCT,
                          "why": "in one plane the planar model leaves out nothing the 3-D "
                                 "model has but the contact's compliance and the "
                                 "integrators' error; leaning in both planes couples them, "
                                 "which the planar models leave out (fall-diagonal)"},
            "scenarios": scen,
            "closed_loop": self.closed,
        }

    def figures(self) -> dict[str, Any]:
        """Named matplotlib figures: responses, relative and absolute lean errors, and
        the closed loop (planar beside 3-D) per controller."""
        from .figures import closed_loop_figure, error_figure, response_figure

        figs = {"open_loop_lean": response_figure(self.open_loop),
                "open_loop_error_relative": error_figure(self.open_loop, relative=True),
                "open_loop_error_absolute": error_figure(self.open_loop, relative=False)}
        for ctl in sorted({c for c, _ in self.logs}):
            figs[f"closed_loop_{ctl}"] = closed_loop_figure(
                {n: v for (c, n), v in self.logs.items() if c == ctl}, ctl)
        return figs

    def save(self, out: str | Path, export_mjcf: bool = False, overwrite: bool = False,
             manifest: dict[str, Any] | None = None) -> list[str]:
        """Write the folder ``out`` (all files together, or none)."""
        from ..io.provenance.atomic import staged_outputs
        from ..io.provenance.manifest import manifest as make_manifest

        if manifest is None:
            manifest = make_manifest("validate-model", [], self.profile)
        with staged_outputs("validate-model", folder=out, overwrite=overwrite) as stage:
            return write_files(self, stage.dir, export_mjcf, manifest)


def _num(v: Any) -> Any:
    if v is None:
        return None
    f = float(v)
    return None if not np.isfinite(f) else f


def write_files(v: Validation, out: Path, export_mjcf: bool,
                manifest: dict[str, Any]) -> list[str]:
    """The validation's files into the existing folder ``out``."""
    import matplotlib.pyplot as plt

    from ..io import write_json
    from ..io.writers.figures import embed_figures
    from .mjcf_model import mjcf

    data = v.to_dict()
    write_json(out / "validation.json", data)
    figs = v.figures()
    pngs, imgs = embed_figures(figs, out, lambda name: CAPTIONS[
        "closed_loop" if name.startswith("closed_loop") else name])
    for fig in figs.values():
        plt.close(fig)
    files = ["validation.json", "validation.html", *pngs]
    if export_mjcf:
        (out / f"{v.profile.name}.xml").write_text(mjcf(v.profile), encoding="utf-8")
        files.append(f"{v.profile.name}.xml")
    (out / "validation.html").write_text(page(data, imgs), encoding="utf-8")
    write_json(out / "manifest.json", {**manifest, "outputs": [*files, "manifest.json"]})
    return [*files, "manifest.json"]


CAPTIONS = {
    "open_loop_lean": "Plane-x lean without control: linear (zero-order hold), nonlinear "
                      "planar and MuJoCo 3-D; dots where the nonlinear lean crosses 5°, 10° "
                      "and 45°.",
    "open_loop_error_relative": "Relative lean error against the nonlinear planar model "
                                "(log scale); dotted lines at the crossings.",
    "open_loop_error_absolute": "Absolute lean error against the nonlinear planar model "
                                "(degrees, log scale); dotted lines at the crossings.",
    "closed_loop": "Closed loop, planar simulator (solid) and MuJoCo 3-D model (dashed): "
                   "lean per plane and distance from the reference.",
}


def page(data: dict[str, Any], imgs: list[str]) -> str:
    """The HTML report of a validation JSON."""
    def f(v: Any, digits: int = 4) -> str:
        return "–" if v is None else (f"{v:.{digits}g}" if isinstance(v, float) else
                                       html.escape(str(v)))

    parts = [f"<h1>Model validation: {html.escape(data['robot'])}</h1>",
             f"<p>ballbot-analysis {html.escape(data['package_version'])}, MuJoCo "
             f"{html.escape(data['models']['mujoco']['version'])}; "
             f"{html.escape(data['tolerance']['why'])}.</p>", "<h2>Open loop</h2>"]
    for name, s in data["scenarios"].items():
        rows = "".join(f"<tr><td>{f(r['lean_deg'])}°</td><td>{f(r['t_s'])}</td>"
                       f"<td>{f(r['err_linear_pct'])}</td><td>{f(r['err_mujoco_pct'])}</td>"
                       "</tr>" for r in s["crossings"])
        parts.append(f"<h3>{html.escape(name)}: {html.escape(s['description'])}</h3>"
                     "<table><tr><th>nonlinear lean</th><th>t (s)</th><th>linear error %"
                     f"</th><th>MuJoCo error %</th></tr>{rows}</table><p>largest error up "
                     f"from 1° to 10°: linear {f(s['max_err_linear_pct_1_to_10deg'])} %, "
                     f"MuJoCo {f(s['max_err_mujoco_pct_1_to_10deg'])} %</p>")
    if data.get("closed_loop"):
        parts.append("<h2>Closed loop (planar / MuJoCo)</h2><table><tr><th>controller</th>"
                     "<th>case</th><th>peak lean °</th><th>largest error m</th>"
                     "<th>settling s</th><th>fell</th></tr>")
        for ctl, cases in data["closed_loop"].items():
            for name, c in cases.items():
                a, b = c["planar"], c["mujoco"]
                parts.append(
                    f"<tr><td>{html.escape(ctl)}</td><td>{html.escape(name)}</td>"
                    f"<td>{f(a['peak_lean_deg'])} / {f(b['peak_lean_deg'])}</td>"
                    f"<td>{f(a['max_error_m'])} / {f(b['max_error_m'])}</td>"
                    f"<td>{f(a['settling_s'])} / {f(b['settling_s'])}</td>"
                    f"<td>{a['fell']} / {b['fell']}</td></tr>")
        parts.append("</table>")
    return ("<!doctype html><html><head><meta charset='utf-8'><title>model validation"
            "</title><style>body{font-family:sans-serif;max-width:1100px;margin:auto}"
            "td,th{padding:2px 10px;border-bottom:1px solid #ddd}img{max-width:100%}"
            "figcaption{color:#444;font-size:90%}</style></head><body>"
            + "".join(parts) + "".join(imgs) + "</body></html>")


def validate_model(profile: Profile, closed: bool = True, duration_scale: float = 1.0,
                   controllers: tuple[str, ...] = CONTROLLERS,
                   progress: Callable[[str], None] | None = None) -> Validation:
    """The open-loop comparison and (``closed``) the closed loop for ``profile``."""
    if progress is not None:
        progress("open loop: fall, step, push, fall-diagonal")
    ol = compare(profile)
    metrics, logs = (closed_loop(profile, controllers, duration_scale, progress=progress)
                     if closed else ({}, {}))
    return Validation(profile, ol, metrics, logs)

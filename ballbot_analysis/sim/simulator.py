"""The simulator's entry points: one robot (:func:`simulate`, a canonical log with its
ground truth) or a batch of robots at once (:func:`simulate_batch`)."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from .. import profiles as _profiles
from ..control.runtime import Kind, control_law_from_profile
from ..errors import ConfigError, SimulationError
from ..limits import check_memory, finite_number
from ..model import PlanarParams
from ..motor import drive_from_profile
from ..profiles import Profile
from ..schema import check_table
from ..sensors import ImuModel, MouseArray, odometry_from_profile
from . import scenarios as _scn
from .cpi import run_cpi_series, run_yaw_turns
from .engine import LoopConfig, PlantStep, Traces, run
from .log import canonical_frame
from .plant import PlantBatch
from .scenarios import SCENARIOS


def true_params(profile: Profile, params: Mapping[str, float] | None = None,
                param_scale: Mapping[str, float] | None = None) -> PlanarParams:
    """The plant's parameters: the profile's, with overrides and then scale factors."""
    base = PlanarParams.from_profile(profile)
    for k, v in (params or {}).items():
        if k in ("mu_v", "mu_c"):
            finite_number(v, f"params[{k!r}]", minimum=0.0)
        else:  # masses, lengths, inertias, gravity, smoothing
            finite_number(v, f"params[{k!r}]", positive=True)
    for k, v in (param_scale or {}).items():
        finite_number(v, f"param_scale[{k!r}]", positive=True)
    try:
        if params:
            base = base.scaled(**{k: 1.0 for k in params})  # validates the names
            base = PlanarParams(**{**base.to_dict(), **{k: float(v) for k, v in params.items()}})
        if param_scale:
            base = base.scaled(**{k: float(v) for k, v in param_scale.items()})
    except (TypeError, ValueError) as err:
        raise ConfigError(f"params / param_scale: {err}") from err
    return base


def _setup(scenario: str, profile: Profile, seed: int, duration: float | None, batch: int,
           noise: bool, cpi_true: Any, options: dict[str, Any]
           ) -> tuple[np.random.Generator, float, np.ndarray, ImuModel, Any]:
    if scenario not in SCENARIOS:
        raise ConfigError(f"scenario '{scenario}': expected one of {', '.join(SCENARIOS)}")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ConfigError(f"seed: expected a non-negative integer, found {seed!r}")
    rng = np.random.default_rng(seed)
    dt = 1.0 / profile.controller.rate
    dur = _scn.DEFAULT_DURATION[scenario] if duration is None else finite_number(
        duration, "duration (seconds)", positive=True)
    ticks = round(dur / dt) + 1
    # the engine keeps ~60 float64 traces per member and tick, the log as many again
    check_memory(ticks * batch * 120 * 8.0, f"simulating {dur:g} s at "
                 f"{profile.controller.rate:g} Hz for {batch} run(s) ({ticks} ticks each)",
                 "shorten the duration or lower the batch size")
    t = np.arange(ticks) * dt
    i = profile.imu
    imu = ImuModel.draw(rng, batch, i.lean_noise * noise, i.yaw_noise * noise,
                        i.gyro_noise * noise, i.lean_bias * noise, i.gyro_bias * noise)
    odometry = odometry_from_profile(profile, rng, batch, cpi_true)
    if isinstance(odometry, MouseArray) and not noise:
        odometry.count_noise = 0.0
    return rng, dt, t, imu, odometry


def _loop_config(profile: Profile, dt: float, integrator: str, substeps: int,
                 yaw_rate: bool, delay: float = 0.0) -> LoopConfig:
    c = profile.controller
    if not (isinstance(delay, int | float) and np.isfinite(delay) and 0 <= delay <= 1.0):
        raise ConfigError(f"actuation_delay: expected 0 to 1 s, found {delay!r}")
    ticks = delay / dt
    if abs(ticks - round(ticks)) > 1e-6:
        raise ConfigError(f"actuation_delay: expected a whole number of control "
                          f"ticks ({dt:g} s each), found {delay:g} s ({ticks:.3g} ticks)")
    if isinstance(substeps, bool) or not isinstance(substeps, int | np.integer) \
            or not 1 <= substeps <= 1000:
        raise ConfigError(f"substeps: expected an integer from 1 to 1000, "
                          f"found {substeps!r}")
    if integrator not in ("rk4", "dop853"):
        raise ConfigError(f"integrator: expected 'rk4' or 'dop853', found {integrator!r}")
    return LoopConfig(dt=dt, torque_max=c.torque_max, drive=drive_from_profile(profile),
                      yaw_control=c.yaw.enabled or yaw_rate, yaw_kp=c.yaw.kp, yaw_kd=c.yaw.kd,
                      n_sub=int(substeps), integrator=integrator,  # type: ignore[arg-type]
                      delay_ticks=round(ticks))


def simulate(scenario: str, profile: Profile | str, seed: int = 0, duration: float | None = None,
             *, controller: Kind | None = None, noise: bool = True,
             params: Mapping[str, float] | None = None,
             param_scale: Mapping[str, float] | None = None, cpi_true: Any = None,
             integrator: str = "rk4", substeps: int = 1, torque_scale: float | None = None,
             progress: Callable[[int, int], None] | None = None,
             plant_step: PlantStep | None = None, actuation_delay: float = 0.0,
             **options: Any) -> pd.DataFrame:
    """Simulate one run of ``scenario`` and return its canonical log.

    Parameters
    ----------
    scenario : one of :data:`SCENARIOS`.
    profile : a loaded profile or a profile name / path.
    seed : seeds the run's random draws (noise, excitation); same seed, same log. The
        mouse sensors' true CPIs belong to the robot, not the run: drawn from its name
        and ``mouse_noise.unit`` (:func:`~ballbot_analysis.sensors.mouse.robot_cpi`).
    duration : seconds (scenario default if omitted).
    controller : override the profile's controller type (``pid``, ``lqr``, ``lqr_reduced``).
    noise : ``False`` turns off IMU and count noise (true CPI still differs from nominal
        unless ``cpi_true`` is given).
    params, param_scale : the true plant's physical parameters (overrides, then factors),
        e.g. ``param_scale={"m_b": 1.25}``; the controller keeps the profile's values.
    cpi_true : true CPI per axis (x0, y0, x1, y1, …), mouse robots only (default: the
        robot's own).
    integrator : ``rk4`` (default, ``substeps`` per tick) or ``dop853`` (adaptive reference).
    torque_scale : N·m per command unit, for PID gains given in command units
        (``controller.gain_unit = "command"``); default the profile's ``source.command_scale``.
    actuation_delay : seconds (a whole number of control ticks) between a command, as
        the log records it, and its effect on the plant: a computer-to-microcontroller
        link; recorded in the truth as ``actuation_delay_s`` (when not 0).
    plant_step : another plant to run the same loop on, one control tick at a time
        (e.g. ``validation.MujocoPlant(profile).stepper(dt)``); default the planar model.
    options : scenario options (``pushes``, ``goal``, ``waypoints``, ``facing_sensor``, …).

    The log's ``attrs`` hold the truth: parameters, true CPI, pushes, and ``fall``
    (time, plane, lean) when the robot fell — the log then ends at the fall.
    """
    prof = _profiles.load(profile)
    rng, dt, t, imu, odometry = _setup(scenario, prof, seed, duration, 1, noise, cpi_true,
                                       options)
    plant_params = true_params(prof, params, param_scale)
    attrs: dict[str, Any] = {
        "source": "simulation", "robot": prof.name, "robot_version": prof.version,
        "scenario": scenario, "seed": int(seed), "clock": "simulation",
        "control_rate_hz": prof.controller.rate,
        "controller": controller or prof.controller.type, "noise": bool(noise)}
    truth: dict[str, Any] = {"params": plant_params.to_dict(),
                             "lumped": dict(zip(("alpha", "beta", "gamma", "eps"),
                                                map(float, plant_params.lumped()), strict=True))}
    if isinstance(odometry, MouseArray):
        truth["cpi_true"] = odometry.cpi_true[0].tolist()
        truth["cpi_nominal"] = odometry.cpi_nominal.tolist()
    if scenario in ("cpi-series", "yaw-turns"):
        run_kinematic = run_cpi_series if scenario == "cpi-series" else run_yaw_turns
        traces, meta = run_kinematic(prof, rng, dt, imu, odometry, dict(options), duration)
        mode = "calibration"
    else:
        inp = _scn.build(scenario, t, rng, options)
        law = control_law_from_profile(prof, controller, station_keeping=inp.station_keeping,
                                       torque_scale=torque_scale)
        cfg = _loop_config(prof, dt, integrator, substeps, inp.yaw_rate_ref is not None,
                           actuation_delay)
        if actuation_delay:
            truth["actuation_delay_s"] = float(actuation_delay)
        plant = PlantBatch.from_params(plant_params, prof.body.inertia_z,
                                       prof.friction.yaw_viscous)
        traces = run(plant, law, inp, cfg, imu, odometry, rng, progress=progress,
                     plant_step=plant_step)
        meta, mode = inp.meta, inp.mode
    truth.update(meta)
    truth["fall"] = _fall_info(traces, 0)
    attrs["truth"] = truth
    df = canonical_frame(traces, mode, prof.odometry.type, prof.ball.radius, attrs)
    values = df.select_dtypes("number").to_numpy(float)
    if not np.isfinite(values).all():
        bad = [c for c in df.select_dtypes("number").columns
               if not np.isfinite(df[c].to_numpy(float)).all()]
        raise SimulationError(f"scenario '{scenario}': the simulation left the finite numbers "
                              f"(columns {', '.join(bad[:6])}); the plant parameters or "
                              "options are outside what the integrator can follow at "
                              f"{prof.controller.rate:g} Hz")
    check_table(df, f"scenario '{scenario}'")
    return df


def _fall_info(traces: Traces, i: int) -> dict[str, Any] | None:
    if not traces.fallen[i]:
        return None
    lean = traces.signals["state"][i, -1, [1, 5]]
    return {"time": float(traces.fall_time[i]), "plane": "xy"[int(traces.fall_plane[i])],
            "lean_deg_last_tick": np.rad2deg(lean).tolist()}


@dataclass(frozen=True)
class BatchResult:
    """Signals of a batch run, each (B, n_ticks, ...), and who fell when; with every
    signal recorded (``record=None``), :meth:`log` gives a member's canonical log."""

    t: np.ndarray
    signals: dict[str, np.ndarray]
    fallen: np.ndarray
    fall_time: np.ndarray
    params: tuple[PlanarParams, ...]
    _context: dict[str, Any] | None = field(default=None, repr=False, compare=False)

    def log(self, member: int) -> pd.DataFrame:
        """Member ``member``'s canonical log with its ground truth, as :func:`simulate`
        writes one (the members share the scenario's inputs; their noise is their own).
        A member that fell ends at its fall."""
        ctx = self._context
        if ctx is None:
            raise ConfigError("BatchResult.log: the batch did not record every signal; "
                              "run simulate_batch(..., record=None)")
        if not 0 <= member < len(self.params):
            raise ConfigError(f"BatchResult.log: member {member}: expected 0 to "
                              f"{len(self.params) - 1}")
        tr: Traces = ctx["traces"]
        p = self.params[member]
        truth: dict[str, Any] = {"params": p.to_dict(), "lumped": dict(zip(
            ("alpha", "beta", "gamma", "eps"), map(float, p.lumped()), strict=True))}
        if ctx["cpi_true"] is not None:
            truth["cpi_true"] = ctx["cpi_true"][member].tolist()
            truth["cpi_nominal"] = ctx["cpi_nominal"]
        truth.update(ctx["meta"])
        truth["fall"] = _fall_info(tr, member)
        attrs = {**ctx["attrs"], "batch_member": int(member), "truth": truth}
        df = canonical_frame(tr, ctx["mode"], ctx["odometry"], ctx["r_w"], attrs, member)
        if self.fallen[member]:
            df = df[df["t"] <= self.fall_time[member] + 1e-12].reset_index(drop=True)
            df.attrs = attrs
        return df

    @property
    def lean(self) -> np.ndarray:
        """True lean (B, n_ticks, 2)."""
        return self.signals["state"][..., [1, 5]]

    def max_lean_deg(self) -> np.ndarray:
        """The largest absolute true lean of each member, degrees."""
        return np.rad2deg(np.max(np.abs(self.lean), axis=(1, 2)))

    def plot(self, ax: Any = None) -> Any:
        """Lean of every member over time (thin lines), falls marked; returns the figure."""
        if ax is None:
            from matplotlib.figure import Figure

            ax = Figure(figsize=(7, 3.5), layout="constrained").subplots()
        lean = np.rad2deg(self.lean[..., 0])
        ax.plot(self.t, lean.T, lw=0.4, alpha=0.5, color="tab:blue")
        for ft in self.fall_time[self.fallen]:
            ax.axvline(ft, color="tab:red", lw=0.5, alpha=0.5)
        ax.set(xlabel="t [s]", ylabel="lean x [°]",
               title=f"{len(self.params)} runs, {int(self.fallen.sum())} fell")
        return ax.figure

    def to_frame(self) -> pd.DataFrame:
        """One row per batch member: its parameters, max lean, fall."""
        rows = [{**p.to_dict(), "max_lean_deg": m, "fallen": bool(f), "fall_time": ft}
                for p, m, f, ft in zip(self.params, self.max_lean_deg(), self.fallen,
                                       self.fall_time, strict=True)]
        return pd.DataFrame(rows)


def simulate_batch(scenario: str, profile: Profile | str, params: Sequence[PlanarParams] | None
                   = None, seed: int = 0, duration: float | None = None, *, size: int | None = None,
                   controller: Kind | None = None, noise: bool = True,
                   gains: Sequence[Mapping[str, float]] | None = None, cpi_true: Any = None,
                   record: tuple[str, ...] = ("state",), integrator: str = "rk4",
                   substeps: int = 1, progress: Callable[[int, int], None] | None = None,
                   **options: Any) -> BatchResult:
    """Simulate many robots at once, vectorised over the batch (Monte-Carlo, tuning).

    ``params`` gives one plant per member (default: ``size`` copies of the profile's);
    ``gains`` optionally one PID gain set per member (``kp, ki, kd, kp_s, kd_s``);
    ``cpi_true`` the true CPI per axis of every member (default: drawn per member).
    """
    prof = _profiles.load(profile)
    if scenario in ("cpi-series", "yaw-turns"):
        raise ConfigError(f"scenario '{scenario}' is kinematic; use simulate() per run")
    plist = list(params) if params is not None else [PlanarParams.from_profile(prof)] * (size or 1)
    B = len(plist)
    if B == 0:
        raise ConfigError("simulate_batch: expected at least one parameter set, found none")
    rng, dt, t, imu, odometry = _setup(scenario, prof, seed, duration, B, noise, cpi_true,
                                       options)
    inp = _scn.build(scenario, t, rng, options)
    law = control_law_from_profile(prof, controller, station_keeping=inp.station_keeping)
    if gains is not None:
        if len(gains) != B:
            raise ConfigError(f"simulate_batch: 'gains' has {len(gains)} entries, expected {B}")
        from dataclasses import replace

        fields = ("kp", "ki", "kd", "kp_s", "kd_s")
        cols = {f: np.array([[g.get(f, getattr(law.gains, f))] for g in gains]) for f in fields}
        law.gains = replace(law.gains, **cols)  # type: ignore[arg-type]
    cfg = _loop_config(prof, dt, integrator, substeps, inp.yaw_rate_ref is not None)
    plant = PlantBatch.from_params(plist, prof.body.inertia_z, prof.friction.yaw_viscous)
    traces = run(plant, law, inp, cfg, imu, odometry, rng, record=record, progress=progress)
    if not traces.signals:
        raise SimulationError("simulate_batch: nothing recorded")
    context = None
    if record is None:  # everything a log needs
        mouse = isinstance(odometry, MouseArray)
        context = {"traces": traces, "mode": inp.mode, "meta": inp.meta,
                   "odometry": prof.odometry.type, "r_w": prof.ball.radius,
                   "cpi_true": odometry.cpi_true if mouse else None,
                   "cpi_nominal": odometry.cpi_nominal.tolist() if mouse else None,
                   "attrs": {"source": "simulation", "robot": prof.name,
                             "robot_version": prof.version, "scenario": scenario,
                             "seed": int(seed), "clock": "simulation",
                             "control_rate_hz": prof.controller.rate,
                             "controller": controller or prof.controller.type,
                             "noise": bool(noise)}}
    return BatchResult(traces.t, traces.signals, traces.fallen, traces.fall_time, tuple(plist),
                       context)

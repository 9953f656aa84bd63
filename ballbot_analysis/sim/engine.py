"""The closed loop at the control rate, vectorised over a batch of robots.

Per tick k at ``t_k = k dt``: sensors read the true state, the controller computes
plane torques, torque limits and the drive's allocation limit are applied, and the
plant is integrated over ``[t_k, t_k+1)`` with the torque and push held (zero-order
hold). A robot whose lean reaches 90° is frozen there and its fall time recorded.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from dataclasses import dataclass, field
from types import ModuleType
from typing import Any, Literal, NamedTuple, Protocol

import numpy as np

from ..accelerate import compiled, forced, numpy_only
from ..control.planning import lean_per_acceleration
from ..control.runtime import ControlLaw, Measurement, Reference
from ..frames import body_rates
from ..motor import OmniwheelDrive, StatorArray
from ..sensors import EncoderArray, ImuModel, MouseArray
from .plant import (
    DPX,
    DPY,
    DTX,
    DTY,
    DYAW,
    N_STATE,
    OMEGA,
    PX,
    PY,
    YAW,
    PlantBatch,
    dop853,
    rk4,
)
from .scenarios import ScenarioInputs

Integrator = Literal["rk4", "dop853"]
FALL_ANGLE = np.pi / 2


@dataclass
class LoopConfig:
    dt: float
    torque_max: float
    drive: StatorArray | OmniwheelDrive
    yaw_control: bool = False
    yaw_kp: float = 0.0
    yaw_kd: float = 0.0
    n_sub: int = 1
    integrator: Integrator = "rk4"
    delay_ticks: int = 0      # the plant gets each tick's command this many ticks late


@dataclass
class Traces:
    """Recorded signals, each (B, n_ticks, ...); ``n_ticks`` is cut at the last fall."""

    t: np.ndarray
    signals: dict[str, np.ndarray] = field(default_factory=dict)
    fallen: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    fall_time: np.ndarray = field(default_factory=lambda: np.zeros(0))
    fall_plane: np.ndarray = field(default_factory=lambda: np.zeros(0, int))


def initial_state(inp: ScenarioInputs, batch: int, r_w: np.ndarray) -> np.ndarray:
    x = np.zeros((N_STATE, batch))
    x[PX], x[PY] = inp.initial_lean
    x[DPX], x[DPY] = inp.initial_rate
    vx, vy = inp.initial_velocity
    x[DTX] = vx / r_w - x[DPX]
    x[DTY] = vy / r_w - x[DPY]
    return x


def _rotate(v: np.ndarray, yaw: np.ndarray | tuple[np.ndarray, np.ndarray],
            inverse: bool = False) -> np.ndarray:
    """``v`` (B, 2) rotated by ``yaw`` (B,), or by its ``(cos, sin)`` computed once."""
    c, s = (np.cos(yaw), np.sin(yaw)) if isinstance(yaw, np.ndarray) else yaw
    if inverse:
        s = -s
    out = np.empty((c.shape[0], 2))
    out[:, 0] = c * v[:, 0] - s * v[:, 1]
    out[:, 1] = s * v[:, 0] + c * v[:, 1]
    return out


def _pair(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(B, 2) from two (B,) columns (faster than np.stack on the last axis)."""
    out = np.empty((a.shape[0], 2))
    out[:, 0], out[:, 1] = a, b
    return out


def _limit(cfg: LoopConfig, tau: np.ndarray) -> np.ndarray:
    tau = np.clip(tau, -cfg.torque_max, cfg.torque_max)
    return cfg.drive.limit(tau)


class PlantStep(Protocol):
    """Another plant for :func:`run`: ``reset`` takes the initial state (15, B) and
    returns the plant's own; a call advances one control tick with the plane torques
    (2, B), yaw torque (B,), the push in the yaw frame (2, B) and its height (B,) held,
    and returns the new state (15, B) (``sim.plant``'s layout)."""

    def reset(self, x: np.ndarray) -> np.ndarray: ...

    def __call__(self, x: np.ndarray, plane_torque: np.ndarray, tau_z: np.ndarray,
                 f_plane: np.ndarray, height: np.ndarray) -> np.ndarray: ...


class _Tick(NamedTuple):
    """What one tick's sensing and control produce (before the plant step)."""

    lean: np.ndarray           # measured lean (B, 2)
    yaw: np.ndarray            # measured yaw (B,)
    rates: np.ndarray          # gyro (B, 3)
    odometry: np.ndarray       # raw odometry (B, m): counts (int64) or wheel angles (rad)
    tau: np.ndarray            # body torque applied, after the limits (B, 3)
    tau_requested: np.ndarray  # before the limits (B, 3)
    lean_ref: np.ndarray       # the planned lean (B, 2)
    true_rates: np.ndarray     # the body rates the gyro saw (B, 3)
    plane_torque: np.ndarray   # the plant's plane torques (2, B)
    f_plane: np.ndarray        # the push in the true yaw frame (2, B)
    height: np.ndarray         # the push's height (B,)


class _NumpyTick:
    """Sensing and control of one tick in numpy (the path without numba)."""

    def __init__(self, plant: PlantBatch, law: ControlLaw | None, inp: ScenarioInputs,
                 cfg: LoopConfig, imu: ImuModel, odometry: MouseArray | EncoderArray,
                 rng: np.random.Generator, x: np.ndarray) -> None:
        self.plant, self.law, self.inp, self.cfg = plant, law, inp, cfg
        self.imu, self.odometry, self.rng = imu, odometry, rng
        B = plant.size
        self.zeros2 = np.zeros((B, 2))
        self.k_lean = lean_per_acceleration(law.params) if law is not None else 0.0
        self.theta_est = np.zeros((B, 2))
        self.pos_est = np.zeros((B, 2))
        self.prev_omega = x[OMEGA].T.copy()
        self.prev_lean_m: np.ndarray | None = None

    def __call__(self, k: int, x: np.ndarray) -> _Tick:
        inp, cfg, law, dt, zeros2 = self.inp, self.cfg, self.law, self.cfg.dt, self.zeros2
        B = x.shape[1]
        phi = x[[PX, PY]].T
        rates = body_rates(x[PX], x[PY], x[DYAW], x[DPX], x[DPY])
        lean_m, yaw_m, rates_m = self.imu.measure(self.rng, phi, x[YAW], rates)
        omega = x[OMEGA].T.copy()
        d_omega = omega - self.prev_omega
        self.prev_omega = omega
        odometry = self.odometry
        if isinstance(odometry, MouseArray):
            raw = odometry.counts(self.rng, d_omega)
        else:
            raw = odometry.read(d_omega)
        d_est = odometry.rotation_estimate(raw)
        d_theta = _pair(d_est[:, 1], -d_est[:, 0])
        self.theta_est = self.theta_est + d_theta
        dtheta_est = d_theta / dt if k else zeros2
        d_lean = zeros2 if self.prev_lean_m is None else lean_m - self.prev_lean_m
        self.prev_lean_m = lean_m
        cs_m = (np.cos(yaw_m), np.sin(yaw_m))  # the controller's yaw frame, used 5 times
        self.pos_est = self.pos_est + _rotate(self.plant.r_w[:, None] * (d_theta + d_lean),
                                              cs_m)
        # the controller works in the yaw frame of its own yaw estimate
        x_ref, v_ref, a_ref, j_ref = (zeros2 if a is None else np.broadcast_to(a[k], (B, 2))
                                      for a in (inp.x_ref, inp.v_ref, inp.a_ref, inp.j_ref))
        # plane y leans about -x: its lean moves the COM toward +y, like plane x toward +x
        ref = Reference(velocity=_rotate(v_ref, cs_m, inverse=True),
                        phi_plan=self.k_lean * _rotate(a_ref, cs_m, inverse=True),
                        dphi_plan=self.k_lean * _rotate(j_ref, cs_m, inverse=True))
        meas = Measurement(theta=self.theta_est, phi=lean_m, dtheta=dtheta_est,
                           dphi=_pair(rates_m[:, 1], -rates_m[:, 0]),
                           position_error=_rotate(x_ref - self.pos_est, cs_m, inverse=True))
        torque = law(meas, ref, dt) if (law is not None and inp.controller_on) else zeros2.copy()
        if inp.torque_dither is not None:
            torque = torque + inp.torque_dither[k]
        tau_z = np.zeros(B)
        if cfg.yaw_control and inp.yaw_ref is not None and inp.yaw_rate_ref is not None:
            tau_z = cfg.yaw_kp * (inp.yaw_ref[k] - yaw_m) + cfg.yaw_kd * (
                inp.yaw_rate_ref[k] - rates_m[:, 2])
        tau_cmd = np.empty((B, 3))
        tau_cmd[:, 0], tau_cmd[:, 1], tau_cmd[:, 2] = -torque[:, 1], torque[:, 0], tau_z
        tau = _limit(cfg, tau_cmd)
        f_world = _push(inp, k, B)
        h = np.zeros(B) if inp.push_height is None else np.full(B, inp.push_height[k])
        return _Tick(lean_m, yaw_m, rates_m, raw, tau, tau_cmd, ref.phi_plan, rates,
                     np.stack([tau[:, 1], -tau[:, 0]]),
                     _rotate(np.asarray(f_world), x[YAW], inverse=True).T, h)


def _push(inp: ScenarioInputs, k: int, batch: int) -> np.ndarray:
    """The world-frame push at tick ``k`` (B, 2)."""
    return (np.zeros((batch, 2)) if inp.push_force is None
            else np.broadcast_to(inp.push_force[k], (batch, 2)))


def _x_ref(inp: ScenarioInputs, k: int, batch: int) -> np.ndarray:
    """The world position reference at tick ``k`` (B, 2)."""
    return (np.zeros((batch, 2)) if inp.x_ref is None
            else np.broadcast_to(inp.x_ref[k], (batch, 2)))


_CONTROLLERS = {"pid": 1, "lqr": 2, "lqr_reduced": 3}
#: runs shorter than this many ticks (and of less work, below) run in numpy: loading the
#: compiled code costs about half a second in a new process, some 600 ticks of the numpy loop
COMPILED_MIN_TICKS = 1000
#: ... and of less than this many robot-ticks (a batch's numpy tick is vectorised)
COMPILED_MIN_WORK = 100_000


def _compiled_tick(plant: PlantBatch, law: ControlLaw | None, inp: ScenarioInputs,
                   cfg: LoopConfig, imu: ImuModel, odometry: MouseArray | EncoderArray,
                   rng: np.random.Generator, x: np.ndarray) -> _CompiledTick | None:
    """The compiled tick, or None: numba missing or switched off, or a part it does not
    know (another integrator, controller, odometry or drive class)."""
    mod = compiled("sim._numba_loop")
    known = (cfg.integrator == "rk4"
             and (law is None or (type(law) is ControlLaw and law.kind in _CONTROLLERS))
             and type(odometry) in (MouseArray, EncoderArray)
             and type(cfg.drive) in (StatorArray, OmniwheelDrive) and type(imu) is ImuModel)
    if mod is None or not known:
        return None
    return _CompiledTick(mod, plant, law, inp, cfg, imu, odometry, rng, x)


class _CompiledTick:
    """Sensing and control of one tick compiled (``sim._numba_loop.sense_control``).

    The state the numpy path keeps in the sensor and controller objects (the mouse
    counts' remainders, the encoders' angles, the PID integrators) is kept in those
    objects' own arrays, updated in place."""

    def __init__(self, mod: ModuleType, plant: PlantBatch, law: ControlLaw | None,
                 inp: ScenarioInputs, cfg: LoopConfig, imu: ImuModel,
                 odometry: MouseArray | EncoderArray, rng: np.random.Generator,
                 x: np.ndarray) -> None:
        B, n = plant.size, inp.t.size
        self.mod, self.imu, self.odometry, self.rng, self.dt = mod, imu, odometry, rng, cfg.dt
        f64 = np.float64

        def table(a: np.ndarray | None, width: int) -> np.ndarray:
            return np.zeros((n, width)) if a is None else np.asarray(a, f64).reshape(n, width)

        yaw_on = bool(cfg.yaw_control and inp.yaw_ref is not None
                      and inp.yaw_rate_ref is not None)
        self.ref = np.ascontiguousarray(np.concatenate(
            [table(inp.x_ref, 2), table(inp.v_ref, 2), table(inp.a_ref, 2),
             table(inp.j_ref, 2), table(inp.torque_dither, 2),
             table(inp.yaw_ref if yaw_on else None, 1),
             table(inp.yaw_rate_ref if yaw_on else None, 1),
             table(inp.push_force, 2), table(inp.push_height, 1)], axis=1))
        assert self.ref.shape[1] == mod.N_REF
        self.lean_bias = np.ascontiguousarray(np.broadcast_to(imu.lean_bias, (B, 2)), f64)
        self.gyro_bias = np.ascontiguousarray(np.broadcast_to(imu.gyro_bias, (B, 3)), f64)
        self.r_w = np.ascontiguousarray(plant.r_w, f64)
        m = odometry.n_axes if isinstance(odometry, MouseArray) else odometry.drive.n
        self.n_axes = m
        if isinstance(odometry, MouseArray):
            odo: tuple[Any, ...] = (mod.MOUSE, odometry.S, odometry.pinv,
                        np.broadcast_to(odometry.cpi_true, (B, m)), odometry.cpi_nominal,
                        float(odometry.slip), 0.0, 1.0)
            if odometry._accum is None:
                odometry._accum = np.zeros((B, m))
            self.acc, self.last = odometry._accum, np.zeros((B, m))
        else:
            drive = odometry.drive
            odo = (mod.ENCODERS, drive.geometry, drive.jacobian, np.ones((B, m)),
                        np.ones(m), 0.0, drive.ball_radius_m / drive.wheel_radius_m,
                        float(odometry.resolution))
            if odometry._angle is None:
                odometry._angle = np.zeros((B, m))
            if odometry._last is None:
                odometry._last = np.zeros((B, m))
            self.acc, self.last = odometry._angle, odometry._last
        self.odo: tuple[Any, ...] = tuple(
            np.ascontiguousarray(v, f64) if isinstance(v, np.ndarray) else v for v in odo)
        self.prev_omega = np.ascontiguousarray(x[OMEGA].T, f64)
        self.theta_est, self.pos_est, self.prev_lean = (np.zeros((B, 2)) for _ in range(3))
        ctl = np.zeros(mod.N_CTL)
        self.ctl_kind = mod.OFF
        self.K = np.zeros(4)
        if law is not None:
            p = law.params
            a_, b_, g_, e_ = p.lumped()
            g = law.gains  # scalars, or (B, 1) per robot (simulate_batch's gains)
            self.gains = np.ascontiguousarray(np.column_stack([
                np.broadcast_to(np.ravel(v), (B,)) for v in (g.kp, g.ki, g.kd, g.kp_s,
                                                             g.kd_s)]), f64)
            ctl[mod.C_STATION] = 1.0 if g.station_keeping else 0.0
            ctl[[mod.C_LB, mod.C_RW, mod.C_V]] = p.l_b, p.r_w, law.V
            ctl[[mod.C_ALPHA, mod.C_BETA, mod.C_GAMMA, mod.C_EPS]] = a_, b_, g_, e_
            ctl[[mod.C_MUV, mod.C_MUC, mod.C_SMOOTH]] = p.mu_v, p.mu_c, p.coulomb_smoothing
            ctl[mod.C_KLEAN] = lean_per_acceleration(p)
            self.K = np.ascontiguousarray(np.ravel(law.K), f64)
            if inp.controller_on:
                self.ctl_kind = _CONTROLLERS[law.kind]
            assert law.integral is not None
            self.integral = law.integral
        else:
            self.integral = np.zeros((B, 2))
            self.gains = np.zeros((B, mod.N_GAINS))
        ctl[[mod.C_YAW_KP, mod.C_YAW_KD]] = cfg.yaw_kp, cfg.yaw_kd
        ctl[mod.C_YAW_ON] = 1.0 if yaw_on else 0.0
        self.ctl = ctl
        drive_cfg = np.zeros(mod.N_DRIVE)
        drive_cfg[mod.D_TORQUE_MAX] = cfg.torque_max
        cfg.drive.limit(np.zeros((1, 3)))  # no limit configured: the same error as numpy
        # the drive's own linear map from torque to what it limits (stator forces or
        # wheel torques), one row per stator or wheel
        if isinstance(cfg.drive, StatorArray):
            d = cfg.drive
            drive_cfg[mod.D_LIMIT] = d._f_max()
            self.bound = (d.axis_torque_max if d.method == "per_axis" else np.full(3, np.inf))
            self.M = d.forces(np.eye(3)).T
        else:
            w = cfg.drive
            drive_cfg[mod.D_LIMIT] = w.wheel_torque_max
            self.bound = np.full(3, np.inf)
            self.M = w.wheel_torques(np.eye(3)).T
        self.bound = np.ascontiguousarray(self.bound, f64)
        self.M = np.ascontiguousarray(self.M, f64)
        self.drive = drive_cfg
        self.zeros = {2: np.zeros((B, 2)), 1: np.zeros(B), 3: np.zeros((B, 3)),
                      m: np.zeros((B, m))}
        self.mouse = isinstance(odometry, MouseArray)

    def __call__(self, k: int, x: np.ndarray) -> _Tick:
        B, m = x.shape[1], self.n_axes
        n_lean, n_yaw, n_gyro = self.imu.noise(self.rng, B)  # the numpy path's draws,
        n_count = (self.odometry.noise(self.rng, B)  # in its order
                   if isinstance(self.odometry, MouseArray) else None)
        z = self.zeros
        out = _Tick(np.empty((B, 2)), np.empty(B), np.empty((B, 3)), np.empty((B, m)),
                    np.empty((B, 3)), np.empty((B, 3)), np.empty((B, 2)), np.empty((B, 3)),
                    np.empty((2, B)), np.empty((2, B)), np.empty(B))
        self.mod.sense_control(
            k, self.dt, np.ascontiguousarray(x), self.ref[k],
            z[2] if n_lean is None else n_lean, z[1] if n_yaw is None else n_yaw,
            z[3] if n_gyro is None else n_gyro, z[m] if n_count is None else n_count,
            self.lean_bias, self.gyro_bias, self.r_w, *self.odo,
            self.prev_omega, self.theta_est, self.pos_est, self.prev_lean, self.acc,
            self.last, self.ctl_kind, self.ctl, self.gains, self.K, self.integral, self.drive,
            self.bound, self.M, *out)
        if self.mouse:
            return out._replace(odometry=out.odometry.astype(np.int64))
        return out


def run(plant: PlantBatch, law: ControlLaw | None, inp: ScenarioInputs, cfg: LoopConfig,
        imu: ImuModel, odometry: MouseArray | EncoderArray, rng: np.random.Generator,
        record: tuple[str, ...] | None = None,
        progress: Callable[[int, int], None] | None = None,
        plant_step: PlantStep | None = None) -> Traces:
    """Simulate every robot of the batch over the scenario's tick grid.

    ``plant_step`` replaces the planar plant by another one (a 3-D model: see
    :class:`PlantStep`); the sensing, control and recording are the same.

    ``record`` names the signals to keep (``None``: all): ``lean``, ``yaw``, ``rates``,
    ``odometry``, ``tau``, ``tau_requested``, ``force``, ``x_ref``, ``lean_ref``,
    ``state``, ``true_rates``. Sensing and control run compiled when numba is installed
    (:class:`_CompiledTick`), else in numpy (:class:`_NumpyTick`); the two agree to
    rounding. A run shorter than :data:`COMPILED_MIN_TICKS` ticks (and of less than
    :data:`COMPILED_MIN_WORK` robot-ticks) runs in numpy, which costs less than loading
    the compiled code, unless ``BALLBOT_NUMBA=always``.
    """
    small = (inp.t.size < COMPILED_MIN_TICKS and inp.t.size * plant.size < COMPILED_MIN_WORK
             and not forced())
    with numpy_only() if small else contextlib.nullcontext():
        return _run(plant, law, inp, cfg, imu, odometry, rng, record, progress, plant_step)


def _run(plant: PlantBatch, law: ControlLaw | None, inp: ScenarioInputs, cfg: LoopConfig,
         imu: ImuModel, odometry: MouseArray | EncoderArray, rng: np.random.Generator,
         record: tuple[str, ...] | None, progress: Callable[[int, int], None] | None,
         plant_step: PlantStep | None) -> Traces:
    B, n, dt = plant.size, inp.t.size, cfg.dt
    x = initial_state(inp, B, plant.r_w)
    if plant_step is not None:
        x = plant_step.reset(x)
    if law is not None:
        law.reset(B)
    tick: _CompiledTick | _NumpyTick | None = _compiled_tick(plant, law, inp, cfg, imu,
                                                             odometry, rng, x)
    if tick is None:
        tick = _NumpyTick(plant, law, inp, cfg, imu, odometry, rng, x)
    fallen = np.zeros(B, bool)
    fall_time = np.full(B, np.nan)
    fall_plane = np.full(B, -1)
    store: dict[str, np.ndarray] = {}  # each (n, B, ...), tick-major: one copy per tick
    wanted = None if record is None else set(record)
    pending: list[tuple[np.ndarray, np.ndarray]] = []  # commands not yet at the motors
    k = 0

    def keep(name: str, value: np.ndarray) -> None:
        if wanted is None or name in wanted:
            if name not in store:
                store[name] = np.empty((n, *np.shape(value)), np.asarray(value).dtype)
            store[name][k] = value

    for k in range(n):
        t = inp.t[k]
        s = tick(k, x)
        keep("lean", s.lean)
        keep("yaw", s.yaw)
        keep("rates", s.rates)
        keep("odometry", s.odometry)
        keep("tau", s.tau)
        keep("tau_requested", s.tau_requested)
        keep("force", _push(inp, k, B))
        keep("x_ref", _x_ref(inp, k, B))
        keep("lean_ref", s.lean_ref)
        keep("state", x.T)
        keep("true_rates", s.true_rates)
        if progress is not None and (k % 200 == 0 or k == n - 1):
            progress(k + 1, n)
        if k == n - 1:
            break
        args = (s.plane_torque, s.tau[:, 2], s.f_plane, s.height)
        if cfg.delay_ticks:
            # a computer-to-motor link: the command the log records now acts later
            pending.append((s.plane_torque, s.tau[:, 2]))
            late = pending.pop(0) if len(pending) > cfg.delay_ticks else (
                np.zeros_like(s.plane_torque), np.zeros_like(s.tau[:, 2]))
            args = (late[0], late[1], s.f_plane, s.height)
        if plant_step is not None:
            x_new = plant_step(x, *args)
        elif cfg.integrator == "rk4":
            x_new = rk4(plant, x, dt, cfg.n_sub, *args)
        else:
            x_new = dop853(plant, x, dt, *args)
        x_new[:, fallen] = x[:, fallen]
        lean_new = np.abs(x_new[[PX, PY]].T)
        newly = (lean_new.max(1) >= FALL_ANGLE) & ~fallen
        if np.any(newly):
            old = np.abs(x[[PX, PY]].T[newly])
            plane = np.argmax(lean_new[newly], 1)
            a0 = old[np.arange(plane.size), plane]
            a1 = lean_new[newly][np.arange(plane.size), plane]
            frac = np.clip((FALL_ANGLE - a0) / np.maximum(a1 - a0, 1e-12), 0.0, 1.0)
            fall_time[newly] = t + frac * dt
            fall_plane[newly] = plane
            fallen |= newly
        x = x_new
        if fallen.all():
            break
    n_rec = k + 1  # the ticks recorded (fewer than n when every robot fell)
    signals = {name: vals[:n_rec].swapaxes(0, 1) for name, vals in store.items()}
    return Traces(inp.t[:n_rec], signals, fallen, fall_time, fall_plane)

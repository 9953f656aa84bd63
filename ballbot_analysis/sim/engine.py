"""The closed loop at the control rate, vectorised over a batch of robots.

Per tick k at ``t_k = k dt``: sensors read the true state, the controller computes
plane torques, torque limits and the drive's allocation limit are applied, and the
plant is integrated over ``[t_k, t_k+1)`` with the torque and push held (zero-order
hold). A robot whose lean reaches 90° is frozen there and its fall time recorded.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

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


def run(plant: PlantBatch, law: ControlLaw | None, inp: ScenarioInputs, cfg: LoopConfig,
        imu: ImuModel, odometry: MouseArray | EncoderArray, rng: np.random.Generator,
        record: tuple[str, ...] | None = None,
        progress: Callable[[int, int], None] | None = None) -> Traces:
    """Simulate every robot of the batch over the scenario's tick grid.

    ``record`` names the signals to keep (``None``: all); see the ``rec`` dict below.
    """
    B, n, dt = plant.size, inp.t.size, cfg.dt
    x = initial_state(inp, B, plant.r_w)
    if law is not None:
        law.reset(B)
    zeros2 = np.zeros((B, 2))
    k_lean = lean_per_acceleration(law.params) if law is not None else 0.0
    theta_est = np.zeros((B, 2))
    pos_est = np.zeros((B, 2))
    prev_omega = x[OMEGA].T.copy()
    prev_lean_m: np.ndarray | None = None
    fallen = np.zeros(B, bool)
    fall_time = np.full(B, np.nan)
    fall_plane = np.full(B, -1)
    store: dict[str, list[np.ndarray]] = {}
    wanted = None if record is None else set(record)

    def keep(name: str, value: np.ndarray) -> None:
        if wanted is None or name in wanted:
            store.setdefault(name, []).append(np.array(value, copy=True))

    for k in range(n):
        t = inp.t[k]
        phi = x[[PX, PY]].T
        rates = body_rates(x[PX], x[PY], x[DYAW], x[DPX], x[DPY])
        lean_m, yaw_m, rates_m = imu.measure(rng, phi, x[YAW], rates)
        omega = x[OMEGA].T.copy()
        d_omega = omega - prev_omega
        prev_omega = omega
        if isinstance(odometry, MouseArray):
            raw = odometry.counts(rng, d_omega)
            d_est = odometry.rotation_estimate(raw)
        else:
            raw = odometry.read(d_omega)
            d_est = odometry.rotation_estimate(raw)
        d_theta = _pair(d_est[:, 1], -d_est[:, 0])
        theta_est = theta_est + d_theta
        dtheta_est = d_theta / dt if k else zeros2
        d_lean = zeros2 if prev_lean_m is None else lean_m - prev_lean_m
        prev_lean_m = lean_m
        cs_m = (np.cos(yaw_m), np.sin(yaw_m))  # the controller's yaw frame, used 5 times
        pos_est = pos_est + _rotate(plant.r_w[:, None] * (d_theta + d_lean), cs_m)
        # the controller works in the yaw frame of its own yaw estimate
        x_ref = zeros2 if inp.x_ref is None else np.broadcast_to(inp.x_ref[k], (B, 2))
        v_ref = zeros2 if inp.v_ref is None else np.broadcast_to(inp.v_ref[k], (B, 2))
        a_ref = zeros2 if inp.a_ref is None else np.broadcast_to(inp.a_ref[k], (B, 2))
        j_ref = zeros2 if inp.j_ref is None else np.broadcast_to(inp.j_ref[k], (B, 2))
        # plane y leans about -x: its lean moves the COM toward +y, like plane x toward +x
        ref = Reference(velocity=_rotate(v_ref, cs_m, inverse=True),
                        phi_plan=k_lean * _rotate(a_ref, cs_m, inverse=True),
                        dphi_plan=k_lean * _rotate(j_ref, cs_m, inverse=True))
        meas = Measurement(theta=theta_est, phi=lean_m, dtheta=dtheta_est,
                           dphi=_pair(rates_m[:, 1], -rates_m[:, 0]),
                           position_error=_rotate(x_ref - pos_est, cs_m, inverse=True))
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
        plane_torque = _pair(tau[:, 1], -tau[:, 0])
        f_world = zeros2 if inp.push_force is None else np.broadcast_to(inp.push_force[k], (B, 2))
        h = np.zeros(B) if inp.push_height is None else np.full(B, inp.push_height[k])

        keep("lean", lean_m)
        keep("yaw", yaw_m)
        keep("rates", rates_m)
        keep("odometry", raw)
        keep("tau", tau)
        keep("tau_requested", tau_cmd)
        keep("force", f_world)
        keep("x_ref", x_ref)
        keep("lean_ref", ref.phi_plan)
        keep("state", x.T)
        keep("true_rates", rates)
        if progress is not None and (k % 200 == 0 or k == n - 1):
            progress(k + 1, n)
        if k == n - 1:
            break
        f_plane = _rotate(np.asarray(f_world), x[YAW], inverse=True)
        args = (plane_torque.T, tau[:, 2], f_plane.T, h)
        if cfg.integrator == "rk4":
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
    # tick-major stacking is a contiguous copy; the (B, n, ...) view costs nothing
    signals = {name: np.stack(vals, 0).swapaxes(0, 1) for name, vals in store.items()}
    n_rec = next(iter(signals.values())).shape[1] if signals else n
    return Traces(inp.t[:n_rec], signals, fallen, fall_time, fall_plane)

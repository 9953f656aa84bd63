"""Global position reconstruction.

Per tick: odometry increments (mouse counts or wheel angles) give the ball's rotation
relative to the body, ``ΔΩ_rel = S⁺ d`` (or ``J Δwheel``); the body's own rotation
increment comes from the gyro or from the logged orientation; both are rotated into the
world with the mid-tick orientation ``R = Rz(yaw) Ry(lean_x) Rx(-lean_y)``; rolling
without slip gives ``Δx = r_w ΔΩ_y``, ``Δy = -r_w ΔΩ_x``. Count increments are
integrated directly (never resampled). The small-angle form ``x = r_w (theta + phi)``
rotated by yaw is computed beside it, as a diagnostic.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from .errors import InputError
from .frames import quat_apply, quat_conj, quat_from_euler, quat_midpoint, quat_mul, quat_to_rotvec
from .profiles import Profile
from .results.calibration import effective_cpi
from .results.trajectory import Trajectory
from .schema import require
from .sensors import INCH, sensor_matrix

COLUMNS = ["t", "x", "y", "vx", "vy", "omega_x", "omega_y", "omega_z", "heading"]


def relative_rotation_increments(log: pd.DataFrame, profile: Profile,
                                 cpi: np.ndarray | None = None) -> np.ndarray:
    """ΔΩ_rel per tick (N, 3), body frame, from the odometry columns of ``log``.

    ``cpi`` is the effective CPI per mouse axis (x0, y0, x1, ...); default: the profile's.
    """
    odo = profile.odometry
    if odo.type == "mouse":
        n = len(odo.sensors)
        cols = [f"mouse{i}_{a}" for i in range(n) for a in "xy"]
        require(log, cols, "mouse odometry")
        counts = log[cols].to_numpy(float)
        scale = INCH / (odo.cpi() if cpi is None else np.asarray(cpi, float))
        S = sensor_matrix(odo, profile.ball.radius)
        return (counts * scale) @ np.linalg.pinv(S).T
    from .motor import OmniwheelDrive, drive_from_profile

    drive = drive_from_profile(profile)
    assert isinstance(drive, OmniwheelDrive)
    cols = [f"wheel{i}" for i in range(drive.n)]
    require(log, cols, "wheel-encoder odometry")
    wheels = log[cols].to_numpy(float)
    d = np.diff(wheels, axis=0, prepend=wheels[:1])
    return drive.ball_rate(d)



def plane_rotation_increments(log: pd.DataFrame, d_rel: np.ndarray) -> np.ndarray:
    """The planar model's ball angle increments Δtheta per tick (N, 2; planes x, y).

    ``d_rel`` is the body-frame relative rotation the odometry measures
    (:func:`relative_rotation_increments`). The planar model's theta is the ball's
    rolling angle in the yaw frame less the lean: ``theta_x' + phi_x'`` is the yaw-frame
    ball rate about +y, ``theta_y' + phi_y'`` about -x. With ``p = lean_x``,
    ``r = -lean_y`` and ``L = Ry(p) Rx(r)`` at mid-tick, the yaw-frame ball rate is
    ``L ΔΩ_rel`` plus the body's own rate ``(cos p r', p', yaw' - sin p r')``, so

        Δtheta_x = (L ΔΩ_rel)_y,    Δtheta_y = -(L ΔΩ_rel)_x + (1 - cos p) Δr.

    Reading the body-frame components as theta directly is off by ``cos(lean)`` and a
    cross-plane term: a ``lean²/2`` scale error, small per tick, but a bias a long log
    resolves.
    """
    d_rel = np.asarray(d_rel, float)
    lx, ly = log["lean_x"].to_numpy(float), log["lean_y"].to_numpy(float)

    def mid(a: np.ndarray) -> np.ndarray:
        return 0.5 * (a + np.r_[a[:1], a[:-1]])

    p, r = mid(lx), -mid(ly)
    sp, cp, sr, cr = np.sin(p), np.cos(p), np.sin(r), np.cos(r)
    # L d = Ry(p) (d0, cr d1 - sr d2, sr d1 + cr d2)
    d1 = cr * d_rel[:, 1] - sr * d_rel[:, 2]
    d2 = sr * d_rel[:, 1] + cr * d_rel[:, 2]
    ld0 = cp * d_rel[:, 0] + sp * d2
    d_r = -np.diff(ly, prepend=ly[:1])
    return np.column_stack([d1, -ld0 + (1.0 - cp) * d_r])

BALL_SPEED_MAX = 20.0  # m/s: faster than any ballbot rolls; odometry that says so is wrong


def trajectory(log: pd.DataFrame, profile: Profile, calibration: Any = None,
               use_gyro: bool | None = None) -> pd.DataFrame:
    """The table of :func:`reconstruct`'s trajectory, its summary in ``attrs``."""
    return reconstruct(log, profile, calibration, use_gyro).path


def reconstruct(log: pd.DataFrame, profile: Profile, calibration: Any = None,
                use_gyro: bool | None = None) -> Trajectory:
    """Reconstruct the ball centre's path in the world frame.

    The :class:`~ballbot_analysis.results.Trajectory`'s table holds ``t, x, y, vx, vy,
    omega_x, omega_y, omega_z, heading`` (world ball angular velocity, body heading) plus
    ``x_small, y_small`` (small-angle form); its summary the length, the patch radius, the
    largest small-angle difference and the gaps. ``calibration``: a
    :class:`~ballbot_analysis.results.Calibration` or a list of them (CPI and yaw), or a
    path to their JSON. ``use_gyro``: default, when logged.
    """
    require(log, ["t", "lean_x", "lean_y", "yaw"], "the orientation")
    t = log["t"].to_numpy(float)
    if t.size < 2:
        raise InputError(f"{log.attrs.get('source', 'the log')}: fewer than two ticks")
    cpi = effective_cpi(profile, calibration) if profile.odometry.type == "mouse" else None
    d_rel = relative_rotation_increments(log, profile, cpi)
    yaw = log["yaw"].to_numpy(float)
    lx, ly = log["lean_x"].to_numpy(float), log["lean_y"].to_numpy(float)
    q = quat_from_euler(yaw, lx, ly)
    q_prev = np.vstack([q[:1], q[:-1]])
    q_mid = quat_midpoint(q_prev, q)
    gyro = {"rate_x", "rate_y", "rate_z"} <= set(log.columns)
    if use_gyro is None:
        use_gyro = gyro
    if use_gyro:
        require(log, ["rate_x", "rate_y", "rate_z"], "gyro-based body rotation")
        w = log[["rate_x", "rate_y", "rate_z"]].to_numpy(float)
        dt = np.diff(t, prepend=t[0])
        w_mid = 0.5 * (w + np.vstack([w[:1], w[:-1]]))
        d_body_w = quat_apply(q_mid, w_mid * dt[:, None])
    else:
        d_body_w = quat_to_rotvec(quat_mul(q, quat_conj(q_prev)))
    d_ball_w = quat_apply(q_mid, d_rel) + d_body_w
    # a tick without odometry or orientation (a gap, NaN) moves the path by nothing: the
    # position after it is uncertain by what the ball travelled meanwhile (reported)
    gap = ~np.all(np.isfinite(d_ball_w), axis=1)
    gap[0] = False
    if gap[1:].all():
        raise InputError(f"{log.attrs.get('source', 'the log')}: no tick has both odometry "
                         "and orientation (every one is a gap: NaN or inf); nothing to "
                         "reconstruct")
    d_ball_w[gap] = 0.0
    r = profile.ball.radius
    speed = r * np.hypot(d_ball_w[1:, 0], d_ball_w[1:, 1]) / np.diff(t)
    if speed.size and float(np.max(speed)) > BALL_SPEED_MAX:
        i = int(np.argmax(speed)) + 1
        raise InputError(f"{log.attrs.get('source', 'the log')}: the odometry moves the ball at "
                         f"{speed[i - 1]:.4g} m/s at t = {t[i]:.3f} s (row {i}), beyond any "
                         f"ballbot ({BALL_SPEED_MAX:g} m/s); check the CPI or encoder "
                         "resolution in the profile and the count columns' units")
    dx, dy = r * d_ball_w[:, 1], -r * d_ball_w[:, 0]
    dx[0] = dy[0] = 0.0
    x, y = np.cumsum(dx), np.cumsum(dy)
    dt = np.diff(t)
    rate = np.vstack([np.zeros((1, 3)), d_ball_w[1:] / dt[:, None]])
    # small-angle form: x_h = r (theta + phi) per plane, rotated by the mid-tick yaw
    d_theta = np.column_stack([d_rel[:, 1], -d_rel[:, 0]])
    d_phi = np.vstack([np.zeros((1, 2)), np.diff(np.column_stack([lx, ly]), axis=0)])
    dh = r * (d_theta + d_phi)
    dh[gap | ~np.all(np.isfinite(dh), axis=1)] = 0.0
    yaw_mid = 0.5 * (yaw + np.r_[yaw[0], yaw[:-1]])
    c, s = np.cos(yaw_mid), np.sin(yaw_mid)
    dxs, dys = c * dh[:, 0] - s * dh[:, 1], s * dh[:, 0] + c * dh[:, 1]
    dxs[0] = dys[0] = 0.0
    dxs[~np.isfinite(dxs)] = 0.0
    dys[~np.isfinite(dys)] = 0.0
    out = pd.DataFrame(copy=False, data={"t": t, "x": x, "y": y,
                        "vx": np.r_[0.0, dx[1:] / dt], "vy": np.r_[0.0, dy[1:] / dt],
                        "omega_x": rate[:, 0], "omega_y": rate[:, 1], "omega_z": rate[:, 2],
                        "heading": yaw, "x_small": np.cumsum(dxs), "y_small": np.cumsum(dys)})
    first_gap = float(t[int(np.argmax(gap))]) if gap.any() else None
    traj = Trajectory.from_frame(
        out, source=log.attrs.get("source"), source_sha256=log.attrs.get("sha256"),
        robot=profile.name, odometry=profile.odometry.type,
        body_rotation="gyro" if use_gyro else "orientation",
        calibrated=calibration is not None, gap_ticks=int(gap.sum()),
        gap_first_t_s=first_gap)
    if gap.any():
        import warnings

        from .errors import BallbotWarning

        warnings.warn(f"{log.attrs.get('source', 'the log')}: {int(gap.sum())} ticks have no "
                      f"odometry or orientation (gaps, first at t = {first_gap:.3f} s); the "
                      "path does not move over them, so the position after the first gap is "
                      "uncertain", BallbotWarning, stacklevel=2)
    return traj

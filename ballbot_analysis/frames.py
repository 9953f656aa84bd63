"""Frames and orientation conventions.

``R = Rz(yaw) · Ry(lean_x) · Rx(-lean_y)``: intrinsic Z-Y-X Euler angles with
yaw, pitch = lean_x, roll = -lean_y. Plane x leans about +y, plane y about -x.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from scipy.spatial.transform import Rotation


def rotation(yaw: np.ndarray, lean_x: np.ndarray, lean_y: np.ndarray) -> Rotation:
    """Body orientation(s) in the world frame as a scipy Rotation."""
    # deferred: scipy.spatial costs a quarter second, and reading a log does without it
    from scipy.spatial.transform import Rotation

    angles = np.stack(np.broadcast_arrays(np.asarray(yaw, float), np.asarray(lean_x, float),
                                          -np.asarray(lean_y, float)), -1)
    return Rotation.from_euler("ZYX", angles)


def euler_from_rotation(rot: Rotation) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(yaw, lean_x, lean_y)`` of orientation(s); yaw wrapped to (-pi, pi]."""
    zyx = np.atleast_2d(rot.as_euler("ZYX"))
    return zyx[:, 0], zyx[:, 1], -zyx[:, 2]


def tilt(lean_x: np.ndarray, lean_y: np.ndarray) -> np.ndarray:
    """Total tilt of the body axis from vertical, ``acos(cos lean_x cos lean_y)``."""
    return np.arccos(np.clip(np.cos(lean_x) * np.cos(lean_y), -1.0, 1.0))


def body_rates(lean_x: np.ndarray, lean_y: np.ndarray, d_yaw: np.ndarray,
               d_lean_x: np.ndarray, d_lean_y: np.ndarray) -> np.ndarray:
    """Body angular velocity in the body frame (gyro reading) from Euler angle rates.

    With roll r = -lean_y, pitch p = lean_x:
    ``w = (r' - yaw' sin p, p' cos r + yaw' cos p sin r, -p' sin r + yaw' cos p cos r)``.
    """
    p, r = np.asarray(lean_x, float), -np.asarray(lean_y, float)
    dp, dr = np.asarray(d_lean_x, float), -np.asarray(d_lean_y, float)
    dy = np.asarray(d_yaw, float)
    sp, cp, sr, cr = np.sin(p), np.cos(p), np.sin(r), np.cos(r)
    out = np.empty((*np.broadcast_shapes(p.shape, dp.shape, dy.shape, dr.shape), 3))
    out[..., 0] = dr - dy * sp
    out[..., 1] = dp * cr + dy * cp * sr
    out[..., 2] = -dp * sr + dy * cp * cr
    return out


def lean_rates(lean_x: np.ndarray, lean_y: np.ndarray, w_body: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
    """The lean angles' rates ``(lean_x', lean_y')`` from a gyro's body rates (..., 3),
    the inverse of :func:`body_rates`: ``p' = w_y cos r - w_z sin r`` and
    ``r' = w_x + tan p (w_y sin r + w_z cos r)``. A gyro's y reading is ``lean_x'``
    only upright; leaning sideways it is ``lean_x' cos(lean_y)`` and part yaw rate.
    """
    p, r = np.asarray(lean_x, float), -np.asarray(lean_y, float)
    w = np.asarray(w_body, float)
    sr, cr = np.sin(r), np.cos(r)
    dp = w[..., 1] * cr - w[..., 2] * sr
    dr = w[..., 0] + np.tan(p) * (w[..., 1] * sr + w[..., 2] * cr)
    return dp, -dr


def relative_ball_rate(lean_x: np.ndarray, lean_y: np.ndarray, omega_ball_yawframe: np.ndarray,
                       w_body: np.ndarray) -> np.ndarray:
    """Ball rotation relative to the body, body frame: ``Rᵀ ω_ball^W - w_b``.

    ``omega_ball_yawframe`` is the ball's world angular velocity expressed in the
    yaw-rotated frame, ``Rz(yaw)ᵀ ω_ball^W`` (..., 3), which removes yaw from the sum.
    """
    p, r = np.asarray(lean_x, float), -np.asarray(lean_y, float)
    a0, a1, a2 = np.moveaxis(np.asarray(omega_ball_yawframe, float), -1, 0)
    sp, cp, sr, cr = np.sin(p), np.cos(p), np.sin(r), np.cos(r)
    b0 = cp * a0 - sp * a2
    b2 = sp * a0 + cp * a2
    rel = np.stack([b0, cr * a1 + sr * b2, -sr * a1 + cr * b2], -1)
    return rel - np.asarray(w_body, float)


def euler_from_quat(q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(yaw, lean_x, lean_y)`` of unit quaternions (N, 4; x, y, z, w), as
    :func:`euler_from_rotation` gives them, without scipy: with ``R = Rz(yaw) Ry(p)
    Rx(r)``, ``yaw = atan2(2(wz + xy), 1 - 2(y² + z²))``, ``p = asin(2(wy - xz))``,
    ``r = atan2(2(wx + yz), 1 - 2(x² + y²))``, ``lean_x = p``, ``lean_y = -r``."""
    q = np.atleast_2d(np.asarray(q, float))
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = np.moveaxis(q, -1, 0)
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    pitch = np.arcsin(np.clip(2.0 * (w * y - x * z), -1.0, 1.0))
    roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    return yaw, pitch, -roll


# -- vectorised unit-quaternion helpers (x, y, z, w order, as scipy), for hot paths over
#    millions of ticks where scipy's Rotation objects cost more than the arithmetic.
def quat_from_euler(yaw: np.ndarray, lean_x: np.ndarray, lean_y: np.ndarray) -> np.ndarray:
    """Quaternions (N, 4) of ``R = Rz(yaw) Ry(lean_x) Rx(-lean_y)``."""
    hy, hp, hr = 0.5 * np.asarray(yaw), 0.5 * np.asarray(lean_x), -0.5 * np.asarray(lean_y)
    cy, sy, cp, sp, cr, sr = np.cos(hy), np.sin(hy), np.cos(hp), np.sin(hp), np.cos(hr), \
        np.sin(hr)
    return np.stack([sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
                     cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy], -1)


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a ⊗ b (rotation b first, then a)."""
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack([aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw,
                     aw * bw - ax * bx - ay * by - az * bz], -1)


def quat_conj(q: np.ndarray) -> np.ndarray:
    return q * np.array([-1.0, -1.0, -1.0, 1.0])


def quat_apply(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors v (N, 3) by unit quaternions q (N, 4)."""
    u, w = q[..., :3], q[..., 3:4]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def quat_to_rotvec(q: np.ndarray) -> np.ndarray:
    """Rotation vectors (N, 3) of unit quaternions, angle in [0, π]."""
    q = np.where(q[..., 3:4] < 0, -q, q)
    u = q[..., :3]
    s = np.linalg.norm(u, axis=-1)
    angle = 2.0 * np.arctan2(s, q[..., 3])
    small = s < 1e-12
    scale = np.where(small, 2.0, angle / np.where(small, 1.0, s))
    return u * scale[..., None]


def quat_midpoint(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The slerp half-way point of unit quaternions a, b (the normalised sum)."""
    b = np.where(np.sum(a * b, axis=-1, keepdims=True) < 0, -b, b)
    m = a + b
    return m / np.linalg.norm(m, axis=-1, keepdims=True)

"""Omniwheel drive of a ball-riding robot.

Wheel i touches the ball at zenith angle ζ and azimuth a_i, contact direction
``c_i = (sin ζ cos a_i, sin ζ sin a_i, cos ζ)``, and drives along the horizontal
tangent ``d_i = s_i (-sin a_i, cos a_i, 0)``. No slip at the contact gives the
wheel rate ``ω_i = (r_b / r) (c_i × d_i) · Ω`` for ball rate Ω (body frame), i.e.
``ω_w = (r_b/r) G Ω`` and ``Ω = J ω_w`` with ``J = (r/r_b) G⁺`` — for three wheels at
0°, 120°, 240° this is the Atlas-platform Jacobian. Power balance gives the ball
torque of wheel torques, ``τ = (r_b/r) Gᵀ t_w``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np


@dataclass(frozen=True)
class OmniwheelDrive:
    azimuths_rad: tuple[float, ...] = (0.0, 2 * np.pi / 3, 4 * np.pi / 3)
    zenith_rad: float = np.pi / 4
    wheel_radius_m: float = 0.05
    ball_radius_m: float = 0.105
    signs: tuple[int, ...] = (1, 1, 1)
    wheel_torque_max: float | None = None

    @property
    def n(self) -> int:
        return len(self.azimuths_rad)

    @cached_property
    def contacts(self) -> np.ndarray:
        a = np.asarray(self.azimuths_rad)
        z = self.zenith_rad
        return np.column_stack([np.sin(z) * np.cos(a), np.sin(z) * np.sin(a),
                                np.full_like(a, np.cos(z))])

    @cached_property
    def drive_directions(self) -> np.ndarray:
        a = np.asarray(self.azimuths_rad)
        s = np.asarray(self.signs, float)
        return s[:, None] * np.column_stack([-np.sin(a), np.cos(a), np.zeros_like(a)])

    @cached_property
    def geometry(self) -> np.ndarray:
        """G (n × 3): row i is c_i × d_i."""
        return np.cross(self.contacts, self.drive_directions)

    @cached_property
    def jacobian(self) -> np.ndarray:
        """J (3 × n): ball angular velocity (body frame) from wheel rates."""
        return (self.wheel_radius_m / self.ball_radius_m) * np.linalg.pinv(self.geometry)

    def wheel_rates(self, omega_ball: np.ndarray) -> np.ndarray:
        """Wheel rates (..., n) for ball angular velocity relative to the body (..., 3)."""
        k = self.ball_radius_m / self.wheel_radius_m
        return k * np.asarray(omega_ball, float) @ self.geometry.T

    def ball_rate(self, wheel_rates: np.ndarray) -> np.ndarray:
        """Ball angular velocity (..., 3) from wheel rates (..., n)."""
        return np.asarray(wheel_rates, float) @ self.jacobian.T

    def wheel_torques(self, tau: np.ndarray) -> np.ndarray:
        """Least-norm wheel torques (..., n) producing ball torque ``tau`` (..., 3)."""
        k = self.wheel_radius_m / self.ball_radius_m
        return k * np.asarray(tau, float) @ np.linalg.pinv(self.geometry.T).T

    def torque(self, wheel_torques: np.ndarray) -> np.ndarray:
        """Ball torque (..., 3) of wheel torques (..., n)."""
        k = self.ball_radius_m / self.wheel_radius_m
        return k * np.asarray(wheel_torques, float) @ self.geometry

    def plane_damping(self, back_emf: float) -> np.ndarray:
        """The rolling damping (planes x, y; N·m·s/rad) of wheel torques ``-back_emf ω_i``:
        wheel rates ``k G Ω`` give the ball torque ``-back_emf k² GᵀG Ω`` (``k = r_b / r``);
        plane x rolls about +y, plane y about -x, so their dampings are the y and x
        diagonal entries."""
        k = self.ball_radius_m / self.wheel_radius_m
        D = back_emf * k**2 * self.geometry.T @ self.geometry
        return np.array([D[1, 1], D[0, 0]])

    def limit(self, tau: np.ndarray, t_max: float | None = None) -> np.ndarray:
        """Achievable torque with ``|t_w| <= t_max`` per wheel (uniform scaling, direction kept)."""
        tm = self.wheel_torque_max if t_max is None else t_max
        if tm is None:
            raise ValueError("OmniwheelDrive: no wheel torque limit given (wheel_torque_max)")
        tau = np.asarray(tau, float)
        peak = np.max(np.abs(self.wheel_torques(tau)), axis=-1, keepdims=True)
        return tau * np.where(peak > tm, tm / np.where(peak > tm, peak, 1.0), 1.0)

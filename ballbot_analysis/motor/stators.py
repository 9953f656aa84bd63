"""Spherical induction motor: body torque <-> stator forces."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Literal

import numpy as np

if TYPE_CHECKING:
    from ..profiles import Profile
    from .omniwheel import OmniwheelDrive


def _rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _ry_prime(b: float) -> np.ndarray:
    c, s = np.cos(b), np.sin(b)
    return np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])


def _rx_prime(g: float) -> np.ndarray:
    c, s = np.cos(g), np.sin(g)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, s], [0.0, -s, c]])


@dataclass(frozen=True)
class StatorArray:
    """``n`` stators at azimuth 2πi/n, elevation and skew, on a sphere of ``radius_m``.

    ``matrix`` is the 3×n map T from stator forces to body torque, ``tau = T F``.
    """

    n: int = 6
    elevation_deg: float = 40.0
    skew_deg: float = 10.0
    radius_m: float = 0.1013
    force_max: float | None = field(default=None)
    method: Literal["uniform", "per_axis"] = "per_axis"

    @cached_property
    def positions(self) -> np.ndarray:
        """Stator contact points p_si (n × 3)."""
        return np.array([self._rotation(i) @ np.array([self.radius_m, 0.0, 0.0])
                         for i in range(self.n)])

    @cached_property
    def directions(self) -> np.ndarray:
        """Unit force directions f_si (n × 3)."""
        g = np.deg2rad(self.skew_deg)
        return np.array([self._rotation(i) @ _rx_prime(g) @ np.array([0.0, 0.0, 1.0])
                         for i in range(self.n)])

    def _rotation(self, i: int) -> np.ndarray:
        return _rz(2.0 * np.pi * i / self.n) @ _ry_prime(np.deg2rad(self.elevation_deg))

    @cached_property
    def matrix(self) -> np.ndarray:
        """T (3 × n): column i is p_si × f_si."""
        return np.cross(self.positions, self.directions).T

    @cached_property
    def pinv(self) -> np.ndarray:
        """T⁺ (n × 3), least-squares forces for a torque."""
        return np.linalg.pinv(self.matrix)

    @cached_property
    def axis_torque_max(self) -> np.ndarray:
        """Per-axis torque bound ``F_max / max_i |T⁺_ij|`` (needs ``force_max``)."""
        return self._f_max() / np.max(np.abs(self.pinv), axis=0)

    def _f_max(self, f_max: float | None = None) -> float:
        value = self.force_max if f_max is None else f_max
        if value is None:
            raise ValueError("StatorArray: no force limit given (force_max)")
        return float(value)

    def forces(self, tau: np.ndarray) -> np.ndarray:
        """Stator forces F = T⁺ τ; ``tau`` is (3,) or (..., 3), result (..., n)."""
        return np.asarray(tau, float) @ self.pinv.T

    def limit(self, tau: np.ndarray, f_max: float | None = None,
              method: Literal["uniform", "per_axis"] | None = None) -> np.ndarray:
        """The torque actually achievable with ``|F_i| <= f_max``.

        ``uniform`` scales τ by f_max / max|F| when that exceeds 1 (direction kept);
        ``per_axis`` first clamps each component to ``±F_max / max_i |T⁺_ij|``, then
        scales.
        Vectorised over leading axes of ``tau``.
        """
        fm = self._f_max(f_max)
        how = method or self.method
        tau = np.asarray(tau, float)
        if how == "per_axis":
            bound = fm / np.max(np.abs(self.pinv), axis=0)
            tau = np.clip(tau, -bound, bound)
        elif how != "uniform":
            raise ValueError(f"limit method: expected 'uniform' or 'per_axis', found {how!r}")
        peak = np.max(np.abs(self.forces(tau)), axis=-1, keepdims=True)
        return tau * np.where(peak > fm, fm / np.where(peak > fm, peak, 1.0), 1.0)


def drive_from_profile(profile: Profile) -> StatorArray | OmniwheelDrive:
    """The drive of a robot profile, as an allocation object."""
    from .omniwheel import OmniwheelDrive

    d = profile.drive
    if d.type == "sim":
        return StatorArray(n=d.n_stators, elevation_deg=float(np.rad2deg(d.elevation)),
                           skew_deg=float(np.rad2deg(d.skew)), radius_m=profile.ball.radius,
                           force_max=d.force_max, method=d.limit_method)
    return OmniwheelDrive(azimuths_rad=tuple(d.azimuths), zenith_rad=d.zenith,
                          wheel_radius_m=d.wheel_radius, ball_radius_m=profile.ball.radius,
                          signs=tuple(d.signs) if d.signs else (1,) * len(d.azimuths),
                          wheel_torque_max=d.wheel_torque_max)

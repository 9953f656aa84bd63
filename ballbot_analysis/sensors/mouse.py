"""Optical mouse sensors reading the ball surface.

Axis j of sensor i reads ``v = omega_rel · (p_i × a_ij)``; stacked, ``V_m = S omega_rel``
with rows ``(x0, y0, x1, y1, ...)`` and ``p_i = r_w direction_i``. Counts are
``d * CPI / 0.0254`` for surface travel d (m).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from ..profiles import Profile
    from ..profiles.schema import MouseOdometry

#: metres per inch (a CPI is counts per inch)
INCH = 0.0254


def sensor_matrix(odometry: MouseOdometry, radius: float) -> np.ndarray:
    """S (2n × 3) of a profile's mouse sensors on a ball of ``radius`` (m)."""
    rows = []
    for s in odometry.sensors:
        p = radius * np.asarray(s.direction, float)
        rows.append(np.cross(p, s.x_axis))
        rows.append(np.cross(p, s.y_axis))
    return np.asarray(rows)


def robot_cpi(profile: Profile) -> np.ndarray:
    """A simulated robot's true CPI per axis (x0, y0, x1, ...): the nominal ones, each
    off by ``mouse_noise.cpi_spread`` (relative std) drawn from the robot's name and
    ``mouse_noise.unit``. The sensors belong to the robot, not to the run: every seed
    of a robot (a calibration series and the logs it calibrates) has the same sensors.
    Rounded to 0.001 count per inch, so that a value written out reads back the same."""
    import hashlib

    odo = profile.odometry
    assert odo.type == "mouse"
    nominal = odo.cpi()
    spread = profile.mouse_noise.cpi_spread
    if not spread:
        return nominal
    key = f"{profile.name}/{profile.mouse_noise.unit}".encode()
    rng = np.random.default_rng(int.from_bytes(hashlib.sha256(key).digest()[:8], "little"))
    return np.round(nominal * (1.0 + spread * rng.standard_normal(nominal.size)), 3)


@dataclass
class MouseArray:
    """Simulated mouse sensors; integer increments with the remainder carried.

    ``cpi_true`` (batch, 2n) is what the sensors really do; ``cpi_nominal`` (2n,) is
    what the robot believes. ``slip`` scales the rolling (x) axes' travel by 1 - slip.
    """

    S: np.ndarray
    cpi_nominal: np.ndarray
    cpi_true: np.ndarray
    count_noise: float = 0.0
    slip: float = 0.0
    _accum: np.ndarray | None = field(default=None, repr=False)

    @classmethod
    def from_profile(cls, profile: Profile, rng: np.random.Generator, batch: int,
                     cpi_true: np.ndarray | None = None) -> MouseArray:
        odo = profile.odometry
        assert odo.type == "mouse"
        S = sensor_matrix(odo, profile.ball.radius)
        nominal = odo.cpi()
        if cpi_true is None:  # the robot's own sensors, whatever the run's seed
            if profile.mouse_noise.cpi_spread:
                # the run's generator still draws what it drew for the CPIs when they
                # were the run's: every seed's noise stays the realisation it was
                rng.normal(0.0, 1.0, (batch, nominal.size))
            cpi_true = np.broadcast_to(robot_cpi(profile), (batch, nominal.size)).copy()
        else:
            cpi_true = np.broadcast_to(np.asarray(cpi_true, float), (batch, nominal.size)).copy()
        return cls(S, nominal, cpi_true, profile.mouse_noise.count_noise, profile.mouse_noise.slip)

    @property
    def n_axes(self) -> int:
        return int(self.S.shape[0])

    @cached_property
    def pinv(self) -> np.ndarray:
        return np.linalg.pinv(self.S)

    def travel(self, d_omega: np.ndarray) -> np.ndarray:
        """True surface travel (m) per axis for a relative rotation increment (B, 3)."""
        d = np.asarray(d_omega, float) @ self.S.T
        if self.slip:
            d = d.copy()
            d[:, 0::2] *= 1.0 - self.slip
        return d

    def counts(self, rng: np.random.Generator, d_omega: np.ndarray) -> np.ndarray:
        """Integer count increments (B, 2n), int64. No count is ever lost to rounding."""
        real = self.travel(d_omega) * self.cpi_true / INCH
        noise = self.noise(rng, real.shape[0])
        if noise is not None:
            real = real + noise
        return self.quantize(real)

    def noise(self, rng: np.random.Generator, batch: int) -> np.ndarray | None:
        """The count noise of one reading of ``batch`` robots (B, 2n), or None (off)."""
        return rng.normal(0.0, self.count_noise, (batch, self.n_axes)) if self.count_noise \
            else None

    def quantize(self, real: np.ndarray) -> np.ndarray:
        """Integer increments of real-valued counts, the fractional remainder carried."""
        if self._accum is None:
            self._accum = np.zeros_like(real)
        before = np.floor(self._accum)
        self._accum = self._accum + real
        return (np.floor(self._accum) - before).astype(np.int64)

    def rotation_estimate(self, counts: np.ndarray) -> np.ndarray:
        """Relative rotation increment (B, 3) from counts, with nominal CPI, via S⁺."""
        return (np.asarray(counts, float) * (INCH / self.cpi_nominal)) @ self.pinv.T

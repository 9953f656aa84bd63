"""Omniwheel encoders: quantised wheel angles from the ball's relative rotation."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..motor.omniwheel import OmniwheelDrive


@dataclass
class EncoderArray:
    drive: OmniwheelDrive
    ticks_per_rev: int
    _angle: np.ndarray | None = field(default=None, repr=False)
    _last: np.ndarray | None = field(default=None, repr=False)

    @property
    def resolution(self) -> float:
        return 2 * np.pi / self.ticks_per_rev

    def read(self, d_omega: np.ndarray) -> np.ndarray:
        """Quantised wheel angles (B, n) in rad after a relative rotation increment (B, 3)."""
        inc = self.drive.wheel_rates(np.asarray(d_omega, float))
        self._angle = inc if self._angle is None else self._angle + inc
        return np.floor(self._angle / self.resolution) * self.resolution

    def rotation_estimate(self, angles: np.ndarray) -> np.ndarray:
        """Relative rotation increment (B, 3) since the previous call, from wheel angles."""
        angles = np.asarray(angles, float)
        last = np.zeros_like(angles) if self._last is None else self._last
        self._last = angles
        return self.drive.ball_rate(angles - last)

"""IMU model: lean, yaw and gyro rates with white noise and a constant bias per run."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class ImuModel:
    lean_noise: float = 0.0
    yaw_noise: float = 0.0
    gyro_noise: float = 0.0
    lean_bias: np.ndarray | float = 0.0   # (batch, 2) drawn once per run
    gyro_bias: np.ndarray | float = 0.0   # (batch, 3)

    @classmethod
    def draw(cls, rng: np.random.Generator, batch: int, lean_noise: float, yaw_noise: float,
             gyro_noise: float, lean_bias_std: float, gyro_bias_std: float) -> ImuModel:
        lean_bias = rng.normal(0.0, lean_bias_std, (batch, 2)) if lean_bias_std else 0.0
        gyro_bias = rng.normal(0.0, gyro_bias_std, (batch, 3)) if gyro_bias_std else 0.0
        return cls(lean_noise, yaw_noise, gyro_noise, lean_bias, gyro_bias)

    def measure(self, rng: np.random.Generator, lean: np.ndarray, yaw: np.ndarray,
                rates: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Noisy ``(lean (B,2), yaw (B,), rates (B,3))``."""
        lean_m = lean + self.lean_bias
        yaw_m = yaw
        rates_m = rates + self.gyro_bias
        if self.lean_noise:
            lean_m = lean_m + rng.normal(0.0, self.lean_noise, lean.shape)
        if self.yaw_noise:
            yaw_m = yaw_m + rng.normal(0.0, self.yaw_noise, yaw.shape)
        if self.gyro_noise:
            rates_m = rates_m + rng.normal(0.0, self.gyro_noise, rates.shape)
        return lean_m, yaw_m, rates_m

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

    def noise(self, rng: np.random.Generator, batch: int
              ) -> tuple[np.ndarray | None, np.ndarray | None, np.ndarray | None]:
        """The white noise of one reading of ``batch`` robots: lean (B, 2), yaw (B,),
        rates (B, 3), in the order they are drawn; None where that noise is off."""
        def draw(std: float, shape: tuple[int, ...]) -> np.ndarray | None:
            return rng.normal(0.0, std, shape) if std else None

        return (draw(self.lean_noise, (batch, 2)), draw(self.yaw_noise, (batch,)),
                draw(self.gyro_noise, (batch, 3)))

    def measure(self, rng: np.random.Generator, lean: np.ndarray, yaw: np.ndarray,
                rates: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Noisy ``(lean (B,2), yaw (B,), rates (B,3))``."""
        lean_m = lean + self.lean_bias
        yaw_m = yaw
        rates_m = rates + self.gyro_bias
        n_lean, n_yaw, n_rates = self.noise(rng, np.shape(yaw)[0])
        if n_lean is not None:
            lean_m = lean_m + n_lean
        if n_yaw is not None:
            yaw_m = yaw_m + n_yaw
        if n_rates is not None:
            rates_m = rates_m + n_rates
        return lean_m, yaw_m, rates_m

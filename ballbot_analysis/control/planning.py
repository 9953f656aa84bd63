"""Point-to-point plans: a minimum-jerk path with the lean that drives it.

A minimum-jerk path in the world frame; the planned lean that makes the planar
model accelerate the ball at ``a`` in steady state is ``phi = k a`` with
``k = (alpha + beta) / (r_w eps)`` (row 2 of the linear model with phi'' = 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model import PlanarParams


@dataclass(frozen=True)
class MinJerkPlan:
    start: tuple[float, float]
    goal: tuple[float, float]
    t0: float
    duration: float

    def at(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity, acceleration, jerk (each (len(t), 2)) at times ``t``."""
        t = np.asarray(t, float)
        T = self.duration
        tau = np.clip((t - self.t0) / T, 0.0, 1.0)
        inside = ((t >= self.t0) & (t <= self.t0 + T)).astype(float)
        s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
        ds = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / T * inside
        dds = (60 * tau - 180 * tau**2 + 120 * tau**3) / T**2 * inside
        ddds = (60 - 360 * tau + 360 * tau**2) / T**3 * inside
        p0, p1 = np.asarray(self.start, float), np.asarray(self.goal, float)
        d = p1 - p0
        return (p0 + s[:, None] * d, ds[:, None] * d, dds[:, None] * d, ddds[:, None] * d)


def lean_per_acceleration(params: PlanarParams) -> float:
    """Steady lean (rad) per unit ball acceleration (m/s²) of the linear model."""
    alpha, beta, _, eps = (float(x) for x in params.lumped())
    return (alpha + beta) / (params.r_w * eps)


def plan_point_to_point(start: tuple[float, float], goal: tuple[float, float], t0: float,
                        max_accel: float = 0.3, duration: float | None = None) -> MinJerkPlan:
    """A min-jerk plan; its duration is chosen so the peak acceleration is ``max_accel``."""
    dist = float(np.hypot(goal[0] - start[0], goal[1] - start[1]))
    if duration is None:
        # peak |s''| of the min-jerk profile is 10/sqrt(3) * dist / T^2
        duration = max(1.0, float(np.sqrt(10.0 / np.sqrt(3.0) * dist / max_accel)))
    return MinJerkPlan(tuple(start), tuple(goal), t0, duration)  # type: ignore[arg-type]

"""N-step prediction error (MODEL.md §8, step 2): from every measured state, simulate N
ticks ahead with the logged (zero-order-held) torque, vectorised over all start ticks,
and compare with the measured wheel angle, lean and gyro rate, each weighted by its
noise level. Open-loop simulation of the whole log would diverge (the plant is
unstable); N ≈ 20 ticks stays well inside the unstable time constant."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model import Lumped, accelerations_lumped
from .data import PlaneData


@dataclass(frozen=True)
class Windows:
    """Start ticks of the prediction windows of one plane and what they are compared to."""

    data: PlaneData
    starts: np.ndarray
    n_steps: int

    @property
    def block(self) -> np.ndarray:
        """Block label (1-s blocks) of each window, for robust covariance and bootstrap."""
        return np.floor((self.data.t[self.starts] - self.data.t[0]) / 1.0).astype(int)


def windows(d: PlaneData, n_steps: int = 20, stride: int = 2,
            mask: np.ndarray | None = None) -> Windows:
    starts = np.arange(1, d.t.size - n_steps - 1, stride)
    if mask is not None:
        starts = starts[mask[starts]]
    return Windows(d, starts, n_steps)


def predict(p: np.ndarray, r_w: float, x0: np.ndarray, torque: np.ndarray, dt: float,
            smoothing: float = 1e-3) -> np.ndarray:
    """States (K, N, 4) after 1..N ticks from ``x0`` (K, 4) with torques (K, N) held."""
    lumped = Lumped(p[0], p[1], p[2], p[3])
    mu_v, mu_c = (p[4], p[5]) if p.size > 4 else (0.0, 0.0)

    def f(x: np.ndarray, T: np.ndarray) -> np.ndarray:
        a_th, a_ph = accelerations_lumped(lumped, r_w, x[:, 1], x[:, 2], x[:, 3], T, 0.0, 0.0,
                                          mu_v, mu_c, smoothing)
        return np.column_stack([x[:, 2], x[:, 3], a_th, a_ph])

    K, N = torque.shape
    out = np.empty((K, N, 4))
    x = x0
    for j in range(N):
        T = torque[:, j]
        k1 = f(x, T)
        k2 = f(x + 0.5 * dt * k1, T)
        k3 = f(x + 0.5 * dt * k2, T)
        k4 = f(x + dt * k3, T)
        x = x + (dt / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
        out[:, j] = x
    return out


def residuals(p: np.ndarray, w: Windows, r_w: float, sigma: tuple[float, float, float]
              ) -> np.ndarray:
    """Weighted residuals (K·N·3,): wheel angle, lean, lean rate, window by window."""
    d, k, N = w.data, w.starts, w.n_steps
    steps = k[:, None] + np.arange(N)[None, :]
    x0 = d.state()[k]
    pred = predict(p, r_w, x0, d.torque[steps], d.dt)
    nxt = steps + 1
    r_th = (pred[:, :, 0] - d.theta[nxt]) / sigma[0]
    r_ph = (pred[:, :, 1] - d.phi[nxt]) / sigma[1]
    r_dph = (pred[:, :, 3] - d.dphi[nxt]) / sigma[2]
    return np.stack([r_th, r_ph, r_dph], -1).reshape(-1)

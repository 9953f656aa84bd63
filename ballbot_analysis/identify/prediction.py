"""Vectorised prediction of the planar model over short windows with the logged,
zero-order-held torque: the core of the multiple-shooting fit. Open-loop simulation of a
whole log would diverge (the plant is unstable); windows stay within a few unstable time
constants."""

from __future__ import annotations

import numpy as np

from ..model import Lumped, accelerations_lumped, rk4_step


def predict(p: np.ndarray, r_w: float, x0: np.ndarray, torque: np.ndarray, dt: float | np.ndarray,
            smoothing: float = 1e-3) -> np.ndarray:
    """States (K, N, 4) after 1..N ticks from ``x0`` (K, 4) with torques (K, N) held.

    ``p`` is ``(alpha, beta, gamma, eps[, mu_v, mu_c])``, one set for every window
    (shape ``(n_p,)``) or one per window (``(K, n_p)``): finite-difference
    sensitivities of all windows then cost a single call. ``dt`` is one step, one per
    window (``(K, 1)``) or one per window and tick (``(K, N)``, for logs whose steps
    jitter: each torque is held over its own interval).
    """
    p = np.asarray(p, float)
    cols = p.T if p.ndim == 2 else p
    lumped = Lumped(cols[0], cols[1], cols[2], cols[3])
    mu_v, mu_c = (cols[4], cols[5]) if p.shape[-1] > 4 else (0.0, 0.0)

    def f(x: np.ndarray, T: np.ndarray) -> np.ndarray:
        a_th, a_ph = accelerations_lumped(lumped, r_w, x[:, 1], x[:, 2], x[:, 3], T, 0.0, 0.0,
                                          mu_v, mu_c, smoothing)
        return np.column_stack([x[:, 2], x[:, 3], a_th, a_ph])

    K, N = torque.shape
    out = np.empty((K, N, 4))
    x = np.asarray(x0, float)
    dt = np.asarray(dt, float)
    per_tick = dt.ndim == 2 and dt.shape[1] == N
    for j in range(N):
        T = torque[:, j]

        def held(y: np.ndarray, T: np.ndarray = T) -> np.ndarray:
            return f(y, T)

        x = rk4_step(held, x, dt[:, j:j + 1] if per_tick else dt)
        out[:, j] = x
    return out

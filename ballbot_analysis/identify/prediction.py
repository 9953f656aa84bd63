"""Vectorised prediction of the planar model over short windows with the logged,
zero-order-held torque: the core of the multiple-shooting fit. Open-loop simulation of a
whole log would diverge (the plant is unstable); windows stay within a few unstable time
constants."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..model import Lumped, accelerations_lumped, rk4_step
from ..model.kernels import kernel as compiled


def predict(p: np.ndarray, r_w: float, x0: np.ndarray, torque: np.ndarray, dt: float | np.ndarray,
            smoothing: float = 1e-3) -> np.ndarray:
    """States (K, N, 4) after 1..N ticks from ``x0`` (K, 4) with torques (K, N) held.

    ``p`` is ``(alpha, beta, gamma, eps[, mu_v, mu_c])``, one set for every window
    (shape ``(n_p,)``) or one per window (``(K, n_p)``): finite-difference
    sensitivities of all windows then cost a single call. ``dt`` is one step, one per
    window (``(K, 1)``) or one per window and tick (``(K, N)``, for logs whose steps
    jitter: each torque is held over its own interval).

    Classic RK4 per tick with the planar model's accelerations (no push) written out on
    the four state components as separate arrays, or the same compiled when numba is
    installed (:mod:`ballbot_analysis.model.kernels`); :func:`predict_reference` is the
    same step through the model's general functions (the tests hold them to 1e-12).
    """
    a, b, ag, e, mu_v, mu_c, friction, coulomb = _constants(p)
    x0 = np.asarray(x0, float)
    K, N = torque.shape
    dt = np.asarray(dt, float)
    steps = dt if dt.ndim == 2 and dt.shape[1] == N else np.broadcast_to(
        dt[:, :1] if dt.ndim == 2 else dt, (K, N))
    fast = compiled("predict")
    if fast is not None:
        return fast(*_per_window((a, b, ag, e, mu_v, mu_c), K), friction, coulomb,
                    float(smoothing), _c(x0), _c(torque), _c(steps))

    def acc(ph: np.ndarray, dth: np.ndarray, dph: np.ndarray, T: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray]:
        s, c = np.sin(ph), np.cos(ph)
        q1 = T - mu_v * dth if friction else T
        if coulomb:
            q1 = q1 - mu_c * np.tanh(dth / smoothing)
        bc = b * c
        m12 = a + bc
        m22 = ag + 2 * bc
        cen = b * s * dph * dph
        r1 = q1 + cen
        r2 = cen + e * s
        det = a * m22 - m12 * m12
        return (m22 * r1 - m12 * r2) / det, (a * r2 - m12 * r1) / det

    out = np.empty((K, N, 4))
    th, ph, dth, dph = (np.ascontiguousarray(x0[:, i]) for i in range(4))
    for j in range(N):
        h = steps[:, j]
        T = torque[:, j]
        k1a, k1b = acc(ph, dth, dph, T)
        ph2, dth2, dph2 = ph + 0.5 * h * dph, dth + 0.5 * h * k1a, dph + 0.5 * h * k1b
        k2a, k2b = acc(ph2, dth2, dph2, T)
        ph3, dth3, dph3 = ph + 0.5 * h * dph2, dth + 0.5 * h * k2a, dph + 0.5 * h * k2b
        k3a, k3b = acc(ph3, dth3, dph3, T)
        ph4, dth4, dph4 = ph + h * dph3, dth + h * k3a, dph + h * k3b
        k4a, k4b = acc(ph4, dth4, dph4, T)
        h6 = h / 6.0
        th = th + h6 * (dth + 2.0 * dth2 + 2.0 * dth3 + dth4)
        ph = ph + h6 * (dph + 2.0 * dph2 + 2.0 * dph3 + dph4)
        dth, dph = (dth + h6 * (k1a + 2.0 * k2a + 2.0 * k3a + k4a),
                    dph + h6 * (k1b + 2.0 * k2b + 2.0 * k3b + k4b))
        out[:, j, 0], out[:, j, 1], out[:, j, 2], out[:, j, 3] = th, ph, dth, dph
    return out


def residuals(p: np.ndarray, r_w: float, x0: np.ndarray, torque: np.ndarray,
              steps: np.ndarray, meas: np.ndarray, sigma: np.ndarray, reps: int,
              smoothing: float = 1e-3) -> np.ndarray:
    """Scaled residuals (K, reps, (N + 1) * 3) of ``reps`` variants of each of K windows.

    Variant ``v`` of window ``k`` starts from ``x0[k * reps + v]`` (K * reps, 4) with
    constants ``p`` (one set, or one per variant: (K * reps, n_p)) under the window's
    torques and steps (K, N); its predicted (theta, phi, phi') at ticks 0..N minus the
    window's measurements ``meas`` (K, N + 1, 3), divided by ``sigma`` (3,). Compiled in
    one pass when numba is installed, else :func:`predict` and numpy (the same numbers
    to rounding).
    """
    K, N = torque.shape
    fast = compiled("residuals")
    if fast is not None:
        a, b, ag, e, mu_v, mu_c, friction, coulomb = _constants(p)
        return fast(*_per_window((a, b, ag, e, mu_v, mu_c), K * reps), friction, coulomb,
                    float(smoothing), _c(x0), _c(torque), _c(steps), _c(meas), _c(sigma),
                    int(reps))
    tq = np.repeat(torque, reps, axis=0)
    dt = np.repeat(steps, reps, axis=0)
    pred = predict(p, r_w, x0, tq, dt, smoothing)
    traj = np.concatenate([np.asarray(x0, float).reshape(K * reps, 1, 4), pred],
                          1)[:, :, [0, 1, 3]]
    r = (traj.reshape(K, reps, N + 1, 3) - meas[:, None]) / sigma
    return r.reshape(K, reps, -1)


def _constants(p: np.ndarray) -> tuple[Any, Any, Any, Any, Any, Any, bool, bool]:
    """``(alpha, beta, alpha + gamma, eps, mu_v, mu_c, friction, coulomb)`` of one set of
    constants (n_p,) or one per window (K, n_p)."""
    p = np.asarray(p, float)
    cols = p.T if p.ndim == 2 else p
    friction = p.shape[-1] > 4
    mu_v = cols[4] if friction else 0.0
    mu_c = cols[5] if friction else 0.0
    coulomb = friction and bool(np.any(np.asarray(mu_c) != 0))
    return cols[0], cols[1], cols[0] + cols[2], cols[3], mu_v, mu_c, friction, coulomb


def _per_window(values: tuple[Any, ...], K: int) -> list[np.ndarray]:
    """Each constant as a contiguous (K,) array (one compiled signature)."""
    return [np.ascontiguousarray(np.broadcast_to(np.asarray(v, float), (K,))) for v in values]


def _c(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, np.float64)


def predict_reference(p: np.ndarray, r_w: float, x0: np.ndarray, torque: np.ndarray,
                      dt: float | np.ndarray, smoothing: float = 1e-3) -> np.ndarray:
    """:func:`predict` through the model's general functions (``accelerations_lumped`` and
    ``rk4_step`` on the stacked state): slower, the reference the fast path is tested
    against. States (K, N, 4) after 1..N ticks from ``x0`` (K, 4) with torques (K, N).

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

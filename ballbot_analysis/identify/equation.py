"""Equation-error starting guess in momentum (integral) form.

The momentum form ``p(t2) - p(t1) = ∫ (forces) dt`` is the equation weighted by a box
window over ``[t1, t2]``. Weighting by a smooth window ``ψ`` instead (zero with its
slope at both ends) moves every time derivative onto ``ψ``::

    -α ∫ψ'(dθ + φ' dt) - β ∫ψ' cos φ φ' dt                      = ∫ψ (T - μ_v dθ - μ_c sgn θ' dt)
    -α ∫ψ'(dθ + φ' dt) - γ ∫ψ' φ' dt - 2β ∫ψ' cos φ φ' dt - β ∫(ψ cos φ)' dθ
                  + β ∫ψ sin φ φ'² dt - ε ∫ψ sin φ dt                      = 0

so the wheel angle enters only through count increments ``dθ`` (summed, not
differentiated: quantisation telescopes) and the lean rate through the gyro; the lean
angle itself, whose noise is comparable to the lean of a balancing robot, appears only
averaged over the window (the gravity term) or inside cos φ. Both rows are linear in
(α, β, γ, ε[, μ_v, μ_c]). Torque is zero-order held from each tick,
so its weight is ψ at mid-tick; increments cover the tick before, so theirs is ψ half a
tick earlier. Noise in the regressors still biases any equation error toward zero: it is
only ever the starting guess of the prediction-error fit.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from .data import PlaneData


def _window(tau: np.ndarray, L: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ψ = sin⁴(π τ) on τ ∈ [0, 1] (window length ``L`` s), and its time derivatives."""
    s, c = np.sin(np.pi * tau), np.cos(np.pi * tau)
    w = np.pi / L
    return s**4, 4 * w * s**3 * c, 4 * w**2 * (3 * s**2 * c**2 - s**4)


def equation_error(d: PlaneData, window_s: float = 1.0, friction: bool = False,
                   smoothing: float = 1e-3) -> np.ndarray:
    """(α, β, γ, ε[, μ_v, μ_c]) by least squares over half-overlapping windows."""
    dt = d.dt
    n = max(8, round(window_s / dt))
    L = n * dt
    ph, gyro = d.phi, d.dphi
    inc = np.r_[0.0, np.diff(d.theta)]       # increment over (t_k-1, t_k]
    rows, rhs = [], []
    ok = d.usable()
    for a in range(0, d.t.size - n - 1, max(1, n // 2)):
        k = slice(a, a + n + 1)
        if not ok[k].all():
            continue
        # the window on the ticks' actual times (steps may jitter), and quadrature
        # weights per tick; psi and its derivative vanish at both ends
        tt = d.t[k] - d.t[a]
        L = float(tt[-1])
        h = np.diff(tt)
        psi, dpsi, _ = _window(tt / L, L)
        psi_mid = _window((tt[:-1] + 0.5 * h) / L, L)[0]   # torque held over a tick
        wq = np.r_[0.5 * h[0], 0.5 * (h[1:] + h[:-1]), 0.5 * h[-1]]
        p, q = ph[k], gyro[k]
        sp, cp = np.sin(p), np.cos(p)
        # increments of ticks a+1..a+n, weighted at mid-interval
        dth = inc[a + 1:a + n + 1]
        g_psi = 0.5 * (psi[1:] + psi[:-1])
        g_dpsi = 0.5 * (dpsi[1:] + dpsi[:-1])
        g = dpsi * cp - psi * sp * q            # (ψ cos φ)'
        g_cos = 0.5 * (g[1:] + g[:-1])
        i_phi = -np.sum(dpsi * q * wq)                 # ∫ψ'' φ
        i_th = -np.sum(g_dpsi * dth) + i_phi           # ∫ψ'' (θ + φ)
        i_sin = -np.sum(dpsi * cp * q * wq)            # ∫ψ'' sin φ
        row1 = [i_th, i_sin, 0.0, 0.0]
        row2 = [i_th, 2 * i_sin - np.sum(g_cos * dth) + np.sum(psi * sp * q * q * wq),
                i_phi, -np.sum(psi * sp * wq)]
        b1 = np.sum(psi_mid * d.torque[a:a + n] * h)
        if friction:
            dth_rate = d.dtheta[k]
            row1 += [np.sum(g_psi * dth), np.sum(psi * np.tanh(dth_rate / smoothing) * wq)]
            row2 += [0.0, 0.0]
        rows += [row1, row2]
        rhs += [b1, 0.0]
    if not rows:
        raise InputError(f"{d.source}: plane {d.plane}: no gap-free window of {n * dt:.2f} s for "
                         "the equation error")
    A, y = np.array(rows), np.array(rhs)
    scale = np.linalg.norm(A, axis=0)
    scale[scale == 0] = 1.0
    sol, *_ = np.linalg.lstsq(A / scale, y, rcond=None)
    return sol / scale

"""Equation-error estimate in momentum (integral) form (MODEL.md §8, step 1).

Over every window [t1, t2]:
    Δ[α(θ'+φ') + β cos φ φ'] = ∫ T dt
    Δ[(α + β cos φ) θ' + (α + γ + 2β cos φ) φ'] + ∫ (β sin φ θ' φ' + β sin φ φ'² − ε sin φ) dt = 0
Both are linear in (α, β, γ, ε). Noise in the regressors biases this toward zero, so
it is only ever the starting guess of the prediction-error fit.
"""

from __future__ import annotations

import numpy as np

from .data import PlaneData


def equation_error(d: PlaneData, window_s: float = 0.25) -> np.ndarray:
    """(α, β, γ, ε) by least squares over consecutive windows."""
    n = max(2, round(window_s / d.dt))
    th_d, ph, ph_d, T = d.dtheta, d.phi, d.dphi, d.torque
    dt = np.diff(d.t, append=d.t[-1] + d.dt)
    c, s = np.cos(ph), np.sin(ph)
    # integrands, then window sums (left Riemann with the held torque)
    int_T = T * dt
    int_b = (s * th_d * ph_d + s * ph_d**2) * dt
    int_e = s * dt
    idx = np.arange(0, d.t.size - n, n)
    rows, rhs = [], []
    for a in idx:
        b = a + n
        rows.append([(th_d[b] + ph_d[b]) - (th_d[a] + ph_d[a]),
                     c[b] * ph_d[b] - c[a] * ph_d[a], 0.0, 0.0])
        rhs.append(int_T[a:b].sum())
        rows.append([(th_d[b] + ph_d[b]) - (th_d[a] + ph_d[a]),
                     (c[b] * th_d[b] + 2 * c[b] * ph_d[b]) - (c[a] * th_d[a] + 2 * c[a] * ph_d[a])
                     + int_b[a:b].sum(), ph_d[b] - ph_d[a], -int_e[a:b].sum()])
        rhs.append(0.0)
    A, y = np.array(rows), np.array(rhs)
    scale = np.linalg.norm(A, axis=0)
    scale[scale == 0] = 1.0
    sol, *_ = np.linalg.lstsq(A / scale, y, rcond=None)
    return sol / scale

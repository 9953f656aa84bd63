"""Multiple shooting (MODEL.md §8, step 2): the log is cut into short segments
(default 0.5 s, about twice the unstable time constant); every segment's initial state
is estimated together with the lumped constants; every segment is simulated with the
logged, zero-order-held torque (vectorised over segments) and fitted to the measured
wheel angle, lean and gyro rate, each weighted by its noise level, with
``scipy.optimize.least_squares`` and a sparse Jacobian.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares
from scipy.sparse import lil_matrix

from .data import PlaneData
from .prediction import predict


@dataclass(frozen=True)
class Segments:
    data: list[PlaneData]
    starts: list[np.ndarray]   # per plane data, start tick of each segment
    n: int                     # ticks per segment

    @property
    def count(self) -> int:
        return int(sum(s.size for s in self.starts))


def segments(data: list[PlaneData], seconds: float = 0.5,
             keep: list[np.ndarray] | None = None) -> Segments:
    """Non-overlapping segments; ``keep`` (per plane data, boolean per segment) selects."""
    starts = []
    n = 1
    for i, d in enumerate(data):
        n = max(5, round(seconds / d.dt))
        s = np.arange(1, d.t.size - n - 1, n)
        if keep is not None:
            s = s[keep[i][: s.size]]
        starts.append(s)
    return Segments(data, starts, n)


def _x0_guess(seg: Segments) -> np.ndarray:
    out = []
    for d, s in zip(seg.data, seg.starts, strict=True):
        out.append(d.state()[s])
    return np.vstack(out)


def residuals(params: np.ndarray, x0: np.ndarray, seg: Segments, r_w: float,
              sigma: np.ndarray) -> np.ndarray:
    """Weighted residuals ordered segment by segment (N ticks × 3 signals each)."""
    res = []
    row = 0
    for d, s in zip(seg.data, seg.starts, strict=True):
        steps = s[:, None] + np.arange(seg.n)[None, :]
        x = x0[row:row + s.size]
        row += s.size
        pred = predict(params, r_w, x, d.torque[steps], d.dt)
        nxt = steps + 1
        r = np.stack([(pred[:, :, 0] - d.theta[nxt]) / sigma[0],
                      (pred[:, :, 1] - d.phi[nxt]) / sigma[1],
                      (pred[:, :, 3] - d.dphi[nxt]) / sigma[2]], -1)
        # the initial state is measured too: tie it to the measurement at the start
        r0 = np.stack([(x[:, 0] - d.theta[s]) / sigma[0], (x[:, 1] - d.phi[s]) / sigma[1],
                       (x[:, 3] - d.dphi[s]) / sigma[2]], -1)
        res.append(np.concatenate([r0[:, None, :], r], 1).reshape(s.size, -1))
    return np.vstack(res).reshape(-1)


@dataclass(frozen=True)
class ShootingFit:
    params: np.ndarray       # lumped constants (and friction when fitted)
    x0: np.ndarray           # per-segment initial states
    cov: np.ndarray          # cluster-robust (segments) covariance of params
    cov_naive: np.ndarray    # Jacobian-only covariance, for comparison
    jac_global: np.ndarray   # residual Jacobian w.r.t. the params (scaled)
    cost: float
    n_residuals: int
    n_segments: int
    condition: float
    nfev: int


def fit(seg: Segments, p0: np.ndarray, r_w: float, sigma: np.ndarray,
        friction: bool = False, fix_params: bool = False) -> ShootingFit:
    """Fit the lumped constants (log-scaled about ``p0``) and every segment's state;
    ``fix_params`` fits the states only (validation on held-out segments)."""
    n_p = 6 if friction else 4
    n_s = seg.count
    x0 = _x0_guess(seg)
    scale_x = np.array([sigma[0] * 10, sigma[1] * 10, 0.05, sigma[2] * 10])

    def unpack(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        g = z[:n_p]
        p = np.empty(n_p)
        p[:4] = p0[:4] * np.exp(g[:4])
        if friction:
            p[4:] = g[4:]
        return p, x0 + z[n_p:].reshape(n_s, 4) * scale_x

    def f(z: np.ndarray) -> np.ndarray:
        p, x = unpack(z)
        return residuals(p, x, seg, r_w, sigma)

    per_seg = (seg.n + 1) * 3
    m = n_s * per_seg
    sparsity = lil_matrix((m, n_p + 4 * n_s), dtype=int)
    sparsity[:, :n_p] = 1
    for i in range(n_s):
        sparsity[i * per_seg:(i + 1) * per_seg, n_p + 4 * i:n_p + 4 * i + 4] = 1
    # stage 1: the segments' states with the constants held (block diagonal, cheap)
    states_only = sparsity[:, n_p:]

    def f_states(zs: np.ndarray) -> np.ndarray:
        return f(np.r_[np.zeros(n_p), zs])

    st = least_squares(f_states, np.zeros(4 * n_s), jac_sparsity=states_only, x_scale="jac",
                       method="trf", xtol=1e-8, ftol=1e-8, max_nfev=30)
    if fix_params:
        p, x = unpack(np.r_[np.zeros(n_p), st.x])
        zero = np.zeros((n_p, n_p))
        return ShootingFit(p, x, zero, zero, np.zeros((0, n_p)), float(st.cost),
                           st.fun.size, n_s, float("nan"), int(st.nfev))
    # stage 2: everything together
    z0 = np.r_[np.zeros(n_p), st.x]
    sol = least_squares(f, z0, jac_sparsity=sparsity, x_scale="jac", method="trf",
                        xtol=1e-8, ftol=1e-9, gtol=1e-8, max_nfev=100)
    p, x = unpack(sol.x)
    J = sol.jac.toarray() if hasattr(sol.jac, "toarray") else np.asarray(sol.jac)
    r = sol.fun
    JtJ = J.T @ J
    bread = np.linalg.pinv(JtJ)
    meat = np.zeros_like(JtJ)
    for i in range(n_s):
        rows = slice(i * per_seg, (i + 1) * per_seg)
        g = J[rows].T @ r[rows]
        meat += np.outer(g, g)
    dof = max(1, m - J.shape[1])
    s2 = float(r @ r) / dof
    cov_z = bread @ meat @ bread * (n_s / max(n_s - 1, 1))
    naive_z = bread * s2
    # from log-scale to parameters: dp/dz = p for the lumped constants
    jac_p = np.ones(n_p)
    jac_p[:4] = p[:4]
    cov = cov_z[:n_p, :n_p] * np.outer(jac_p, jac_p)
    naive = naive_z[:n_p, :n_p] * np.outer(jac_p, jac_p)
    Jg = J[:, :n_p]
    sv = np.linalg.svd(Jg / np.linalg.norm(Jg, axis=0), compute_uv=False)
    return ShootingFit(p, x, cov, naive, Jg, float(sol.cost), m, n_s,
                       float(sv[0] / max(sv[-1], 1e-300)), int(sol.nfev))

"""Does a set of CPIs fit a log? The log's own mouse odometry says.

Three mouse sensors measure six counts per tick of a ball that has three rotation
components, so a log over-determines its ball's rotation: with the right CPIs every
tick's scaled counts ``m_t`` (inches per count times counts, per axis) lie in the range
of the sensor matrix ``S`` (6 × 3). With per-axis scale errors ``s`` they do so only
after ``diag(s) m_t``, so ``Q diag(m_t) s = 0`` for every tick, ``Q = I - S S⁺``. Stacked
over the log's moving ticks this is a 6-column homogeneous least-squares problem: its
smallest right singular vector is the relative scale of each axis that makes the
sensors agree. A common factor of all six is invisible (the log cannot tell it from a
bigger ball), so the scales are normalised to a geometric mean of one.

Their spread comes from a bootstrap over blocks of ticks (the counts' errors are
correlated over a few ticks).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..profiles import Profile
from ..sensors.mouse import INCH, sensor_matrix

BLOCKS = 20
REPLICATES = 200
TOLERANCE = 0.01      # a relative CPI error under 1 % is not called a mismatch
SIGMAS = 4.0          # and one within 4 std of zero is not either
SEPARATION_MIN = 3.0  # the null direction must stand out: second / smallest singular value


@dataclass(frozen=True)
class OdometryConsistency:
    """How the CPIs used fit a log's odometry: per axis (x0, y0, x1, ...) the factor the
    log asks each CPI to be multiplied by, its std, and whether the set is mismatched."""

    axes: tuple[str, ...]
    correction: tuple[float, ...]       # relative CPI factor the log implies, mean 1
    std: tuple[float, ...]
    separation: float                   # second / smallest singular value
    mismatched: tuple[str, ...]         # axes off by more than the tolerance and 4 std

    @property
    def determined(self) -> bool:
        """Whether the log's motion pins the relative scales at all."""
        return self.separation >= SEPARATION_MIN

    def describe(self) -> str:
        """The axes that disagree, with the factor the log asks for."""
        return ", ".join(f"{a}'s CPI {c - 1:+.1%} (± {s:.1%})" for a, c, s in
                         zip(self.axes, self.correction, self.std, strict=True)
                         if a in self.mismatched)


def _null_scale(A: np.ndarray) -> tuple[np.ndarray, float]:
    """The unit null direction of A (n, 6) with positive mean, and the separation."""
    _, sv, vt = np.linalg.svd(A, full_matrices=False)
    v = vt[-1] * np.sign(np.sum(vt[-1]))
    return v, float(sv[-2] / max(sv[-1], 1e-300))


def odometry_consistency(log: pd.DataFrame, profile: Profile, cpi: np.ndarray,
                         seed: int = 0) -> OdometryConsistency | None:
    """The relative CPI factors this log's odometry implies for ``cpi`` (x0, y0, x1, ...),
    or None for a robot without mouse sensors or a log without the counts or motion."""
    odo = profile.odometry
    if odo.type != "mouse":
        return None
    n = len(odo.sensors)
    axes = tuple(f"mouse{i}_{a}" for i in range(n) for a in "xy")
    if not set(axes) <= set(log.columns) or n < 2:
        return None
    m = log[list(axes)].to_numpy(float) * (INCH / np.asarray(cpi, float))
    m = m[np.all(np.isfinite(m), axis=1)]
    moving = np.linalg.norm(m, axis=1)
    m = m[moving > 0.1 * np.median(moving[moving > 0])] if np.any(moving > 0) else m[:0]
    if m.shape[0] < 10 * BLOCKS:
        return None
    S = sensor_matrix(odo, profile.ball.radius)
    corr = np.full(len(axes), np.nan)
    std = np.full(len(axes), np.nan)
    seps = []
    for g in _groups(S):
        if g.size < 2:
            continue
        # rolling and yaw are seen by different axes (a group each), each group's
        # common scale is its own unknown: one homogeneous problem per group
        Sg = S[np.ix_(g, np.flatnonzero(np.any(np.abs(S[g]) > 1e-12, axis=0)))]
        Q = np.eye(g.size) - Sg @ np.linalg.pinv(Sg)
        if np.allclose(Q, 0):
            continue  # no redundancy: nothing to check
        rows = Q[None, :, :] * m[:, g][:, None, :]
        v, sep = _null_scale(rows.reshape(-1, g.size))
        if sep < SEPARATION_MIN or np.any(v <= 0):
            continue  # this log does not move these axes enough to tell
        seps.append(sep)
        # the counts were scaled by 1/cpi: a factor v on them is a CPI divided by v
        corr[g] = np.exp(-(np.log(v) - np.mean(np.log(v))))
        std[g] = _block_bootstrap_std(rows, seed)
    off = tuple(a for a, c, s in zip(axes, corr, std, strict=True)
                if np.isfinite(c) and abs(c - 1) > TOLERANCE and abs(c - 1) > SIGMAS * s)
    return OdometryConsistency(axes, tuple(map(float, corr)), tuple(map(float, std)),
                               float(min(seps)) if seps else 0.0, off)


def _groups(S: np.ndarray) -> list[np.ndarray]:
    """Rows of S connected through the rotation components they share."""
    nz = np.abs(S) > 1e-12 * np.abs(S).max()
    label = -np.ones(S.shape[0], int)
    for start in range(S.shape[0]):
        if label[start] >= 0:
            continue
        label[start] = start
        cols = nz[start].copy()
        grew = True
        while grew:
            new = (label < 0) & np.any(nz[:, cols], axis=1)
            grew = bool(new.any())
            label[new] = start
            cols |= np.any(nz[label == start], axis=0)
    return [np.flatnonzero(label == k) for k in np.unique(label)]


def _block_bootstrap_std(rows: np.ndarray, seed: int) -> np.ndarray:
    """Std of the group's normalised CPI factors over a bootstrap of blocks of ticks."""
    rng = np.random.default_rng(seed)
    blocks = np.array_split(np.arange(rows.shape[0]), BLOCKS)
    grams = np.array([np.einsum("tij,tik->jk", rows[b], rows[b]) for b in blocks])
    reps = []
    for _ in range(REPLICATES):
        w = rng.multinomial(BLOCKS, np.full(BLOCKS, 1.0 / BLOCKS))
        _, vecs = np.linalg.eigh(np.tensordot(w, grams, 1))
        r = vecs[:, 0] * np.sign(np.sum(vecs[:, 0]))
        if np.all(r > 0):
            reps.append(np.exp(-(np.log(r) - np.mean(np.log(r)))))
    return np.std(reps, axis=0, ddof=1) if len(reps) > 2 else np.full(rows.shape[2], np.inf)

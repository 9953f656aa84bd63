"""Linearisation, poles, controllability, discretisation."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .planar import PlanarParams


def linearize(params: PlanarParams) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` about the upright rest, state ``(theta, phi, theta', phi')``, input T.

    Viscous friction (and a voltage drive's back-EMF, which acts alike) enters as its
    generalised force ``-mu_v theta'`` on the ball's coordinate; Coulomb friction, not
    linear about rest, is left out.
    """
    alpha, beta, gamma, eps = (float(x) for x in params.lumped())
    return linear_lumped(alpha, beta, gamma, eps, float(params.mu_v))


def linear_lumped(alpha: ArrayLike, beta: ArrayLike, gamma: ArrayLike, eps: ArrayLike,
                  mu_v: ArrayLike = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """:func:`linearize` from the lumped constants and the viscous term, each a number or
    an array of one shape (...): ``A`` (..., 4, 4) and ``B`` (..., 4, 1)."""
    alpha, beta, gamma, eps, mu_v = np.broadcast_arrays(
        *(np.asarray(v, float) for v in (alpha, beta, gamma, eps, mu_v)))
    den = beta**2 - alpha * gamma
    A = np.zeros((*alpha.shape, 4, 4))
    A[..., 0, 2] = A[..., 1, 3] = 1.0
    A[..., 2, 1] = (alpha + beta) * eps / den
    A[..., 3, 1] = -alpha * eps / den
    B = np.zeros((*alpha.shape, 4, 1))
    B[..., 2, 0] = -(alpha + gamma + 2 * beta) / den
    B[..., 3, 0] = (alpha + beta) / den
    A[..., :, 2] -= mu_v[..., None] * B[..., :, 0]   # T - mu_v theta' enters where T does
    return A, B


def poles(params: PlanarParams) -> np.ndarray:
    """Open-loop poles of the linear model, sorted by real part."""
    A, _ = linearize(params)
    ev = np.linalg.eigvals(A)
    return ev[np.argsort(ev.real)]


def controllability_matrix(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``[B, AB, A²B, ...]``."""
    n = A.shape[0]
    cols = [B]
    for _ in range(n - 1):
        cols.append(A @ cols[-1])
    return np.hstack(cols)


def is_controllable(A: np.ndarray, B: np.ndarray) -> bool:
    """Whether the controllability matrix has full rank."""
    return bool(np.linalg.matrix_rank(controllability_matrix(A, B)) == A.shape[0])


def discretize(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation at period ``dt``: ``(Ad, Bd)``, from the exponential
    of the input-augmented matrix ``[[A, B], [0, 0]] dt`` (``Ad = e^(A dt)``,
    ``Bd = int_0^dt e^(A s) ds B``)."""
    # deferred: scipy.linalg costs a fifth of a second at start; only this needs it here
    from scipy.linalg import expm

    n, m = B.shape
    aug = np.zeros((n + m, n + m))
    aug[:n, :n], aug[:n, n:] = A, B
    e = expm(aug * dt)
    return e[:n, :n], e[:n, n:]


def reduced_linear(params: PlanarParams) -> tuple[np.ndarray, np.ndarray]:
    """Acceleration-input model of the ball-riding paper.

    State ``(tilt, tilt', e, e')`` with ``e = r_w theta``, input ``u = e''``:
    ``tilt'' = a tilt - b u``, ``a = beta g / (M11 r_w)``, ``b = M12 / (M11 r_w)``.
    """
    alpha, beta, gamma, _ = (float(x) for x in params.lumped())
    m11 = alpha + gamma + 2 * beta
    m12 = alpha + beta
    a = beta * params.g / (m11 * params.r_w)
    b = m12 / (m11 * params.r_w)
    A = np.array([[0.0, 1.0, 0.0, 0.0], [a, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0],
                  [0.0, 0.0, 0.0, 0.0]])
    B = np.array([[0.0], [-b], [0.0], [1.0]])
    return A, B

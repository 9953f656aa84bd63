"""LQR designs with reference precompensation."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model import PlanarParams, linearize, reduced_linear


def lqr_gain(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray | float) -> np.ndarray:
    """K = R⁻¹ Bᵀ P with P from the continuous algebraic Riccati equation."""
    # deferred: scipy.linalg costs a fifth of a second at start (a PID robot's report)
    from scipy.linalg import solve_continuous_are

    R = np.atleast_2d(np.asarray(R, float))
    P = solve_continuous_are(A, B, Q, R)
    return np.asarray(np.linalg.solve(R, B.T @ P))


@dataclass(frozen=True)
class LqrDesign:
    """``u = V r - K x``; ``form`` is ``"torque"`` (the torque-input model) or ``"reduced"``."""

    form: str
    A: np.ndarray
    B: np.ndarray
    K: np.ndarray
    V: float
    ref_index: int

    @property
    def A_cl(self) -> np.ndarray:
        return self.A - self.B @ self.K

    @property
    def closed_loop_poles(self) -> np.ndarray:
        ev = np.linalg.eigvals(self.A_cl)
        return ev[np.argsort(ev.real)]

    def to_dict(self) -> dict[str, object]:
        """The design as JSON data: form, gain ``K``, precompensation ``V``, closed-loop poles."""
        return {"form": self.form, "K": self.K.ravel().tolist(), "V": self.V,
                "closed_loop_poles": [complex(p).__repr__() for p in self.closed_loop_poles]}


def _precompensation(A_cl: np.ndarray, B: np.ndarray, ref_index: int) -> float:
    C = np.zeros((1, A_cl.shape[0]))
    C[0, ref_index] = 1.0
    return float(-1.0 / (C @ np.linalg.solve(A_cl, B)).item())


def design_lqr(params: PlanarParams, q: np.ndarray, r: float = 1.0) -> LqrDesign:
    """Torque-input LQR on (theta, phi, theta', phi'); reference on theta."""
    A, B = linearize(params)
    Q = np.diag(q) if np.ndim(q) == 1 else np.asarray(q, float)
    K = lqr_gain(A, B, Q, r)
    return LqrDesign("torque", A, B, K, _precompensation(A - B @ K, B, 0), 0)


def design_lqr_reduced(params: PlanarParams, q: np.ndarray, r: float = 1.0) -> LqrDesign:
    """Acceleration-input LQR on (tilt, tilt', e, e'), e = r_w theta; reference on e."""
    A, B = reduced_linear(params)
    Q = np.diag(q) if np.ndim(q) == 1 else np.asarray(q, float)
    K = lqr_gain(A, B, Q, r)
    return LqrDesign("reduced", A, B, K, _precompensation(A - B @ K, B, 2), 2)

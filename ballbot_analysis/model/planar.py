"""Planar two-body ballbot model.

One plane: generalised coordinates ``q = (theta, phi)`` (ball rotation relative to
the body, body lean), input ``T`` (drive torque on the ball, reaction on the body).
Every function broadcasts over leading axes, so the simulator evaluates a whole
batch of robots at once.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

if TYPE_CHECKING:
    from ..profiles import Profile

ArrayLike = float | np.ndarray


def back_emf_damping(profile: Profile) -> float:
    """The rolling damping (N·m·s/rad per plane) of a voltage drive's known back-EMF
    (``drive.back_emf``, per wheel), 0 without one."""
    k_e = getattr(profile.drive, "back_emf", None)
    if not k_e:
        return 0.0
    from ..motor import OmniwheelDrive, drive_from_profile

    drive = drive_from_profile(profile)
    assert isinstance(drive, OmniwheelDrive)  # back_emf is a key of omniwheel drives only
    return float(np.mean(drive.plane_damping(k_e)))


class Lumped(NamedTuple):
    """The four identifiable constants of one plane."""

    alpha: ArrayLike
    beta: ArrayLike
    gamma: ArrayLike
    eps: ArrayLike


@dataclass(frozen=True)
class PlanarParams:
    """Physical parameters of one plane of the ballbot, SI units.

    ``mu_v`` (N·m·s/rad) and ``mu_c`` (N·m) are viscous and Coulomb friction of the
    relative ball rotation; ``coulomb_smoothing`` (rad/s) replaces ``sign`` by
    ``tanh(theta' / coulomb_smoothing)`` so that the integrator sees a smooth field.
    """

    m_b: float
    l_b: float
    I_b: float
    m_w: float
    r_w: float
    I_w: float
    g: float = 9.81
    mu_v: float = 0.0
    mu_c: float = 0.0
    coulomb_smoothing: float = 1e-3

    @classmethod
    def from_profile(cls, profile: Profile) -> PlanarParams:
        """The profile's plant; ``mu_v`` is its viscous friction plus, for a voltage drive
        with a known ``drive.back_emf``, the rolling damping of that back-EMF (the two
        planes' mean: they differ only for an asymmetric drive)."""
        return cls(m_b=profile.body.mass, l_b=profile.body.com_distance, I_b=profile.body.inertia,
                   m_w=profile.ball.mass, r_w=profile.ball.radius, I_w=profile.ball.inertia,
                   g=profile.environment.gravity,
                   mu_v=profile.friction.viscous + back_emf_damping(profile),
                   mu_c=profile.friction.coulomb)

    def lumped(self) -> Lumped:
        """``(alpha, beta, gamma, eps)``."""
        alpha = (self.m_b + self.m_w) * self.r_w**2 + self.I_w
        beta = self.m_b * self.r_w * self.l_b
        gamma = self.I_b + self.m_b * self.l_b**2
        eps = self.m_b * self.g * self.l_b
        return Lumped(alpha, beta, gamma, eps)

    @classmethod
    def from_lumped(cls, alpha: float, beta: float, gamma: float, *, m_w: float, r_w: float,
                    I_w: float, g: float = 9.81, mu_v: float = 0.0, mu_c: float = 0.0
                    ) -> PlanarParams:
        """The inverse of :meth:`lumped`: the body (``m_b, l_b, I_b``) from ``alpha, beta,
        gamma`` and the ball, which the lumped constants cannot separate.

        >>> p = PlanarParams(m_b=8.0, l_b=0.3, I_b=1.2, m_w=2.0, r_w=0.1, I_w=0.01)
        >>> a, b, c, _ = p.lumped()
        >>> q = PlanarParams.from_lumped(a, b, c, m_w=2.0, r_w=0.1, I_w=0.01)
        >>> round(q.m_b, 12), round(q.l_b, 12), round(q.I_b, 12)
        (8.0, 0.3, 1.2)
        """
        body = body_from_lumped(np.asarray(alpha, float), np.asarray(beta, float),
                                np.asarray(gamma, float), m_w=m_w, r_w=r_w, I_w=I_w)
        return cls(m_b=float(body["m_b"]), l_b=float(body["l_b"]), I_b=float(body["I_b"]),
                   m_w=m_w, r_w=r_w, I_w=I_w, g=g, mu_v=mu_v, mu_c=mu_c)

    def scaled(self, **factors: float) -> PlanarParams:
        """A copy with some physical parameters multiplied by factors (``m_b=1.25``)."""
        unknown = set(factors) - set(asdict(self))
        if unknown:
            raise ValueError(f"scaled: unknown parameter(s) {sorted(unknown)}; "
                             f"expected some of {sorted(asdict(self))}")
        return replace(self, **{k: getattr(self, k) * v for k, v in factors.items()})

    def to_dict(self) -> dict[str, float]:
        """The parameters as a plain dict of floats."""
        return {k: float(v) for k, v in asdict(self).items()}


def body_from_lumped(alpha: np.ndarray, beta: np.ndarray, gamma: np.ndarray, *, m_w: float,
                     r_w: float, I_w: float) -> dict[str, np.ndarray]:
    """``m_b, l_b, I_b`` from ``alpha = (m_b + m_w) r_w² + I_w``, ``beta = m_b r_w l_b``
    and ``gamma = I_b + m_b l_b²``, elementwise over arrays (bootstrap replicates)."""
    m_b = (alpha - I_w) / r_w**2 - m_w
    l_b = beta / (m_b * r_w)
    return {"m_b": m_b, "l_b": l_b, "I_b": gamma - m_b * l_b**2}


def mass_matrix(lumped: Lumped, phi: ArrayLike) -> np.ndarray:
    """M(phi), shape (..., 2, 2)."""
    a, b, c, _ = (np.asarray(x, float) for x in lumped)
    cphi = np.cos(phi)
    m12 = a + b * cphi
    m22 = a + c + 2 * b * cphi
    a_b = np.broadcast_to(a, np.shape(m12))
    return np.stack([np.stack([a_b, m12], -1), np.stack([m12, m22], -1)], -2)


def energy(params: PlanarParams, state: np.ndarray) -> np.ndarray:
    """Total mechanical energy ½ q'ᵀ M q' + eps cos(phi) (J), over leading axes."""
    state = np.asarray(state, float)
    lp = params.lumped()
    _, phi, dth, dph = np.moveaxis(state, -1, 0)
    M = mass_matrix(lp, phi)
    qd = np.stack([dth, dph], -1)
    kinetic = 0.5 * np.einsum("...i,...ij,...j->...", qd, M, qd)
    return kinetic + lp.eps * np.cos(phi)


def accelerations_lumped(lumped: Lumped, r_w: ArrayLike, phi: ArrayLike, dtheta: ArrayLike,
                         dphi: ArrayLike, torque: ArrayLike, force: ArrayLike = 0.0,
                         push_height: ArrayLike = 0.0, mu_v: ArrayLike = 0.0,
                         mu_c: ArrayLike = 0.0, coulomb_smoothing: float = 1e-3,
                         ) -> tuple[np.ndarray, np.ndarray]:
    """``(theta'', phi'')`` from the lumped constants; the simulator's inner loop.

    Generalised forces: ``Q = (T - mu_v theta' - mu_c sign(theta'), 0)`` plus the push
    ``Q_e = (r_w F, (r_w + h_e cos phi) F)``.
    """
    alpha, beta, gamma, eps = lumped
    s, c = np.sin(phi), np.cos(phi)
    q1 = torque + r_w * force - mu_v * dtheta
    if np.any(np.asarray(mu_c) != 0):
        q1 = q1 - mu_c * np.tanh(np.asarray(dtheta) / coulomb_smoothing)
    q2 = (r_w + push_height * c) * force
    m12 = alpha + beta * c
    m22 = alpha + gamma + 2 * beta * c
    centripetal = beta * s * dphi * dphi
    r1 = q1 + centripetal
    r2 = q2 + centripetal + eps * s
    det = alpha * m22 - m12 * m12  # = alpha gamma - beta^2 cos^2 phi > 0
    return (m22 * r1 - m12 * r2) / det, (alpha * r2 - m12 * r1) / det


def accelerations(params: PlanarParams, state: np.ndarray, torque: ArrayLike,
                  force: ArrayLike = 0.0, push_height: ArrayLike = 0.0,
                  friction: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """``(theta'', phi'')`` for state ``(theta, phi, theta', phi')`` (last axis).

    ``force`` is a horizontal push (N) on the body at ``push_height`` (m) above the
    ball centre along the body axis; ``friction=False`` drops mu_v and mu_c.
    """
    state = np.asarray(state, float)
    _, phi, dth, dph = np.moveaxis(state, -1, 0)
    return accelerations_lumped(
        params.lumped(), params.r_w, phi, dth, dph, torque, force, push_height,
        params.mu_v if friction else 0.0, params.mu_c if friction else 0.0,
        params.coulomb_smoothing)


def computed_torque(params: PlanarParams, state: np.ndarray, theta_dd: ArrayLike) -> np.ndarray:
    """The torque T that gives relative ball acceleration ``theta_dd`` (inverse dynamics).

    Row 2 of ``M q'' + C + G = Q`` fixes phi'' for a given theta''; row 1 then gives T.
    Friction is compensated. Used to apply an acceleration-input controller.
    """
    state = np.asarray(state, float)
    _, phi, dth, dph = np.moveaxis(state, -1, 0)
    alpha, beta, gamma, eps = params.lumped()
    s, c = np.sin(phi), np.cos(phi)
    m12 = alpha + beta * c
    m22 = alpha + gamma + 2 * beta * c
    phi_dd = (eps * s + beta * s * dph**2 - m12 * theta_dd) / m22
    friction = params.mu_v * dth + params.mu_c * np.tanh(dth / params.coulomb_smoothing)
    return np.asarray(alpha * theta_dd + m12 * phi_dd - beta * s * dph**2 + friction)


def rk4_step(f: Callable[[np.ndarray], np.ndarray], x: np.ndarray, h: float | np.ndarray
             ) -> np.ndarray:
    """One classic Runge–Kutta step of ``x' = f(x)`` (inputs held over the step)."""
    k1 = f(x)
    k2 = f(x + 0.5 * h * k1)
    k3 = f(x + 0.5 * h * k2)
    k4 = f(x + h * k3)
    return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)

"""The control law the simulator runs, vectorised over a batch and the two planes.

Arrays have shape ``(batch, 2)``: one column per plane (x, y). Plane torques ``T``
map to body torque as ``tau = (-T_y, T_x, tau_z)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

import numpy as np

from ..errors import ConfigError
from ..model import PlanarParams, computed_torque
from .cascade import CascadeGains
from .lqr import design_lqr, design_lqr_reduced

if TYPE_CHECKING:
    from ..profiles import Profile

Kind = Literal["pid", "lqr", "lqr_reduced"]


@dataclass(frozen=True)
class Measurement:
    """What the controller sees, per plane: odometry theta, theta' and IMU phi, phi'."""

    theta: np.ndarray
    phi: np.ndarray
    dtheta: np.ndarray
    dphi: np.ndarray
    position_error: np.ndarray  # world reference minus estimated position, heading frame (m)


@dataclass(frozen=True)
class Reference:
    """Per plane: velocity reference (m/s), planned lean and its rate, heading frame."""

    velocity: np.ndarray
    phi_plan: np.ndarray
    dphi_plan: np.ndarray


@dataclass
class ControlLaw:
    """A controller instance (holds the PID integrator).

    Build it with :func:`control_law_from_profile`.
    """

    kind: Kind
    params: PlanarParams  # the controller's model (the profile's nominal values)
    gains: CascadeGains = field(default_factory=CascadeGains)
    K: np.ndarray = field(default_factory=lambda: np.zeros(4))
    V: float = 0.0
    integral: np.ndarray | None = None

    def reset(self, batch: int) -> None:
        """Clear the integrators for a batch of ``batch`` robots (before a run)."""
        self.integral = np.zeros((batch, 2))

    def __call__(self, m: Measurement, ref: Reference, dt: float) -> np.ndarray:
        if self.kind == "pid":
            return self._pid(m, ref, dt)
        return self._lqr(m, ref)

    def _pid(self, m: Measurement, ref: Reference, dt: float) -> np.ndarray:
        g, lb, rw = self.gains, self.params.l_b, self.params.r_w
        phi_d = ref.phi_plan
        if g.station_keeping:
            phi_d = phi_d + g.kp_s * m.position_error + g.kd_s * (ref.velocity - rw * m.dtheta)
        x_d = lb * np.sin(phi_d)
        dx_d = lb * np.cos(phi_d) * ref.dphi_plan
        e_com = x_d - lb * np.sin(m.phi)
        if self.integral is None:
            self.reset(e_com.shape[0])
        assert self.integral is not None
        self.integral = self.integral + e_com * dt
        u = g.kp * e_com + g.ki * self.integral + g.kd * (dx_d - lb * np.cos(m.phi) * m.dphi)
        return np.asarray(-u)

    def _lqr(self, m: Measurement, ref: Reference) -> np.ndarray:
        """``u = V r - K x`` with the reference r = current odometry + position error."""
        rw = self.params.r_w
        k0, k1, k2, k3 = self.K.ravel()
        sk = 1.0 if self.gains.station_keeping else 0.0
        if self.kind == "lqr":
            theta_r = m.theta + sk * m.position_error / rw
            u = (self.V * theta_r - k0 * m.theta - k1 * (m.phi - ref.phi_plan)
                 - k2 * (m.dtheta - (ref.velocity / rw - ref.dphi_plan))
                 - k3 * (m.dphi - ref.dphi_plan))
            return np.asarray(u)
        e = rw * m.theta
        e_r = e + sk * m.position_error
        u = (self.V * e_r - k2 * e - k0 * (m.phi - ref.phi_plan) - k1 * (m.dphi - ref.dphi_plan)
             - k3 * (rw * m.dtheta - ref.velocity))
        state = np.stack([m.theta, m.phi, m.dtheta, m.dphi], -1)
        return np.asarray(computed_torque(self.params, state, u / rw))


def control_law_from_profile(profile: Profile, kind: Kind | None = None,
                             station_keeping: bool = True,
                             torque_scale: float | None = None) -> ControlLaw:
    """The controller a profile configures (``kind`` overrides the profile's type);
    ``torque_scale`` (N·m per unit) converts PID gains given in command units."""
    c = profile.controller
    kind = kind or c.type
    params = PlanarParams.from_profile(profile)
    if kind == "pid":
        return ControlLaw("pid", params, CascadeGains.from_profile(
            profile, torque_scale, station_keeping))
    gains = CascadeGains(kp_s=c.station.kp, kd_s=c.station.kd,
                         station_keeping=station_keeping)
    if kind == "lqr":
        d = design_lqr(params, c.lqr.q_matrix(), c.lqr.r)
    elif kind == "lqr_reduced":
        d = design_lqr_reduced(params, c.lqr_reduced.q_matrix(), c.lqr_reduced.r)
    else:
        raise ConfigError(f"controller: expected 'pid', 'lqr' or "
                          f"'lqr_reduced', found {kind!r}")
    return ControlLaw(kind, params, gains, K=d.K.ravel(), V=d.V)

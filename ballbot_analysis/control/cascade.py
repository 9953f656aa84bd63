"""Cascaded PID with station-keeping PD, and its linearisation.

Inner loop, per plane:  e_com = x_d - l_b sin(phi),
    u = kp e_com + ki ∫e_com + kd (x_d' - l_b cos(phi) phi'),  T = -u.
Outer loop:  phi_d = phi_plan + kp_s (x_ref - r_w (theta + phi)) + kd_s (v_ref - r_w theta'),
    x_d = l_b sin(phi_d),  x_d' = l_b cos(phi_d) phi_plan'  (only the plan is differentiated).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..errors import ConfigError
from ..model import PlanarParams, discretize, linearize

if TYPE_CHECKING:
    from ..profiles import Profile


@dataclass(frozen=True)
class CascadeGains:
    kp: float = 750.0
    ki: float = 55.0
    kd: float = 55.0
    kp_s: float = np.deg2rad(3.0)
    kd_s: float = np.deg2rad(0.7)
    station_keeping: bool = True

    @classmethod
    def from_profile(cls, profile: Profile, torque_scale: float | None = None,
                     station_keeping: bool = True) -> CascadeGains:
        """The profile's gains in N·m. Gains in command units (``controller.gain_unit =
        "command"``) are multiplied by ``torque_scale`` (N·m per command unit; default the
        profile's ``source.command_scale``); without a scale that is an error."""
        c = profile.controller
        k = 1.0
        if c.command_gains:
            scale = torque_scale if torque_scale is not None else profile.source.command_scale
            if scale is None:
                raise ConfigError(
                    f"{profile.name}: controller.gain_unit = 'command': the PID gains are in "
                    "command units and the torque scale (N·m per unit) is unknown; set "
                    "source.command_scale in the profile, or identify it (ballbot identify) "
                    "and pass the parameters")
            k = float(scale)
        if c.gain_unit.endswith("/rad"):  # per radian of lean: per metre of l_b sin(lean)
            k /= profile.body.com_distance
        return cls(k * c.pid.kp, k * c.pid.ki, k * c.pid.kd, c.station.kp, c.station.kd,
                   station_keeping)


def cascade_closed_loop(params: PlanarParams, gains: CascadeGains, l_b: float | None = None,
                        r_w: float | None = None, dt: float | None = None) -> np.ndarray:
    """Closed-loop matrix of the linearised cascade; state (theta, phi, theta', phi', z).

    ``z`` is the integral of e_com. With ``dt`` the plant is discretised by ZOH and the
    controller sampled, giving the discrete closed-loop matrix (poles inside the unit
    circle when stable); otherwise the continuous one (poles in the left half plane).
    ``l_b`` and ``r_w`` are the controller's values (default: the plant's).
    """
    A, B = linearize(params)
    lb = params.l_b if l_b is None else l_b
    rw = params.r_w if r_w is None else r_w
    ks = gains.kp_s if gains.station_keeping else 0.0
    kds = gains.kd_s if gains.station_keeping else 0.0
    # phi_d = -ks rw theta - ks rw phi - kds rw theta'; e_com = lb (phi_d - phi)
    e_com = lb * np.array([-ks * rw, -ks * rw - 1.0, -kds * rw, 0.0])
    # T = -u = -(kp e_com + ki z - kd lb phi')
    k_x = -(gains.kp * e_com + gains.kd * lb * np.array([0.0, 0.0, 0.0, -1.0]))
    k_z = -gains.ki
    if dt is None:
        top = np.hstack([A + B @ k_x[None, :], B * k_z])
        bottom = np.hstack([e_com[None, :], np.zeros((1, 1))])
        return np.vstack([top, bottom])
    Ad, Bd = discretize(A, B, dt)
    top = np.hstack([Ad + Bd @ k_x[None, :], Bd * k_z])
    bottom = np.hstack([dt * e_com[None, :], np.ones((1, 1))])  # forward-Euler integrator
    return np.vstack([top, bottom])


def cascade_poles(params: PlanarParams, gains: CascadeGains, **kw: float | None) -> np.ndarray:
    """Closed-loop poles of the cascaded PID on the linear model, largest magnitude first (discrete
    when ``dt`` is given)."""
    ev = np.linalg.eigvals(cascade_closed_loop(params, gains, **kw))
    return ev[np.argsort(-np.abs(ev))]


def is_stable(params: PlanarParams, gains: CascadeGains, dt: float | None = None) -> bool:
    """Whether the cascaded PID stabilises the linear model (continuous, or discrete at ``dt``)."""
    ev = cascade_poles(params, gains, dt=dt)
    return bool(np.all(np.abs(ev) < 1.0)) if dt else bool(np.all(ev.real < 0))

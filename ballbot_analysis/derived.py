"""Quantities derived from a robot profile, for ``ballbot profile show`` and reports."""

from __future__ import annotations

from typing import Any

import numpy as np

from .control import CascadeGains, cascade_poles, design_lqr, design_lqr_reduced
from .errors import ConfigError
from .model import PlanarParams, is_controllable, linearize, poles
from .motor import StatorArray, drive_from_profile
from .profiles import Profile
from .sensors import sensor_matrix


def _c(z: complex) -> list[float]:
    return [float(np.real(z)), float(np.imag(z))]


def derived(profile: Profile) -> dict[str, Any]:
    """Lumped constants, poles, controller gains and sensor/drive matrices of a profile."""
    p = PlanarParams.from_profile(profile)
    alpha, beta, gamma, eps = (float(v) for v in p.lumped())
    A, B = linearize(p)
    c = profile.controller
    out: dict[str, Any] = {
        "lumped": {"alpha": alpha, "beta": beta, "gamma": gamma, "eps": eps},
        "eps_over_beta": eps / beta, "g_over_r_w": p.g / p.r_w,
        "open_loop_poles": [_c(z) for z in poles(p)],
        "unstable_time_constant_s": float(1.0 / np.max(poles(p).real)),
        "controllable": is_controllable(A, B),
    }
    lqr = design_lqr(p, c.lqr.q_matrix(), c.lqr.r)
    red = design_lqr_reduced(p, c.lqr_reduced.q_matrix(), c.lqr_reduced.r)
    out["lqr"] = {"K": lqr.K.ravel().tolist(), "V": lqr.V,
                  "closed_loop_poles": [_c(z) for z in lqr.closed_loop_poles]}
    out["lqr_reduced"] = {"K": red.K.ravel().tolist(), "V": red.V,
                          "closed_loop_poles": [_c(z) for z in red.closed_loop_poles]}
    try:
        gains = CascadeGains.from_profile(profile)
    except ConfigError as err:  # gains in command units, scale unknown
        out["cascade"] = {"poles": None, "stable": None, "discrete_pole_radius_max": None,
                          "unknown": str(err)}
    else:
        cont = cascade_poles(p, gains)
        disc = cascade_poles(p, gains, dt=1.0 / c.rate)
        out["cascade"] = {"poles": [_c(z) for z in cont],
                          "stable": bool(np.all(cont.real < 0)),
                          "discrete_pole_radius_max": float(np.max(np.abs(disc))),
                          "gains_n_m": [gains.kp, gains.ki, gains.kd]}
    drive = drive_from_profile(profile)
    if isinstance(drive, StatorArray):
        out["stators"] = {"T": drive.matrix.tolist(), "T_pinv": drive.pinv.tolist(),
                          "axis_torque_max": drive.axis_torque_max.tolist()}
    else:
        out["omniwheels"] = {"J": drive.jacobian.tolist()}
    if profile.odometry.type == "mouse":
        S = sensor_matrix(profile.odometry, profile.ball.radius)
        out["mouse"] = {"S": S.tolist(), "S_pinv": np.linalg.pinv(S).tolist(),
                        "cpi": profile.odometry.cpi().tolist()}
    return out

"""The horizontal push on the body, estimated from a log through the planar model's
momentum balance (the same integral form as the equation-error start of the
identification)."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np
import pandas as pd

from ..model import PlanarParams
from ..profiles import Profile
from ..signals import savgol_derivative
from .data import plane_data
from .result import IdentificationResult

NO_GYRO_SMOOTHING = 2  # the lean rate's window over the force's, without a gyro


def estimate_force(log: pd.DataFrame, profile: Profile, params: IdentificationResult | None = None,
                   calibration: Any = None, smooth_s: float = 0.2, equation: str = "ball"
                   ) -> pd.DataFrame:
    """The horizontal push on the body from a momentum balance, per plane.

    ``equation="ball"``: ``r_w F = d/dt[α(θ' + φ') + β cos φ φ'] - T (+ friction)``;
    exact whatever the push height, needs the torque. ``equation="body"`` (no torque):
    ``(r_w + h cos φ) F = d/dt p_φ + β sin φ (θ' φ' + φ'²) - ε sin φ`` with the push
    assumed at the centre of mass (``h = l_b``) and the push-free baseline (median,
    e.g. an IMU mounting offset times ε) removed. θ' and the final derivative come from
    Savitzky–Golay fits over ``smooth_s`` (NaN within half a window of the ends and of
    gaps), and so does the lean rate when the log has no gyro (derived rates); the
    constants from ``params`` (an identification result) or the profile.
    """
    pp = PlanarParams.from_profile(profile)
    a, b, g, e = (float(v) for v in pp.lumped())
    mu_v, mu_c = pp.mu_v, pp.mu_c
    if params is not None:
        a, b, g, e = (float(v) for v in params.lumped())
        if params.friction:
            mu_v, mu_c = params.combined["mu_v"].value, params.combined["mu_c"].value
    r_w = profile.ball.radius
    out = {"t": log["t"].to_numpy(float)}
    derived = set(log.attrs.get("derived") or {})
    planes = plane_data(log, profile, calibration, torque=equation == "ball",
                        cpi_sensitivity=False)
    for k, d in planes.items():
        dt = d.dt
        n = max(5, round(smooth_s / dt) | 1)
        th_d = savgol_derivative(d.theta, n, 3, dt)
        if {"rate_x", "rate_y"} & derived:
            # no gyro: the lean rate from the same smoothing as theta', not from the
            # ingest's short differentiator (its noise would be differentiated again)
            d = replace(d, dphi=savgol_derivative(d.phi, NO_GYRO_SMOOTHING * n | 1, 3, dt))
        c, s = np.cos(d.phi), np.sin(d.phi)
        if equation == "ball":
            mom = a * (th_d + d.dphi) + b * c * d.dphi
            drive = d.torque - mu_v * th_d - mu_c * np.tanh(th_d / pp.coulomb_smoothing)
            lever = np.full(d.t.size, r_w)
        else:
            mom = (a + b * c) * th_d + (a + g + 2 * b * c) * d.dphi
            drive = e * s - b * s * (th_d * d.dphi + d.dphi**2)
            lever = r_w + profile.body.com_distance * c
        ok = d.usable()
        impulse = mom - np.r_[0.0, np.cumsum(np.nan_to_num(drive[:-1])) * dt]
        # bridge gaps for the filter (the estimate is dropped around them below)
        impulse = np.interp(d.t, d.t[ok], impulse[ok])
        lever = np.interp(d.t, d.t[ok], lever[ok])
        f = savgol_derivative(impulse, n, 3, dt) / lever
        f[:n // 2] = f[-(n // 2):] = np.nan  # the fit's edges: not an estimate
        near_gap = np.convolve(~ok, np.ones(n), mode="same") > 0
        f[near_gap] = np.nan  # nor within half a window of a gap
        out[f"force_{k}"] = f - np.nanmedian(f) if equation == "body" else f
    return pd.DataFrame(out)

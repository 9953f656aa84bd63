"""``PlanarIdentifier``: the lumped constants of the planar model from logs (MODEL.md §8).

Work in progress (issue 5): per-plane multiple-shooting fits with a cluster-robust
covariance over segments, the combined estimate as the inverse-covariance-weighted mean
of the planes, derived physical parameters, the ε/β physics check, held-out validation.
Interval coverage has not been checked yet, and the fit is slower than the goal.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from ..errors import ConfigError, InputError
from ..model import PlanarParams
from ..profiles import Profile
from .data import PlaneData, plane_data
from .shooting import ShootingFit, fit, residuals, segments

SCHEMA = "ballbot.params/1"
NAMES = ("alpha", "beta", "gamma", "eps")


def _entry(value: float, std: float) -> dict[str, Any]:
    return {"value": float(value), "std": float(std),
            "ci95": [float(value - 1.96 * std), float(value + 1.96 * std)]}


@dataclass(frozen=True)
class IdentificationResult:
    planes: dict[str, dict[str, Any]]
    combined: dict[str, Any]
    physical: dict[str, Any]
    checks: dict[str, Any]
    validation: dict[str, Any]
    warnings: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {"schema": SCHEMA, "planes": self.planes, "combined": self.combined,
                "physical": self.physical, "checks": self.checks,
                "validation": self.validation, "warnings": self.warnings}

    def lumped(self) -> np.ndarray:
        return np.array([self.combined[n]["value"] for n in NAMES])

    def to_frame(self) -> pd.DataFrame:
        rows = [{"estimate": k, "param": n, **{kk: v[n][kk] for kk in ("value", "std")}}
                for k, v in (("combined", self.combined), *self.planes.items()) for n in NAMES]
        return pd.DataFrame(rows)


class PlanarIdentifier:
    """Estimate (α, β, γ, ε) per plane and combined (scikit-learn style)."""

    def __init__(self, profile: Profile | str | None = None, segment_s: float = 0.5,
                 holdout_every: int = 5, sigma: Sequence[float] | None = None,
                 condition_warn: float = 1e4) -> None:
        self.profile = profile
        self.segment_s = segment_s
        self.holdout_every = holdout_every
        self.sigma = sigma
        self.condition_warn = condition_warn

    def fit(self, logs: Sequence[pd.DataFrame], profile: Profile | str | None = None,
            calibration: Any = None) -> PlanarIdentifier:
        from ..calibration.cpi import resolve_profile

        prof = resolve_profile(profile or self.profile, logs)
        if not logs:
            raise InputError("identification: expected at least one log, found none")
        sigma = np.asarray(self.sigma, float) if self.sigma is not None else np.array([
            1.5e-4, max(prof.imu.lean_noise, np.deg2rad(0.01)),
            max(prof.imu.gyro_noise, np.deg2rad(0.01))])
        if sigma.shape != (3,) or np.any(sigma <= 0):
            raise ConfigError("sigma: expected three positive noise levels (wheel angle rad, "
                              f"lean rad, lean rate rad/s), found {sigma.tolist()}")
        per_plane: dict[str, list[PlaneData]] = {"x": [], "y": []}
        for log in logs:
            for k, d in plane_data(log, prof, calibration).items():
                per_plane[k].append(d)
        p0 = np.array(PlanarParams.from_profile(prof).lumped(), float)
        fits: dict[str, ShootingFit] = {}
        val: dict[str, Any] = {}
        warnings: list[str] = []
        for k, data in per_plane.items():
            all_seg = segments(data, self.segment_s)
            keep = [np.arange(s.size) % self.holdout_every != 0 for s in all_seg.starts]
            train = segments(data, self.segment_s, keep)
            if train.count < 8:
                raise InputError(f"identification: plane {k}: only {train.count} training "
                                 f"segments of {self.segment_s} s; a longer log is needed")
            fits[k] = fit(train, p0, prof.ball.radius, sigma)
            held = segments(data, self.segment_s, [~m for m in keep])
            val[k] = self._validate(held, fits[k].params, prof.ball.radius, sigma)
            if fits[k].condition > self.condition_warn:
                warnings.append(f"plane {k}: condition number {fits[k].condition:.3g} > "
                                f"{self.condition_warn:g}: the log does not excite the "
                                "parameters well; intervals are wide")
        planes = {k: {n: _entry(f.params[i], np.sqrt(f.cov[i, i])) for i, n in enumerate(NAMES)}
                  | {"segments": f.n_segments, "condition": f.condition}
                  for k, f in fits.items()}
        # combined: inverse-covariance weighted mean of the two planes (independent data)
        infos = [np.linalg.pinv(f.cov) for f in fits.values()]
        cov = np.linalg.pinv(sum(infos))
        value = cov @ sum(i @ f.params for i, f in zip(infos, fits.values(), strict=True))
        combined = {n: _entry(value[i], np.sqrt(cov[i, i])) for i, n in enumerate(NAMES)}
        self.fits_, self.params_, self.cov_ = fits, value, cov
        self.result_ = IdentificationResult(planes, combined, self._physical(prof, value),
                                            self._checks(prof, value, cov), val, warnings)
        return self

    @staticmethod
    def _validate(held: Any, params: np.ndarray, r_w: float, sigma: np.ndarray
                  ) -> dict[str, Any]:
        """NRMSE of lean and wheel angle on held-out segments (their states fitted, the
        constants fixed)."""
        if held.count == 0:
            return {"segments": 0}
        f = fit(held, params, r_w, sigma, fix_params=True)
        res = residuals(f.params, f.x0, held, r_w, sigma).reshape(held.count, held.n + 1, 3)
        meas_phi = np.concatenate([d.phi[s[:, None] + np.arange(1, held.n + 1)]
                                   for d, s in zip(held.data, held.starts, strict=True)])
        meas_th = np.concatenate([d.theta[s[:, None] + np.arange(1, held.n + 1)]
                                  - d.theta[s][:, None]
                                  for d, s in zip(held.data, held.starts, strict=True)])
        err_phi = res[:, 1:, 1] * sigma[1]
        err_th = res[:, 1:, 0] * sigma[0]
        return {"segments": held.count,
                "nrmse_lean": float(np.sqrt(np.mean(err_phi**2)) / np.std(meas_phi)),
                "nrmse_wheel": float(np.sqrt(np.mean(err_th**2)) / np.std(meas_th))}

    @staticmethod
    def _physical(prof: Profile, p: np.ndarray) -> dict[str, Any]:
        r, m_w, I_w = prof.ball.radius, prof.ball.mass, prof.ball.inertia
        m_b = (p[0] - I_w) / r**2 - m_w
        l_b = p[1] / (m_b * r)
        return {"assumed": {"r_w": r, "m_w": m_w, "I_w": I_w}, "m_b": float(m_b),
                "l_b": float(l_b), "I_b": float(p[2] - m_b * l_b**2)}

    @staticmethod
    def _checks(prof: Profile, p: np.ndarray, cov: np.ndarray) -> dict[str, Any]:
        ratio = p[3] / p[1]
        # delta method for eps/beta
        g = np.array([0.0, -p[3] / p[1] ** 2, 0.0, 1.0 / p[1]])
        std = float(np.sqrt(g @ cov @ g))
        expect = prof.environment.gravity / prof.ball.radius
        return {"eps_over_beta": float(ratio), "eps_over_beta_std": std,
                "g_over_r_w": float(expect), "relative_difference": float(ratio / expect - 1),
                "consistent": bool(abs(ratio - expect) < 3 * std + 1e-3 * expect)}

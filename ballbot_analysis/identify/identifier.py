"""``PlanarIdentifier``: the lumped constants of the planar model from logs.

Per plane a multiple-shooting fit (:mod:`.shooting`) with a bootstrap over segments for
the spread (percentile 95 % intervals); the combined estimate is the inverse-covariance
weighted mean of the two planes (independent data), its replicates the same mean of the
planes' replicates. The start is the better of the equation-error guess and the
profile. Derived physical parameters (with bootstrap spread), the ε/β physics check,
held-out validation, and warnings (poor excitation, far from the profile, impossible
body) complete the result.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from ..errors import ConfigError, IdentificationWarning, InputError, SimulationError
from ..estimator import Estimator, learned
from ..limits import check_memory, finite_number
from ..model import PlanarParams, body_from_lumped
from ..profiles import Profile, resolve_profile
from ..results.base import Estimate, Result
from .data import PlaneData, plane_data
from .equation_error import equation_error
from .shooting import ShootingFit, fit, fixed_constant_residuals, profiled_cost, segments

SCHEMA = "ballbot.params/1"
NAMES = ("alpha", "beta", "gamma", "eps")
FRICTION_NAMES = ("mu_v", "mu_c")


def _entries(names: Sequence[str], value: np.ndarray, boot: np.ndarray,
             cov_jacobian: np.ndarray) -> dict[str, Any]:
    """Value, bootstrap std and percentile 95 % interval; the Jacobian-only std beside
    them shows how optimistic it would have been."""
    lo, hi = np.percentile(boot, [2.5, 97.5], axis=0)
    sd = np.std(boot, axis=0, ddof=1)
    return {n: {"value": float(value[i]), "std": float(sd[i]),
                "ci95": [float(lo[i]), float(hi[i])],
                "std_jacobian": float(np.sqrt(cov_jacobian[i, i]))}
            for i, n in enumerate(names)}


@dataclass(frozen=True)
class IdentificationResult(Result):
    """The identified constants (``ballbot.params/1``): per plane and combined, the body's
    physical parameters, the ε/β check, the held-out validation, warnings and the
    verdict; ``inputs`` and ``manifest`` are provenance, written when set (the command
    line sets them, so :meth:`save` writes its bytes)."""

    planes: dict[str, dict[str, Any]]
    combined: dict[str, Any]
    physical: dict[str, Any]
    checks: dict[str, Any]
    validation: dict[str, Any]
    warnings: list[str] = field(default_factory=list)
    verdict: dict[str, Any] = field(default_factory=dict)
    inputs: list[dict[str, Any]] | None = field(default=None, compare=False)
    manifest: dict[str, Any] | None = field(default=None, compare=False)

    schema = SCHEMA

    def estimate(self, name: str, plane: str | None = None) -> Estimate:
        """Constant ``name`` (``alpha``, ``mu_v``...) combined, or of ``plane`` (x, y)."""
        table = self.combined if plane is None else self.planes[plane]
        return Estimate.from_dict(table[name])

    @property
    def trustworthy(self) -> bool:
        """Whether the fit passed every check of :attr:`verdict` (see :func:`verdict`)."""
        return bool(self.verdict.get("trustworthy", True))

    def to_dict(self) -> dict[str, Any]:
        """The result as ``ballbot.params/1`` JSON data."""
        return {"schema": SCHEMA, "planes": self.planes, "combined": self.combined,
                "physical": self.physical, "checks": self.checks,
                "validation": self.validation, "warnings": self.warnings,
                "verdict": self.verdict,
                **({"inputs": self.inputs} if self.inputs is not None else {}),
                **({"manifest": self.manifest} if self.manifest is not None else {})}

    def lumped(self) -> np.ndarray:
        """The combined ``(alpha, beta, gamma, eps)`` estimates."""
        return np.array([self.combined[n]["value"] for n in NAMES])

    @classmethod
    def _from_dict(cls, d: dict[str, Any]) -> IdentificationResult:
        res = cls(d["planes"], d["combined"], d["physical"], d["checks"], d["validation"],
                  list(d.get("warnings", [])), dict(d.get("verdict", {})), d.get("inputs"),
                  d.get("manifest"))
        for n in NAMES:
            float(res.combined[n]["value"])
        return res

    def plot(self, ax: Any = None) -> Any:
        """Each constant per plane and combined with its 95 % interval, relative to the
        combined value (the planes should agree within their intervals)."""
        from matplotlib.figure import Figure

        fig = ax.figure if ax is not None else Figure(figsize=(7, 3.5), layout="constrained")
        ax = ax if ax is not None else fig.subplots()
        names = list(self.combined)
        rows = [("combined", self.combined), *((f"plane {k}", v) for k, v in self.planes.items())]
        for j, (label, est) in enumerate(rows):
            x = np.arange(len(names)) + (j - 1) * 0.22
            ref = np.array([self.combined[n]["value"] for n in names])
            scale = np.where(np.abs(ref) > 0, np.abs(ref), 1.0)
            v = np.array([est[n]["value"] for n in names], float)
            lo, hi = (np.array([est[n]["ci95"][i] for n in names], float) for i in (0, 1))
            # an estimate outside its own interval (a failed fit) draws a hollow marker
            outside = (v < lo) | (v > hi)
            err = np.nan_to_num(np.clip([100 * (v - lo) / scale, 100 * (hi - v) / scale],
                                        0, None))
            y = 100 * (v - ref) / scale
            bar = ax.errorbar(x, y, yerr=err, fmt="o", capsize=3, label=label)
            if outside.any():
                ax.plot(x[outside], y[outside], "o", mfc="white",
                        color=bar.lines[0].get_color(), label=f"{label}: outside its interval")
        ax.axhline(0, color="0.6", lw=0.6)
        ax.set_xticks(np.arange(len(names)), names)
        ax.set(ylabel="relative to combined [%]", title="identified constants, 95 % intervals")
        ax.legend(fontsize=8)
        return fig

    def to_frame(self) -> pd.DataFrame:
        """One row per estimate (combined, plane x, plane y) and constant: value and standard
        deviation."""
        rows = [{"estimate": k, "param": n, **{kk: v[n][kk] for kk in ("value", "std")}}
                for k, v in (("combined", self.combined), *self.planes.items()) for n in NAMES]
        return pd.DataFrame(rows)


CONDITION_MAX = 1e8       # the reduced curvature's condition number
RELATIVE_STD_MAX = 0.5    # a constant known to worse than ±50 % is not identified
EPS_BETA_STD_MAX = 0.1    # the ε/β test needs an interval tighter than ±10 % to pass


def verdict(planes: dict[str, Any], combined: dict[str, Any], physical: dict[str, Any],
            checks: dict[str, Any]) -> dict[str, Any]:
    """Whether an identification can be trusted, check by check.

    Per plane: the fit moved from its start (a plane whose values equal the starting
    guess did not fit); every estimate lies inside its own 95 % interval; the curvature
    is well conditioned; every constant is known to better than ±50 %. Combined: a
    physically valid body (m_b, l_b, I_b > 0) and ε/β consistent with g/r_w by a test a
    huge interval cannot pass (the interval must also be tighter than ±10 %)."""
    items: list[dict[str, Any]] = []

    def check(name: str, ok: bool, why: str) -> None:
        items.append({"check": name, "passed": bool(ok), **({} if ok else {"why": why})})

    for k, pl in planes.items():
        vals = np.array([pl[n]["value"] for n in NAMES])
        start = np.asarray(pl.get("start", {}).get("values", vals * 0), float)
        moved = float(np.max(np.abs(vals / np.where(start == 0, 1, start) - 1))) \
            if start.any() else 1.0
        check(f"plane {k}: moved from its start", moved > 1e-6,
              f"the estimate equals the starting guess (changed by {moved:.1e}): the fit did "
              "not move")
        outside = [n for n in NAMES if not pl[n]["ci95"][0] <= pl[n]["value"] <= pl[n]["ci95"][1]]
        check(f"plane {k}: estimates inside their 95 % intervals", not outside,
              f"{', '.join(outside)} outside their own interval (the bootstrap replicates "
              "disagree with the fit)")
        cond = float(pl.get("condition", 0.0))
        check(f"plane {k}: well-conditioned curvature", np.isfinite(cond) and cond < CONDITION_MAX,
              f"condition number {cond:.3g} (at most {CONDITION_MAX:.0e}): the data do not "
              "separate the constants")
        vague = [n for n in NAMES if not abs(pl[n]["std"]) < RELATIVE_STD_MAX * abs(pl[n]["value"])]
        check(f"plane {k}: constants identified", not vague,
              f"{', '.join(vague)} known to worse than ±{RELATIVE_STD_MAX:.0%}")
    body = {n: physical.get(n) for n in ("m_b", "l_b", "I_b")}
    bad = [n for n, v in body.items() if not (v is not None and np.isfinite(v) and v > 0)]
    check("physically valid body", not bad,
          f"{', '.join(f'{n} = {body[n]:.4g}' for n in bad)}: not a body (check the torque's "
          "units and sign, and the ball's mass, inertia and radius in the profile)")
    ratio, std = checks.get("eps_over_beta"), checks.get("eps_over_beta_std")
    tight = ratio is not None and std is not None and std < EPS_BETA_STD_MAX * abs(ratio)
    check("eps/beta consistent with g/r_w", bool(checks.get("consistent")) and tight,
          f"eps/beta = {ratio:.4g} ± {std:.3g} against g/r_w = {checks.get('g_over_r_w'):.4g}"
          + ("" if tight else f" (the interval is wider than ±{EPS_BETA_STD_MAX:.0%}, so "
             "the test cannot tell)"))
    failed = [c for c in items if not c["passed"]]
    return {"trustworthy": not failed, "checks": items,
            "reasons": [f"{c['check']}: {c['why']}" for c in failed]}


BOOTSTRAP_MAX = 100_000
SEGMENT_MAX_S = 10.0


# the lean's motion over its noise above which fits without a gyro held (tests)
SNR_NO_GYRO = 4.0


class PlanarIdentifier(Estimator):
    """Estimate the planar model's lumped constants (α, β, γ, ε) per plane and combined,
    with bootstrap intervals and a verdict (scikit-learn style).

    >>> from ballbot_analysis import sim
    >>> log = sim.simulate("identification", "simbot", seed=1, duration=20)
    >>> res = PlanarIdentifier(bootstrap=200).fit([log]).result_
    >>> res.trustworthy
    True
    >>> truth = log.attrs["truth"]["lumped"]
    >>> abs(res.combined["alpha"]["value"] / truth["alpha"] - 1) < 0.03
    True

    Parameters
    ----------
    profile : Profile, str or None
        The robot profile; None: the one the logs name in their ``attrs["robot"]``.
    segment_s : float
        Length of the multiple-shooting segments, seconds.
    holdout_every : int
        Every n-th segment is held out for validation.
    sigma : three floats or None
        Noise levels of the wheel angle (rad), lean (rad) and lean rate (rad/s); default
        from the profile's IMU.
    condition_warn, rel_std_warn, residual_warn : float
        Thresholds of the warnings (curvature condition number, relative standard
        deviation, held-out residual ratio).
    friction : bool
        Also identify viscous and Coulomb friction.
    sensor_bias : bool
        Also estimate each log's lean offset and gyro bias.
    bootstrap : int
        Bootstrap replicates over segments (50 to 100000).
    seed : int
        Seed of the bootstrap.

    Warnings recorded in the result are also raised as
    :class:`~ballbot_analysis.errors.IdentificationWarning`.
    """

    result_ = learned("the IdentificationResult")
    params_ = learned("the combined constants (alpha, beta, gamma, eps[, mu_v, mu_c])")
    cov_ = learned("their bootstrap covariance")
    fits_ = learned("the per-plane shooting fits")

    def __init__(self, profile: Profile | str | None = None, segment_s: float = 0.5,
                 holdout_every: int = 5, sigma: Sequence[float] | None = None,
                 condition_warn: float = 1e4, rel_std_warn: float = 0.05,
                 residual_warn: float = 1.1,
                 friction: bool = False, sensor_bias: bool = True,
                 bootstrap: int = 2000, seed: int = 0) -> None:
        self.profile = profile
        self.segment_s = segment_s
        self.holdout_every = holdout_every
        self.sigma = sigma
        self.condition_warn = condition_warn
        self.rel_std_warn = rel_std_warn
        self.residual_warn = residual_warn
        self.friction = friction
        self.sensor_bias = sensor_bias
        self.bootstrap = bootstrap
        self.seed = seed

    def fit(self, logs: Sequence[pd.DataFrame], calibration: Any = None) -> PlanarIdentifier:
        """Fit the constants to ``logs`` (canonical logs); ``calibration``: CPI / yaw
        calibrations (objects or JSON paths) of mouse odometry."""
        prof = resolve_profile(self.profile, logs)
        if not logs:
            raise InputError("identification: expected at least one log, found none")
        lean_sigma = max(prof.imu.lean_noise, np.deg2rad(0.01))
        # rates derived from the angles (no gyro) are as noisy as the lean times the
        # differentiator's gain: weight them so
        gains = [d.get("noise_gain_per_s_median") or 0.0 for log in logs
                 for d in (log.attrs.get("derived") or {}).values()]
        gyro_sigma = max(prof.imu.gyro_noise, np.deg2rad(0.01), lean_sigma * max(gains or [0]))
        sigma = np.asarray(self.sigma, float) if self.sigma is not None else np.array([
            1.5e-4, lean_sigma, gyro_sigma])
        if sigma.shape != (3,) or not np.all(np.isfinite(sigma) & (sigma > 0)):
            raise ConfigError("sigma: expected three positive noise levels (wheel angle rad, "
                              f"lean rad, lean rate rad/s), found {sigma.tolist()}")
        if not 50 <= self.bootstrap <= BOOTSTRAP_MAX:
            raise ConfigError(f"bootstrap (option --bootstrap): expected 50 to "
                              f"{BOOTSTRAP_MAX} replicates, found {self.bootstrap}")
        seg_s = finite_number(self.segment_s, "segment_s (option --segment, seconds)",
                              positive=True)
        if seg_s > SEGMENT_MAX_S:
            raise ConfigError(f"segment_s (option --segment): expected at most {SEGMENT_MAX_S} "
                              f"s (the model drifts over longer open-loop segments), found "
                              f"{seg_s:g}")
        ticks = sum(len(log) for log in logs)
        # each replicate keeps a weight per segment and a few constants per plane
        check_memory(self.bootstrap * (ticks / max(seg_s * 50, 1) + 16) * 8.0 * 4,
                     f"{self.bootstrap} bootstrap replicates over {ticks} ticks",
                     "use fewer replicates (--bootstrap)")
        per_plane: dict[str, list[PlaneData]] = {"x": [], "y": []}
        for log in logs:
            for k, d in plane_data(log, prof, calibration).items():
                per_plane[k].append(d)
        units = {str(log.attrs.get("torque_unit", "N*m")) for log in logs}
        if len(units) > 1:
            raise InputError("identification: the logs mix torque in N·m and in command units "
                             f"({', '.join(sorted(units))}); fit them separately")
        command = units == {"command"}
        pp = PlanarParams.from_profile(prof)
        p0 = np.array(pp.lumped(), float)
        p0_si = p0.copy()
        k_prior = 1.0
        names: tuple[str, ...] = NAMES
        if self.friction:
            p0 = np.r_[p0, pp.mu_v, pp.mu_c]
            names = NAMES + FRICTION_NAMES
        fits: dict[str, ShootingFit] = {}
        starts: dict[str, dict[str, Any]] = {}
        skipped: dict[str, int] = {}
        val: dict[str, Any] = {}
        warnings: list[str] = []
        if command:  # start from the profile's constants in command units
            k_prior = self._command_scale_prior(per_plane["x"], p0)
            p0 = p0 / k_prior
        for k, data in per_plane.items():
            all_seg = segments(data, self.segment_s)
            keep = [np.arange(s.size) % self.holdout_every != 0 for s in all_seg.starts]
            train = segments(data, self.segment_s, keep)
            if train.count < 8:
                gaps = (f" ({all_seg.skipped} more contain gaps)" if all_seg.skipped else "")
                raise InputError(f"identification: plane {k}: only {train.count} training "
                                 f"segments of {self.segment_s} s{gaps}; a longer log is "
                                 "needed")
            skipped[k] = all_seg.skipped
            start, starts[k] = self._start(data, train, p0, prof.ball.radius, sigma)
            starts[k]["values"] = [float(v) for v in np.asarray(start)[:len(NAMES)]]
            fits[k] = fit(train, start, prof.ball.radius, sigma, friction=self.friction,
                          bootstrap=self.bootstrap, seed=self.seed + len(fits),
                          sensor_bias=self.sensor_bias)
            held = segments(data, self.segment_s, [~m for m in keep])
            val[k] = self._validate(held, fits[k].params, prof.ball.radius, sigma,
                                    fits[k].bias)
            warnings += self._excitation_warnings(k, fits[k])
            warnings += self._residual_warnings(k, val[k])
        planes = {k: _entries(names, f.params, f.boot, f.cov_naive)
                  | {"segments": f.n_segments, "segments_with_gaps_skipped": skipped[k],
                     "condition": f.condition, "start": starts[k],
                     "sensor_bias": self._bias_entries(f, per_plane[k])}
                  for k, f in fits.items()}
        # combined: inverse-covariance weighted mean of the two planes (independent data);
        # its replicates are the same mean of the planes' independent replicates
        infos = [np.linalg.pinv(f.cov) for f in fits.values()]
        cov_mean = np.linalg.pinv(sum(infos))
        mats = [cov_mean @ i for i in infos]
        value = sum(m @ f.params for m, f in zip(mats, fits.values(), strict=True))
        boot = sum(f.boot @ m.T for m, f in zip(mats, fits.values(), strict=True))
        naive = np.linalg.pinv(sum(np.linalg.pinv(f.cov_naive) for f in fits.values()))
        cov = np.cov(np.asarray(boot).T)
        combined = _entries(names, np.asarray(value), np.asarray(boot), naive)
        self.fits_, self.params_, self.cov_ = fits, np.asarray(value), cov
        scale = None
        if command:
            scale = self._command_scale(prof, np.asarray(value), np.asarray(boot))
            warnings.append(
                "torque in command units with an unknown scale: the constants are per "
                f"command unit; the scale, {scale['value']:.4g} ± {scale['std']:.2g} N·m per "
                "unit, follows from the ball and the profile's body mass (assumed, not "
                "identified)")
        k_val = scale["value"] if scale else 1.0
        warnings += self._plausibility_warnings(np.asarray(value) * k_val, p0_si, prof)
        if gains:
            warnings.append(self._derived_rates_warning(per_plane, lean_sigma))
        if scale is not None:
            k_boot = np.asarray(scale.pop("_replicates"))[:, None]
            physical = self._physical(prof, self.params_ * scale["value"],
                                      np.asarray(boot) * k_boot)
            physical["torque_scale"] = scale
        else:
            physical = self._physical(prof, self.params_, np.asarray(boot))
        checks = self._checks(prof, self.params_, np.asarray(boot))
        self.result_ = IdentificationResult(planes, combined, physical, checks, val, warnings,
                                            verdict(planes, combined, physical, checks))
        self._warn(warnings, IdentificationWarning)
        return self

    @staticmethod
    def _derived_rates_warning(per_plane: dict[str, list[PlaneData]], lean_sigma: float
                               ) -> str:
        """How far to trust a fit whose rates were differentiated from the angles: by how
        much the lean moves above its noise (the fit then rests on the lean alone)."""
        snr = min(float(np.nanstd(np.concatenate([d.phi[d.usable()] for d in data])))
                  for data in per_plane.values()) / lean_sigma
        head = (f"lean rates derived from the angles (the log has no gyro): the fit rests "
                f"on the lean, which moves {snr:.1f}× its noise ({np.rad2deg(lean_sigma):.3g}° "
                "from the profile) in the weaker plane; ")
        if snr >= SNR_NO_GYRO:
            return head + ("on synthetic logs moving as much the constants came within 2 % "
                           "of the truth")
        return head + (f"below {SNR_NO_GYRO:g}× the constants came out 5-30 % low on "
                       "synthetic logs, outside their intervals: treat them as rough, excite "
                       "the robot more (torque dither, pushes), or log the gyro")

    def _start(self, data: list[PlaneData], train: Any, p0: np.ndarray, r_w: float,
               sigma: np.ndarray) -> tuple[np.ndarray, dict[str, Any]]:
        """The better start, by profiled shooting cost, of the equation-error guess
        (the momentum form; biased toward zero by noise) and the profile's values."""
        guesses = []
        for d in data:
            try:
                guesses.append(equation_error(d, friction=self.friction))
            except InputError:
                continue  # no gap-free window in this log
        ee = np.median(guesses, axis=0) if guesses else np.full(p0.size, np.nan)
        if np.all(ee[:4] < 0):
            # T -> -T is fitted exactly by -(alpha, beta, gamma, eps): a reversed torque
            raise InputError(f"{data[0].source}: plane {data[0].plane}: the equation error "
                             f"gives negative constants {np.round(ee[:4], 6).tolist()}: the "
                             "torque's sign looks reversed against the lean and odometry; "
                             "check `sign` of tau_x / tau_y in the profile's [source]")
        physical = bool(np.all(ee[:4] > 0) and ee[0] * ee[2] > ee[1] ** 2)
        cost_p = profiled_cost(train, p0, r_w, sigma)
        cost_e = profiled_cost(train, ee, r_w, sigma) if physical else float("inf")
        use_ee = cost_e < cost_p
        info = {"equation_error": dict(zip(NAMES + FRICTION_NAMES, map(float, ee),
                                           strict=False)),
                "used": "equation-error" if use_ee else "profile",
                "cost_equation_error": cost_e if np.isfinite(cost_e) else None,
                "cost_profile": cost_p if np.isfinite(cost_p) else None}
        if not (use_ee or np.isfinite(cost_p)):
            raise SimulationError("identification: the shooting predictions diverge from "
                                  "both the profile's constants and the equation-error "
                                  f"guess {ee.tolist()}; check the torque sign and units "
                                  "of the log and the profile")
        return (ee if use_ee else p0), info

    def _bias_entries(self, f: ShootingFit, data: list[PlaneData]) -> list[dict[str, Any]]:
        """Per log: the plane's lean offset and lean-rate (gyro) bias, fitted or not."""
        if not self.sensor_bias:
            return []
        return [{"source": d.source,
                 "lean_offset_deg": float(np.rad2deg(b[0])),
                 "lean_offset_std_deg": float(np.rad2deg(sd[0])),
                 "gyro_bias_deg_s": float(np.rad2deg(b[1])),
                 "gyro_bias_std_deg_s": float(np.rad2deg(sd[1]))}
                for d, b, sd in zip(data, f.bias, f.bias_std, strict=True)]

    def _plausibility_warnings(self, p: np.ndarray, p0: np.ndarray, prof: Profile
                               ) -> list[str]:
        """Far from the profile, or a body no robot has: most often torque units."""
        out = []
        ratio = p[:4] / p0[:4]
        if np.any((ratio > 3) | (ratio < 1 / 3)):
            worst = int(np.argmax(np.abs(np.log(ratio))))
            out.append(f"{NAMES[worst]} is {ratio[worst]:.3g}x the profile's value: check the "
                       "torque unit and scale in the profile's [source] (a factor of all "
                       "four constants alike), or that the profile describes this robot")
        body = self._body(prof, p)
        if not (body["m_b"] > 0 and body["l_b"] > 0 and body["I_b"] > 0):
            out.append("the identified constants give an impossible body (m_b "
                       f"{float(body['m_b']):.3g} kg, l_b {float(body['l_b']):.3g} m, I_b "
                       f"{float(body['I_b']):.3g} kg m²) with the profile's ball (r_w, m_w, "
                       "I_w): check those, and the torque scale")
        return out

    def _residual_warnings(self, plane: str, val: dict[str, Any]) -> list[str]:
        """Held-out lean or gyro residuals clearly above the assumed sensor noise: the
        model does not explain the log."""
        ratio = val.get("residual_over_noise", {})
        high = {k: v for k, v in ratio.items() if k in ("lean", "gyro")
                and v > self.residual_warn}
        if not high:
            return []
        worst = ", ".join(f"{k} {v:.2f}x" for k, v in high.items())
        return [f"plane {plane}: held-out residuals exceed the assumed noise ({worst}): "
                "the model does not explain this log fully; likely causes are uncalibrated "
                "odometry (pass the CPI calibration), unmodelled friction (fit it), or noise "
                "levels that the profile understates"]

    def _excitation_warnings(self, plane: str, f: ShootingFit) -> list[str]:
        """The log does not excite the constants: they are nearly collinear (condition
        number of the column-normalised reduced Jacobian), or simply poorly determined
        (relative standard deviation)."""
        out = []
        if f.condition > self.condition_warn:
            out.append(f"plane {plane}: condition number {f.condition:.3g} > "
                       f"{self.condition_warn:g}: the constants are nearly collinear in this "
                       "log; excite it more (torque dither, pushes)")
        rel = np.sqrt(np.diag(f.cov))[:4] / np.abs(f.params[:4])
        if np.max(rel) > self.rel_std_warn:
            worst = NAMES[int(np.argmax(rel))]
            out.append(f"plane {plane}: {worst} is known only to {np.max(rel):.1%} (warning "
                       f"above {self.rel_std_warn:.0%}): the log does not excite the "
                       "constants well, or the model does not fit it (see the residual "
                       "warning if any); use an excitation log or more of them")
        return out

    @staticmethod
    def _validate(held: Any, params: np.ndarray, r_w: float, sigma: np.ndarray,
                  bias: np.ndarray | None = None
                  ) -> dict[str, Any]:
        """NRMSE of lean and wheel angle on held-out segments (their states fitted, the
        constants and sensor biases fixed)."""
        if held.count == 0:
            return {"segments": 0}
        res, meas = fixed_constant_residuals(held, params, r_w, sigma, bias)
        res, meas = res[:, 1:], meas[:, 1:]
        return {"segments": held.count,
                "nrmse_lean": float(np.sqrt(np.mean((res[..., 1] * sigma[1]) ** 2))
                                    / np.std(meas[..., 1])),
                "nrmse_wheel": float(np.sqrt(np.mean((res[..., 0] * sigma[0]) ** 2))
                                     / np.std(meas[..., 0])),
                # about 1 when the model explains everything but the sensor noise
                "residual_over_noise": {n: float(np.sqrt(np.mean(res[..., i] ** 2)))
                                        for i, n in enumerate(("wheel", "lean", "gyro"))}}

    @staticmethod
    def _command_scale_prior(data: list[PlaneData], p0: np.ndarray) -> float:
        """A first guess of N·m per command unit: the profile's α over the equation-error
        α (in command units); 1 when the equation error has no physical answer."""
        for d in data:
            try:
                ee = equation_error(d)
            except InputError:
                continue
            if np.all(ee[:4] > 0):
                return float(p0[0] / ee[0])
        return 1.0

    @staticmethod
    def _command_scale(prof: Profile, p: np.ndarray, boot: np.ndarray) -> dict[str, Any]:
        """N·m per command unit from α in command units: α k = I_w + (m_w + m_b) r_w², with
        the ball's constants and the body mass of the profile (a robot is easy to weigh);
        spread from the bootstrap replicates."""
        r, m_w, I_w, m_b = (prof.ball.radius, prof.ball.mass, prof.ball.inertia,
                            prof.body.mass)
        alpha_si = I_w + (m_w + m_b) * r**2
        reps = alpha_si / boot[:, 0]
        return {"value": float(alpha_si / p[0]), "std": float(np.std(reps, ddof=1)),
                "ci95": [float(x) for x in np.percentile(reps, [2.5, 97.5])],
                "unit": "N*m per command unit",
                "assumed": {"m_b": m_b, "m_w": m_w, "I_w": I_w, "r_w": r},
                "_replicates": reps.tolist()}

    @staticmethod
    def _body(prof: Profile, p: np.ndarray) -> dict[str, np.ndarray]:
        """m_b, l_b, I_b from (α, β, γ); ``p`` (..., n_p)."""
        return body_from_lumped(p[..., 0], p[..., 1], p[..., 2], m_w=prof.ball.mass,
                                r_w=prof.ball.radius, I_w=prof.ball.inertia)

    def _physical(self, prof: Profile, p: np.ndarray, boot: np.ndarray) -> dict[str, Any]:
        """The body from the combined constants, spread from the bootstrap replicates."""
        value, reps = self._body(prof, p), self._body(prof, boot)
        return {"assumed": {"r_w": prof.ball.radius, "m_w": prof.ball.mass,
                            "I_w": prof.ball.inertia},
                **{k: float(v) for k, v in value.items()},
                "uncertainty": {k: {"std": float(np.std(reps[k], ddof=1)),
                                    "ci95": [float(x) for x in np.percentile(reps[k],
                                                                             [2.5, 97.5])]}
                                for k in value}}

    @staticmethod
    def _checks(prof: Profile, p: np.ndarray, boot: np.ndarray) -> dict[str, Any]:
        """ε/β against g/r_w, its spread from the bootstrap replicates."""
        ratio = p[3] / p[1]
        std = float(np.std(boot[:, 3] / boot[:, 1], ddof=1))
        expect = prof.environment.gravity / prof.ball.radius
        return {"eps_over_beta": float(ratio), "eps_over_beta_std": std,
                "g_over_r_w": float(expect), "relative_difference": float(ratio / expect - 1),
                "consistent": bool(abs(ratio - expect) < 3 * std + 1e-3 * expect)}

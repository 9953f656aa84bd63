"""The identification's result (``ballbot.params/1``), typed: per-plane fits and the
combined constants as :class:`ConstantEstimate`, the body as :class:`Estimate`, the ε/β
check, the held-out validation and the :class:`Verdict`.

Every part has ``to_dict`` / ``from_dict``; :meth:`IdentificationResult.to_dict` writes
the same JSON the command line writes (keys in the same order), and a loaded file saves
to the same bytes.

>>> est = ConstantEstimate(2.0, 0.1, (1.8, 2.2), std_jacobian=0.05)
>>> est.to_dict()
{'value': 2.0, 'std': 0.1, 'ci95': [1.8, 2.2], 'std_jacobian': 0.05}
>>> ConstantEstimate.from_dict(est.to_dict()) == est
True
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from ..errors import ConfigError
from ..results.base import Estimate, Result

#: the ``schema`` of an identification result file
SCHEMA = "ballbot.params/1"
NAMES = ("alpha", "beta", "gamma", "eps")
FRICTION_NAMES = ("mu_v", "mu_c")
BODY_NAMES = ("m_b", "l_b", "I_b")

CONDITION_MAX = 1e8       # the reduced curvature's condition number
RELATIVE_STD_MAX = 0.5    # a constant known to worse than ±50 % is not identified
EPS_BETA_STD_MAX = 0.1    # the ε/β test needs an interval tighter than ±10 % to pass
NRMSE_MAX = 1.0           # a held-out lean prediction worse than none explains nothing
RESIDUAL_MAX = 3.0        # held-out lean / gyro residuals at most 3x the assumed noise
MOVED_MIN_STD = 0.01      # a fit moved from its start: by more than this many std
LOPSIDED_MAX = 10.0       # an interval's longer side at most this many times the shorter


def _opt(v: Any) -> float | None:
    return None if v is None else float(v)


@dataclass(frozen=True)
class ConstantEstimate(Estimate):
    """A fitted constant: the bootstrap's std and percentile interval, and beside them the
    std the Jacobian alone gives (how optimistic it would have been)."""

    std_jacobian: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """``{"value", "std", "ci95", "std_jacobian"}``."""
        return {**super().to_dict(), "std_jacobian": self.std_jacobian}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ConstantEstimate:
        """From the JSON entry (``std_jacobian`` optional)."""
        e = Estimate.from_dict(d)
        return cls(e.value, e.std, e.ci95, _opt(d.get("std_jacobian")))


def constant_estimates(names: tuple[str, ...], value: np.ndarray, boot: np.ndarray,
                       cov_jacobian: np.ndarray, dof: float | None = None
                       ) -> dict[str, ConstantEstimate]:
    """Per name: value, bootstrap std, 95 % interval and the Jacobian std.

    The interval is the value plus the replicates' 2.5 and 97.5 % deviations from it,
    widened by Student's t over the normal quantile at ``dof`` degrees of freedom (the
    segments less the fitted constants: a few segments' bootstrap is too narrow), and it
    always holds the value (a skewed bootstrap cannot put the estimate outside its own
    interval)."""
    value = np.asarray(value, float)
    lo, hi = interval_about(value, boot, student_widening(dof))
    sd = np.std(boot, axis=0, ddof=1)
    return {n: ConstantEstimate(float(value[i]), float(sd[i]), (float(lo[i]), float(hi[i])),
                                float(np.sqrt(cov_jacobian[i, i])))
            for i, n in enumerate(names)}


def interval_about(value: Any, reps: np.ndarray, widen: float = 1.0
                   ) -> tuple[np.ndarray, np.ndarray]:
    """A 95 % interval that holds ``value``: the value plus the replicates' (rows of
    ``reps``) 2.5 and 97.5 % deviations from it, times ``widen``, each side at least 0."""
    value = np.asarray(value, float)
    dev_lo, dev_hi = np.percentile(np.asarray(reps, float) - value, [2.5, 97.5], axis=0)
    return (value + widen * np.minimum(dev_lo, 0.0), value + widen * np.maximum(dev_hi, 0.0))


def estimate_about(value: float, reps: np.ndarray) -> Estimate:
    """``value`` with its replicates' std and the interval of :func:`interval_about`."""
    lo, hi = interval_about(value, reps)
    return Estimate(float(value), float(np.std(reps, ddof=1)), (float(lo), float(hi)))


def student_widening(dof: float | None) -> float:
    """Student's 97.5 % quantile over the normal one at ``dof`` degrees of freedom (1
    without them)."""
    if dof is None or not np.isfinite(dof):
        return 1.0
    from scipy.stats import norm, t

    return float(t.ppf(0.975, max(dof, 1.0)) / norm.ppf(0.975))


@dataclass(frozen=True)
class StartChoice:
    """Where a plane's fit started: the equation-error guess or the profile, whichever had
    the lower shooting cost (``None``: that start diverged)."""

    equation_error: dict[str, float]
    used: str
    cost_equation_error: float | None
    cost_profile: float | None
    values: tuple[float, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """The JSON entry."""
        return {"equation_error": self.equation_error, "used": self.used,
                "cost_equation_error": self.cost_equation_error,
                "cost_profile": self.cost_profile, "values": list(self.values)}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> StartChoice:
        """From the JSON entry."""
        return cls({k: float(v) for k, v in d.get("equation_error", {}).items()},
                   str(d.get("used", "")), _opt(d.get("cost_equation_error")),
                   _opt(d.get("cost_profile")), tuple(float(v) for v in d.get("values", [])))


@dataclass(frozen=True)
class SensorBias:
    """One log's fitted lean offset and lean-rate (gyro) bias in one plane, degrees; the
    gyro's are None when the log has no gyro (rates derived from the angles have no bias
    of their own, and are not fitted)."""

    source: str
    lean_offset_deg: float
    lean_offset_std_deg: float
    gyro_bias_deg_s: float | None
    gyro_bias_std_deg_s: float | None

    def to_dict(self) -> dict[str, Any]:
        """The JSON entry."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SensorBias:
        """From the JSON entry."""
        return cls(str(d["source"]), float(d["lean_offset_deg"]),
                   float(d["lean_offset_std_deg"]), _opt(d.get("gyro_bias_deg_s")),
                   _opt(d.get("gyro_bias_std_deg_s")))


@dataclass(frozen=True)
class PlaneFit:
    """One plane's fit: its constants, the segments used and skipped, the curvature's
    condition number, the start and the per-log sensor biases."""

    constants: dict[str, ConstantEstimate]
    segments: int
    segments_with_gaps_skipped: int
    condition: float
    start: StartChoice
    sensor_bias: tuple[SensorBias, ...] = ()
    segment_s: float | None = None
    #: the fit that gave the constants: "kalman" (the prediction-error fit with a
    #: Kalman predictor, started from the shooting fit) or "shooting"
    method: str = "shooting"

    def __getitem__(self, name: str) -> ConstantEstimate:
        return self.constants[name]

    def to_dict(self) -> dict[str, Any]:
        """The JSON entry: the constants by name, then the fit's facts."""
        return {**{n: e.to_dict() for n, e in self.constants.items()},
                "segments": self.segments, "segment_s": self.segment_s,
                "segments_with_gaps_skipped": self.segments_with_gaps_skipped,
                "condition": self.condition, "start": self.start.to_dict(),
                "sensor_bias": [b.to_dict() for b in self.sensor_bias],
                "method": self.method}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> PlaneFit:
        """From the JSON entry."""
        return cls({n: ConstantEstimate.from_dict(d[n])
                    for n in (*NAMES, *(f for f in FRICTION_NAMES if f in d))},
                   int(d.get("segments", 0)), int(d.get("segments_with_gaps_skipped", 0)),
                   float(d.get("condition", 0.0)), StartChoice.from_dict(d.get("start", {})),
                   tuple(SensorBias.from_dict(b) for b in d.get("sensor_bias", [])),
                   _opt(d.get("segment_s")), str(d.get("method", "shooting")))


@dataclass(frozen=True)
class TorqueScale(Estimate):
    """N·m per command unit, for a torque logged in command units: from α and the ball's
    constants and the profile's body mass (``assumed``, not identified)."""

    unit: str = "N*m per command unit"
    assumed: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """The JSON entry."""
        return {**super().to_dict(), "unit": self.unit, "assumed": self.assumed}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TorqueScale:
        """From the JSON entry."""
        e = Estimate.from_dict(d)
        return cls(e.value, e.std, e.ci95, str(d.get("unit", "N*m per command unit")),
                   {k: float(v) for k, v in d.get("assumed", {}).items()})


@dataclass(frozen=True)
class Body:
    """The body's mass ``m_b``, centre-of-mass distance ``l_b`` and inertia ``I_b`` that
    the combined constants give with the profile's ball (``assumed``)."""

    m_b: Estimate
    l_b: Estimate
    I_b: Estimate
    assumed: dict[str, float]
    torque_scale: TorqueScale | None = None
    #: a voltage drive's back-EMF damping on the ball's rolling relative to the body,
    #: N·m·s/rad per plane (viscous friction included: the two act alike)
    back_emf: Estimate | None = None
    #: whether ``back_emf`` was held at the profile's ``drive.back_emf`` (no std then)
    back_emf_held: bool = False

    def values(self) -> dict[str, float]:
        """``{"m_b", "l_b", "I_b"}``: the values alone."""
        return {n: getattr(self, n).value for n in BODY_NAMES}

    def to_dict(self) -> dict[str, Any]:
        """The JSON entry: the values, then their std and ci95 under ``uncertainty``."""
        ests = {n: getattr(self, n) for n in BODY_NAMES}
        return {"assumed": self.assumed, **{n: e.value for n, e in ests.items()},
                "uncertainty": {n: {"std": e.std, "ci95": None if e.ci95 is None
                                    else list(e.ci95)} for n, e in ests.items()},
                **({"torque_scale": self.torque_scale.to_dict()}
                   if self.torque_scale is not None else {}),
                **({"back_emf": {**self.back_emf.to_dict(),
                                 "source": "profile" if self.back_emf_held else "fitted"}}
                   if self.back_emf is not None else {})}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Body:
        """From the JSON entry."""
        unc = d.get("uncertainty", {})
        m_b, l_b, I_b = (Estimate.from_dict({"value": d[n], **unc.get(n, {})})
                         for n in BODY_NAMES)
        ts = d.get("torque_scale")
        emf = d.get("back_emf")
        return cls(m_b, l_b, I_b, {k: float(v) for k, v in d.get("assumed", {}).items()},
                   None if ts is None else TorqueScale.from_dict(ts),
                   None if emf is None else Estimate.from_dict(emf),
                   emf is not None and emf.get("source") == "profile")


@dataclass(frozen=True)
class EpsBetaCheck:
    """ε/β against g/r_w (the physics the lumped constants must obey), its bootstrap std,
    and whether they agree within three of it."""

    eps_over_beta: float
    eps_over_beta_std: float
    g_over_r_w: float
    relative_difference: float
    consistent: bool

    @property
    def outcome(self) -> str:
        """"consistent" (within three std, and the std under ±10 % of the ratio), "not
        consistent" (more than three std off, however wide the interval), or "cannot
        tell" (within three std of an interval too wide to test anything)."""
        if not self.consistent:
            return "not consistent"
        tight = self.eps_over_beta_std < EPS_BETA_STD_MAX * abs(self.eps_over_beta)
        return "consistent" if tight else "cannot tell"

    def to_dict(self) -> dict[str, Any]:
        """The JSON entry (``result``: :attr:`outcome`)."""
        return {**asdict(self), "result": self.outcome}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> EpsBetaCheck:
        """From the JSON entry."""
        return cls(float(d["eps_over_beta"]), float(d["eps_over_beta_std"]),
                   float(d["g_over_r_w"]), float(d["relative_difference"]),
                   bool(d["consistent"]))


@dataclass(frozen=True)
class Validation:
    """One plane's held-out segments: the NRMSE of lean and wheel angle, and the residuals
    over the assumed sensor noise (about 1 when the model explains all but the noise)."""

    segments: int
    nrmse_lean: float | None = None
    nrmse_wheel: float | None = None
    residual_over_noise: dict[str, float] = field(default_factory=dict)
    #: the lean residual's largest feature, when one stands out (see
    #: :func:`residual_feature`)
    residual_feature: str | None = None

    def to_dict(self) -> dict[str, Any]:
        """The JSON entry (only ``segments`` when none was held out)."""
        if self.segments == 0:
            return {"segments": 0}
        return {"segments": self.segments, "nrmse_lean": self.nrmse_lean,
                "nrmse_wheel": self.nrmse_wheel,
                "residual_over_noise": self.residual_over_noise,
                **({"residual_feature": self.residual_feature}
                   if self.residual_feature else {})}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Validation:
        """From the JSON entry."""
        return cls(int(d.get("segments", 0)), _opt(d.get("nrmse_lean")),
                   _opt(d.get("nrmse_wheel")),
                   {k: float(v) for k, v in d.get("residual_over_noise", {}).items()},
                   d.get("residual_feature"))


#: without a gyro, the least spread of the lean over its noise a trusted fit needs
SNR_NO_GYRO = 4.0
DEADBAND_FRACTION = 0.1  # a command this small of its limit may not turn a geared motor
FEATURE_RATIO = 3.0   # a feature stands out when its part of the residual is 3x the rest


def residual_feature(res: np.ndarray, torque: np.ndarray, t: np.ndarray,
                     limit: float | None) -> str | None:
    """What the held-out lean residuals (segments, ticks; in noise units) show most,
    when it stands out: growth along the segments (the predictions diverge: the unstable
    mode runs off, a sign, scale or frame the model gets wrong), saturation (the residual
    is larger where the torque sits at its limit), a dead band (larger where the command
    is small), or a trend (the segments' mean residual drifts over the log); a misfit
    that none of these explains is said to be one. ``torque`` (segments, ticks) and
    ``t`` (segments,) the segments' start times; ``limit`` the torque's limit in its
    unit, if known."""
    if res.size == 0:
        return None
    r2 = res**2
    n = res.shape[1]
    early = float(np.sqrt(np.mean(r2[:, : max(1, n // 4)])))
    late = float(np.sqrt(np.mean(r2[:, -max(1, n // 4):])))
    # residuals in noise units: a hundred times the noise at a segment's end is a run-off
    if late > FEATURE_RATIO * max(early, 1e-12) and late > 100:
        return (f"the predictions diverge along the segments (the residual grows "
                f"{late / max(early, 1e-12):.3g}x from a segment's start to its end): the "
                "unstable mode runs off, as with a torque whose sign, scale or frame the "
                "model gets wrong")
    cap = limit if limit else float(np.nanmax(np.abs(torque)))
    size = np.abs(torque[:, : res.shape[1]])

    def larger_on(mask: np.ndarray) -> float | None:
        """How many times the RMS residual on ``mask`` is the rest's, when it stands out
        (and the mask holds 1 to 90 % of the ticks)."""
        if not 0.01 < mask.mean() < 0.9:
            return None
        ratio = float(np.sqrt(np.mean(r2[mask])) / np.sqrt(np.mean(r2[~mask])))
        return ratio if ratio > FEATURE_RATIO else None

    sat = size >= 0.98 * cap
    if (ratio := larger_on(sat)) is not None:
        return (f"saturation: the residual is {ratio:.3g}x larger where the torque "
                f"sits at its limit ({sat.mean():.0%} of the ticks)")
    small = size < DEADBAND_FRACTION * cap
    if (ratio := larger_on(small)) is not None:
        return (f"a dead band or stiction: the residual is {ratio:.3g}x larger where "
                f"the command is small (under {DEADBAND_FRACTION:.0%} of its limit, "
                f"{small.mean():.0%} of the ticks): the motors barely turn for small "
                "commands, which the model takes as torque")
    means = res.mean(axis=1)
    if means.size >= 6 and np.std(t) > 0:
        slope, icpt = np.polyfit(t, means, 1)
        trend = slope * (t - t.mean())
        if np.std(trend) > FEATURE_RATIO * np.std(means - trend - icpt + np.mean(means)) \
                and abs(np.std(trend)) > 1:
            return ("a trend: the segments' mean lean residual drifts over the log (a lean "
                    "offset or gyro bias that changes, a slope, a battery running down)")
    if early > 3 or late > 3:  # misfit that no single feature explains: say so, and how
        return (f"none stands out (no run-off, saturation, dead band or trend; the residual "
                f"is {early:.3g}x the noise at a segment's start and {late:.3g}x at its "
                "end): dynamics the planar model lacks (a flexible body, slip, the motors' "
                "own lag) or noise levels the profile understates")
    return None


@dataclass(frozen=True)
class VerdictCheck:
    """One check of the verdict; ``why`` says what failed."""

    check: str
    passed: bool
    why: str | None = None

    def to_dict(self) -> dict[str, Any]:
        """The JSON entry (``why`` only when failed)."""
        return {"check": self.check, "passed": self.passed,
                **({} if self.why is None else {"why": self.why})}


@dataclass(frozen=True)
class Verdict:
    """Whether the identification can be trusted, check by check."""

    checks: tuple[VerdictCheck, ...]

    @property
    def trustworthy(self) -> bool:
        """Every check passed."""
        return all(c.passed for c in self.checks)

    @property
    def reasons(self) -> list[str]:
        """``"check: why"`` for each failed check."""
        return [f"{c.check}: {c.why}" for c in self.checks if not c.passed]

    def to_dict(self) -> dict[str, Any]:
        """The JSON entry."""
        return {"trustworthy": self.trustworthy, "checks": [c.to_dict() for c in self.checks],
                "reasons": self.reasons}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Verdict:
        """From the JSON entry (its ``trustworthy`` and ``reasons`` follow from the
        checks)."""
        return cls(tuple(VerdictCheck(str(c["check"]), bool(c["passed"]), c.get("why"))
                         for c in d.get("checks", [])))


def logs_truth(logs: Any) -> dict[str, float] | None:
    """The lumped constants every log carries as its truth (synthetic logs, in N·m units),
    when they all carry the same; None otherwise (real logs, different bodies, a torque
    logged as a command of unknown scale)."""
    truths = []
    for log in logs:
        attrs = getattr(log, "attrs", {}) or {}
        lumped = (attrs.get("truth") or {}).get("lumped")
        if lumped is None or attrs.get("torque_unit", "N*m") == "command":
            return None
        truths.append({n: float(lumped[n]) for n in NAMES if n in lumped})
    if not truths or any(t != truths[0] for t in truths):
        return None
    return truths[0]


def lopsided(e: Estimate) -> bool:
    """The interval is missing, or one side is over LOPSIDED_MAX times the other."""
    if e.ci95 is None:
        return True
    lo, hi = e.value - e.ci95[0], e.ci95[1] - e.value
    short, long = sorted((lo, hi))
    return not (np.isfinite(long) and long <= LOPSIDED_MAX * short)


def verdict(planes: dict[str, PlaneFit], physical: Body, checks: EpsBetaCheck,
            validation: dict[str, Validation] | None = None,
            odometry: dict[str, str] | None = None,
            lean_snr: float | None = None) -> Verdict:
    """Whether an identification can be trusted, check by check.

    Per plane: the fit moved from its start by more than MOVED_MIN_STD of a standard
    deviation in some constant (noise alone moves a converged fit by about one; a fit
    that stays put did not fit, whatever a fixed tolerance says); the bootstrap centres
    on the estimate (an interval whose one side is more than LOPSIDED_MAX times the
    other: the replicates disagree with the fit); the curvature is well conditioned;
    every constant is known to better than ±50 %; the held-out prediction explains the
    data. Combined: a physically valid body (m_b, l_b, I_b > 0) and ε/β consistent with
    g/r_w by a test a huge interval cannot pass (the interval must also be tighter than
    ±10 %). ``odometry``: per log of a mouse robot whose motion pins its sensors'
    relative scales, the axes whose CPIs do not fit it ("" when all fit); a mismatched
    CPI set biases every constant, so it fails the verdict. ``lean_snr``: for a log
    without a gyro, the lean's spread over its noise in the weaker plane; below
    SNR_NO_GYRO the controller's feedback of the lean noise into the torque biases the
    constants by more than their intervals show (on synthetic logs 1-2.5 std low at
    30-120 s), so it fails the verdict."""
    items: list[VerdictCheck] = []

    def check(name: str, ok: bool, why: str) -> None:
        items.append(VerdictCheck(name, bool(ok), None if ok else why))

    for k, pl in planes.items():
        vals = np.array([pl[n].value for n in NAMES])
        stds = np.array([pl[n].std if pl[n].std else np.nan for n in NAMES])
        start = np.asarray(pl.start.values or vals * np.nan, float)
        with np.errstate(all="ignore"):
            moved_std = np.abs(vals - start) / stds
        moved = float(np.nanmax(moved_std)) if np.isfinite(moved_std).any() else np.inf
        rel = float(np.nanmax(np.abs(vals / start - 1))) if np.isfinite(start).all() \
            and np.all(start != 0) else np.nan
        check(f"plane {k}: moved from its start", moved > MOVED_MIN_STD,
              f"the estimate is {moved:.2g} std from the starting guess at most (changed by "
              f"{rel:.1e}; noise alone moves a fit about 1 std): the fit did not move, so "
              "its values are the start's, not the log's")
        skewed = [n for n in NAMES if lopsided(pl[n])]
        check(f"plane {k}: the bootstrap centres on the estimate", not skewed,
              f"{', '.join(skewed)}: the interval's one side is over {LOPSIDED_MAX:g}x the "
              "other (the bootstrap replicates disagree with the fit: a constant the log "
              "barely determines, or a fit that did not converge)")
        cond = pl.condition
        check(f"plane {k}: well-conditioned curvature", np.isfinite(cond) and cond < CONDITION_MAX,
              f"condition number {cond:.3g} (at most {CONDITION_MAX:.0e}): the data do not "
              "separate the constants")
        vague = [n for n, e in ((n, pl[n]) for n in NAMES)
                 if e.std is None or not abs(e.std) < RELATIVE_STD_MAX * abs(e.value)]
        check(f"plane {k}: constants identified", not vague,
              f"{', '.join(vague)} known to worse than ±{RELATIVE_STD_MAX:.0%}")
        v = (validation or {}).get(k)
        if v is not None and v.segments > 0:
            res = {n: r for n, r in v.residual_over_noise.items() if n in ("lean", "gyro")}
            worst = max(res.values(), default=0.0)
            nrmse = v.nrmse_lean if v.nrmse_lean is not None else float("inf")
            check(f"plane {k}: the held-out prediction explains the data",
                  nrmse <= NRMSE_MAX and worst <= RESIDUAL_MAX,
                  f"on {v.segments} held-out segments the lean's NRMSE is {nrmse:.3g} (at "
                  f"most {NRMSE_MAX:g}) and the residuals are "
                  + ", ".join(f"{n} {r:.3g}x" for n, r in res.items())
                  + f" the assumed noise (at most {RESIDUAL_MAX:g}x): the model does not "
                  "explain this log" + (f"; the residual's largest feature: "
                                        f"{v.residual_feature}" if v.residual_feature else ""))
    if odometry:
        off = {src: why for src, why in odometry.items() if why}
        check("the odometry's CPIs fit the logs", not off,
              "; ".join(f"{src}: the sensors agree only with {why}"
                        for src, why in off.items())
              + ": a calibration made from other sensors, or none for uncalibrated ones "
              "(the wheel angle is then scaled wrong and biases every constant)")
    if lean_snr is not None:
        check("without a gyro, the lean moves well above its noise", lean_snr >= SNR_NO_GYRO,
              f"the lean moves {lean_snr:.2g}x its noise in the weaker plane (at least "
              f"{SNR_NO_GYRO:g}x without a gyro): the controller feeds the lean's noise "
              "into the torque, and with rates derived from the noisy lean that biases the "
              "constants beyond their intervals; log the gyro, or excite the robot more "
              "(a larger torque dither, pushes)")
    body = physical.values()
    bad = [n for n, v in body.items() if not (np.isfinite(v) and v > 0)]
    check("physically valid body", not bad,
          f"{', '.join(f'{n} = {body[n]:.4g}' for n in bad)}: not a body (check the torque's "
          "units and sign, and the ball's mass, inertia and radius in the profile)")
    ratio, std, outcome = checks.eps_over_beta, checks.eps_over_beta_std, checks.outcome
    check("eps/beta consistent with g/r_w", outcome == "consistent",
          f"eps/beta = {ratio:.4g} ± {std:.3g} against g/r_w = {checks.g_over_r_w:.4g}"
          + {"not consistent": f" ({abs(ratio - checks.g_over_r_w) / std:.3g} std off: the "
                               "lumped constants break the physics they must obey)",
             "cannot tell": f" (the interval is wider than ±{EPS_BETA_STD_MAX:.0%}, so the "
                            "test cannot tell)"}.get(outcome, ""))
    return Verdict(tuple(items))


def constant_units(command: bool = False) -> dict[str, str]:
    """The lumped constants' units: the torque's unit times s² per radian for alpha,
    beta and gamma (kg·m² when the torque is in N·m), the torque's unit for eps (its
    lean's gravity torque); ``command``: a torque logged in command units ("unit")."""
    t = "unit" if command else "N·m"
    inertia = "unit·s²" if command else "kg·m²"
    return {"alpha": inertia, "beta": inertia, "gamma": inertia, "eps": t}


@dataclass(frozen=True)
class IdentificationResult(Result):
    """The identified constants (``ballbot.params/1``): per plane and combined, the body's
    physical parameters, the ε/β check, the held-out validation, warnings and the
    verdict; ``inputs`` and ``manifest`` are provenance, written when set (the command
    line sets them, so :meth:`save` writes its bytes).

    A file without a verdict (written before there was one) gets it computed on load.
    """

    planes: dict[str, PlaneFit]
    combined: dict[str, ConstantEstimate]
    physical: Body
    checks: EpsBetaCheck
    validation: dict[str, Validation]
    verdict: Verdict
    warnings: list[str] = field(default_factory=list)
    inputs: list[dict[str, Any]] | None = field(default=None, compare=False)
    manifest: dict[str, Any] | None = field(default=None, compare=False)
    #: the actuation's command-to-effect delay, seconds (when estimated): combined, and
    #: per plane
    delay: dict[str, Estimate] | None = None

    schema = SCHEMA

    @property
    def units(self) -> dict[str, str]:
        """The lumped constants' units (:func:`constant_units`): per command unit when
        the torque was logged in command units (a torque scale was inferred)."""
        return constant_units(command=self.physical.torque_scale is not None)

    def estimate(self, name: str, plane: str | None = None) -> ConstantEstimate:
        """Constant ``name`` (``alpha``, ``mu_v``...) combined, or of ``plane`` (x, y)."""
        return self.combined[name] if plane is None else self.planes[plane][name]

    @property
    def trustworthy(self) -> bool:
        """Whether the fit passed every check of :attr:`verdict`."""
        return self.verdict.trustworthy

    @property
    def friction(self) -> bool:
        """Whether viscous and Coulomb friction were fitted."""
        return "mu_v" in self.combined

    def plant_values(self) -> dict[str, float]:
        """The identified plant as physical parameters for the simulator, the controller
        analysis and the tuning: ``m_b``, ``l_b``, ``I_b``, and for a voltage drive its
        back-EMF damping as ``mu_v`` (it acts as viscous friction does)."""
        out = dict(self.physical.values())
        if self.physical.back_emf is not None:
            out["mu_v"] = self.physical.back_emf.value
        bad = [f"{k} = {v:.4g}" for k, v in out.items()
               if not math.isfinite(v) or (v < 0 if k == "mu_v" else v <= 0)]
        if bad:
            raise ConfigError(f"the identified plant is not a body ({', '.join(bad)}): it "
                              "cannot be simulated or tuned on; identify again, or weigh the "
                              "body and measure the ball (see the result's verdict)")
        return out

    def lumped(self) -> np.ndarray:
        """The combined ``(alpha, beta, gamma, eps)`` estimates."""
        return np.array([self.combined[n].value for n in NAMES])

    def against_truth(self, truth: dict[str, float]) -> dict[str, dict[str, float | None]]:
        """Each combined constant beside a known truth (synthetic logs): the truth, the
        relative error and the error in standard deviations (None without a std)."""
        out: dict[str, dict[str, float | None]] = {}
        for n in NAMES:
            if n not in truth:
                continue
            e, true = self.combined[n], float(truth[n])
            out[n] = {"truth": true, "relative_error": e.value / true - 1 if true else None,
                      "z": (e.value - true) / e.std if e.std else None}
        return out

    def to_dict(self) -> dict[str, Any]:
        """The result as ``ballbot.params/1`` JSON data."""
        return {"schema": SCHEMA, "planes": {k: p.to_dict() for k, p in self.planes.items()},
                "combined": {n: e.to_dict() for n, e in self.combined.items()},
                "physical": self.physical.to_dict(), "checks": self.checks.to_dict(),
                "validation": {k: v.to_dict() for k, v in self.validation.items()},
                "warnings": self.warnings, "verdict": self.verdict.to_dict(),
                **({"delay_s": {k: e.to_dict() for k, e in self.delay.items()}}
                   if self.delay is not None else {}),
                **({"inputs": self.inputs} if self.inputs is not None else {}),
                **({"manifest": self.manifest} if self.manifest is not None else {})}

    @classmethod
    def _from_dict(cls, d: dict[str, Any]) -> IdentificationResult:
        comb = d["combined"]
        planes = {k: PlaneFit.from_dict(v) for k, v in d["planes"].items()}
        body, checks = Body.from_dict(d["physical"]), EpsBetaCheck.from_dict(d["checks"])
        return cls(planes, {n: ConstantEstimate.from_dict(comb[n])
                            for n in (*NAMES, *(f for f in FRICTION_NAMES if f in comb))},
                   body, checks,
                   {k: Validation.from_dict(v) for k, v in d.get("validation", {}).items()},
                   Verdict.from_dict(d["verdict"]) if d.get("verdict")
                   else verdict(planes, body, checks, {
                       k: Validation.from_dict(v) for k, v in d.get("validation", {}).items()}),
                   [str(w) for w in d.get("warnings", [])], d.get("inputs"), d.get("manifest"),
                   {k: Estimate.from_dict(v) for k, v in d["delay_s"].items()}
                   if d.get("delay_s") else None)

    def plot(self, ax: Any = None) -> Any:
        """Each constant per plane and combined with its 95 % interval, relative to the
        combined value (the planes should agree within their intervals)."""
        from matplotlib.figure import Figure

        fig = ax.figure if ax is not None else Figure(figsize=(7, 3.5), layout="constrained")
        ax = ax if ax is not None else fig.subplots()
        names = list(self.combined)
        rows = [("combined", self.combined),
                *((f"plane {k}", v.constants) for k, v in self.planes.items())]
        ref = np.array([self.combined[n].value for n in names])
        scale = np.where(np.abs(ref) > 0, np.abs(ref), 1.0)
        for j, (label, est) in enumerate(rows):
            x = np.arange(len(names)) + (j - 1) * 0.22
            v = np.array([est[n].value for n in names], float)
            ci = [est[n].ci95 or (np.nan, np.nan) for n in names]
            lo, hi = np.array(ci, float).T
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

    def _repr_html_(self) -> str:
        """How a notebook shows it: the combined constants with their intervals and
        units (a constant known to worse than 100 % as "not identified"), the ε/β check
        and the verdict with its failed checks."""
        import html

        units = self.units
        rows = []
        for n, e in self.combined.items():
            rel = e.relative_std
            known = ("not identified" if rel is None or not math.isfinite(rel) or rel > 1
                     else f"{100 * rel:.2g} %")
            ci = "-" if e.ci95 is None else f"[{e.ci95[0]:.5g}, {e.ci95[1]:.5g}]"
            rows.append(f"<tr><td>{html.escape(n)}</td><td>{e.value:.6g}</td>"
                        f"<td>{'-' if e.std is None else format(e.std, '.3g')}</td>"
                        f"<td>{ci}</td><td>{html.escape(units.get(n, ''))}</td>"
                        f"<td>{known}</td></tr>")
        c = self.checks
        verdict = ("<p style='color:#070'><b>trustworthy</b>: every check passed</p>"
                   if self.trustworthy else "<p style='color:#b00'><b>NOT trustworthy</b>:"
                   "</p><ul>" + "".join(f"<li>{html.escape(r)}</li>"
                                        for r in self.verdict.reasons) + "</ul>")
        return (f"<p><b>IdentificationResult ({html.escape(self.schema or '')})</b></p>"
                "<table><tr><th>constant</th><th>value</th><th>std</th><th>95 % interval"
                "</th><th>unit</th><th>relative std</th></tr>" + "".join(rows) + "</table>"
                f"<p>ε/β {c.eps_over_beta:.4g} ± {c.eps_over_beta_std:.3g} against g/r_w "
                f"{c.g_over_r_w:.4g}: {html.escape(c.outcome)}</p>" + verdict)

    def to_frame(self) -> pd.DataFrame:
        """One row per estimate (combined, plane x, plane y) and constant: value, standard
        deviation and 95 % interval."""
        tables = (("combined", self.combined),
                  *((k, v.constants) for k, v in self.planes.items()))
        return pd.DataFrame([{"estimate": k, "param": n, "value": e.value, "std": e.std,
                              "ci95_low": None if e.ci95 is None else e.ci95[0],
                              "ci95_high": None if e.ci95 is None else e.ci95[1]}
                             for k, table in tables for n, e in table.items()])

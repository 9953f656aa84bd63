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

from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace
from typing import Any

import numpy as np
import pandas as pd

from ..errors import ConfigError, FitError, IdentificationWarning, InputError, SimulationError
from ..estimator import Estimator, learned
from ..io.ingest.logs import rate_differs
from ..limits import check_memory, finite_number
from ..model import PlanarParams, body_from_lumped, kernels
from ..profiles import Profile, resolve_profile
from ..results.base import Estimate
from ..results.calibration import cpi_uncertainty
from .data import PlaneData, plane_data
from .delay import MAX_TICKS as DELAY_MAX_TICKS
from .delay import DelayScan, scan, shifted
from .delay import common as delay_common
from .equation import equation_error
from .kalman import refine
from .result import (
    FRICTION_NAMES,
    NAMES,
    RESIDUAL_MAX,
    SNR_NO_GYRO,
    Body,
    EpsBetaCheck,
    IdentificationResult,
    PlaneFit,
    SensorBias,
    StartChoice,
    TorqueScale,
    Validation,
    constant_estimates,
    estimate_about,
    interval_about,
    lopsided,
    residual_feature,
    verdict,
)
from .shooting import (
    N_LUMPED,
    Friction,
    ShootingFit,
    fit,
    fixed_constant_residuals,
    friction_terms,
    profiled_cost,
    segments,
)

BOOTSTRAP_MAX = 100_000
#: the fits: "kalman", the prediction-error fit with a Kalman predictor started from the
#: multiple-shooting fit; "shooting", that fit alone; "auto" (the default): "kalman" when
#: the lean rate is measured (a gyro) and the compiled kernels are installed, else
#: "shooting" (without the rate the Kalman predictor's noise model leaves a bias of
#: about half a std on long synthetic logs, more than the shooting fit's; without numba
#: its filter is a Python loop, some minutes a minute of log)
METHODS = ("auto", "kalman", "shooting")
#: the Kalman fit stands only within this many of the shooting fit's std of it
KALMAN_MOVE_MAX = 5.0
SEGMENT_MAX_S = 10.0
# automatic segment length: this many unstable time constants of the starting model
# (shorter segments leave the segment states to the noise the controller feeds back, a
# bias of several std on synthetic logs; longer ones let the unstable mode amplify model
# error), within these bounds and at least SEGMENTS_MIN segments per plane
SEGMENT_TAUS = 4.0
SEGMENT_AUTO_MIN_S = 0.2
SEGMENT_AUTO_MAX_S = 2.0
SEGMENTS_MIN = 12
SEGMENT_SHORTER = 0.7    # the fitted model's length replaces the profile's below this


def combine_planes(fits: list[ShootingFit]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The planes' inverse-covariance weighted mean (independent data): value,
    replicates (the same mean of the planes' independent replicates) and Jacobian
    covariance. A plane whose bootstrap left the finite numbers (replicates that
    diverged) carries no weight; when no plane has a finite one, the plain mean, with
    replicates of not-a-number (the constants are then not identified)."""
    usable = [f for f in fits if np.all(np.isfinite(f.cov)) and np.all(np.isfinite(f.boot))]
    if not usable:
        value = np.mean([f.params for f in fits], axis=0)
        return value, np.full_like(fits[0].boot, np.nan), np.full_like(fits[0].cov, np.nan)
    infos = [np.linalg.pinv(f.cov) for f in usable]
    cov_mean = np.linalg.pinv(sum(infos))
    mats = [cov_mean @ i for i in infos]
    value = sum(m @ f.params for m, f in zip(mats, usable, strict=True))
    boot = sum(f.boot @ m.T for m, f in zip(mats, usable, strict=True))
    naive = [f.cov_naive for f in usable if np.all(np.isfinite(f.cov_naive))]
    cov_naive = (np.linalg.pinv(sum(np.linalg.pinv(c) for c in naive)) if naive
                 else np.full_like(usable[0].cov, np.nan))
    return np.asarray(value), np.asarray(boot), cov_naive


class PlanarIdentifier(Estimator):
    """Estimate the planar model's lumped constants (α, β, γ, ε) per plane and combined,
    with bootstrap intervals and a verdict (scikit-learn style).

    >>> from ballbot_analysis import profiles, sim
    >>> simbot = profiles.load("simbot")
    >>> log = sim.simulate("identification", simbot, seed=1, duration=20,
    ...                    cpi_true=simbot.odometry.cpi())   # calibrated mouse sensors
    >>> res = PlanarIdentifier(bootstrap=200).fit([log]).result_
    >>> res.trustworthy
    True
    >>> truth = log.attrs["truth"]["lumped"]
    >>> alpha = res.estimate("alpha")
    >>> abs(alpha.value / truth["alpha"] - 1) < 0.03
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
    delay : bool
        Also estimate the actuation's command-to-effect delay (0 to 8 ticks, with a
        bootstrap interval); the constants are then fitted at that delay.
    method : {"auto", "kalman", "shooting"}
        ``"kalman"``: the multiple-shooting fit, then the prediction-error fit with a
        Kalman predictor from there (consistent under the controller's feedback of the
        noise, and narrower intervals); ``"shooting"``: the multiple-shooting fit alone;
        ``"auto"``: ``"kalman"`` when the logs have a gyro and numba is installed (the
        ``fast`` extra), else ``"shooting"`` (a warning says so when only numba is
        missing).

    Warnings recorded in the result are also raised as
    :class:`~ballbot_analysis.errors.IdentificationWarning`.
    """

    result_ = learned("the IdentificationResult")
    params_ = learned("the combined constants (alpha, beta, gamma, eps[, mu_v, mu_c])")
    cov_ = learned("their bootstrap covariance")
    fits_ = learned("the per-plane shooting fits")

    def __init__(self, profile: Profile | str | None = None, segment_s: float | None = None,
                 holdout_every: int = 5, sigma: Sequence[float] | None = None,
                 condition_warn: float = 1e4, rel_std_warn: float = 0.05,
                 residual_warn: float = 1.1,
                 friction: bool = False, sensor_bias: bool = True,
                 bootstrap: int = 2000, seed: int = 0, delay: bool = False,
                 method: str = "auto") -> None:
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
        self.delay = delay
        self.method = method

    def fit(self, logs: Sequence[pd.DataFrame], calibration: Any = None,
            progress: Callable[[int, int, str], None] | None = None) -> PlanarIdentifier:
        """Fit the constants to ``logs`` (canonical logs); ``calibration``: CPI / yaw
        calibrations (objects or JSON paths) of mouse odometry; ``progress(done, total,
        what)`` is told each stage (a plane's fit with its bootstrap, its validation, the
        combination), from the planes' threads."""
        say = progress or (lambda done, total, what: None)
        if not logs:  # before the profile: "no logs" says more than "no robot named"
            raise InputError("identification: expected at least one log, found none")
        prof = resolve_profile(self.profile, logs)
        lean_sigma = max(prof.imu.lean_noise, np.deg2rad(0.01))
        # rates derived from the angles (no gyro) are a smoothed function of the lean, not
        # a measurement: fitted as one they bias the constants (their noise is the lean's,
        # spread over the neighbouring ticks and fed back by the controller), so their
        # channel is left out (an infinite noise level) and the lean carries the fit
        gains = [d.get("noise_gain_per_s_median") or 0.0 for log in logs
                 for d in (log.attrs.get("derived") or {}).values()]
        gyro_sigma = np.inf if gains else max(prof.imu.gyro_noise, np.deg2rad(0.01))
        self._derived_sources = {str(log.attrs.get("source", "log")) for log in logs
                                 if log.attrs.get("derived")}
        sigma = np.asarray(self.sigma, float) if self.sigma is not None else np.array([
            1.5e-4, lean_sigma, gyro_sigma])
        if sigma.shape != (3,) or not (np.all(np.isfinite(sigma[:2])) and np.all(sigma > 0)):
            raise ConfigError("sigma: expected three positive noise levels (wheel angle rad, "
                              f"lean rad, lean rate rad/s), found {sigma.tolist()}")
        if self.method not in METHODS:
            raise ConfigError(f"method: expected one of {', '.join(METHODS)}, found "
                              f"{self.method!r}")
        if not 50 <= self.bootstrap <= BOOTSTRAP_MAX:
            raise ConfigError(f"bootstrap: expected 50 to "
                              f"{BOOTSTRAP_MAX} replicates, found {self.bootstrap}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) \
                or self.seed < 0:
            raise ConfigError(f"seed: expected a whole number of at least 0, "
                              f"found {self.seed!r}")
        if self.segment_s is not None:
            seg_s = finite_number(self.segment_s, "segment_s (seconds)",
                                  positive=True)
        else:
            seg_s = SEGMENT_AUTO_MIN_S
        if seg_s > SEGMENT_MAX_S:
            raise ConfigError(f"segment_s: expected at most {SEGMENT_MAX_S} "
                              f"s (the model drifts over longer open-loop segments), found "
                              f"{seg_s:g}")
        ticks = sum(len(log) for log in logs)
        # each replicate keeps a weight per segment and a few constants per plane
        check_memory(self.bootstrap * (ticks / max(seg_s * 50, 1) + 16) * 8.0 * 4,
                     f"{self.bootstrap} bootstrap replicates over {ticks} ticks",
                     "use fewer bootstrap replicates")
        # what the mouse sensors' CPIs are not known to (a calibrated axis its own std):
        # a systematic error of the wheel angle the intervals carry
        cpi_tol = (cpi_uncertainty(prof, calibration) if prof.odometry.type == "mouse"
                   else np.zeros(0))
        per_plane: dict[str, list[PlaneData]] = {"x": [], "y": []}
        for log in logs:
            for k, d in plane_data(log, prof, calibration,
                                   cpi_sensitivity=bool(np.any(cpi_tol > 0))).items():
                per_plane[k].append(d)
        units = {str(log.attrs.get("torque_unit", "N*m")) for log in logs}
        if len(units) > 1:
            raise InputError("identification: the logs mix torque in N·m and in command units "
                             f"({', '.join(sorted(units))}); fit them separately")
        command = units == {"command"}
        warnings: list[str] = []
        pp = PlanarParams.from_profile(prof)
        p0 = np.array(pp.lumped(), float)
        p0_si = p0.copy()
        k_prior = 1.0
        names: tuple[str, ...] = NAMES
        # a voltage (duty) drive: the command's torque falls with the wheels' speed, a
        # damping on the ball's rolling relative to the body, fitted as the viscous term
        voltage = getattr(prof.drive, "command", "torque") == "voltage"
        # a known back-EMF (drive.back_emf) is held, not fitted, when the torque is in
        # N·m: in command units its value per unit rests on the scale the fit is after
        emf_known = voltage and getattr(prof.drive, "back_emf", None) is not None
        if emf_known and command:
            warnings.append(
                "drive.back_emf is fitted, not held: the logs' torque is in command units "
                "with no source.command_scale, so a damping in N·m·s/rad has no value per "
                "command unit until the scale is known; declare source.command_scale to "
                "hold it")
        hold = emf_known and not command
        self._fric: Friction = True if self.friction else (
            "viscous" if voltage and not hold else False)
        self._emf_held = hold and not self.friction
        if not command and (pp.mu_v or pp.mu_c):  # known friction: held where not fitted
            per_plane = {k: [replace(d, known_friction=(pp.mu_v, pp.mu_c)) for d in v]
                         for k, v in per_plane.items()}
        n_f = friction_terms(self._fric)
        if n_f:
            p0 = np.r_[p0, pp.mu_v, pp.mu_c][:len(NAMES) + n_f]
            names = NAMES + FRICTION_NAMES[:n_f]
        fits: dict[str, ShootingFit] = {}
        starts: dict[str, StartChoice] = {}
        skipped: dict[str, int] = {}
        val: dict[str, Validation] = {}
        if command:  # start from the profile's constants in command units
            k_prior = self._command_scale_prior(per_plane["x"], p0)
            p0 = p0 / k_prior
        if self.segment_s is None:
            seg_s = self._auto_segment(p0, per_plane)
        # the torque's limit in the logs' unit (the saturation diagnosis)
        limit = (prof.source.command_limit if command else prof.controller.torque_max) or None

        def one_plane(i: int, k: str) -> tuple[int, StartChoice, ShootingFit, Validation,
                                                list[str], float]:
            data = delay_common(per_plane[k]) if self.delay else per_plane[k]

            def cut(seg: float) -> tuple[Any, list[np.ndarray], Any]:
                all_seg = segments(data, seg)
                keep = [np.arange(s.size) % self.holdout_every != 0 for s in all_seg.starts]
                train = segments(data, seg, keep)
                if train.count < 8:
                    gaps = (f" ({all_seg.skipped} more contain gaps)" if all_seg.skipped
                            else "")
                    raise InputError(f"identification: plane {k}: only {train.count} "
                                     f"training segments of {seg:.3g} s{gaps}; a longer "
                                     "log is needed")
                return all_seg, keep, train

            auto = self.segment_s is None
            # automatic: a first fit on two time constants of the profile's model (a short
            # segment's cost is nearly quadratic, so a far-off profile still converges),
            # then the profile's four, or four of the fitted constants' own when clearly
            # shorter
            seg_k = max(SEGMENT_AUTO_MIN_S, seg_s / 2) if auto else seg_s
            all_seg, keep, train = cut(seg_k)
            say(len(stage), total, f"plane {k}: fitting {train.count} segments, then "
                f"{self.bootstrap} bootstrap replicates")
            start, choice = self._start(data, train, p0, prof.ball.radius, sigma)
            if auto:
                # fitted on the short segments, the constants' own time constant: the
                # profile's length stands unless the log's is clearly shorter (a far-off
                # profile, whose four time constants would let the unstable mode run off)
                start = self._refit(train, start, prof.ball.radius, sigma)
                own = self._auto_segment(start, {k: data})
                seg_k = own if own < SEGMENT_SHORTER * seg_s else seg_s
                all_seg, keep, train = cut(seg_k)
            else:
                start = self._best_start(data, keep, seg_k, train, start, prof.ball.radius,
                                         sigma)
            if self.delay:
                say(len(stage), total, f"plane {k}: fitting every delay from 0 to "
                    f"{DELAY_MAX_TICKS} ticks")
                scans[k] = self._delay_scan(data, keep, seg_k, start, prof.ball.radius,
                                            sigma, self.seed + i)
                data = [shifted(d, scans[k].ticks, prepared=True) for d in data]
                train = segments(data, seg_k, keep)
            f = fit(train, start, prof.ball.radius, sigma, friction=self._fric,
                    bootstrap=self.bootstrap, seed=self.seed + i, sensor_bias=self.sensor_bias,
                    cpi_tolerance=cpi_tol, cpi_seed=self.seed)
            if use_kalman:
                say(len(stage), total, f"plane {k}: the Kalman predictor's fit")
                try:
                    f = self._refined(k, f, refine(
                        train, f, prof.ball.radius, sigma, friction=self._fric,
                        bootstrap=self.bootstrap, seed=self.seed + i, cpi_seed=self.seed),
                        kalman_failed)
                except FitError as exc:
                    kalman_failed[k] = f"plane {k}: {exc}; the multiple-shooting fit stands"
            stage.append(k)
            say(len(stage), total, f"plane {k}: fitted; validating on held-out segments")
            held = segments(data, seg_k, [~m for m in keep])
            v = self._validate(held, f.params, prof.ball.radius, sigma, f.bias, limit)
            stage.append(k)
            say(len(stage), total, f"plane {k}: validated")
            return (all_seg.skipped, choice, f, v,
                    self._excitation_warnings(k, f, seg_k) + self._residual_warnings(
                        k, v, prof, bool(command)), seg_k)

        stage: list[str] = []  # stages done, appended from the planes' threads
        # per plane, why the shooting fit stands (the planes' threads end in any order:
        # the warnings follow the planes' order)
        kalman_failed: dict[str, str] = {}
        # auto: the Kalman fit for logs with a gyro, when the compiled kernels are there
        # (numpy's filter is a Python loop over the ticks: a 60-s log's fit takes
        # minutes, against seconds compiled)
        gyro = bool(np.isfinite(sigma[2]))
        use_kalman = self.method == "kalman" or (self.method == "auto" and gyro
                                                 and kernels.enabled())
        if self.method == "auto" and gyro and not use_kalman:
            warnings.append(
                "the multiple-shooting fit stands: the Kalman predictor's fit (intervals "
                "about half as wide on logs with a gyro) runs compiled, and numba is not "
                "installed or BALLBOT_NUMBA switches it off; install the fast extra "
                "(pip install 'ballbot-analysis[fast]'), or ask for it anyway with "
                "method='kalman' (identify --method kalman: some minutes a minute of log)")
        scans: dict[str, DelayScan] = {}
        total = 2 * len(per_plane) + 1
        # the planes are independent fits: with the compiled kernels (which release the
        # GIL) one thread each, the same results as one after another; numpy's path is
        # many small operations that hold the GIL, so threads would only slow it
        with ThreadPoolExecutor(max_workers=len(per_plane) if kernels.enabled() else 1
                                ) as pool:
            done = list(pool.map(one_plane, range(len(per_plane)), list(per_plane)))
        seg_used: dict[str, float] = {}
        warnings += [kalman_failed[k] for k in per_plane if k in kalman_failed]
        for k, (n_skipped, choice, f, v, w, seg_k) in zip(per_plane, done, strict=True):
            skipped[k], starts[k], fits[k], val[k], seg_used[k] = n_skipped, choice, f, v, seg_k
            warnings += w
        planes = {k: PlaneFit(constant_estimates(names, f.params, f.boot, f.cov_naive, f.dof),
                              f.n_segments, skipped[k], f.condition, starts[k],
                              self._bias_entries(f, per_plane[k]), seg_used[k], f.method)
                  for k, f in fits.items()}
        value, boot, naive = combine_planes(list(fits.values()))
        cov = np.cov(np.asarray(boot).T)
        combined = constant_estimates(names, np.asarray(value), np.asarray(boot), naive,
                                      sum(f.dof for f in fits.values()))
        self.fits_, self.params_, self.cov_ = fits, np.asarray(value), cov
        scale, k_boot = None, np.ones((np.asarray(boot).shape[0], 1))
        if command:
            scale, reps = self._command_scale(prof, np.asarray(value), np.asarray(boot))
            k_boot = reps[:, None]
            warnings.append(
                "torque in command units with an unknown scale: the constants are per "
                f"command unit; the scale, {scale.value:.4g} ± {scale.std:.2g} N·m per "
                "unit, follows from the ball and the profile's body mass (assumed, not "
                "identified)")
            lo, hi = scale.ci95 if scale.ci95 is not None else (np.nan, np.nan)
            if not (abs(scale.std or np.inf) < 0.5 * abs(scale.value)) or lopsided(scale):
                warnings.append(
                    "the torque scale is not identifiable from this log (its interval "
                    f"[{lo:.3g}, {hi:.3g}] N·m per unit): it rests on the body's and the "
                    "ball's masses, so weigh the body (body.mass) and measure the ball "
                    "(ball.mass, ball.radius, ball.inertia); if the motors' torque per "
                    "command unit is known, declare it as source.command_scale")
        k_val = scale.value if scale else 1.0
        warnings += self._plausibility_warnings(np.asarray(value) * k_val, p0_si, prof)
        snr = self._lean_snr(per_plane, lean_sigma) if gains else None
        if snr is not None:
            warnings.append(self._derived_rates_warning(snr, lean_sigma))
        for log in logs:
            rate = log.attrs.get("measured_rate_hz")
            want = prof.controller.rate
            if rate_differs(rate, want):
                warnings.append(
                    f"{log.attrs.get('source', 'a log')} ticks at {rate:.4g} Hz, the "
                    f"profile's controller.rate is {want:g} Hz: the fit holds each torque "
                    "over its own logged interval, but a re-simulation, the controller's "
                    "analysis and the tuning at the profile's rate would not be this loop; "
                    "set controller.rate")
        physical = self._physical(prof, self.params_ * k_val, np.asarray(boot) * k_boot, scale)
        checks = self._checks(prof, self.params_, np.asarray(boot))
        odometry = self._odometry_checks(logs, prof, calibration)
        warnings += [f"{src}: the odometry does not fit the CPIs used: the sensors agree "
                     f"only with {why}; pass a CPI calibration of these "
                     "sensors (ballbot calibrate cpi)" for src, why in odometry.items() if why]
        if prof.odometry.type == "mouse" and calibration is None and not checks.consistent:
            # the symptom a CPI error leaves: it scales the wheel angle, so alpha, beta and
            # gamma, and not eps (the lean's gravity torque)
            warnings.append("eps/beta does not match g/r_w, and no CPI calibration was "
                            "given: the mouse odometry counted with the profile's CPIs; "
                            "if they are the sensors' nominal values, a CPI off by x % "
                            "scales the wheel angle and biases the constants by about as "
                            "much (alpha, beta and gamma most); calibrate these sensors "
                            "(ballbot calibrate cpi) and pass the calibration")
        self.result_ = IdentificationResult(planes, combined, physical, checks, val,
                                            verdict(planes, physical, checks, val, odometry, snr),
                                            warnings, delay=self._delay_estimates(
                                                scans, per_plane))
        say(total, total, "planes combined, verdict made")
        self._warn(warnings, IdentificationWarning)
        return self

    @staticmethod
    def _refined(plane: str, shoot: ShootingFit, kalman: ShootingFit,
                 notes: dict[str, str]) -> ShootingFit:
        """The Kalman fit, unless it moved a constant further from the shooting fit than
        that fit's own uncertainty allows (KALMAN_MOVE_MAX std; half the value where
        the shooting fit has no finite std): both estimate the same constants from the
        same data, so such a move is a log that holds too little for the filter (it
        then runs off), and the shooting fit stands, with a note in ``notes[plane]``."""
        n = N_LUMPED
        a, b = np.asarray(kalman.params[:n], float), np.asarray(shoot.params[:n], float)
        with np.errstate(all="ignore"):
            std = np.sqrt(np.diag(np.asarray(shoot.cov, float))[:n])
            moved = np.abs(a - b) / std
            rel = np.abs(a / b - 1)
        far = np.where(np.isfinite(moved), moved > KALMAN_MOVE_MAX, ~(rel <= 0.5))
        if np.all(np.isfinite(a)) and not np.any(far):
            return kalman
        i = int(np.nanargmax(np.where(np.isfinite(moved), moved, np.inf)))
        notes[plane] = (f"plane {plane}: the Kalman predictor's fit moved {NAMES[i]} from "
                        f"{b[i]:.4g} to {a[i]:.4g}, beyond {KALMAN_MOVE_MAX:g} std of the "
                        "multiple-shooting fit: this log holds too little for the filter; "
                        "the multiple-shooting fit stands")
        return shoot

    def _point_fit(self, train: Any, start: np.ndarray, r_w: float, sigma: np.ndarray
                   ) -> ShootingFit | None:
        """The fit (no bootstrap) from ``start`` with this identifier's friction and bias
        settings; None when its predictions diverge."""
        try:
            return fit(train, start, r_w, sigma, friction=self._fric, bootstrap=0,
                       sensor_bias=self.sensor_bias)
        except SimulationError:
            return None

    def _refit(self, train: Any, start: np.ndarray, r_w: float, sigma: np.ndarray
               ) -> np.ndarray:
        """The constants fitted (no bootstrap) from ``start``; ``start`` if that diverges."""
        f = self._point_fit(train, start, r_w, sigma)
        return start if f is None else f.params

    def _best_start(self, data: list[PlaneData], keep: list[np.ndarray], seg_s: float,
                    train: Any, start: np.ndarray, r_w: float, sigma: np.ndarray
                    ) -> np.ndarray:
        """The converged constants of the lower-cost fit on the training segments from
        ``start`` and from :meth:`_warm_start` (a long segment's cost has local minima)."""
        best, cost = start, np.inf
        for c in (start, self._warm_start(data, keep, seg_s, start, r_w, sigma)):
            f = self._point_fit(train, c, r_w, sigma)
            if f is not None and f.cost < cost:
                best, cost = f.params, f.cost
        return best

    def _warm_start(self, data: list[PlaneData], keep: list[np.ndarray], seg_s: float,
                    start: np.ndarray, r_w: float, sigma: np.ndarray) -> np.ndarray:
        """The constants fitted on segments half as long: a shorter segment's cost is
        closer to quadratic in the constants, so a fit on the full ones started there does
        not stop in a local minimum as easily (continuation over the segment length). The
        start as given when the short fit fails."""
        half = seg_s / 2
        if half < SEGMENT_AUTO_MIN_S:
            return start
        # the short segments inside the training segments only (held-out data stays out)
        full, every = segments(data, seg_s), segments(data, half)
        inside = []
        for d, s_full, k_full, s_short in zip(data, full.starts, keep, every.starts,
                                              strict=True):
            held = np.zeros(d.t.size + 1, bool)
            for s0 in s_full[~k_full[: s_full.size]]:
                held[s0:s0 + full.n + 1] = True
            inside.append(np.array([not held[s0:s0 + every.n + 1].any() for s0 in s_short],
                                   bool))
        short = segments(data, half, inside)
        return self._refit(short, start, r_w, sigma) if short.count >= 8 else start

    @staticmethod
    def _delay_estimates(scans: dict[str, DelayScan],
                         per_plane: dict[str, list[PlaneData]]) -> dict[str, Estimate] | None:
        """Seconds per plane and combined (one link delays both planes: the inverse-
        variance mean, its replicates the same mean of the planes' replicates)."""
        if not scans:
            return None
        dt = float(np.median([d.dt for data in per_plane.values() for d in data]))
        out = {k: estimate_about(sc.ticks * dt, sc.replicates * dt)
               for k, sc in scans.items()}
        var = np.array([max(np.var(sc.replicates, ddof=1), 1e-6) for sc in scans.values()])
        w = (1 / var) / np.sum(1 / var)
        value = float(sum(wi * sc.ticks for wi, sc in zip(w, scans.values(), strict=True)))
        reps = sum(wi * sc.replicates for wi, sc in zip(w, scans.values(), strict=True))
        out["combined"] = estimate_about(value * dt, np.asarray(reps) * dt)
        return out

    def _delay_scan(self, data: list[PlaneData], keep: list[np.ndarray], seg_s: float,
                    start: np.ndarray, r_w: float, sigma: np.ndarray, seed: int
                    ) -> DelayScan:
        """Every whole-tick delay fitted on the same training segments (see
        :mod:`.delay`)."""
        train0 = segments(data, seg_s, keep)
        logs = np.concatenate([np.full(s.size, j) for j, s in enumerate(train0.starts)])

        def costs(shifted_data: list[PlaneData]) -> np.ndarray:
            tr = segments(shifted_data, seg_s, keep)
            f0 = self._point_fit(tr, start, r_w, sigma)
            if f0 is None:  # this delay's predictions diverge: no candidate
                return np.full(tr.count, np.inf)
            try:
                res, _ = fixed_constant_residuals(tr, f0.params, r_w, sigma, f0.bias)
            except FitError:  # a segment runs off at this delay's constants: no candidate
                return np.full(tr.count, np.inf)
            return 0.5 * np.sum(res**2, axis=(1, 2))

        return scan(data, costs, logs, seed)

    @staticmethod
    def _odometry_checks(logs: Sequence[pd.DataFrame], prof: Profile, calibration: Any
                         ) -> dict[str, str]:
        """Per log of a mouse robot: the axes whose CPIs (the calibration's, else the
        profile's) its own odometry contradicts, with the factor it asks for ("" when
        they fit); logs whose motion cannot tell are left out."""
        if prof.odometry.type != "mouse":
            return {}
        from ..calibration.consistency import odometry_consistency
        from ..results.calibration import effective_cpi

        cpi = effective_cpi(prof, calibration)
        out = {}
        for i, log in enumerate(logs):
            c = odometry_consistency(log, prof, cpi)
            if c is not None and c.determined:
                out[str(log.attrs.get("source", f"log {i + 1}"))] = c.describe()
        return out

    @staticmethod
    def _auto_segment(p0: np.ndarray, per_plane: dict[str, list[PlaneData]]) -> float:
        """SEGMENT_TAUS unstable time constants of the starting constants (the upright
        model's unstable pole, sqrt(alpha eps / det M)), within the bounds, and short
        enough that the shorter plane gives SEGMENTS_MIN segments."""
        a, b, g, e = (float(v) for v in p0[:4])
        det = a * (a + g + 2 * b) - (a + b) ** 2
        tau = np.sqrt(det / (a * e)) if a * e > 0 and det > 0 else 0.25
        seg = float(np.clip(SEGMENT_TAUS * tau, SEGMENT_AUTO_MIN_S, SEGMENT_AUTO_MAX_S))
        usable = min(sum(float(np.sum(d.usable())) * d.dt for d in data)
                     for data in per_plane.values())
        return max(SEGMENT_AUTO_MIN_S, min(seg, usable / SEGMENTS_MIN))

    @staticmethod
    def _lean_snr(per_plane: dict[str, list[PlaneData]], lean_sigma: float) -> float:
        """The lean's spread over its noise level in the weaker plane."""
        return min(float(np.nanstd(np.concatenate([d.phi[d.usable()] for d in data])))
                   for data in per_plane.values()) / lean_sigma

    @staticmethod
    def _derived_rates_warning(snr: float, lean_sigma: float) -> str:
        """How far to trust a fit whose rates were differentiated from the angles: by how
        much the lean moves above its noise (the fit then rests on the lean alone)."""
        head = (f"lean rates derived from the angles (the log has no gyro): they are not "
                "fitted as a measurement, so the fit rests on the lean alone, which moves "
                f"{snr:.1f}× its noise ({np.rad2deg(lean_sigma):.3g}° from the profile) in "
                "the weaker plane; ")
        if snr >= SNR_NO_GYRO:
            return head + ("the intervals are wider for it (on synthetic logs without a gyro "
                           "they held the truth as often as with one)")
        return head + (f"below {SNR_NO_GYRO:g}× the lean barely shows the dynamics and "
                       "the controller's feedback of its noise biases the constants, so the "
                       "fit is not trusted; excite the robot more (torque dither, pushes), "
                       "or log the gyro")

    def _start(self, data: list[PlaneData], train: Any, p0: np.ndarray, r_w: float,
               sigma: np.ndarray) -> tuple[np.ndarray, StartChoice]:
        """The better start, by profiled shooting cost, of the equation-error guess
        (the momentum form; biased toward zero by noise) and the profile's values."""
        guesses = []
        for d in data:
            try:
                guesses.append(equation_error(d, friction=bool(self._fric))[:p0.size])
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
        start = ee if use_ee else p0
        info = StartChoice(dict(zip(NAMES + FRICTION_NAMES, map(float, ee), strict=False)),
                           "equation-error" if use_ee else "profile",
                           float(cost_e) if np.isfinite(cost_e) else None,
                           float(cost_p) if np.isfinite(cost_p) else None,
                           tuple(float(v) for v in np.asarray(start)[:len(NAMES)]))
        if not (use_ee or np.isfinite(cost_p)):
            raise SimulationError("identification: the shooting predictions diverge from "
                                  "both the profile's constants and the equation-error "
                                  f"guess {ee.tolist()}; check the torque sign and units "
                                  "of the log and the profile")
        return start, info

    def _bias_entries(self, f: ShootingFit, data: list[PlaneData]) -> tuple[SensorBias, ...]:
        """Per log: the plane's lean offset and lean-rate (gyro) bias, fitted or not."""
        if not self.sensor_bias:
            return ()
        gyro = not any((d.source in self._derived_sources) for d in data)
        return tuple(SensorBias(d.source, float(np.rad2deg(b[0])), float(np.rad2deg(sd[0])),
                                float(np.rad2deg(b[1])) if gyro else None,
                                float(np.rad2deg(sd[1])) if gyro else None)
                     for d, b, sd in zip(data, f.bias, f.bias_std, strict=True))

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

    def _residual_warnings(self, plane: str, val: Validation, prof: Profile,
                           command: bool = False) -> list[str]:
        """Held-out lean or gyro residuals clearly above the assumed sensor noise: the
        model does not explain the log; the likely causes are those of this robot."""
        ratio = val.residual_over_noise
        high = {k: v for k, v in ratio.items() if k in ("lean", "gyro")
                and v > self.residual_warn}
        if not high:
            return []
        worst = ", ".join(f"{k} {v:.2f}x" for k, v in high.items())
        causes = ["uncalibrated odometry (pass the CPI calibration)"
                  if prof.odometry.type == "mouse" else
                  "a wrong wheel geometry or encoder resolution (drive.zenith, "
                  "drive.wheel_radius, odometry.ticks_per_rev)"]
        if command:
            causes.append("a duty command whose torque falls with the wheels' speed "
                          "(a voltage drive), an actuation delay or saturation")
        causes += ["unmodelled friction (fit it)", "noise levels that the profile understates"]
        return [f"plane {plane}: held-out residuals exceed the assumed noise ({worst}): "
                "the model does not explain this log fully; likely causes: "
                + "; ".join(causes)]

    def _excitation_warnings(self, plane: str, f: ShootingFit, segment_s: float
                             ) -> list[str]:
        """The log does not excite the constants: they are nearly collinear (condition
        number of the column-normalised reduced Jacobian), or simply poorly determined
        (relative standard deviation)."""
        out = []
        if f.condition > self.condition_warn:
            out.append(f"plane {plane}: condition number {f.condition:.3g} > "
                       f"{self.condition_warn:g}: the constants are nearly collinear in this "
                       "log; excite it more (torque dither, pushes)")
        # the sampling part alone (what more data of this excitation shrinks); the CPIs'
        # share is said apart, since only a calibration shrinks it
        var = np.diag(f.cov)[:4]
        cpi = np.clip(np.diag(f.cov_cpi)[:4], 0.0, None)
        rel = np.sqrt(np.clip(var - cpi, 0.0, None)) / np.abs(f.params[:4])
        rel_cpi = np.sqrt(cpi) / np.abs(f.params[:4])
        if np.max(rel_cpi) > 0.1 * self.rel_std_warn:
            parts = ", ".join(f"{n} ±{r:.1%}" for n, r in zip(NAMES, rel_cpi, strict=True))
            out.append(f"plane {plane}: the mouse sensors' CPIs that no calibration measured "
                       f"(odometry.cpi_tolerance) alone make {parts}; a CPI calibration of "
                       "these sensors (ballbot calibrate cpi) removes this part")
        if np.max(rel) > self.rel_std_warn:
            worst = NAMES[int(np.argmax(rel))]
            how = (f"is known only to ±{np.max(rel):.1%}" if np.max(rel) <= 1.0 else
                   "is not identified (its standard deviation exceeds its value)")
            # the information grows with the data: std ~ 1 / sqrt(seconds) of the same
            # excitation, so the seconds this log's excitation needs follow from its own
            used_s = f.n_segments * segment_s
            need_s = used_s * (float(np.max(rel)) / self.rel_std_warn) ** 2
            more = (f"; at this log's excitation it needs at least about {need_s:.3g} s "
                    f"of fitted segments (this log gives {used_s:.3g} s) to reach ±"
                    f"{self.rel_std_warn:.0%} (a lower bound: a short log's bootstrap is "
                    "optimistic)" if np.isfinite(need_s) and np.max(rel) <= 1.0 else "")
            out.append(f"plane {plane}: {worst} {how} (warning above "
                       f"{self.rel_std_warn:.0%}): the log does not excite the "
                       "constants well, or the model does not fit it (see the residual "
                       f"warning if any); use an excitation log or more of them{more}")
        return out

    @staticmethod
    def _validate(held: Any, params: np.ndarray, r_w: float, sigma: np.ndarray,
                  bias: np.ndarray | None = None, limit: float | None = None) -> Validation:
        """NRMSE of lean and wheel angle on held-out segments (their states fitted, the
        constants and sensor biases fixed), and the lean residual's largest feature."""
        if held.count == 0:
            return Validation(0)
        res, meas = fixed_constant_residuals(held, params, r_w, sigma, bias)
        res, meas = res[:, 1:], meas[:, 1:]
        ratio = {n: float(np.sqrt(np.mean(res[..., i] ** 2)))
                 for i, n in enumerate(("wheel", "lean", "gyro"))
                 if np.isfinite(sigma[i])}  # a rate derived from the angles is not fitted
        feature = None
        if max(ratio["lean"], ratio.get("gyro", 0.0)) > RESIDUAL_MAX:
            st = [(d.torque[s[:, None] + np.arange(held.n)[None, :]], d.t[s])
                  for d, s in zip(held.data, held.starts, strict=True)]
            feature = residual_feature(res[..., 1], np.concatenate([a for a, _ in st]),
                                       np.concatenate([b for _, b in st]), limit)
        return Validation(
            held.count,
            float(np.sqrt(np.mean((res[..., 1] * sigma[1]) ** 2)) / np.std(meas[..., 1])),
            float(np.sqrt(np.mean((res[..., 0] * sigma[0]) ** 2)) / np.std(meas[..., 0])),
            # about 1 when the model explains everything but the sensor noise
            ratio, feature)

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
    def _command_scale(prof: Profile, p: np.ndarray, boot: np.ndarray
                       ) -> tuple[TorqueScale, np.ndarray]:
        """N·m per command unit from α in command units: α k = I_w + (m_w + m_b) r_w², with
        the ball's constants and the body mass of the profile (a robot is easy to weigh);
        spread from the bootstrap replicates."""
        r, m_w, I_w, m_b = (prof.ball.radius, prof.ball.mass, prof.ball.inertia,
                            prof.body.mass)
        alpha_si = I_w + (m_w + m_b) * r**2
        reps = alpha_si / boot[:, 0]
        value = float(alpha_si / p[0])
        # the interval holds its value by construction (a replicate of α near zero would
        # otherwise put a percentile interval beside the estimate)
        lo, hi = interval_about(value, reps)
        return TorqueScale(value, float(np.std(reps, ddof=1)), (float(lo), float(hi)),
                           assumed={"m_b": m_b, "m_w": m_w, "I_w": I_w, "r_w": r}), reps

    @staticmethod
    def _body(prof: Profile, p: np.ndarray) -> dict[str, np.ndarray]:
        """m_b, l_b, I_b from (α, β, γ); ``p`` (..., n_p)."""
        return body_from_lumped(p[..., 0], p[..., 1], p[..., 2], m_w=prof.ball.mass,
                                r_w=prof.ball.radius, I_w=prof.ball.inertia)

    def _physical(self, prof: Profile, p: np.ndarray, boot: np.ndarray,
                  torque_scale: TorqueScale | None) -> Body:
        """The body from the combined constants, spread from the bootstrap replicates."""
        value, reps = self._body(prof, p), self._body(prof, boot)
        est = {}
        for k in ("m_b", "l_b", "I_b"):
            lo, hi = np.percentile(reps[k], [2.5, 97.5])
            est[k] = Estimate(float(value[k]), float(np.std(reps[k], ddof=1)),
                              (float(lo), float(hi)))
        emf, held = None, False
        if self._fric == "viscous":  # the voltage drive's damping, in N·m·s/rad
            emf = estimate_about(float(p[4]), boot[:, 4])
        elif self._emf_held:
            # held at the profile's back-EMF (with its viscous friction): no spread
            emf, held = Estimate(PlanarParams.from_profile(prof).mu_v), True
        return Body(est["m_b"], est["l_b"], est["I_b"],
                    {"r_w": prof.ball.radius, "m_w": prof.ball.mass, "I_w": prof.ball.inertia},
                    torque_scale, emf, held)

    @staticmethod
    def _checks(prof: Profile, p: np.ndarray, boot: np.ndarray) -> EpsBetaCheck:
        """ε/β against g/r_w, its spread from the bootstrap replicates."""
        ratio = p[3] / p[1]
        std = float(np.std(boot[:, 3] / boot[:, 1], ddof=1))
        expect = prof.environment.gravity / prof.ball.radius
        return EpsBetaCheck(float(ratio), std, float(expect), float(ratio / expect - 1),
                            bool(abs(ratio - expect) < 3 * std + 1e-3 * expect))

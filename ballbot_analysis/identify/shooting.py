"""Multiple shooting, solved by variable projection.

The log is cut into short segments (default 0.5 s, about twice the unstable time
constant). Every segment is simulated from its own initial state with the logged,
zero-order-held torque and fitted to the measured wheel angle, lean and gyro rate, each
weighted by its noise level; the initial state is tied to the measurement at the start.

The segment states enter only their own segment, so they are projected out: for given
constants every segment's 4-state Gauss–Newton problem is solved at once (batched 4×4
systems), and ``scipy.optimize.least_squares`` moves the constants alone on the reduced
residual with the Kaufman Jacobian ``(I - P_s) J_p``. All finite-difference
sensitivities (the segments' states and the constants) come from one vectorised
prediction call per evaluation (rows = segments × perturbations), which is what makes
the fit fast; the wheel angle enters the dynamics only through its initial value, whose
sensitivity is exact. Optionally every log's constant lean offset and gyro bias are
fitted with the constants (their sensitivities are exact too). Segments that touch a
gap of the data are left out.

Intervals: the segments are the independent units (Jacobian intervals of
closed-loop data are optimistic), so the spread comes from a bootstrap over segments.
Each replicate re-weights the segments' reduced normal equations and takes the Newton
step from the estimate (a one-step bootstrap; :func:`refit_weighted` does full refits
to check it).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import least_squares

from ..errors import FitError, InputError, SimulationError
from .data import PlaneData
from .prediction import residuals

N_LUMPED = 4
STATE_FD = 1e-4   # central-difference step of the scaled states
PARAM_FD = 1e-5   # central-difference step of the log constants / scaled friction
FRICTION_SCALE = np.array([1e-2, 1e-2])  # N m s/rad, N m: typical magnitudes
BIAS_SCALE = np.array([1e-3, 1e-3])      # rad, rad/s: lean offset, gyro bias


Friction = bool | str   # True: viscous and Coulomb; "viscous": viscous alone; False


def friction_terms(friction: Friction) -> int:
    """How many friction constants a fit with ``friction`` has."""
    return 1 if friction == "viscous" else 2 if friction else 0


def friction_of(n_params: int) -> Friction:
    """The friction setting of a constant vector of ``n_params`` entries."""
    if n_params == N_LUMPED:
        return False
    return "viscous" if n_params == N_LUMPED + 1 else True


def _gram(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a[k]ᵀ b[k]`` per segment k: (K, m, i) and (K, m, j) to (K, i, j), batched BLAS
    (18× an einsum over the same axes on 400 segments of 300 residuals)."""
    return np.matmul(a.swapaxes(1, 2), b)


@dataclass(frozen=True)
class Segments:
    data: list[PlaneData]
    starts: list[np.ndarray]   # per plane data, start tick of each segment
    n: int                     # ticks per segment
    skipped: int = 0           # segments left out because they contain a gap

    @property
    def count(self) -> int:
        return int(sum(s.size for s in self.starts))


def segments(data: list[PlaneData], seconds: float = 0.5,
             keep: list[np.ndarray] | None = None) -> Segments:
    """Non-overlapping segments of ``seconds`` (ticks from the median rate of all
    logs) that contain no gap; ``keep`` (per plane data, boolean per segment) selects."""
    if not data:
        raise InputError("identification: expected at least one log, found none")
    dt = float(np.median([d.dt for d in data]))
    n = max(5, round(seconds / dt))
    starts = []
    skipped = 0
    for i, d in enumerate(data):
        s = np.arange(1, d.t.size - n - 1, n)
        bad = np.r_[0, np.cumsum(~d.usable())]  # invalid ticks before each index
        clean = bad[s + n + 1] - bad[s] == 0
        skipped += int(np.sum(~clean))
        s = s[clean]
        if keep is not None:
            s = s[keep[i][: s.size]]
        starts.append(s)
    return Segments(data, starts, n, skipped)


class _Diverged(FitError):
    """A segment's prediction left the finite numbers (constants far off)."""


@dataclass(frozen=True)
class _Stack:
    """All segments' measurements and inputs as arrays (K segments)."""

    meas: np.ndarray     # (K, n+1, 3): theta - theta(start), phi, phi'
    x_meas: np.ndarray   # (K, 4) measured start state (theta relative: 0)
    torque: np.ndarray   # (K, n)
    dt: np.ndarray       # (K, n): each tick's actual step (they may jitter)
    log: np.ndarray      # (K,) index of the segment's log in ``seg.data``
    #: (axes, K, n+1): how the measured theta - theta(start) moves per relative change
    #: of each mouse axis's CPI (None: encoders, or logs without it)
    theta_cpi: np.ndarray | None = None

    @classmethod
    def of(cls, seg: Segments) -> _Stack:
        meas, xm, tq, dts, logs, sens = [], [], [], [], [], []
        for i, (d, s) in enumerate(zip(seg.data, seg.starts, strict=True)):
            logs.append(np.full(s.size, i))
            steps = s[:, None] + np.arange(seg.n + 1)[None, :]
            th = d.theta[steps] - d.theta[s][:, None]
            meas.append(np.stack([th, d.phi[steps], d.dphi[steps]], -1))
            xm.append(np.column_stack([np.zeros(s.size), d.phi[s], d.dtheta[s], d.dphi[s]]))
            tq.append(d.torque[steps[:, :-1]])
            dts.append(np.diff(d.t[steps], axis=1))
            if d.theta_cpi is not None:
                sens.append(d.theta_cpi[:, steps] - d.theta_cpi[:, s][:, :, None])
        same = len(sens) == len(seg.data) and len({x.shape[0] for x in sens}) == 1
        return cls(np.concatenate(meas), np.concatenate(xm), np.concatenate(tq),
                   np.concatenate(dts), np.concatenate(logs).astype(int),
                   np.concatenate(sens, axis=1) if same and sens else None)


class _Problem:
    """Residuals, batched sensitivities and the inner state solve of one fit."""

    def __init__(self, seg: Segments, p0: np.ndarray, r_w: float, sigma: np.ndarray,
                 friction: Friction, weights: np.ndarray | None = None,
                 sensor_bias: bool = False, bias: np.ndarray | None = None) -> None:
        self.st = _Stack.of(seg)
        self.n_logs = len(seg.data)
        # which biases are fitted: the lean offset, and the gyro bias only when the rate
        # channel is fitted (a rate derived from the angles has no bias of its own)
        self.bias_cols = [c for c in (0, 1) if sensor_bias and np.isfinite(sigma[c + 1])]
        self.n_b = len(self.bias_cols) * self.n_logs
        self.K = seg.count
        self.n = seg.n
        self.r_w = r_w
        self.sigma = np.asarray(sigma, float)
        self.p0 = np.asarray(p0, float)[:N_LUMPED]
        # friction: True fits viscous and Coulomb, "viscous" the viscous term alone (a
        # voltage drive's back-EMF), False neither
        self.n_f = friction_terms(friction)
        self.n_p = N_LUMPED + self.n_f
        # the friction terms not fitted are held at the data's known values (often 0)
        known = np.asarray(seg.data[0].known_friction, float)[self.n_f:]
        self.held = known if self.n_f < 2 and np.any(known) else None
        # the lean rate's scale stays finite when its channel is not fitted (sigma inf)
        self.scale_x = np.array([sigma[0] * 10, sigma[1] * 10, 0.05,
                                 min(sigma[2], 10 * sigma[1]) * 10])
        self.sqrt_w = np.sqrt(weights) if weights is not None else np.ones(self.K)
        self.x = self.st.x_meas.copy()   # warm start of the inner solve
        #: added to the measured wheel angle (K, n+1): a what-if of the data (a CPI error)
        self.theta_shift: np.ndarray | float = 0.0
        self.set_bias(np.zeros((self.n_logs, 2)) if bias is None else np.asarray(bias, float))

    def set_bias(self, bias: np.ndarray) -> None:
        """Per log (lean offset, gyro bias): measured = true + bias."""
        self.bias = np.asarray(bias, float).reshape(self.n_logs, 2)
        off = np.zeros((self.K, 1, 3))
        off[:, 0, 1:] = self.bias[self.st.log]
        self.meas = self.st.meas - off
        self.meas[..., 0] += self.theta_shift

    def reduced_jacobian(self, zp: np.ndarray, x: np.ndarray, Js: np.ndarray) -> np.ndarray:
        """The weighted Jacobian (K, M, n_z) of the residual in the constants ``zp`` and
        the biases, with the segments' states (at ``x``, Jacobian ``Js``) projected out."""
        Jp = self.param_jacobian(zp, x)
        if self.n_b:
            Jp = np.concatenate([Jp, self.bias_jacobian()], -1)
        return self.project(Jp, Js) * self.sqrt_w[:, None, None]

    def bias_jacobian(self) -> np.ndarray:
        """Exact Jacobian (K, M, n_b) of the residual w.r.t. the scaled biases."""
        M = (self.n + 1) * 3
        J = np.zeros((self.K, M, self.n_b))
        k = np.arange(self.K)
        nc = len(self.bias_cols)
        for j, c in enumerate(self.bias_cols):
            J[k, 1 + c::3, nc * self.st.log + j] = BIAS_SCALE[c] / self.sigma[1 + c]
        return J

    def bias_of(self, zb: np.ndarray) -> np.ndarray:
        """(logs, 2) biases from the scaled fitted ones (zero where not fitted)."""
        out = np.zeros((self.n_logs, 2))
        out[:, self.bias_cols] = np.asarray(zb, float).reshape(self.n_logs, -1) \
            * BIAS_SCALE[self.bias_cols]
        return out

    def z_of(self, bias: np.ndarray) -> np.ndarray:
        """The scaled fitted biases of (logs, 2) ``bias``."""
        return (np.asarray(bias, float)[:, self.bias_cols] / BIAS_SCALE[self.bias_cols]
                ).reshape(-1)

    def params(self, z: np.ndarray) -> np.ndarray:
        """Constants from the fit variables: log-scaled lumped, scaled friction."""
        z = np.asarray(z, float)
        lumped = self.p0 * np.exp(z[..., :N_LUMPED])
        if self.n_p == N_LUMPED:
            return lumped
        return np.concatenate([lumped, z[..., N_LUMPED:self.n_p]
                               * FRICTION_SCALE[:self.n_f]], -1)

    def _run(self, p: np.ndarray, x: np.ndarray, reps: int) -> np.ndarray:
        """Residuals (K, reps, M) of ``reps`` stacked variants per segment:
        ``p`` (K, reps, n_p) or (n_p,), ``x`` (K, reps, 4)."""
        K = self.K
        pp = self.with_held(p.reshape(K * reps, -1) if p.ndim == 3 else p)
        return residuals(pp, self.r_w, x.reshape(K * reps, 4), self.st.torque, self.st.dt,
                         self.meas, self.sigma, reps)

    def with_held(self, p: np.ndarray) -> np.ndarray:
        """Constants ``p`` (..., n_p) as the predictor takes them: the friction terms
        not fitted appended at their held values (a zero Coulomb term after a fitted
        viscous one); unchanged when there is nothing to append."""
        if self.held is not None:  # the predictor takes (..., mu_v, mu_c)
            return np.concatenate([p, np.broadcast_to(self.held, (*p.shape[:-1],
                                                                  self.held.size))], -1)
        if self.n_f == 1:  # no Coulomb term
            return np.concatenate([p, np.zeros((*p.shape[:-1], 1))], -1)
        return p

    def residual(self, p: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Residual (K, M) of the segments' predictions from states ``x`` (K, 4)."""
        return self._run(p, x[:, None, :], 1)[:, 0]

    def state_jacobian(self, p: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Residual (K, M) and its Jacobian (K, M, 4) w.r.t. the scaled states."""
        xs = np.repeat(x[:, None, :], 7, axis=1)
        for j, c in enumerate((1, 2, 3)):
            xs[:, 1 + 2 * j, c] += STATE_FD * self.scale_x[c]
            xs[:, 2 + 2 * j, c] -= STATE_FD * self.scale_x[c]
        r = self._run(p, xs, 7)
        J = np.empty(r.shape[:1] + r.shape[2:] + (4,))
        J[..., 1:] = ((r[:, 1::2] - r[:, 2::2]) / (2 * STATE_FD)).transpose(0, 2, 1)
        # theta enters the dynamics only through its initial value: exact sensitivity
        J[..., 0] = 0.0
        J[:, 0::3, 0] = self.scale_x[0] / self.sigma[0]
        return r[:, 0], J

    def param_jacobian(self, z: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Jacobian (K, M, n_p) of the residual w.r.t. the fit variables ``z``."""
        n_p = self.n_p
        zs = np.repeat(z[None, :], 2 * n_p, axis=0)
        idx = np.arange(n_p)
        zs[2 * idx, idx] += PARAM_FD
        zs[2 * idx + 1, idx] -= PARAM_FD
        ps = np.broadcast_to(self.params(zs), (self.K, 2 * n_p, n_p))
        r = self._run(ps, np.repeat(x[:, None, :], 2 * n_p, axis=1), 2 * n_p)
        return ((r[:, 0::2] - r[:, 1::2]) / (2 * PARAM_FD)).transpose(0, 2, 1)

    def solve_states(self, p: np.ndarray, x: np.ndarray, max_iter: int = 20, tol: float = 1e-7
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every segment's least-squares initial state for constants ``p`` (batched
        Gauss–Newton on 4×4 systems): states, residual and state Jacobian there."""
        for _ in range(max_iter):
            with np.errstate(all="ignore"):
                r, J = self.state_jacobian(p, x)
            if not (np.all(np.isfinite(r)) and np.all(np.isfinite(J))):
                raise _Diverged("a segment's prediction left the finite numbers (the constants "
                                "are far off, or the log is not of a balancing robot)")
            H = _gram(J, J)
            H += 1e-12 * np.trace(H, axis1=1, axis2=2)[:, None, None] * np.eye(4)
            g = _gram(J, r[..., None])[..., 0]
            dz = -np.linalg.solve(H, g[..., None])[..., 0]
            if np.max(np.abs(dz)) < tol:
                break
            x = x + dz * self.scale_x
        return x, r, J

    @staticmethod
    def project(Jp: np.ndarray, Js: np.ndarray) -> np.ndarray:
        """``(I - Js (Js'Js)^-1 Js') Jp`` per segment (the Kaufman VarPro Jacobian)."""
        coef = np.linalg.solve(_gram(Js, Js), _gram(Js, Jp))
        return Jp - Js @ coef


@dataclass(frozen=True)
class ShootingFit:
    params: np.ndarray       # lumped constants (then mu_v, mu_c when fitted)
    x0: np.ndarray           # per-segment initial states (theta relative to its start)
    cov: np.ndarray          # bootstrap-over-segments covariance of params
    cov_sandwich: np.ndarray  # segment-cluster sandwich, for comparison
    cov_naive: np.ndarray    # Jacobian-only covariance, for comparison
    boot: np.ndarray         # (B, n_p) bootstrap replicates of params
    cost: float
    n_residuals: int
    n_segments: int
    condition: float
    nfev: int
    reduced: tuple[np.ndarray, np.ndarray, np.ndarray]  # per segment A_i, u_i; z-hat
    bias: np.ndarray         # (logs, 2) lean offset rad, gyro bias rad/s (zero: not fitted)
    bias_std: np.ndarray     # (logs, 2)

    #: the part of ``cov`` from the CPIs no calibration measured (zeros: none)
    cov_cpi: np.ndarray
    dof: float = np.inf      # segments less the fitted constants and biases
    #: the constants' fit variables' shift per unit normal CPI error of each axis
    #: (axes, n_p; empty: none), drawn into every replicate
    cpi_dz: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    #: "shooting", or "kalman" (:mod:`.kalman`'s prediction-error fit)
    method: str = "shooting"
    #: the Kalman predictor's noise intensities (see :data:`.kalman.NOISE_START`)
    noise: tuple[float, ...] = ()

    def ci95(self) -> np.ndarray:
        """Percentile 95 % intervals (n_p, 2) from the bootstrap replicates."""
        return np.percentile(self.boot, [2.5, 97.5], axis=0).T


def fit(seg: Segments, p0: np.ndarray, r_w: float, sigma: np.ndarray,
        friction: Friction = False, bootstrap: int = 2000,
        seed: int = 0, weights: np.ndarray | None = None, sensor_bias: bool = False,
        bias: np.ndarray | None = None, cpi_tolerance: float | np.ndarray = 0.0,
        cpi_seed: int = 0) -> ShootingFit:
    """Fit the constants (log-scaled about ``p0``; viscous and Coulomb friction too with
    ``friction``) and every segment's state; with ``sensor_bias`` also every log's
    constant lean offset and gyro bias (a tilted IMU, an uncalibrated gyro), starting
    from ``bias``. ``weights`` multiply the segments' squared residuals (bootstrap
    refits).

    ``cpi_tolerance``: the mouse sensors' CPIs are known only to this relative standard
    deviation (one for all axes, or one per axis: 0 where a calibration measured it).
    Such an error scales the measured wheel angle in every segment alike, so it is a
    systematic error the bootstrap over segments cannot see: each replicate also draws
    every axis's CPI error (from ``cpi_seed``, so that both planes, which share the
    sensors, draw the same) and moves by the fit's linear response to it
    (:func:`cpi_response`)."""
    prob = _Problem(seg, p0, r_w, sigma, friction, weights, sensor_bias, bias)
    n_p, n_b = prob.n_p, prob.n_b
    n_z = n_p + n_b
    z0 = np.zeros(n_z)
    if friction and np.asarray(p0).size > N_LUMPED:
        z0[N_LUMPED:n_p] = np.asarray(p0, float)[N_LUMPED:n_p] / FRICTION_SCALE[:prob.n_f]
    if n_b:
        z0[n_p:] = prob.z_of(prob.bias)
    cache: dict[str, Any] = {}

    def f(z: np.ndarray) -> np.ndarray:
        if n_b:
            prob.set_bias(prob.bias_of(z[n_p:]))
        try:
            x, r, Js = prob.solve_states(prob.params(z[:n_p]), prob.x)
        except _Diverged:
            if not cache:
                raise SimulationError(
                    "identification: the segments' predictions diverge at the starting "
                    f"constants {prob.params(z[:n_p]).tolist()}; start from a closer profile"
                ) from None
            return np.full(prob.K * prob.st.meas[0].size, 1e8)  # reject this step
        prob.x = x
        cache.update(z=z.copy(), x=x, Js=Js)
        return (r * prob.sqrt_w[:, None]).reshape(-1)

    def jac(z: np.ndarray) -> np.ndarray:
        if "z" not in cache or not np.array_equal(cache["z"], z):
            f(z)
        return prob.reduced_jacobian(z[:n_p], cache["x"], cache["Js"]).reshape(-1, n_z)

    sol = least_squares(f, z0, jac=jac, method="lm", x_scale="jac", xtol=1e-10, ftol=1e-12,
                        gtol=1e-10, max_nfev=200)
    z = sol.x
    r = f(z).reshape(prob.K, -1)
    J = jac(z).reshape(prob.K, -1, n_z)
    if not (np.all(np.isfinite(r)) and np.all(np.isfinite(J))) or np.max(np.abs(r)) >= 1e8:
        raise SimulationError("identification: the fit ended where the segments' "
                              f"predictions diverge (constants {prob.params(z[:n_p]).tolist()})"
                              "; check the torque sign and units of the log and profile")
    A = _gram(J, J)
    u = _gram(J, r[..., None])[..., 0]
    s2 = float(np.sum(r**2)) / max(1, r.size - n_z - 4 * prob.K)
    # a bootstrap over K units that fits n_z values spreads by about sqrt((K - n_z) / K)
    # too little (the degrees of freedom the fit uses up): its deviations, and the
    # sandwich, are widened so
    dof = float(max(prob.K - n_z, 1))
    cov_z_naive, cov_z_sand = _jacobian_covariances(A, u, s2)
    cov_z_sand = cov_z_sand * (prob.K - 1) / dof   # the sandwich has K / (K - 1) already
    d = _dp_dz(prob, z[:n_p])
    sandwich = cov_z_sand[:n_p, :n_p] * np.outer(d, d)
    bias_std = prob.bias_of(np.sqrt(np.diag(cov_z_sand)[n_p:]))
    tol = np.zeros(0)
    dz_cpi = np.zeros((0, n_z))
    if prob.st.theta_cpi is not None and np.any(np.asarray(cpi_tolerance) > 0):
        tol = np.broadcast_to(np.asarray(cpi_tolerance, float),
                              (prob.st.theta_cpi.shape[0],)).copy()
        dz_cpi = cpi_response(prob, z, cache["x"]) * tol[:, None]   # per unit normal draw
    cov_cpi = dz_cpi[:, :n_p].T @ dz_cpi[:, :n_p] * np.outer(d, d)
    if bootstrap > 0:
        boot_z = z + (_one_step_bootstrap(A, u, z, bootstrap, seed, prob.st.log) - z) * np.sqrt(
            prob.K / dof)
        if dz_cpi.size:
            draws = np.random.default_rng(cpi_seed).standard_normal((bootstrap, tol.size))
            boot_z = boot_z + draws @ dz_cpi
        boot = prob.params(boot_z[:, :n_p])
        cov = np.cov(boot.T).reshape(n_p, n_p)
        if n_b:
            bias_std = prob.bias_of(np.std(boot_z[:, n_p:], axis=0, ddof=1))
    else:
        boot, cov = np.zeros((0, n_p)), sandwich + cov_cpi
    # condition of the constants with the states and biases projected out
    H = A.sum(0)
    S = H[:n_p, :n_p] - H[:n_p, n_p:] @ _solve(H[n_p:, n_p:], H[n_p:, :n_p]) \
        if n_b else H
    with np.errstate(all="ignore"):
        Sn = np.sqrt(np.diag(S))
        C = S / np.outer(Sn, Sn)
    ev = np.linalg.eigvalsh(C) if np.all(np.isfinite(C)) else np.array([0.0, 1.0])
    return ShootingFit(prob.params(z[:n_p]), cache["x"], cov, sandwich,
                       cov_z_naive[:n_p, :n_p] * np.outer(d, d), boot,
                       0.5 * float(np.sum(r**2)), r.size, prob.K,
                       float(np.sqrt(ev[-1] / max(ev[0], 1e-300))), int(sol.nfev), (A, u, z),
                       prob.bias.copy(), bias_std, cov_cpi, dof,
                       dz_cpi[:, :n_p] if dz_cpi.size else np.zeros((0, n_p)))


CPI_STEP = 0.01      # relative CPI change of the response's difference
CPI_ITERATIONS = 2   # Gauss-Newton steps of each perturbed refit (from the estimate)
CPI_NEGLIGIBLE = 1e-3  # an axis moving theta this little of the most moving one is left out


def cpi_response(prob: _Problem, z: np.ndarray, x: np.ndarray) -> np.ndarray:
    """The fit variables' change (axes, n_z) per relative CPI change of each mouse axis,
    by a central difference of refits: the measured wheel angle moved by ``theta_cpi``
    times ±CPI_STEP, a few Gauss-Newton steps on each from the estimate ``z`` (the
    segments' states ``x``), each step's states solved again. (A single linear step
    misses up to a fifth of some responses: the segments' states move with the data, and
    their sensitivities with them; and a one-sided difference takes in how far the
    Gauss-Newton steps would move the estimate on the data as they are.) An axis that
    hardly moves this plane's wheel angle (a yaw axis) responds with zeros."""
    sens = prob.st.theta_cpi
    assert sens is not None
    n_p = prob.n_p
    size = np.max(np.abs(sens), axis=(1, 2))
    out = []
    try:
        for a in range(sens.shape[0]):
            if not size[a] > CPI_NEGLIGIBLE * np.max(size):
                out.append(np.zeros(z.size))
                continue
            ends = []
            for sign in (1.0, -1.0):
                prob.theta_shift = sign * CPI_STEP * sens[a]
                za, xa = z.copy(), x.copy()
                for _ in range(CPI_ITERATIONS):
                    # the biases as fitted now (those not fitted stay as they are held)
                    prob.set_bias(prob.bias_of(za[n_p:]) if prob.n_b else prob.bias)
                    xa, r, Js = prob.solve_states(prob.params(za[:n_p]), xa)
                    J = prob.reduced_jacobian(za[:n_p], xa, Js)
                    r = r * prob.sqrt_w[:, None]
                    H = _gram(J, J).sum(0)
                    g = _gram(J, r[..., None])[..., 0].sum(0)
                    za = za - _solve(H, g[:, None])[:, 0]
                ends.append(za)
            out.append((ends[0] - ends[1]) / (2 * CPI_STEP))
    except _Diverged:
        return np.full((sens.shape[0], z.size), np.nan)
    finally:
        prob.theta_shift = 0.0
        prob.set_bias(prob.bias_of(z[n_p:]) if prob.n_b else prob.bias)
    return np.array(out)


def profiled_cost(seg: Segments, p: np.ndarray, r_w: float, sigma: np.ndarray) -> float:
    """Half the squared residual with every segment's state solved for constants ``p``
    (``inf`` when the predictions diverge): compares starting points."""
    prob = _Problem(seg, p, r_w, sigma, friction=friction_of(np.asarray(p).size))
    try:
        _, r, _ = prob.solve_states(np.asarray(p, float), prob.x)
    except _Diverged:
        return float("inf")
    return 0.5 * float(np.sum(r**2))


def _dp_dz(prob: _Problem, z: np.ndarray) -> np.ndarray:
    d = np.ones(prob.n_p)
    d[:N_LUMPED] = prob.params(z)[:N_LUMPED]
    if prob.n_p > N_LUMPED:
        d[N_LUMPED:] = FRICTION_SCALE[:prob.n_f]
    return d


def _jacobian_covariances(A: np.ndarray, u: np.ndarray, s2: float
                          ) -> tuple[np.ndarray, np.ndarray]:
    """Naive ``s² (J'J)^-1`` and the segment-cluster sandwich (fit-variable units)."""
    K = A.shape[0]
    bread = _solve(A.sum(0), np.eye(A.shape[1]))
    return s2 * bread, bread @ (u.T @ u) @ bread * (K / max(K - 1, 1))


def _solve(H: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``H⁻¹ b`` for one system or a batch (H (..., n, n), b (..., n, m)); a singular
    system gives not-a-number rows rather than an exception: a curvature with a zero
    direction is a constant the data do not determine (its interval is then unknown,
    which the verdict reports), not a crash."""
    try:
        return np.linalg.solve(H, b)
    except np.linalg.LinAlgError:
        pass
    out = np.full(np.broadcast_shapes(H.shape[:-2], b.shape[:-2]) + b.shape[-2:], np.nan)
    if H.ndim == 2:
        return out
    for i in range(H.shape[0]):
        try:
            out[i] = np.linalg.solve(H[i], b[i] if b.ndim == H.ndim else b)
        except np.linalg.LinAlgError:
            continue
    return out


def stratified_weights(groups: np.ndarray, B: int, rng: np.random.Generator) -> np.ndarray:
    """``B`` bootstrap weight rows over the units (segments) labelled ``groups``: each
    group's units drawn with replacement within the group, so it keeps its count."""
    groups = np.asarray(groups)
    W = np.zeros((B, groups.size))
    for i in np.unique(groups):
        idx = np.flatnonzero(groups == i)
        W[:, idx] = rng.multinomial(idx.size, np.full(idx.size, 1.0 / idx.size), size=B)
    return W


def _one_step_bootstrap(A: np.ndarray, u: np.ndarray, z: np.ndarray, B: int, seed: int,
                        log: np.ndarray | None = None) -> np.ndarray:
    """Replicates of ``z``: segments drawn with replacement within each log (``log``,
    the segments' log index: every replicate keeps each log's count, so a log's own
    sensor biases stay determined), one Newton step on their re-weighted reduced normal
    equations from the estimate."""
    K = A.shape[0]
    W = stratified_weights(np.zeros(K, int) if log is None else np.asarray(log), B,
                           np.random.default_rng(seed))
    H = (W @ A.reshape(K, -1)).reshape(B, *A.shape[1:])
    g = W @ u
    return z - _solve(H, g[..., None])[..., 0]


def refit_weighted(seg: Segments, p0: np.ndarray, r_w: float, sigma: np.ndarray,
                   weights: np.ndarray, friction: Friction = False,
                   sensor_bias: bool = False
                   ) -> np.ndarray:
    """Constants from a full nonlinear refit with segment weights (checks the one-step
    bootstrap)."""
    return fit(seg, p0, r_w, sigma, friction=friction, bootstrap=0, weights=weights,
               sensor_bias=sensor_bias).params


def fixed_constant_residuals(seg: Segments, params: np.ndarray, r_w: float,
                             sigma: np.ndarray, bias: np.ndarray | None = None
                             ) -> tuple[np.ndarray, np.ndarray]:
    """Weighted residuals (K, n+1, 3) with only the segments' states fitted (constants
    and ``bias`` (logs, 2) held), and the measurements (K, n+1, 3: wheel angle from the
    segment's start, lean, gyro): validation on held-out segments."""
    params = np.asarray(params, float)
    prob = _Problem(seg, params, r_w, sigma, friction=friction_of(params.size), bias=bias)
    _, r, _ = prob.solve_states(params, prob.x)
    return r.reshape(prob.K, seg.n + 1, 3), prob.st.meas

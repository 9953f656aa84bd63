"""Prediction-error fit with a Kalman predictor: the closed loop's consistent estimator.

The multiple-shooting fit (:mod:`.shooting`) gives every short segment its own initial
state, fitted to all of that segment's samples. On a balancing robot the controller
feeds the measurement noise back into the torque, so a segment's later torques carry
the noise of its earlier samples, and the fitted segment states couple the two: a bias
of a few tenths of a standard deviation on long logs, and more where the lean's noise is
large against its motion.

This fit runs a Kalman filter through each unbroken stretch of a log instead: at every
tick the prediction of (wheel angle, lean[, lean rate]) is made from the earlier
samples only, and the constants minimise the squared innovations, each whitened by its
own predicted covariance. The score at a tick then depends only on the past, so the
noise fed back cannot bias it (the direct prediction-error method of closed-loop
identification), and the innovations are uncorrelated, so blocks of ticks are
independent units for the bootstrap. Because the filter carries the wheel angle and its
rate through the whole stretch, it also uses the information that the segments' free
starts throw away: on synthetic logs with a gyro the intervals came out about half as
wide, as often holding the truth.

- The mean state is propagated with the nonlinear planar model (one RK4 step per tick,
  the torque held over the tick's own interval, the identifier's predictor); the
  covariance with the model linearised about upright.
- Noise model: the measurement noise of the lean (and gyro) from the identifier's
  levels times a fitted scale, a white wheel-angle noise, a random walk of the wheel
  angle (odometry count noise integrates) and a torque disturbance on the dynamics
  (at least :data:`TORQUE_FLOOR` of the torque's RMS a tick). Their four intensities
  are chosen by maximum likelihood at the starting constants (a pattern search in
  decades), then held while the constants and sensor biases are fitted.
- Every tick updates the filter; the innovations of the ticks held out for validation
  are left out of the fit. (Predicting through them without updates instead doubled
  the spread of the errors against the intervals on 30-s logs.)
- Stretches break at gaps; each starts from its measured state with a wide covariance.

:func:`refine` starts from a shooting fit's constants and sensor biases and returns the
same :class:`~.shooting.ShootingFit` record, with this fit's constants, biases and
bootstrap; the CPIs' share of the intervals is the shooting fit's response to them.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import least_squares

from ..errors import FitError
from ..model.kernels import kernel as compiled
from ..model.linear import linear_lumped
from .prediction import _constants, _per_window, predict
from .shooting import (
    FRICTION_SCALE,
    N_LUMPED,
    Segments,
    ShootingFit,
    _dp_dz,
    _jacobian_covariances,
    _one_step_bootstrap,
    _Problem,
)

PARAM_FD = 1e-5          # central-difference step of the fit variables
STRETCH_MIN = 50         # ticks: a shorter unbroken stretch is left out
#: the noise intensities' starting values: torque disturbance (N² m² s), wheel-angle
#: random walk (rad² / s), white wheel-angle noise (rad²), scale of the IMU's variances
NOISE_START = np.array([1e-4, 1e-7, 1e-10, 1.0])
NOISE_FLOOR = np.array([1e-14, 1e-14, 1e-16, 1e-2])
#: the torque disturbance is at least this share of the torque's RMS per tick: with less
#: the filter trusts the model without end, and the small errors of any model (the
#: discretisation, the linearised covariance, the odometry's geometry) add up along a
#: stretch into intervals too narrow (on synthetic 30-s logs with a gyro, an interval
#: spread of about 2 where 1 is honest; with this floor, 0.8-1.2)
TORQUE_FLOOR = 0.01
SEARCH_STEP = 1.0        # decades: the pattern search's first step
SEARCH_MIN_STEP = 0.25   # ... and its last
SEARCH_TICKS = 6000      # the noise search uses at most this many ticks of each stretch
#: the bootstrap's blocks: this many to a segment's length. The innovations of a right
#: noise model are uncorrelated tick to tick, so short blocks are independent units;
#: a quarter segment keeps the units many on a short log (the small-sample widening
#: sqrt(K / (K - p)) then stays near 1) and still spans the filter's own correlations
BLOCKS_PER_SEGMENT = 4


@dataclass(frozen=True)
class Stretch:
    """One unbroken run of valid ticks of one log (wheel angle from the run's start)."""

    log: int
    y: np.ndarray       # (N, 3): theta - theta(start), phi, phi' as measured
    use: np.ndarray     # (N,) bool: the ticks that update the filter
    fit: np.ndarray     # (N,) bool: the ticks whose innovations the fit minimises
    torque: np.ndarray  # (N,)
    steps: np.ndarray   # (N,): each tick's interval to the next (the last one unused)
    x0: np.ndarray      # (4,) measured start state
    p0: np.ndarray      # (4,) its variances


def stretches(seg: Segments, sigma: np.ndarray) -> list[Stretch]:
    """The unbroken stretches of the segments' logs. Every tick updates the filter; the
    innovations of the ticks that the (training) segments ``seg`` cover are the fit's,
    those of the held-out ones are left out of it."""
    out = []
    for i, (d, starts) in enumerate(zip(seg.data, seg.starts, strict=True)):
        fit = np.zeros(d.t.size, bool)
        for s in starts:
            fit[s:s + seg.n + 1] = True
        ok = d.usable()
        edges = np.flatnonzero(np.diff(np.r_[0, ok.astype(int), 0]))
        for a, b in zip(edges[::2], edges[1::2], strict=True):
            if b - a < STRETCH_MIN or not fit[a:b].any():
                continue
            sl = slice(a, b)
            y = np.column_stack([d.theta[sl] - d.theta[a], d.phi[sl], d.dphi[sl]])
            steps = np.r_[np.diff(d.t[sl]), 0.0]
            x0 = np.array([0.0, y[0, 1], d.dtheta[a], y[0, 2]])
            p0 = np.array([sigma[0] ** 2, 9 * sigma[1] ** 2, 0.05 ** 2,
                           (0.1 if not np.isfinite(sigma[2]) else 3 * sigma[2]) ** 2])
            out.append(Stretch(i, np.nan_to_num(y), np.ones(b - a, bool), fit[sl].copy(),
                               np.ascontiguousarray(d.torque[sl], float), steps, x0, p0))
    return out


def innovations(p: np.ndarray, noise: np.ndarray, st: Stretch, sigma: np.ndarray,
                off: np.ndarray | None = None, smoothing: float = 1e-3
                ) -> tuple[np.ndarray, np.ndarray]:
    """Whitened innovations (R, N, ny) of R filter variants through stretch ``st`` and
    their summed log-determinants (R,): constants ``p`` (R, 4 or 6: alpha, beta, gamma,
    eps[, mu_v, mu_c]), noise intensities (R, 4, see :data:`NOISE_START`), offsets ``off``
    (R, 3) subtracted from the measurements (a lean offset, a gyro bias; default none).
    ``ny`` is 3 with a gyro channel (``sigma[2]`` finite), else 2. Compiled when numba
    is installed."""
    R = p.shape[0]
    ny = 3 if np.isfinite(sigma[2]) else 2
    off = np.zeros((R, 3)) if off is None else np.ascontiguousarray(off, float)
    r_base = np.array([0.0, sigma[1] ** 2, sigma[2] ** 2 if ny == 3 else 1.0])
    a, b, ag, e, mu_v, mu_c, friction, coulomb = _constants(p)
    fast = compiled("kalman")
    if fast is not None:
        return fast(*_per_window((a, b, ag, e, mu_v, mu_c), R), friction, coulomb,
                    float(smoothing), np.ascontiguousarray(noise, float), r_base,
                    np.ascontiguousarray(st.y), off, np.ascontiguousarray(st.use),
                    st.torque, np.ascontiguousarray(st.steps), st.x0, st.p0, ny)
    return _innovations_numpy(p, noise, st, off, r_base, ny, smoothing)


def _outer(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return u[:, :, None] * v[:, None, :]


def _innovations_numpy(p: np.ndarray, noise: np.ndarray, st: Stretch, off: np.ndarray,
                       r_base: np.ndarray, ny: int, smoothing: float
                       ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`innovations` in numpy, the R variants side by side: the same steps as the
    compiled kernel (``S = C P C' + R = L L'``, ``w = L^-1 e``, ``Y = L^-1 C P``,
    ``x += Y' w``, ``P -= Y' Y``; then ``x`` one RK4 tick on, ``P = A P A' + Q``)."""
    R, N = p.shape[0], st.torque.size
    Ac, B = linear_lumped(p[:, 0], p[:, 1], p[:, 2], p[:, 3],
                          p[:, 4] if p.shape[1] > 4 else 0.0)
    bc = B[..., 0]
    ab = (Ac @ B)[..., 0]
    rm = np.column_stack([noise[:, 2], r_base[1] * noise[:, 3],
                          r_base[2] * noise[:, 3]])[:, :ny]
    ch = [0, 1, 3][:ny]
    out = np.zeros((R, N, ny))
    logdet = np.zeros(R)
    x = np.repeat(st.x0[None, :], R, 0)
    x[:, 1] -= off[:, 1]
    x[:, 3] -= off[:, 2]
    P = np.repeat(np.diag(st.p0)[None], R, 0)
    eye = np.eye(4)
    A = np.repeat(eye[None], R, 0)
    Q = np.zeros((R, 4, 4))
    h_last = -1.0
    for k in range(N):
        if st.use[k]:
            S = P[:, ch][:, :, ch] + rm[:, :, None] * np.eye(ny)
            L = np.linalg.cholesky(S)
            ev = st.y[k, :ny] - off[:, :ny] - x[:, ch]
            w = np.linalg.solve(L, ev[..., None])[..., 0]
            out[:, k] = w
            logdet += 2.0 * np.log(np.diagonal(L, axis1=1, axis2=2)).sum(1)
            Y = np.linalg.solve(L, P[:, ch, :])
            x = x + (Y.swapaxes(1, 2) @ w[..., None])[..., 0]
            P = P - Y.swapaxes(1, 2) @ Y
        if k == N - 1:
            break
        h = float(st.steps[k])
        x = predict(p, 0.0, x, np.full((R, 1), st.torque[k]), np.full((R, 1), h),
                    smoothing)[:, 0]
        if h != h_last:
            hA = h * Ac
            term = np.repeat(eye[None], R, 0)
            A = term.copy()
            for n in range(1, 5):
                term = term @ hA / n
                A = A + term
            Q = (h * _outer(bc, bc) + 0.5 * h * h * (_outer(ab, bc) + _outer(bc, ab))
                 + h ** 3 / 3.0 * _outer(ab, ab)) * noise[:, 0, None, None]
            Q[:, 0, 0] += h * noise[:, 1]
            h_last = h
        P = A @ P @ A.swapaxes(1, 2) + Q
        P = 0.5 * (P + P.swapaxes(1, 2))
    return out, logdet


class _Pem:
    """The fit's variables (the constants as the shooting fit scales them, then the
    fitted sensor biases) and its batched evaluations over every stretch."""

    def __init__(self, prob: _Problem, parts: list[Stretch], sigma: np.ndarray) -> None:
        self.prob = prob          # the shooting problem: the variables' scaling
        self.parts = parts
        self.sigma = sigma
        torque = np.concatenate([st.torque[:-1] for st in parts])
        dt = float(np.median(np.concatenate([st.steps[:-1] for st in parts])))
        self.floor = NOISE_FLOOR.copy()
        self.floor[0] = max(self.floor[0], (TORQUE_FLOOR * float(np.sqrt(np.mean(
            torque ** 2)))) ** 2 * dt)
        self.noise = np.maximum(NOISE_START, self.floor)

    def split(self, zs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(R, n) constants as the predictor takes them (any held friction appended),
        and (R, logs, 2) biases."""
        prob = self.prob
        bias = np.array([prob.bias_of(z[prob.n_p:]) if prob.n_b else prob.bias
                         for z in zs])
        return prob.with_held(prob.params(zs[:, :prob.n_p])), bias

    def run(self, zs: np.ndarray, noise: np.ndarray | None = None,
            ticks: int | None = None, every: bool = False
            ) -> tuple[list[np.ndarray], np.ndarray]:
        """Innovations per stretch (R, N_used, ny) and summed log-determinants (R,) for
        the fit variables ``zs`` (R, n_z) and noise intensities (R, 4; default the held
        ones); ``ticks`` cuts every stretch to at most that many; ``every``: the
        innovations of every tick, not only the fit's."""
        p, bias = self.split(zs)
        nz = np.repeat(self.noise[None], p.shape[0], 0) if noise is None else noise
        ws, ld = [], np.zeros(p.shape[0])
        for st in self.parts:
            if ticks is not None and st.torque.size > ticks:
                st = replace(st, y=st.y[:ticks], use=st.use[:ticks], fit=st.fit[:ticks],
                             torque=st.torque[:ticks], steps=st.steps[:ticks])
            off = np.zeros((p.shape[0], 3))
            off[:, 1:] = bias[:, st.log]
            with np.errstate(all="ignore"):
                w, d = innovations(p, nz, st, self.sigma, off)
            ws.append(w if every else w[:, st.fit])
            ld += d
        return ws, ld

    def residual(self, z: np.ndarray) -> np.ndarray:
        ws, _ = self.run(z[None])
        r = np.concatenate([w[0].reshape(-1) for w in ws])
        return np.where(np.isfinite(r), r, 1e8)

    def jacobian(self, z: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
        """The residual's Jacobian (M, n_z) by central differences, and the innovations
        at ``z`` per stretch (N_used, ny)."""
        n = z.size
        zs = np.repeat(z[None], 2 * n + 1, 0)
        idx = np.arange(n)
        zs[1 + 2 * idx, idx] += PARAM_FD
        zs[2 + 2 * idx, idx] -= PARAM_FD
        ws, _ = self.run(zs)
        J = np.concatenate([((w[1::2] - w[2::2]) / (2 * PARAM_FD)).reshape(n, -1).T
                            for w in ws])
        return J, [w[0] for w in ws]

    def choose_noise(self, z: np.ndarray) -> None:
        """Maximum-likelihood noise intensities at ``z``: a pattern search in decades
        over the four, every candidate of a round filtered side by side."""
        cur = np.log10(self.noise)
        floor = np.log10(self.floor)
        step = SEARCH_STEP

        def nll(cands: np.ndarray) -> np.ndarray:
            ws, ld = self.run(np.repeat(z[None], len(cands), 0), 10.0 ** cands,
                              ticks=SEARCH_TICKS, every=True)
            ss = sum(np.sum(w.reshape(w.shape[0], -1) ** 2, 1) for w in ws)
            out = 0.5 * (ss + ld)
            return np.where(np.isfinite(out), out, np.inf)

        best = float(nll(cur[None])[0])
        while step >= SEARCH_MIN_STEP:
            cands = []
            for i in range(cur.size):
                for sgn in (step, -step):
                    c = cur.copy()
                    c[i] = max(c[i] + sgn, floor[i])
                    cands.append(c)
            vals = nll(np.array(cands))
            j = int(np.argmin(vals))
            if vals[j] < best - 1e-9:
                best, cur = float(vals[j]), cands[j]
            else:
                step /= 2
        self.noise = 10.0 ** cur


def refine(seg: Segments, start: ShootingFit, r_w: float, sigma: np.ndarray,
           friction: bool | str = False, bootstrap: int = 2000, seed: int = 0,
           cpi_seed: int = 0) -> ShootingFit:
    """The prediction-error fit of the constants from the shooting fit ``start`` (its
    constants, sensor biases and CPI response) on the training segments ``seg``; the
    bootstrap over blocks of a quarter segment. Raises :class:`FitError` when the
    filter cannot run (no stretch long enough, or it leaves the finite numbers)."""
    fitted_bias = bool(np.any(start.bias_std > 0))
    prob = _Problem(seg, start.params, r_w, sigma, friction, sensor_bias=fitted_bias,
                    bias=start.bias)
    parts = stretches(seg, sigma)
    if not parts:
        raise FitError("identification: no unbroken stretch of the log is long enough "
                       "for the Kalman predictor")
    pem = _Pem(prob, parts, np.asarray(sigma, float))
    n_p, n_z = prob.n_p, prob.n_p + prob.n_b
    z0 = np.zeros(n_z)
    if n_p > N_LUMPED:
        z0[N_LUMPED:n_p] = np.asarray(start.params, float)[N_LUMPED:n_p] / \
            FRICTION_SCALE[:n_p - N_LUMPED]
    if prob.n_b:
        z0[n_p:] = prob.z_of(start.bias)
    pem.choose_noise(z0)

    def jac(z: np.ndarray) -> np.ndarray:
        return pem.jacobian(z)[0]

    # the residual marks a filter that left the finite numbers with 1e8
    if np.max(np.abs(pem.residual(z0))) >= 1e8:
        raise FitError("identification: the Kalman predictor leaves the finite numbers "
                       "at the shooting fit's constants")
    sol = least_squares(pem.residual, z0, jac=jac, method="lm", x_scale="jac",
                        xtol=1e-10, ftol=1e-12, gtol=1e-10, max_nfev=100)
    z = sol.x
    J, ws = pem.jacobian(z)
    r = np.concatenate([w.reshape(-1) for w in ws])
    if not (np.all(np.isfinite(J)) and np.all(np.isfinite(r))) or np.max(np.abs(r)) >= 1e8:
        raise FitError("identification: the Kalman predictor's fit left the finite numbers")
    # blocks of a quarter segment: the units of the bootstrap and the sandwich
    ny = ws[0].shape[1]
    A_l, u_l, logs = [], [], []
    row = 0
    for st, w in zip(parts, ws, strict=True):
        m = w.shape[0]
        Jb = J[row:row + m * ny].reshape(m, ny, n_z)
        rb = w
        row += m * ny
        nb = max(1, BLOCKS_PER_SEGMENT * m // (seg.n + 1))
        for c in np.array_split(np.arange(m), nb):
            Jc = Jb[c].reshape(-1, n_z)
            rc = rb[c].reshape(-1)
            A_l.append(Jc.T @ Jc)
            u_l.append(Jc.T @ rc)
            logs.append(st.log)
    A = np.array(A_l)
    u = np.array(u_l)
    K = A.shape[0]
    # the degrees of freedom the fit uses up: the constants, the biases and the four noise
    # intensities chosen from the same data (on 8-s logs the intervals came out about 8 %
    # too narrow counting the constants and biases alone)
    dof = float(max(K - n_z - NOISE_START.size, 1))
    s2 = float(r @ r) / max(1, r.size - n_z)
    cov_z_naive, cov_z_sand = _jacobian_covariances(A, u, s2)
    cov_z_sand = cov_z_sand * (K - 1) / dof
    d = _dp_dz(prob, z[:n_p])
    sandwich = cov_z_sand[:n_p, :n_p] * np.outer(d, d)
    bias_std = prob.bias_of(np.sqrt(np.diag(cov_z_sand)[n_p:])) if prob.n_b \
        else start.bias_std
    cpi = start.cpi_dz
    cov_cpi = (cpi.T @ cpi * np.outer(d, d)) if cpi.size else np.zeros((n_p, n_p))
    if bootstrap > 0:
        boot_z = z + (_one_step_bootstrap(A, u, z, bootstrap, seed, np.array(logs)) - z) \
            * np.sqrt(K / dof)
        if cpi.size:
            draws = np.random.default_rng(cpi_seed).standard_normal((bootstrap, cpi.shape[0]))
            boot_z[:, :n_p] = boot_z[:, :n_p] + draws @ cpi
        boot = prob.params(boot_z[:, :n_p])
        cov = np.cov(boot.T).reshape(n_p, n_p)
        if prob.n_b:
            bias_std = prob.bias_of(np.std(boot_z[:, n_p:], axis=0, ddof=1))
    else:
        boot, cov = np.zeros((0, n_p)), sandwich + cov_cpi
    # condition of the constants with the biases projected out
    Hf = A.sum(0)
    H = Hf[:n_p, :n_p] - Hf[:n_p, n_p:] @ np.linalg.pinv(Hf[n_p:, n_p:]) @ Hf[n_p:, :n_p] \
        if prob.n_b else Hf
    with np.errstate(all="ignore"):
        Hn = np.sqrt(np.diag(H))
        C = H / np.outer(Hn, Hn)
    ev = np.linalg.eigvalsh(C) if np.all(np.isfinite(C)) else np.array([0.0, 1.0])
    return replace(start, params=prob.params(z[:n_p]), cov=cov, cov_sandwich=sandwich,
                   cov_naive=cov_z_naive[:n_p, :n_p] * np.outer(d, d), boot=boot,
                   bias=prob.bias_of(z[n_p:]) if prob.n_b else start.bias,
                   bias_std=bias_std,
                   cost=0.5 * float(r @ r), n_residuals=int(r.size), n_segments=K,
                   condition=float(np.sqrt(ev[-1] / max(ev[0], 1e-300))),
                   nfev=int(sol.nfev), reduced=(A, u, z), cov_cpi=cov_cpi, dof=dof,
                   method="kalman", noise=tuple(float(v) for v in pem.noise))


"""The numba kernels behind :mod:`.kernels` (imported only when numba is installed)."""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np


@numba.njit(cache=True, nogil=True, error_model="numpy")
def derivatives(x: Any, alpha: Any, beta: Any, gamma: Any, eps: Any, r_w: Any,
                mu_v: Any, mu_c: Any, inertia_z: Any, yaw_damping: Any,
                smoothing: float, torque: Any, tau_z: Any, force: Any,
                height: Any, dx: Any) -> None:  # pragma: no cover - compiled
    # the same expressions, in the same order, as sim.plant.derivatives and
    # model.accelerations_lumped (per robot, both planes)
    for i in range(x.shape[1]):
        a, b, g, e, r = alpha[i], beta[i], gamma[i], eps[i], r_w[i]
        for j in range(2):
            phi, dth, dph = x[1 + 4 * j, i], x[2 + 4 * j, i], x[3 + 4 * j, i]
            s, c = math.sin(phi), math.cos(phi)
            f = force[j, i]
            q1 = torque[j, i] + r * f - mu_v[i] * dth
            if mu_c[i] != 0.0:
                q1 = q1 - mu_c[i] * math.tanh(dth / smoothing)
            q2 = (r + height[i] * c) * f
            m12 = a + b * c
            m22 = a + g + 2.0 * b * c
            centripetal = b * s * dph * dph
            r1 = q1 + centripetal
            r2 = q2 + centripetal + e * s
            det = a * m22 - m12 * m12
            dx[4 * j, i] = dth
            dx[1 + 4 * j, i] = dph
            dx[2 + 4 * j, i] = (m22 * r1 - m12 * r2) / det
            dx[3 + 4 * j, i] = (a * r2 - m12 * r1) / det
        dyaw = x[9, i]
        dx[8, i] = dyaw
        dx[9, i] = (tau_z[i] - yaw_damping[i] * dyaw) / inertia_z[i]
        roll0, roll1 = x[2, i] + x[3, i], x[6, i] + x[7, i]
        phi0, phi1 = x[1, i], x[5, i]
        sp, cp = math.sin(phi0), math.cos(phi0)
        sr, cr = math.sin(-phi1), math.cos(-phi1)
        a0, a1 = -roll1, roll0
        b0 = cp * a0
        b2 = sp * a0
        dp, dr = x[3, i], -x[7, i]
        dx[10, i] = b0 - (dr - dyaw * sp)
        dx[11, i] = cr * a1 + sr * b2 - (dp * cr + dyaw * cp * sr)
        dx[12, i] = -sr * a1 + cr * b2 - (-dp * sr + dyaw * cp * cr)
        cy, sy = math.cos(x[8, i]), math.sin(x[8, i])
        vx, vy = r * roll0, r * roll1
        dx[13, i] = cy * vx - sy * vy
        dx[14, i] = sy * vx + cy * vy

@numba.njit(cache=True, nogil=True, error_model="numpy")
def rk4(x0: Any, dt: float, n_sub: int, alpha: Any, beta: Any, gamma: Any, eps: Any,
        r_w: Any, mu_v: Any, mu_c: Any, inertia_z: Any, yaw_damping: Any,
        smoothing: float, torque: Any, tau_z: Any, force: Any, height: Any
        ) -> Any:  # pragma: no cover - compiled
    x = x0.copy()
    n, m = x.shape
    k1, k2, k3, k4 = (np.empty((n, m)), np.empty((n, m)), np.empty((n, m)),
                      np.empty((n, m)))
    y = np.empty((n, m))
    h = dt / n_sub
    for _ in range(n_sub):
        derivatives(x, alpha, beta, gamma, eps, r_w, mu_v, mu_c, inertia_z,
                    yaw_damping, smoothing, torque, tau_z, force, height, k1)
        for p in range(n):
            for q in range(m):
                y[p, q] = x[p, q] + 0.5 * h * k1[p, q]
        derivatives(y, alpha, beta, gamma, eps, r_w, mu_v, mu_c, inertia_z,
                    yaw_damping, smoothing, torque, tau_z, force, height, k2)
        for p in range(n):
            for q in range(m):
                y[p, q] = x[p, q] + 0.5 * h * k2[p, q]
        derivatives(y, alpha, beta, gamma, eps, r_w, mu_v, mu_c, inertia_z,
                    yaw_damping, smoothing, torque, tau_z, force, height, k3)
        for p in range(n):
            for q in range(m):
                y[p, q] = x[p, q] + h * k3[p, q]
        derivatives(y, alpha, beta, gamma, eps, r_w, mu_v, mu_c, inertia_z,
                    yaw_damping, smoothing, torque, tau_z, force, height, k4)
        w = h / 6.0
        for p in range(n):
            for q in range(m):
                x[p, q] = x[p, q] + w * (k1[p, q] + 2.0 * k2[p, q] + 2.0 * k3[p, q]
                                         + k4[p, q])
    return x



@numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _planar_acc(a: float, b: float, ag: float, e: float, mu_v: float, mu_c: float,
                friction: bool, coulomb: bool, smoothing: float, ph: float, dth: float,
                dph: float, T: float) -> tuple[float, float]:  # pragma: no cover - compiled
    # the same expressions, in the same order, as identify.prediction.predict's acc()
    s, c = math.sin(ph), math.cos(ph)
    q1 = T - mu_v * dth if friction else T
    if coulomb:
        q1 = q1 - mu_c * math.tanh(dth / smoothing)
    bc = b * c
    m12 = a + bc
    m22 = ag + 2.0 * bc
    cen = b * s * dph * dph
    r1 = q1 + cen
    r2 = cen + e * s
    det = a * m22 - m12 * m12
    return (m22 * r1 - m12 * r2) / det, (a * r2 - m12 * r1) / det


@numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _rk4_tick(ak: float, bk: float, agk: float, ek: float, mv: float, mc: float,
              friction: bool, coulomb: bool, smoothing: float, th: float, ph: float,
              dth: float, dph: float, T: float, h: float
              ) -> tuple[float, float, float, float]:  # pragma: no cover - compiled
    # one tick of identify.prediction.predict, the same expressions in the same order
    k1a, k1b = _planar_acc(ak, bk, agk, ek, mv, mc, friction, coulomb, smoothing,
                           ph, dth, dph, T)
    ph2, dth2, dph2 = ph + 0.5 * h * dph, dth + 0.5 * h * k1a, dph + 0.5 * h * k1b
    k2a, k2b = _planar_acc(ak, bk, agk, ek, mv, mc, friction, coulomb, smoothing,
                           ph2, dth2, dph2, T)
    ph3, dth3, dph3 = ph + 0.5 * h * dph2, dth + 0.5 * h * k2a, dph + 0.5 * h * k2b
    k3a, k3b = _planar_acc(ak, bk, agk, ek, mv, mc, friction, coulomb, smoothing,
                           ph3, dth3, dph3, T)
    ph4, dth4, dph4 = ph + h * dph3, dth + h * k3a, dph + h * k3b
    k4a, k4b = _planar_acc(ak, bk, agk, ek, mv, mc, friction, coulomb, smoothing,
                           ph4, dth4, dph4, T)
    h6 = h / 6.0
    return (th + h6 * (dth + 2.0 * dth2 + 2.0 * dth3 + dth4),
            ph + h6 * (dph + 2.0 * dph2 + 2.0 * dph3 + dph4),
            dth + h6 * (k1a + 2.0 * k2a + 2.0 * k3a + k4a),
            dph + h6 * (k1b + 2.0 * k2b + 2.0 * k3b + k4b))


@numba.njit(cache=True, nogil=True, error_model="numpy")
def predict(a: Any, b: Any, ag: Any, e: Any, mu_v: Any, mu_c: Any, friction: bool,
            coulomb: bool, smoothing: float, x0: Any, torque: Any, steps: Any
            ) -> Any:  # pragma: no cover - compiled
    """identify.prediction.predict, one window at a time: constants (K,), x0 (K, 4),
    torque and steps (K, N); states (K, N, 4)."""
    K, N = torque.shape
    out = np.empty((K, N, 4))
    for k in range(K):
        ak, bk, agk, ek, mv, mc = a[k], b[k], ag[k], e[k], mu_v[k], mu_c[k]
        th, ph, dth, dph = x0[k, 0], x0[k, 1], x0[k, 2], x0[k, 3]
        for j in range(N):
            th, ph, dth, dph = _rk4_tick(ak, bk, agk, ek, mv, mc, friction, coulomb,
                                         smoothing, th, ph, dth, dph, torque[k, j],
                                         steps[k, j])
            out[k, j, 0], out[k, j, 1], out[k, j, 2], out[k, j, 3] = th, ph, dth, dph
    return out


@numba.njit(cache=True, nogil=True, error_model="numpy")
def residuals(a: Any, b: Any, ag: Any, e: Any, mu_v: Any, mu_c: Any, friction: bool,
              coulomb: bool, smoothing: float, x0: Any, torque: Any, steps: Any, meas: Any,
              sigma: Any, reps: int) -> Any:  # pragma: no cover - compiled
    """identify.prediction.residuals: ``reps`` variants of each of K windows, constants
    and x0 per variant (K * reps, ...), torque and steps per window (K, N), measurements
    (K, N + 1, 3) of (theta, phi, phi'); residuals (K, reps, (N + 1) * 3)."""
    K, N = torque.shape
    out = np.empty((K, reps, (N + 1) * 3))
    s0, s1, s2 = sigma[0], sigma[1], sigma[2]
    for k in range(K):
        for v in range(reps):
            w = k * reps + v
            ak, bk, agk, ek, mv, mc = a[w], b[w], ag[w], e[w], mu_v[w], mu_c[w]
            th, ph, dth, dph = x0[w, 0], x0[w, 1], x0[w, 2], x0[w, 3]
            o = out[k, v]
            o[0] = (th - meas[k, 0, 0]) / s0
            o[1] = (ph - meas[k, 0, 1]) / s1
            o[2] = (dph - meas[k, 0, 2]) / s2
            for j in range(N):
                th, ph, dth, dph = _rk4_tick(ak, bk, agk, ek, mv, mc, friction, coulomb,
                                             smoothing, th, ph, dth, dph, torque[k, j],
                                             steps[k, j])
                q = 3 * (j + 1)
                o[q] = (th - meas[k, j + 1, 0]) / s0
                o[q + 1] = (ph - meas[k, j + 1, 1]) / s1
                o[q + 2] = (dph - meas[k, j + 1, 2]) / s2
    return out



@numba.njit(cache=True, nogil=True, error_model="numpy")
def kalman(a: Any, b: Any, ag: Any, e: Any, mu_v: Any, mu_c: Any, friction: bool,
           coulomb: bool, smoothing: float, noise: Any, r_base: Any, y: Any, off: Any,
           use: Any, torque: Any, steps: Any, x0: Any, p0: Any, ny: int
           ) -> tuple[Any, Any]:  # pragma: no cover - compiled
    """identify.kalman.innovations, one row at a time: constants (R,), noise (R, 4),
    measurements y (N, 3) less the row's offsets off (R, 3), update mask (N,), torque
    and steps (N,), start state (4,) and its variances (4,); whitened innovations
    (R, N, ny) and the log-determinants (R,). The same steps as the numpy path."""
    R = a.shape[0]
    N = torque.shape[0]
    out = np.zeros((R, N, ny))
    logdet = np.zeros(R)
    Ac = np.zeros((4, 4))
    A = np.zeros((4, 4))
    T1 = np.zeros((4, 4))
    T2 = np.zeros((4, 4))
    P = np.zeros((4, 4))
    Q = np.zeros((4, 4))
    bc = np.zeros(4)
    ab = np.zeros(4)
    L = np.zeros((3, 3))
    Y = np.zeros((3, 4))
    w = np.zeros(3)
    ev = np.zeros(3)
    rm = np.zeros(3)
    x = np.zeros(4)
    ch = np.array([0, 1, 3])
    for r in range(R):
        ar, br, agr, er, mvr, mcr = a[r], b[r], ag[r], e[r], mu_v[r], mu_c[r]
        m11, m12, m22 = ar, ar + br, agr + 2.0 * br
        det = m11 * m22 - m12 * m12
        i00, i01, i11 = m22 / det, -m12 / det, m11 / det
        Ac[:, :] = 0.0
        Ac[0, 2] = 1.0
        Ac[1, 3] = 1.0
        Ac[2, 1] = i01 * er
        Ac[3, 1] = i11 * er
        if friction:
            Ac[2, 2] = -i00 * mvr
            Ac[3, 2] = -i01 * mvr
        bc[0], bc[1], bc[2], bc[3] = 0.0, 0.0, i00, i01
        for i in range(4):
            acc = 0.0
            for j in range(4):
                acc += Ac[i, j] * bc[j]
            ab[i] = acc
        rm[0] = noise[r, 2]
        rm[1] = r_base[1] * noise[r, 3]
        rm[2] = r_base[2] * noise[r, 3]
        x[0], x[1], x[2], x[3] = x0[0], x0[1] - off[r, 1], x0[2], x0[3] - off[r, 2]
        P[:, :] = 0.0
        for i in range(4):
            P[i, i] = p0[i]
        h_last = -1.0
        for k in range(N):
            if use[k]:
                # S = C P C' + R, its Cholesky factor L; w = L^-1 e; Y = L^-1 C P
                for i in range(ny):
                    for j in range(i + 1):
                        acc = P[ch[i], ch[j]] + (rm[i] if i == j else 0.0)
                        for q in range(j):
                            acc -= L[i, q] * L[j, q]
                        if i == j:
                            L[i, i] = math.sqrt(acc)
                        else:
                            L[i, j] = acc / L[j, j]
                    ev[i] = y[k, i] - off[r, i] - x[ch[i]]
                for i in range(ny):
                    acc = ev[i]
                    for q in range(i):
                        acc -= L[i, q] * w[q]
                    w[i] = acc / L[i, i]
                    out[r, k, i] = w[i]
                    logdet[r] += 2.0 * math.log(L[i, i])
                    for j in range(4):
                        acc = P[ch[i], j]
                        for q in range(i):
                            acc -= L[i, q] * Y[q, j]
                        Y[i, j] = acc / L[i, i]
                # x += Y' w; P -= Y' Y
                for j in range(4):
                    acc = 0.0
                    for i in range(ny):
                        acc += Y[i, j] * w[i]
                    x[j] += acc
                for p_ in range(4):
                    for j in range(4):
                        acc = 0.0
                        for i in range(ny):
                            acc += Y[i, p_] * Y[i, j]
                        P[p_, j] -= acc
            if k == N - 1:
                break
            h = steps[k]
            th, ph, dth, dph = _rk4_tick(ar, br, agr, er, mvr, mcr, friction, coulomb,
                                         smoothing, x[0], x[1], x[2], x[3], torque[k], h)
            x[0], x[1], x[2], x[3] = th, ph, dth, dph
            if h != h_last:
                # RK4 of the linear model: exp(h Ac)'s Taylor polynomial to 4th order,
                # and the torque disturbance over the tick to third order in h
                for i in range(4):
                    for j in range(4):
                        T1[i, j] = 1.0 if i == j else 0.0
                        A[i, j] = T1[i, j]
                for n in range(1, 5):
                    for i in range(4):
                        for j in range(4):
                            acc = 0.0
                            for q in range(4):
                                acc += T1[i, q] * Ac[q, j]
                            T2[i, j] = acc * h / n
                    for i in range(4):
                        for j in range(4):
                            T1[i, j] = T2[i, j]
                            A[i, j] += T2[i, j]
                for i in range(4):
                    for j in range(4):
                        Q[i, j] = noise[r, 0] * (
                            h * bc[i] * bc[j] + 0.5 * h * h * (ab[i] * bc[j] + bc[i] * ab[j])
                            + h * h * h / 3.0 * ab[i] * ab[j])
                Q[0, 0] += h * noise[r, 1]
                h_last = h
            # P = A P A' + Q
            for i in range(4):
                for j in range(4):
                    acc = 0.0
                    for q in range(4):
                        acc += A[i, q] * P[q, j]
                    T1[i, j] = acc
            for i in range(4):
                for j in range(i, 4):
                    acc = Q[i, j]
                    for q in range(4):
                        acc += T1[i, q] * A[j, q]
                    P[i, j] = acc
                    P[j, i] = acc
    return out, logdet

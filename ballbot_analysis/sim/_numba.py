"""The numba kernels behind :mod:`.kernels` (imported only when numba is installed)."""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def derivatives(x: Any, alpha: Any, beta: Any, gamma: Any, eps: Any, r_w: Any,
                mu_v: Any, mu_c: Any, inertia_z: Any, yaw_damping: Any,
                smoothing: float, torque: Any, tau_z: Any, force: Any,
                height: Any, dx: Any) -> None:  # pragma: no cover - compiled
    # the same expressions, in the same order, as plant.derivatives and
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

@numba.njit(cache=True, nogil=True)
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


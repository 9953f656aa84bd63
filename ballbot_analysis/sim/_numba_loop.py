"""The closed loop's sensing and control tick compiled (the ``fast`` extra, numba).

:func:`sense_control` does for a whole batch, in one call, what
:func:`ballbot_analysis.sim.engine.run`'s numpy path does between reading the state
and integrating the plant: the IMU and odometry readings, the odometry and position
estimates, the controller, the torque limit and the drive's allocation limit. It
evaluates the same expressions in the same order, so the two paths agree to rounding
(the tests hold them to 1e-12). The random draws stay in numpy (the caller passes the
noise), so both paths use the same random stream.

Imported only when numba is installed (see :mod:`ballbot_analysis.accelerate`).
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np

INCH = 0.0254

# odometry kinds
MOUSE, ENCODERS = 0, 1
# controller kinds (OFF: no torque)
OFF, PID, LQR, LQR_REDUCED = 0, 1, 2, 3
# the per-tick input row (one row per tick, shared by the batch)
R_XREF, R_VREF, R_AREF, R_JREF, R_DITHER = 0, 2, 4, 6, 8
R_YAW, R_YAW_RATE, R_FORCE, R_HEIGHT, N_REF = 10, 11, 12, 14, 15
# the controller's constants
(C_STATION, C_LB, C_RW, C_V, C_ALPHA, C_BETA, C_GAMMA, C_EPS, C_MUV, C_MUC, C_SMOOTH,
 C_KLEAN, C_YAW_KP, C_YAW_KD, C_YAW_ON, N_CTL) = range(16)
# the PID gains, per robot (a batch may tune them)
G_KP, G_KI, G_KD, G_KPS, G_KDS, N_GAINS = range(6)
# the drive's constants
D_TORQUE_MAX, D_LIMIT, N_DRIVE = range(3)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def sense_control(k: int, dt: float, x: Any, ref: Any,
                  noise_lean: Any, noise_yaw: Any, noise_gyro: Any, noise_count: Any,
                  lean_bias: Any, gyro_bias: Any, r_w: Any,
                  odo_kind: int, A: Any, P: Any, cpi_true: Any, cpi_nominal: Any,
                  slip: float, enc_k: float, enc_res: float,
                  prev_omega: Any, theta_est: Any, pos_est: Any, prev_lean: Any,
                  acc: Any, last: Any,
                  ctl_kind: int, ctl: Any, gains: Any, K: Any, integral: Any,
                  drive: Any, bound: Any, M: Any,
                  lean_m: Any, yaw_m: Any, rates_m: Any, raw: Any, tau: Any, tau_cmd: Any,
                  lean_ref: Any, true_rates: Any, plane_torque: Any, f_plane: Any,
                  height: Any) -> None:  # pragma: no cover - compiled
    B = x.shape[1]
    m = A.shape[0]
    n_drive = M.shape[0]
    d_omega = np.empty(3)
    d_est = np.empty(3)
    vec = np.empty(m)
    tq = np.empty(3)
    for i in range(B):
        # IMU: body rates from the Euler rates (frames.body_rates), bias, then noise
        lx, ly, dyaw = x[1, i], x[5, i], x[9, i]
        dlx, dly = x[3, i], x[7, i]
        p, r, dp, dr = lx, -ly, dlx, -dly
        sp, cp, sr, cr = math.sin(p), math.cos(p), math.sin(r), math.cos(r)
        w0 = dr - dyaw * sp
        w1 = dp * cr + dyaw * cp * sr
        w2 = -dp * sr + dyaw * cp * cr
        true_rates[i, 0], true_rates[i, 1], true_rates[i, 2] = w0, w1, w2
        lm0 = lx + lean_bias[i, 0] + noise_lean[i, 0]
        lm1 = ly + lean_bias[i, 1] + noise_lean[i, 1]
        ym = x[8, i] + noise_yaw[i]
        g0 = w0 + gyro_bias[i, 0] + noise_gyro[i, 0]
        g1 = w1 + gyro_bias[i, 1] + noise_gyro[i, 1]
        g2 = w2 + gyro_bias[i, 2] + noise_gyro[i, 2]
        lean_m[i, 0], lean_m[i, 1], yaw_m[i] = lm0, lm1, ym
        rates_m[i, 0], rates_m[i, 1], rates_m[i, 2] = g0, g1, g2
        # odometry: the ball's rotation since the last tick, read and estimated back
        for j in range(3):
            om = x[10 + j, i]
            d_omega[j] = om - prev_omega[i, j]
            prev_omega[i, j] = om
        if odo_kind == MOUSE:  # MouseArray.counts, .quantize, .rotation_estimate
            for a in range(m):
                d = d_omega[0] * A[a, 0] + d_omega[1] * A[a, 1] + d_omega[2] * A[a, 2]
                if slip != 0.0 and a % 2 == 0:
                    d = d * (1.0 - slip)
                real = d * cpi_true[i, a] / INCH + noise_count[i, a]
                before = math.floor(acc[i, a])
                acc[i, a] = acc[i, a] + real
                c = math.floor(acc[i, a]) - before
                raw[i, a] = c
                vec[a] = c * (INCH / cpi_nominal[a])
        else:  # EncoderArray.read, .rotation_estimate
            for a in range(m):
                inc = (enc_k * d_omega[0] * A[a, 0] + enc_k * d_omega[1] * A[a, 1]
                       + enc_k * d_omega[2] * A[a, 2])
                acc[i, a] = acc[i, a] + inc
                angle = math.floor(acc[i, a] / enc_res) * enc_res
                raw[i, a] = angle
                vec[a] = angle - last[i, a]
                last[i, a] = angle
        for j in range(3):
            s = 0.0
            for a in range(m):
                s += vec[a] * P[j, a]
            d_est[j] = s
        dth0, dth1 = d_est[1], -d_est[0]
        theta_est[i, 0] = theta_est[i, 0] + dth0
        theta_est[i, 1] = theta_est[i, 1] + dth1
        if k:
            v_th0, v_th1 = dth0 / dt, dth1 / dt
            dl0, dl1 = lm0 - prev_lean[i, 0], lm1 - prev_lean[i, 1]
        else:
            v_th0 = v_th1 = dl0 = dl1 = 0.0
        prev_lean[i, 0], prev_lean[i, 1] = lm0, lm1
        # the position estimate and the references, in the controller's yaw frame
        c, s = math.cos(ym), math.sin(ym)
        u0, u1 = r_w[i] * (dth0 + dl0), r_w[i] * (dth1 + dl1)
        pos_est[i, 0] = pos_est[i, 0] + (c * u0 - s * u1)
        pos_est[i, 1] = pos_est[i, 1] + (s * u0 + c * u1)
        si = -s  # the inverse rotation
        vel0 = c * ref[R_VREF] - si * ref[R_VREF + 1]
        vel1 = si * ref[R_VREF] + c * ref[R_VREF + 1]
        klean = ctl[C_KLEAN]
        pp0 = klean * (c * ref[R_AREF] - si * ref[R_AREF + 1])
        pp1 = klean * (si * ref[R_AREF] + c * ref[R_AREF + 1])
        dpp0 = klean * (c * ref[R_JREF] - si * ref[R_JREF + 1])
        dpp1 = klean * (si * ref[R_JREF] + c * ref[R_JREF + 1])
        lean_ref[i, 0], lean_ref[i, 1] = pp0, pp1
        e0, e1 = ref[R_XREF] - pos_est[i, 0], ref[R_XREF + 1] - pos_est[i, 1]
        pe0, pe1 = c * e0 - si * e1, si * e0 + c * e1
        # the controller, plane by plane (control.runtime.ControlLaw)
        t_plane = (0.0, 0.0)
        if ctl_kind != OFF:
            t0 = _plane(ctl_kind, ctl, gains, K, integral, i, 0, dt, theta_est[i, 0], lm0,
                        v_th0, g1, pe0, vel0, pp0, dpp0)
            t1 = _plane(ctl_kind, ctl, gains, K, integral, i, 1, dt, theta_est[i, 1], lm1,
                        v_th1, -g0, pe1, vel1, pp1, dpp1)
            t_plane = (t0, t1)
        tp0 = t_plane[0] + ref[R_DITHER]
        tp1 = t_plane[1] + ref[R_DITHER + 1]
        tau_z = 0.0
        if ctl[C_YAW_ON] != 0.0:
            tau_z = ctl[C_YAW_KP] * (ref[R_YAW] - ym) + ctl[C_YAW_KD] * (ref[R_YAW_RATE] - g2)
        tau_cmd[i, 0], tau_cmd[i, 1], tau_cmd[i, 2] = -tp1, tp0, tau_z
        # the torque limit, then the drive's allocation limit (StatorArray/OmniwheelDrive)
        tm = drive[D_TORQUE_MAX]
        for j in range(3):
            v = tau_cmd[i, j]
            if v > tm:
                v = tm
            elif v < -tm:
                v = -tm
            if v > bound[j]:
                v = bound[j]
            elif v < -bound[j]:
                v = -bound[j]
            tq[j] = v
        peak = 0.0
        for q in range(n_drive):  # the stator forces or wheel torques of the torque
            f = tq[0] * M[q, 0] + tq[1] * M[q, 1] + tq[2] * M[q, 2]
            peak = max(peak, abs(f))
        fm = drive[D_LIMIT]
        scale = fm / peak if peak > fm else 1.0
        for j in range(3):
            tau[i, j] = tq[j] * scale
        plane_torque[0, i], plane_torque[1, i] = tau[i, 1], -tau[i, 0]
        # the push, from the world frame into the true yaw frame
        cy, sy = math.cos(x[8, i]), -math.sin(x[8, i])
        fx, fy = ref[R_FORCE], ref[R_FORCE + 1]
        f_plane[0, i] = cy * fx - sy * fy
        f_plane[1, i] = sy * fx + cy * fy
        height[i] = ref[R_HEIGHT]


@numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _plane(kind: int, ctl: Any, gains: Any, K: Any, integral: Any, i: int, j: int,
           dt: float,
           theta: float, phi: float, dtheta: float, dphi: float, pe: float, vel: float,
           phi_plan: float, dphi_plan: float) -> float:  # pragma: no cover - compiled
    rw = ctl[C_RW]
    sk = ctl[C_STATION]
    if kind == PID:
        lb = ctl[C_LB]
        phi_d = phi_plan
        if sk != 0.0:
            phi_d = phi_d + gains[i, G_KPS] * pe + gains[i, G_KDS] * (vel - rw * dtheta)
        x_d = lb * math.sin(phi_d)
        dx_d = lb * math.cos(phi_d) * dphi_plan
        e_com = x_d - lb * math.sin(phi)
        integral[i, j] = integral[i, j] + e_com * dt
        u = (gains[i, G_KP] * e_com + gains[i, G_KI] * integral[i, j]
             + gains[i, G_KD] * (dx_d - lb * math.cos(phi) * dphi))
        return -u
    k0, k1, k2, k3 = K[0], K[1], K[2], K[3]
    if kind == LQR:
        theta_r = theta + sk * pe / rw
        return (ctl[C_V] * theta_r - k0 * theta - k1 * (phi - phi_plan)
                - k2 * (dtheta - (vel / rw - dphi_plan)) - k3 * (dphi - dphi_plan))
    # the reduced design: an acceleration command, applied by inverse dynamics
    e = rw * theta
    e_r = e + sk * pe
    u = (ctl[C_V] * e_r - k2 * e - k0 * (phi - phi_plan) - k1 * (dphi - dphi_plan)
         - k3 * (rw * dtheta - vel))
    th_dd = u / rw
    a, b, g, eps = ctl[C_ALPHA], ctl[C_BETA], ctl[C_GAMMA], ctl[C_EPS]
    s, c = math.sin(phi), math.cos(phi)
    m12 = a + b * c
    m22 = a + g + 2 * b * c
    phi_dd = (eps * s + b * s * dphi ** 2 - m12 * th_dd) / m22
    friction = ctl[C_MUV] * dtheta + ctl[C_MUC] * math.tanh(dtheta / ctl[C_SMOOTH])
    return a * th_dd + m12 * phi_dd - b * s * dphi ** 2 + friction

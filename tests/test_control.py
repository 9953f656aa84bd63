"""Controllers: LQR optimality and precompensation, cascade stability."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import solve_continuous_lyapunov

from ballbot_analysis.control import (
    CascadeGains,
    cascade_closed_loop,
    design_lqr,
    design_lqr_reduced,
    is_stable,
)
from ballbot_analysis.model import PlanarParams

Q_REPORT = [10.0, 100.0, 1.0, 1000.0]


def _cost(A, B, K, Q, R, x0):
    """Infinite-horizon cost of u = -K x from x0, by a Lyapunov equation."""
    Acl = A - B @ K
    P = solve_continuous_lyapunov(Acl.T, -(Q + K.T @ np.atleast_2d(R) @ K))
    return float(x0 @ P @ x0)


def test_lqr_is_stable_and_optimal(simbot_params):
    d = design_lqr(simbot_params, Q_REPORT)
    assert np.all(d.closed_loop_poles.real < 0)
    Q, x0 = np.diag(Q_REPORT), np.array([0.1, 0.02, 0.0, 0.0])
    best = _cost(d.A, d.B, d.K, Q, 1.0, x0)
    rng = np.random.default_rng(0)
    for _ in range(20):  # any stabilising perturbation costs more
        K = d.K * (1 + 0.05 * rng.standard_normal(d.K.shape))
        if np.all(np.linalg.eigvals(d.A - d.B @ K).real < 0):
            assert _cost(d.A, d.B, K, Q, 1.0, x0) > best


def test_precompensation_reaches_the_reference(simbot_params, ball_rider):
    """Simulate the linear closed loop with u = V r - K x: theta (or e) settles at r."""
    for d in (design_lqr(simbot_params, Q_REPORT),
              design_lqr_reduced(PlanarParams.from_profile(ball_rider),
                                 ball_rider.controller.lqr_reduced.q_matrix())):
        r = 0.7
        sol = solve_ivp(lambda _t, x, d=d, r=r: (d.A_cl @ x + d.B[:, 0] * d.V * r), (0, 60),
                        np.zeros(4), rtol=1e-10, atol=1e-12)
        assert sol.y[d.ref_index, -1] == pytest.approx(r, rel=1e-6)


def test_cascade_stable_per_degree_unstable_per_radian(simbot_params):
    per_degree = CascadeGains()  # kp_s = 3°/m, kd_s = 0.7°·s/m in rad
    assert is_stable(simbot_params, per_degree)
    assert is_stable(simbot_params, per_degree, dt=1 / 200)
    assert not is_stable(simbot_params, CascadeGains(kp_s=3.0, kd_s=0.7))
    # inner loop alone holds the lean (wheel angle drifts: marginal poles at 0)
    ev = np.linalg.eigvals(cascade_closed_loop(simbot_params,
                                               CascadeGains(station_keeping=False)))
    assert np.all(ev.real < 1e-9)


def test_report_derivative_term_is_unstable(simbot_params):
    """kd (x_d' - r_w theta') instead of the lean rate: RHP poles whatever the sign of T."""
    from ballbot_analysis.model import linearize

    A, B = linearize(simbot_params)
    g, lb, rw = CascadeGains(station_keeping=False), simbot_params.l_b, simbot_params.r_w
    for sign in (1.0, -1.0):
        k_x = sign * -(g.kp * lb * np.array([0, -1.0, 0, 0]) + g.kd * np.array([0, 0, -rw, 0]))
        Acl = np.vstack([np.hstack([A + B @ k_x[None, :], B * (sign * -g.ki)]),
                         np.hstack([lb * np.array([[0, -1.0, 0, 0]]), [[0.0]]])])
        assert np.max(np.linalg.eigvals(Acl).real) > 0


def test_linear_cascade_predicts_the_simulator(simbot):
    """The linearised cascade and the nonlinear closed-loop simulation agree at small lean."""
    from ballbot_analysis import sim

    df = sim.simulate("balancing", simbot, seed=0, duration=1.5, noise=False,
                      cpi_true=simbot.odometry.cpi(), initial_lean_deg=0.05)
    p = PlanarParams.from_profile(simbot)
    Acl = cascade_closed_loop(p, CascadeGains(station_keeping=False), dt=1 / 200)
    x = np.array([0.0, np.deg2rad(0.05), 0.0, 0.0, 0.0])
    lean = []
    for _ in range(len(df)):
        lean.append(x[1])
        x = Acl @ x
    err = np.abs(np.array(lean) - df["true_lean_x"].to_numpy())
    assert err.max() < 0.03 * np.deg2rad(0.05)

"""The planar model, checked against independent computations."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from ballbot_analysis.model import (
    PlanarParams,
    accelerations,
    computed_torque,
    controllability_matrix,
    discretize,
    energy,
    is_controllable,
    linearize,
    mass_matrix,
    poles,
    reduced_linear,
)


def _f(params, x, u, **kw):
    th_dd, ph_dd = accelerations(params, x, u, **kw)
    return np.array([x[2], x[3], th_dd, ph_dd])


def test_explicit_accelerations_solve_the_euler_lagrange_equations(simbot_params):
    """M q'' + C + G = Q, with M, C, G built independently of the explicit solution."""
    rng = np.random.default_rng(0)
    lp = simbot_params.lumped()
    for _ in range(50):
        x = rng.normal(0, [1.0, 0.6, 2.0, 1.5])
        T, F, h = rng.normal(0, 5), rng.normal(0, 10), rng.uniform(0, 1)
        qdd = np.array(accelerations(simbot_params, x, T, force=F, push_height=h))
        phi, dph = x[1], x[3]
        M = mass_matrix(lp, phi)
        C = np.array([-lp.beta * np.sin(phi) * dph**2] * 2)
        G = np.array([0.0, -lp.eps * np.sin(phi)])
        # push: generalised force = d(application point x)/dq * F, point at
        # r_w (theta + phi) + h sin(phi) -> (r_w, r_w + h cos(phi))
        Q = np.array([T + simbot_params.r_w * F, (simbot_params.r_w + h * np.cos(phi)) * F])
        np.testing.assert_allclose(M @ qdd + C + G, Q, rtol=1e-10, atol=1e-9)


def test_push_generalised_force_by_virtual_work(simbot_params):
    """Q_e from finite differences of the application point's horizontal position."""
    r, h, phi0 = simbot_params.r_w, 0.5, 0.3

    def point(q):
        return r * (q[0] + q[1]) + h * np.sin(q[1])

    e = 1e-6
    jac = [(point(np.array([e, phi0])) - point(np.array([-e, phi0]))) / (2 * e),
           (point(np.array([0, phi0 + e])) - point(np.array([0, phi0 - e]))) / (2 * e)]
    x = np.array([0.0, phi0, 0.0, 0.0])
    d_with = np.array(accelerations(simbot_params, x, 0.0, force=7.0, push_height=h))
    d_without = np.array(accelerations(simbot_params, x, 0.0))
    M = mass_matrix(simbot_params.lumped(), phi0)
    np.testing.assert_allclose(M @ (d_with - d_without), 7.0 * np.array(jac), rtol=1e-8)


def test_linearisation_equals_finite_difference_jacobian(simbot_params, ball_rider):
    damped = PlanarParams(**{**simbot_params.to_dict(), "mu_v": 0.3})  # viscous / back-EMF
    for params in (simbot_params, PlanarParams.from_profile(ball_rider),
                   simbot_params.scaled(m_b=1.3, I_b=0.7, l_b=1.2), damped):
        A, B = linearize(params)
        x0, e = np.zeros(4), 1e-6
        A_fd = np.column_stack([(_f(params, x0 + e * np.eye(4)[i], 0.0)
                                 - _f(params, x0 - e * np.eye(4)[i], 0.0)) / (2 * e)
                                for i in range(4)])
        B_fd = (_f(params, x0, e) - _f(params, x0, -e)) / (2 * e)
        np.testing.assert_allclose(A, A_fd, rtol=1e-7, atol=1e-7)
        np.testing.assert_allclose(B[:, 0], B_fd, rtol=1e-7, atol=1e-9)


def test_printed_row_three_is_not_the_linearisation(simbot_params):
    """The source report's printed row three is not the linearisation: its A[2,1] and
    B[2] differ from the Jacobian."""
    alpha, beta, gamma, eps = simbot_params.lumped()
    den = beta**2 - alpha * gamma
    A, B = linearize(simbot_params)
    assert not np.isclose(A[2, 1], -beta * eps / den, rtol=1e-3)
    assert not np.isclose(B[2, 0], (beta + gamma) / den, rtol=1e-3)


def test_poles_closed_form_and_controllability(simbot_params):
    alpha, beta, gamma, eps = simbot_params.lumped()
    den = beta**2 - alpha * gamma
    p = np.sqrt(-alpha * eps / den)
    np.testing.assert_allclose(np.sort(poles(simbot_params).real), [-p, 0, 0, p], atol=1e-9)
    A, B = linearize(simbot_params)
    assert is_controllable(A, B)
    assert np.linalg.matrix_rank(controllability_matrix(A, B)) == 4
    # an input that only moves theta cannot stabilise phi
    assert not is_controllable(A, np.array([[0.0], [0.0], [1.0], [0.0]]))
    assert np.linalg.matrix_rank(controllability_matrix(A, np.array([[0.0], [0.0], [1.0],
                                                                     [0.0]]))) == 2


def test_zoh_discretisation_matches_augmented_exponential(simbot_params):
    A, B = linearize(simbot_params)
    dt = 1 / 200
    Ad, Bd = discretize(A, B, dt)
    M = np.zeros((5, 5))
    M[:4, :4], M[:4, 4:] = A, B
    E = expm(M * dt)
    np.testing.assert_allclose(Ad, E[:4, :4], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(Bd, E[:4, 4:], rtol=1e-12, atol=1e-14)


def test_free_motion_conserves_energy(simbot_params):
    x0 = np.array([0.0, 0.4, 1.0, -0.5])

    def rhs(_t, x):
        return _f(simbot_params, x, 0.0, friction=False)

    sol = solve_ivp(rhs, (0, 1.0), x0, method="DOP853", rtol=1e-12, atol=1e-12,
                    dense_output=True)
    E = energy(simbot_params, sol.y.T)
    assert np.ptp(E) / abs(E[0]) < 1e-9
    # and friction dissipates it
    fr = PlanarParams(**{**simbot_params.to_dict(), "mu_v": 0.5})
    sol_f = solve_ivp(lambda t, x: _f(fr, x, 0.0), (0, 0.5), x0, method="DOP853",
                      rtol=1e-10, atol=1e-10)
    assert energy(fr, sol_f.y[:, -1]) < energy(fr, x0) - 1e-3


def test_computed_torque_inverts_the_dynamics(simbot_params):
    rng = np.random.default_rng(1)
    p = PlanarParams(**{**simbot_params.to_dict(), "mu_v": 0.2, "mu_c": 0.1})
    for _ in range(20):
        x = rng.normal(0, [1, 0.5, 2, 1])
        want = rng.normal(0, 5)
        T = computed_torque(p, x, want)
        th_dd, _ = accelerations(p, x, T)
        assert th_dd == pytest.approx(want, rel=1e-9, abs=1e-9)


def test_reduced_model_is_the_jacobian_under_computed_torque(ball_rider):
    """State (tilt, tilt', e, e'), input e'': linearise phi'' of the nonlinear model with the
    torque that produces theta'' = u / r_w."""
    p = PlanarParams.from_profile(ball_rider)
    A, B = reduced_linear(p)

    def tilt_dd(phi, dphi, u):
        x = np.array([0.0, phi, 0.0, dphi])
        return accelerations(p, x, computed_torque(p, x, u / p.r_w))[1]

    e = 1e-6
    a_fd = (tilt_dd(e, 0, 0) - tilt_dd(-e, 0, 0)) / (2 * e)
    b_fd = (tilt_dd(0, 0, e) - tilt_dd(0, 0, -e)) / (2 * e)
    assert A[1, 0] == pytest.approx(a_fd, rel=1e-6)
    assert B[1, 0] == pytest.approx(b_fd, rel=1e-6)
    assert A[1, 1] == 0 and (tilt_dd(0, e, 0) - tilt_dd(0, -e, 0)) / (2 * e) == pytest.approx(
        0, abs=1e-6)


def test_lumped_physics_invariant(simbot_params):
    _, beta, _, eps = simbot_params.lumped()
    assert eps / beta == pytest.approx(simbot_params.g / simbot_params.r_w, rel=1e-12)

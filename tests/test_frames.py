"""Frames against explicit matrices and finite differences."""

from __future__ import annotations

import numpy as np

from ballbot_analysis import frames


def _rz(a):
    return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])


def _ry(a):
    return np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])


def _rx(a):
    return np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])


def _R(yaw, lx, ly):
    return _rz(yaw) @ _ry(lx) @ _rx(-ly)


def test_rotation_convention_and_round_trip():
    rng = np.random.default_rng(0)
    for yaw, lx, ly in rng.uniform(-1, 1, (20, 3)):
        R = frames.rotation(yaw, lx, ly).as_matrix()
        np.testing.assert_allclose(R, _R(yaw, lx, ly), atol=1e-12)
        y2, lx2, ly2 = frames.euler_from_rotation(frames.rotation(yaw, lx, ly))
        np.testing.assert_allclose([y2[0], lx2[0], ly2[0]], [yaw, lx, ly], atol=1e-12)
    # positive lean_x moves the body axis toward +x, positive lean_y toward +y
    assert _R(0, 0.1, 0)[0, 2] > 0 and _R(0, 0, 0.1)[1, 2] > 0
    assert np.isclose(frames.tilt(0.3, 0.4), np.arccos(_R(0, 0.3, 0.4)[2, 2]))


def test_body_rates_equal_finite_difference_of_rotation():
    rng = np.random.default_rng(1)
    for _ in range(10):
        a0, da = rng.uniform(-0.8, 0.8, 3), rng.normal(0, 1, 3)
        h = 1e-6
        Rm, Rp = _R(*(a0 - h * da)), _R(*(a0 + h * da))
        W = _R(*a0).T @ (Rp - Rm) / (2 * h)
        w_fd = np.array([W[2, 1], W[0, 2], W[1, 0]])
        w = frames.body_rates(a0[1], a0[2], da[0], da[1], da[2])
        np.testing.assert_allclose(w, w_fd, atol=1e-7)


def test_lean_rates_invert_the_gyro_reading_of_a_rotation():
    """The leans' rates from a body rate differenced from explicit matrices (not from
    body_rates): the gyro's y reading is lean_x' only upright."""
    rng = np.random.default_rng(2)
    for _ in range(10):
        a0, da = rng.uniform(-0.8, 0.8, 3), rng.normal(0, 1, 3)
        h = 1e-6
        W = _R(*a0).T @ (_R(*(a0 + h * da)) - _R(*(a0 - h * da))) / (2 * h)
        w = np.array([W[2, 1], W[0, 2], W[1, 0]])
        d_lx, d_ly = frames.lean_rates(a0[1], a0[2], w)
        np.testing.assert_allclose([d_lx, d_ly], da[1:], atol=1e-7)
    # leaning 0.3 rad sideways, a pure lean_x rate reads cos(0.3) of itself on the gyro
    w = np.array([frames.body_rates(0.0, 0.3, 0.0, 1.0, 0.0)])
    assert np.isclose(w[0, 1], np.cos(0.3))
    assert np.allclose(np.ravel(frames.lean_rates(0.0, 0.3, w)), (1.0, 0.0))


def test_relative_ball_rate_matches_rotation_and_planar_case():
    rng = np.random.default_rng(2)
    for _ in range(10):
        yaw, lx, ly = rng.uniform(-0.5, 0.5, 3)
        omega_w, w_b = rng.normal(size=3), rng.normal(size=3)
        want = _R(yaw, lx, ly).T @ omega_w - w_b
        got = frames.relative_ball_rate(lx, ly, _rz(yaw).T @ omega_w, w_b)
        np.testing.assert_allclose(got, want, atol=1e-12)
    # one plane: omega_rel = (0, theta', 0) exactly, whatever the lean
    th_d, ph, ph_d = 0.7, 0.4, -0.3
    w_b = frames.body_rates(ph, 0.0, 0.0, ph_d, 0.0)
    got = frames.relative_ball_rate(ph, 0.0, np.array([0.0, th_d + ph_d, 0.0]), w_b)
    np.testing.assert_allclose(got, [0.0, th_d, 0.0], atol=1e-12)


def test_plant_relative_rate_equals_frames(simbot):
    """The simulator's inlined 3-D relative rotation equals frames.relative_ball_rate."""
    from ballbot_analysis.model import PlanarParams
    from ballbot_analysis.sim.plant import OMEGA, PlantBatch, derivatives

    plant = PlantBatch.from_params([PlanarParams.from_profile(simbot)] * 5, 1.5, 0.5)
    rng = np.random.default_rng(3)
    x = rng.normal(0, 0.4, (15, 5))
    dx = derivatives(plant, x, np.zeros((2, 5)), np.zeros(5), np.zeros((2, 5)), np.zeros(5))
    lx, ly, dyaw = x[1], x[5], x[9]
    roll = x[[2, 6]] + x[[3, 7]]
    w_b = frames.body_rates(lx, ly, dyaw, x[3], x[7])
    want = frames.relative_ball_rate(lx, ly, np.stack([-roll[1], roll[0], 0 * lx], -1), w_b)
    np.testing.assert_allclose(dx[OMEGA].T, want, atol=1e-12)


def test_quaternion_helpers_match_scipy():
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(4)
    yaw, lx, ly = rng.uniform(-3, 3, 50), rng.uniform(-1, 1, 50), rng.uniform(-1, 1, 50)
    q = frames.quat_from_euler(yaw, lx, ly)
    R = frames.rotation(yaw, lx, ly)
    np.testing.assert_allclose(np.abs(np.sum(q * R.as_quat(), axis=1)), 1.0, atol=1e-12)
    v = rng.normal(size=(50, 3))
    np.testing.assert_allclose(frames.quat_apply(q, v), R.apply(v), atol=1e-12)
    q2 = frames.quat_from_euler(yaw + 0.1, lx - 0.05, ly + 0.02)
    R2 = Rotation.from_quat(q2)
    np.testing.assert_allclose(Rotation.from_quat(frames.quat_mul(q2, q)).as_matrix(),
                               (R2 * R).as_matrix(), atol=1e-12)
    rel = frames.quat_mul(q2, frames.quat_conj(q))
    np.testing.assert_allclose(frames.quat_to_rotvec(rel), (R2 * R.inv()).as_rotvec(),
                               atol=1e-10)
    mid = frames.quat_midpoint(q, q2)
    half = R * Rotation.from_rotvec(0.5 * (R.inv() * R2).as_rotvec())
    np.testing.assert_allclose(Rotation.from_quat(mid).as_matrix(), half.as_matrix(),
                               atol=1e-10)


def test_euler_from_quat_matches_scipy_everywhere():
    """The scipy-free conversion the readers use, against scipy's own, on random unit
    quaternions (either sign; any orientation away from gimbal lock)."""
    from scipy.spatial.transform import Rotation

    q = np.random.default_rng(7).standard_normal((5000, 4))
    want = frames.euler_from_rotation(Rotation.from_quat(q))
    got = frames.euler_from_quat(q)
    for w, g in zip(want, got, strict=True):
        assert np.abs(np.angle(np.exp(1j * (w - g)))).max() < 1e-12

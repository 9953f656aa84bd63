"""Sensor models: geometry, count conservation, quantisation."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from ballbot_analysis import sim
from ballbot_analysis.motor import OmniwheelDrive
from ballbot_analysis.sensors import INCH, EncoderArray, MouseArray, sensor_matrix


def test_sensor_matrix_matches_model_formula(simbot):
    """Rows (p × x), (p × y) with p_i = r (cos 2πi/3, -sin 2πi/3, 0)."""
    r = simbot.ball.radius
    S = sensor_matrix(simbot.odometry, r)
    for i in range(3):
        a = 2 * np.pi * i / 3
        p = r * np.array([np.cos(a), -np.sin(a), 0.0])
        x_ax, y_ax = np.array([0, 0, 1.0]), np.array([-np.sin(a), -np.cos(a), 0.0])
        np.testing.assert_allclose(S[2 * i], np.cross(p, x_ax), atol=1e-15)
        np.testing.assert_allclose(S[2 * i + 1], np.cross(p, y_ax), atol=1e-15)
    omega = np.array([0.3, -0.2, 0.5])
    np.testing.assert_allclose(np.linalg.pinv(S) @ (S @ omega), omega, atol=1e-12)
    # rolling reading of a facing sensor: -p · v for v = omega × (0,0,r) ... (x rolls, y yaws)
    assert np.allclose(S[1::2, :2], 0)  # y axes see only rotation about z


@given(st.lists(st.integers(-3200, 3200).map(lambda k: k / 64), min_size=1, max_size=200))
@settings(max_examples=100, deadline=None)
def test_counts_never_lose_a_count(increments):
    """Summed integer increments equal floor of the summed real-valued counts.

    Increments are multiples of 1/64, so every sum below is exact in floating point."""
    m = MouseArray(np.eye(2, 3), np.array([INCH, INCH]), np.array([[INCH, INCH]]))
    total, real = np.zeros(2, np.int64), np.zeros(2)
    for v in increments:
        step = np.array([[v, -v / 4]])
        total += m.quantize(step)[0]
        real += step[0]
        np.testing.assert_array_equal(total, np.floor(real))


def test_summed_counts_equal_true_surface_travel(simbot):
    """Over a whole drive, counts per axis equal ∫ true travel × CPI / inch within 1 count."""
    cpi = simbot.odometry.cpi() * np.array([1.02, 0.97, 1.01, 1.0, 0.99, 1.03])
    df = sim.simulate("trajectory", simbot, seed=3, duration=6, noise=False, cpi_true=cpi,
                      goal=[0.6, 0.3], yaw_rate_deg_s=10.0)
    S = sensor_matrix(simbot.odometry, simbot.ball.radius)
    rot = df[["true_rot_x", "true_rot_y", "true_rot_z"]].to_numpy()
    travel_counts = S @ (rot[-1] - rot[0]) * cpi / INCH
    cols = [f"mouse{i}_{a}" for i in range(3) for a in "xy"]
    counts = df[cols].to_numpy().sum(0)
    assert df[cols].dtypes.unique().tolist() == [np.dtype("int64")]
    np.testing.assert_array_less(np.abs(counts - travel_counts), 1.0 + 1e-9)
    assert np.abs(travel_counts).max() > 1000  # the drive really moved the ball


def test_encoders_quantise_and_invert():
    drive = OmniwheelDrive(wheel_torque_max=5.0)
    enc = EncoderArray(drive, 4096)
    rng = np.random.default_rng(0)
    total = np.zeros(3)
    est = np.zeros(3)
    for _ in range(500):
        d = rng.normal(0, 0.01, (1, 3))
        total += d[0]
        est += enc.rotation_estimate(enc.read(d))[0]
    true_wheels = drive.wheel_rates(total)
    read = enc.read(np.zeros((1, 3)))[0]
    assert np.all(np.abs(read - true_wheels) <= enc.resolution + 1e-12)
    np.testing.assert_allclose(drive.wheel_rates(est), read, atol=1e-12)

"""Global position reconstruction against simulated truth."""

from __future__ import annotations

import numpy as np
import pytest

from ballbot_analysis import sim
from ballbot_analysis.errors import ConfigError, InputError
from ballbot_analysis.reconstruct import reconstruct, trajectory
from ballbot_analysis.results.trajectory import plot_trajectory

SQUARE = [[2.5, 0], [2.5, 2.5], [0, 2.5], [0, 0], [2.5, 0], [2.5, 2.5], [0, 2.5], [0, 0.5]]


@pytest.fixture(scope="module")
def drive(simbot):
    """60 s, > 10 m, > 180° of yaw, lean up to ~3°, true CPI, no slip."""
    return sim.simulate("trajectory", simbot, seed=7, duration=60, cpi_true=simbot.odometry.cpi(),
                        waypoints=SQUARE, max_accel=0.32, yaw_rate_deg_s=6.0, t_start=0.5,
                        hold=0.5)


@pytest.mark.slow
def test_drive_meets_the_conditions(drive):
    lean = np.rad2deg(drive[["true_lean_x", "true_lean_y"]].abs().to_numpy().max())
    assert 2.5 < lean < 3.6
    assert np.rad2deg(np.ptp(drive["true_yaw"])) >= 180
    assert np.hypot(np.diff(drive["true_x"]), np.diff(drive["true_y"])).sum() >= 10


@pytest.mark.parametrize("use_gyro", [True, False])
def test_full_rotation_is_within_3_mm_and_small_angle_is_worse(drive, simbot, use_gyro):
    tr = trajectory(drive, simbot, use_gyro=use_gyro)
    err = np.hypot(tr["x"] - drive["true_x"], tr["y"] - drive["true_y"])
    err_small = np.hypot(tr["x_small"] - drive["true_x"], tr["y_small"] - drive["true_y"])
    assert err.max() <= 0.003
    assert err_small.max() > 3 * err.max()  # the small-angle form is several times worse
    assert tr.attrs["small_angle_diff_max_m"] == pytest.approx(
        np.hypot(tr["x"] - tr["x_small"], tr["y"] - tr["y_small"]).max())
    assert list(tr.columns[:9]) == ["t", "x", "y", "vx", "vy", "omega_x", "omega_y", "omega_z",
                                    "heading"]
    # per-tick velocity = mean over the tick: compare with the true displacement per tick
    dt = np.diff(drive["t"])
    v_err = np.hypot(tr["vx"][1:] - np.diff(drive["true_x"]) / dt,
                     tr["vy"][1:] - np.diff(drive["true_y"]) / dt)
    # from the gyro, velocity is clean; from differenced orientation it carries the IMU's
    # white lean noise (0.05° per tick is ~2.5 cm/s), which cancels in the position
    assert np.median(v_err) < (0.005 if use_gyro else 0.05)


def test_world_angular_velocity_matches_rolling(drive, simbot):
    traj = reconstruct(drive, simbot)
    tr = trajectory(drive, simbot)
    assert traj.path.equals(tr) and traj.to_frame().attrs == tr.attrs == traj.summary()
    from ballbot_analysis.errors import ConfigError
    from ballbot_analysis.results import Trajectory

    assert Trajectory.from_dict(traj.to_dict(table=True)) == traj  # the whole of it
    with pytest.raises(ConfigError, match="key 'path'"):
        Trajectory.from_dict(traj.to_dict())  # the summary alone has no table
    assert traj.path_length_m == pytest.approx(
        np.hypot(np.diff(drive["true_x"]), np.diff(drive["true_y"])).sum(), rel=1e-3)
    r = simbot.ball.radius
    np.testing.assert_allclose(r * tr["omega_y"][1:], tr["vx"][1:], atol=1e-9)
    np.testing.assert_allclose(-r * tr["omega_x"][1:], tr["vy"][1:], atol=1e-9)


def test_wrong_cpi_shows_and_calibration_fixes_it(simbot):
    from ballbot_analysis.calibration import CpiCalibration, layout_of
    from ballbot_analysis.results import SensorResult

    cpi = simbot.odometry.cpi() * np.array([1.04, 1, 0.97, 1, 1.02, 1])
    log = sim.simulate("trajectory", simbot, seed=2, duration=10, noise=False, cpi_true=cpi,
                       goal=[1.0, 0.5])
    raw = trajectory(log, simbot)
    cal = CpiCalibration("pinv", 3400.0, [
        SensorResult(j, "x", None, cpi[2 * j] / 3400, float(cpi[2 * j]), 0.0, None)
        for j in range(3)], layout_of(simbot), ref_distance_m=0.3)
    fixed = trajectory(log, simbot, calibration=cal)
    end = np.array([log["true_x"].iloc[-1], log["true_y"].iloc[-1]])
    e_raw = np.hypot(*(raw[["x", "y"]].iloc[-1].to_numpy() - end))
    e_fix = np.hypot(*(fixed[["x", "y"]].iloc[-1].to_numpy() - end))
    assert e_raw > 0.01 and e_fix < 1e-3
    other = {**layout_of(simbot), "n_sensors": 4, "directions": [[1, 0, 0]] * 4}
    bad = CpiCalibration("pinv", 3400.0, cal.sensors, other, ref_distance_m=0.3)
    with pytest.raises(ConfigError, match="different sensor layout"):
        trajectory(log, simbot, calibration=bad)


def test_ball_rider_encoders_through_the_same_interface(ball_rider):
    log = sim.simulate("trajectory", ball_rider, seed=3, duration=10, goal=[0.8, -0.4],
                       yaw_rate_deg_s=5.0)
    tr = trajectory(log, ball_rider)
    err = np.hypot(tr["x"] - log["true_x"], tr["y"] - log["true_y"])
    assert err.max() < 0.005  # encoder quantisation (4096 ticks/rev)
    assert tr.attrs["odometry"] == "encoders"


def test_missing_columns_are_named(simbot, drive):
    with pytest.raises(InputError, match=r"missing column\(s\) mouse1_x"):
        trajectory(drive.drop(columns=["mouse1_x"]), simbot)
    with pytest.raises(InputError, match=r"missing column\(s\) yaw"):
        trajectory(drive.drop(columns=["yaw"]), simbot)
    fig = plot_trajectory(trajectory(drive.iloc[:500], simbot), drive.iloc[:500])
    assert fig.axes[0].get_title() == "reconstructed ball path"


def test_plane_rotation_increments_undo_the_lean_exactly():
    """The planar theta from body-frame odometry, against rotations built with scipy: the
    ball's world rate is (theta' + phi') per plane in the yaw frame plus a spin, the body's
    rate is differenced from its rotation matrices, and the odometry sees their difference
    in the body frame. Reading the body-frame components as theta is off by cos(lean)."""
    import pandas as pd
    from scipy.spatial.transform import Rotation

    from ballbot_analysis.reconstruct import plane_rotation_increments

    fine, every = 2000.0, 20                  # integrate at 2 kHz, log at 100 Hz
    t = np.arange(0, 4.0 + 0.5 / fine, 1 / fine)
    lx, ly = 0.14 * np.sin(2.1 * t), 0.12 * np.cos(1.3 * t + 0.4)   # up to 8 degrees
    yaw = 0.3 * t + 0.2 * np.sin(t)
    th_x, th_y = 2.0 * np.sin(1.7 * t), -1.5 * np.sin(0.9 * t + 1.0)
    d = np.gradient
    roll_x, roll_y = d(th_x, t) + d(lx, t), d(th_y, t) + d(ly, t)
    spin = 0.4 * np.cos(0.7 * t)
    R = Rotation.from_euler("ZYX", np.column_stack([yaw, lx, -ly]))
    w_ball = Rotation.from_euler("z", yaw[:, None]).apply(np.column_stack([-roll_y, roll_x, spin]))
    h = 1 / fine                              # the body's world rate, centred differences
    w_body = np.zeros_like(w_ball)
    w_body[1:-1] = (R[2:] * R[:-2].inv()).as_rotvec() / (2 * h)
    rel = R.inv().apply(w_ball - w_body)      # what the odometry measures, body frame
    # per logged tick: the trapezoid integral of the body-frame rate since the last tick
    cum = np.r_[np.zeros((1, 3)), np.cumsum(0.5 * (rel[1:] + rel[:-1]) * h, axis=0)]
    idx = np.arange(every, t.size - every, every)
    d_rel = np.diff(cum[idx], axis=0, prepend=cum[idx[:1]])
    log = pd.DataFrame({"lean_x": lx[idx], "lean_y": ly[idx]})
    got = plane_rotation_increments(log, d_rel)[1:]
    want = np.column_stack([np.diff(th_x[idx]), np.diff(th_y[idx])])
    naive = np.column_stack([d_rel[1:, 1], -d_rel[1:, 0]])
    scale = np.abs(want).max()
    err = np.abs(got - want).max() / scale
    err_naive = np.abs(naive - want).max() / scale
    assert err < 1e-5
    assert err_naive > 1e-2                   # the cos(lean) error the transform removes
    # and over the whole run, theta's drift
    assert abs(got[:, 0].sum() - (th_x[idx[-1]] - th_x[idx[0]])) < 1e-3

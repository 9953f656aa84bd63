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

"""Frame consistency from the log alone, on logs whose mapping was deliberately broken
(the truth: how each was broken)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from ballbot_analysis import profiles, sim
from ballbot_analysis.consistency import fit_rotation, frame_consistency

PUSHES = [{"t": 1.0, "duration": 1.0, "force": 12.0, "direction_deg": 30.0},
          {"t": 6.0, "duration": 1.0, "force": 12.0, "direction_deg": 120.0}]


@pytest.fixture(scope="module", params=["ball_rider", "simbot"])
def robot(request):
    prof = profiles.load(request.param)
    return prof, sim.simulate("station-keeping", prof, seed=1, duration=12.0, pushes=PUSHES)


def test_fit_rotation_recovers_a_known_rotation_and_reflection():
    rng = np.random.default_rng(0)
    u = rng.standard_normal((500, 2))
    a = np.deg2rad(37.0)
    R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    f = fit_rotation(u, u @ R.T)
    assert f["rotation_deg"] == pytest.approx(37.0) and f["rotation_agreement"] > 0.999
    f = fit_rotation(u, (u * [1, -1]) @ R.T)
    assert f["reflection_deg"] == pytest.approx(37.0) and f["reflection_agreement"] > 0.999


def test_a_right_mapping_raises_no_warning(robot):
    prof, log = robot
    r = frame_consistency(log, prof)
    assert set(r["checks"]) == {"torque", "ball acceleration", "yaw"}
    assert r["checks"]["yaw"]["result"] == "cannot tell"  # it does not turn
    assert all(r["checks"][c]["result"] == "consistent" for c in ("torque", "ball acceleration")
               ), r["checks"]
    assert r["warnings"] == []


@pytest.mark.parametrize("broken,fix", [
    (lambda d: d.assign(lean_x=d["lean_y"], lean_y=d["lean_x"]), "swapped"),
    (lambda d: d.assign(lean_x=-d["lean_x"]), "lean_x has its sign flipped"),
    (lambda d: d.assign(lean_y=-d["lean_y"]), "lean_y has its sign flipped"),
])
def test_swapped_or_flipped_lean_axes_are_named(robot, broken, fix):
    prof, log = robot
    r = frame_consistency(broken(log), prof)
    assert r["warnings"] and all(fix in w for w in r["warnings"]), r["warnings"]


def test_an_imu_turned_about_z_is_measured_and_the_fix_works(robot, tmp_path):
    prof, log = robot
    R_bi = Rotation.from_euler("ZYX", [40.0, 0.0, 0.0], degrees=True)
    body = Rotation.from_euler("ZYX", np.column_stack([log["yaw"], log["lean_x"],
                                                       -log["lean_y"]]))
    zyx = (body * R_bi).as_euler("ZYX")
    w = R_bi.inv().apply(log[["rate_x", "rate_y", "rate_z"]].to_numpy(copy=True))
    seen = log.assign(yaw=zyx[:, 0], lean_x=zyx[:, 1], lean_y=-zyx[:, 2], rate_x=w[:, 0],
                      rate_y=w[:, 1], rate_z=w[:, 2])
    seen.attrs = dict(log.attrs)
    r = frame_consistency(seen, prof)
    assert r["checks"]["torque"]["result"] == "rotated"
    assert r["checks"]["torque"]["rotation_deg"] == pytest.approx(40.0, abs=5.0)
    assert any('mounting = ["40 deg"' in w or 'mounting = ["39 deg"' in w
               or 'mounting = ["41 deg"' in w for w in r["warnings"]), r["warnings"]
    # the suggested mounting, in a profile, makes the log consistent
    from ballbot_analysis.io.ingest.logs import apply_mounting
    from ballbot_analysis.profiles import shipped_dir

    text = (shipped_dir() / f"{prof.name}.toml").read_text()
    fixed = tmp_path / "fixed.toml"
    fixed.write_text(text.replace("[imu]\n", '[imu]\nmounting = ["40 deg", "0 deg", "0 deg"]\n'))
    cols = apply_mounting({c: seen[c].to_numpy() for c in seen.columns}, profiles.load(fixed))
    back = seen.assign(**{c: cols[c] for c in ("lean_x", "lean_y", "yaw", "rate_x",
                                               "rate_y", "rate_z")})
    back.attrs = dict(log.attrs)
    assert frame_consistency(back, prof)["warnings"] == []


def test_inspect_shows_the_check():
    from pathlib import Path

    from typer.testing import CliRunner

    from ballbot_analysis.cli import app

    sample = Path(__file__).resolve().parents[1] / "sample_data" / "station_keeping_simbot.mcap"
    res = CliRunner().invoke(app, ["inspect", str(sample), "--robot", "simbot"])
    assert res.exit_code == 0, res.output
    assert "frame consistency" in res.output and "torque" in res.output
    assert "consistent" in res.output and "warning: the lean" not in res.output


def test_the_yaw_check_catches_a_flipped_or_scaled_yaw():
    """A robot turning at 30°/s while balancing: the odometry's ball rotation about z is
    minus the yaw's turn (slope 1); the yaw logged with its sign flipped gives -1, half
    the yaw (a wrong unit or CPI) 2; without turns the check cannot tell."""
    prof = profiles.load("simbot")
    log = sim.simulate("balancing", prof, seed=1, duration=8.0, yaw_rate_deg_s=30.0)
    right = frame_consistency(log, prof)["checks"]["yaw"]
    assert right["result"] == "consistent" and right["slope"] == pytest.approx(1.0, abs=0.05)
    for factor, result, slope in ((-1.0, "mirrored", -1.0), (0.5, "scaled", 2.0)):
        bad = log.assign(yaw=log["yaw"] * factor)
        r = frame_consistency(bad, prof)
        assert r["checks"]["yaw"]["result"] == result, r
        assert r["checks"]["yaw"]["slope"] == pytest.approx(slope, rel=0.05)
        assert any("about z" in w for w in r["warnings"])
    still = sim.simulate("balancing", prof, seed=1, duration=8.0)
    assert frame_consistency(still, prof)["checks"]["yaw"]["result"] == "cannot tell"


@pytest.fixture(scope="module")
def omni():
    prof = profiles.load("ball_rider")
    return prof, sim.simulate("station-keeping", prof, seed=1, duration=12.0, pushes=PUSHES)


def _column(prof, name, topic):
    """The canonical column a fix names: a column itself, or a field of ``topic`` that
    the profile's source.map maps to one (its ROS logs' advice names the fields)."""
    fields = {m.field: m.column for m in prof.source.map if m.topic == topic}
    return fields.get(name, name)


def _apply_torque_fix(log, warning, prof):
    """The fix the warning names, applied to the log's columns as the profile would."""
    import re

    m = re.search(r"map tau_x from '([^']+)' with sign = (-?1) and tau_y from '([^']+)' "
                  r"with sign = (-?1)", warning)
    assert m, warning
    src_x = _column(prof, m.group(1), "/ballbot/torque_cmd")
    src_y = _column(prof, m.group(3), "/ballbot/torque_cmd")
    return log.assign(tau_x=int(m.group(2)) * log[src_x], tau_y=int(m.group(4)) * log[src_y])


@pytest.mark.parametrize("broken", [
    lambda d: d.assign(tau_x=d["tau_y"], tau_y=-d["tau_x"]),   # swapped: a 90° rotation
    lambda d: d.assign(tau_x=-d["tau_x"]),                     # one sign: a reflection
])
def test_a_wrong_torque_mapping_is_blamed_on_the_torque_not_the_imu(omni, broken):
    """The torque check fails alone while the ball accelerates toward the lean: the lean
    is right, so the advice is the torque's mapping, and that fix makes every check
    agree."""
    prof, log = omni
    bad = broken(log)
    bad.attrs = dict(log.attrs)
    r = frame_consistency(bad, prof)
    assert r["checks"]["ball acceleration"]["result"] == "consistent"
    (w,) = r["warnings"]
    assert "suspect is the torque's mapping, not the IMU" in w and "mounting" not in w
    fixed = _apply_torque_fix(bad, w, prof)
    fixed.attrs = dict(log.attrs)
    assert frame_consistency(fixed, prof)["warnings"] == []


@pytest.mark.parametrize("perm,signs", [((1, 2, 0), (1, 1, 1)), ((1, 0, 2), (1, 1, 1)),
                                        ((0, 1, 2), (-1, -1, -1))])
def test_wheels_in_another_order_or_reversed_are_named(omni, perm, signs):
    import re

    prof, log = omni
    bad = log.assign(**{f"wheel{i}": signs[i] * log[f"wheel{perm[i]}"] for i in range(3)})
    bad.attrs = dict(log.attrs)
    r = frame_consistency(bad, prof)
    assert r["checks"]["torque"]["result"] == "consistent"
    (w,) = r["warnings"]
    assert "suspect is the odometry" in w and "mounting" not in w, w
    # the named fix, applied, makes the ball accelerate toward the lean again
    order = re.findall(r"wheel(\d) from '([^']+)'", w)
    fixed = bad.assign(**{f"wheel{a}": bad[_column(prof, b, "/ballbot/wheels")]
                          for a, b in order})
    s = re.search(r"drive.signs = \[(.*?)\]", w)
    if s:
        for i, v in enumerate(int(x) for x in s.group(1).split(",")):
            fixed[f"wheel{i}"] = v * fixed[f"wheel{i}"]
    fixed.attrs = dict(log.attrs)
    again = frame_consistency(fixed, prof)
    assert again["checks"]["ball acceleration"]["result"] == "consistent", (w, again)
    assert np.allclose(fixed[[f"wheel{i}" for i in range(3)]],
                       log[[f"wheel{i}" for i in range(3)]])


def test_one_informative_check_names_both_suspects(omni):
    """Without odometry the torque check cannot tell a turned IMU from a torque mapped
    the wrong way round: both are named, neither is asserted."""
    prof, log = omni
    bad = log.drop(columns=["wheel0", "wheel1", "wheel2"]).assign(
        tau_x=log["tau_y"], tau_y=-log["tau_x"])
    bad.attrs = dict(log.attrs)
    (w,) = frame_consistency(bad, prof)["warnings"]
    assert "cannot tell which is wrong" in w and "mounting" in w and "map tau_x" in w


@pytest.fixture(scope="module")
def turned_wheels():
    """A ball_rider whose wheels really sit 90° further round than its profile says (a
    real student robot's profile was off like this), simulated; the truth is that
    robot's own azimuths."""
    prof = profiles.load("ball_rider")
    true_az = [a + np.pi / 2 for a in prof.drive.azimuths]
    real = prof.model_copy(update={"drive": prof.drive.model_copy(update={
        "azimuths": true_az})})
    log = sim.simulate("station-keeping", real, seed=2, duration=12.0, pushes=PUSHES)
    return prof, real, log, [f'"{np.rad2deg(a) % 360:.0f} deg"' for a in true_az]


def test_wheel_azimuths_turned_by_a_quarter_turn_are_found(turned_wheels):
    """No order or sign of the wheels turns the odometry by 90°: the azimuth grid does,
    and names the robot's true azimuths."""
    prof, _, log, truth = turned_wheels
    r = frame_consistency(log, prof)
    assert r["checks"]["torque"]["result"] == "consistent"
    assert r["checks"]["ball acceleration"]["result"] != "consistent"
    (w,) = r["warnings"]
    assert "suspect is the odometry" in w and f"drive.azimuths = [{', '.join(truth)}]" in w, w


def test_wheel_commands_wired_backwards_on_turned_wheels_are_both_named(turned_wheels):
    """The log holds the wheel commands (here of the opposite sign to the encoders, as a
    motor driver wired the other way round), not the body torque: the torque and the
    odometry then share the wrong geometry, and one fix names the azimuths and the
    commands' sign; applied, every check agrees."""
    from ballbot_analysis.io.ingest.logs import torques_from_wheel_commands
    from ballbot_analysis.motor.stators import drive_from_profile

    prof, real, log, truth = turned_wheels
    u = drive_from_profile(real).wheel_torques(log[["tau_x", "tau_y", "tau_z"]].to_numpy())

    def as_logged(profile, sign):
        d = log.drop(columns=["tau_x", "tau_y", "tau_z"]).assign(
            **{f"u{i}": sign * u[:, i] for i in range(3)})
        d.attrs = dict(log.attrs)
        assert torques_from_wheel_commands(d, profile)
        return d

    r = frame_consistency(as_logged(prof, -1.0), prof)
    (w,) = r["warnings"]
    assert "share the drive's geometry" in w and "sign = -1 on u0" in w, w
    assert f"drive.azimuths = [{', '.join(truth)}]" in w, w
    assert frame_consistency(as_logged(real, 1.0), real)["warnings"] == []

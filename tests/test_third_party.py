"""A log of another lab's robot, end to end: irregular rate, degrees, a flipped roll,
no gyro, a PWM torque of hidden scale, an abort flag, an idle start, a launch, two
falls and a re-engagement. Truth: the simulated session it was written from."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import BOOT_S, identification_log, third_party_profile, third_party_text_log

from ballbot_analysis import profiles
from ballbot_analysis.consistency import frame_consistency
from ballbot_analysis.io import read_log
from ballbot_analysis.report import build_report


@pytest.fixture(scope="module")
def robot(tmp_path_factory):
    d = tmp_path_factory.mktemp("third_party")
    made = third_party_text_log(d / "run.txt", seed=4)
    return made, d / "run.txt", profiles.load(third_party_profile(d / "robot.toml"))


def test_ingest_recovers_the_session(robot):
    made, path, prof = robot
    with pytest.warns(Warning, match="no gyro columns"):
        df = read_log(path, prof)
    rows = made["rows"]
    np.testing.assert_allclose(df["t"], rows["t"] - rows["t"].iloc[0], atol=1e-6)
    np.testing.assert_allclose(df["lean_y"], rows["lean_y"], atol=1e-9)  # roll flipped back
    assert df.attrs["torque_unit"] == "command"
    np.testing.assert_allclose(df["tau_x"], np.clip(rows["tau_x"] / made["scale"], -.96, .96))
    np.testing.assert_array_equal(df["enabled"], rows["enabled"])
    assert set(df.attrs["derived"]) == {"rate_x", "rate_y", "rate_z"}
    for c in ("mouse0_x", "mouse2_y"):  # counts of the dropped ticks are not lost
        assert df[c].sum() == made["log"][c].sum()
    # derived rates against the simulator's gyro while balancing (irregular steps): the
    # error is the differentiated lean noise the attrs announce, and no more
    on = np.zeros(len(rows), bool)
    for a, b in made["truth"]["steady"]:  # away from the session's joints
        on |= ((rows["t"] >= a + 0.1) & (rows["t"] < b - 0.1)).to_numpy()
    err = df["rate_y"].to_numpy()[on] - rows["rate_y"].to_numpy()[on]
    expected = df.attrs["derived"]["rate_y"]["noise_gain_per_s_median"] * prof.imu.lean_noise
    assert np.sqrt(np.mean(err**2)) < 1.5 * expected


def test_report_finds_the_episodes_and_settled_metrics(robot):
    made, path, prof = robot
    log = read_log(path, prof)
    rep = build_report(log, prof, "balancing", simulate=False)
    bal = rep.metrics["balancing"]
    assert [e["end_reason"] for e in bal["episodes"]] == ["fall", "fall"]
    assert bal["engaged_from"] == "enabled column and torque" and bal["torque_unit"] == "command"
    for e, tr in zip(bal["episodes"], made["truth"]["episodes"], strict=True):
        assert e["start_s"] == pytest.approx(tr["start_s"], abs=0.02)
        assert e["end_s"] == pytest.approx(tr["fall_s"], abs=0.02)
    steady = np.zeros(len(made["log"]), bool)
    for a, b in made["truth"]["steady"]:
        steady |= (made["log"]["t"] >= a) & (made["log"]["t"] < b)
    want = np.rad2deg(np.sqrt(np.mean(made["log"]["lean_x"][steady] ** 2)))
    assert bal["lean_x_rms_deg"] == pytest.approx(want, rel=0.5)
    assert bal["whole_log"]["lean_x_rms_deg"] > 20 * bal["lean_x_rms_deg"]
    # each settled stretch on its own (the robot is re-placed between episodes): the
    # lean RMS of the session's own rows there; the totals are the worst and the sum
    rows = made["rows"]
    for e in bal["episodes"]:
        on = ((rows["t"] >= e["settled_from_s"]) & (rows["t"] <= e["settled_to_s"])).to_numpy()
        want = np.rad2deg(np.sqrt(np.mean(rows["lean_x"].to_numpy()[on] ** 2)))
        assert e["settled_lean_x_rms_deg"] == pytest.approx(want, rel=1e-3)  # edge ticks
    assert bal["patch_radius_m"] == max(e["settled_patch_radius_m"] for e in bal["episodes"])
    assert bal["yaw_drift_deg"] == pytest.approx(sum(e["settled_yaw_drift_deg"]
                                                     for e in bal["episodes"]))
    # the file's own clock beside t: its first row is at the session's first kept tick
    off = BOOT_S + made["rows"]["t"].iloc[0]
    assert off > 100
    assert bal["time_offset_s"] == pytest.approx(off, abs=1e-6)
    for e, tr in zip(bal["episodes"], made["truth"]["episodes"], strict=True):
        assert e["start_file_s"] == pytest.approx(tr["start_s"] + off, abs=0.02)


def test_the_frame_check_catches_the_forgotten_roll_sign(robot, tmp_path):
    _, path, prof = robot
    right = frame_consistency(read_log(path, prof), prof)
    assert right["warnings"] == [], right
    wrong_prof = profiles.load(third_party_profile(tmp_path / "wrong.toml", roll_sign=1))
    wrong = frame_consistency(read_log(path, wrong_prof), wrong_prof)
    assert wrong["warnings"] and all("lean_y has its sign flipped" in w
                                     for w in wrong["warnings"]), wrong


def test_profile_show_says_the_torque_is_a_command(robot):
    from typer.testing import CliRunner

    from ballbot_analysis.cli import app

    _, _, prof = robot
    res = CliRunner().invoke(app, ["profile", "show", profiles.source_of(prof)])
    assert res.exit_code == 0, res.output
    assert "logs its torque as a command (scale unknown" in res.output


@pytest.fixture(scope="module")
def excited(tmp_path_factory):
    """An excitation run of the same robot in the same firmware format (degrees, roll
    flipped, PWM of hidden scale 8 N·m per unit, no gyro), identified through the CLI."""
    import json

    from helpers import write_third_party_text
    from typer.testing import CliRunner

    from ballbot_analysis.cli import app

    d = tmp_path_factory.mktemp("excited")
    prof = profiles.load("simbot")
    log = identification_log(prof, seed=7, duration=25.0, torque_dither=6.0,
                       cpi_true=prof.odometry.cpi())
    _, scale = write_third_party_text(log, d / "id.txt", drop=0.0)
    robot_toml = third_party_profile(d / "robot.toml")
    res = CliRunner().invoke(app, ["identify", str(d / "id.txt"), "--robot", str(robot_toml),
                                   "--out", str(d / "params.json"), "--bootstrap", "300"])
    return log, scale, robot_toml, d, res, json.loads((d / "params.json").read_text())


@pytest.mark.slow
def test_identification_without_a_gyro_recovers_the_hidden_torque_scale(excited):
    log, scale, _, _, res, params = excited
    assert res.exit_code == 0, res.output
    assert "derived from the angles" in res.output and params["verdict"]["trustworthy"]
    assert "in the weaker plane; the intervals are wider for it" in res.output
    k = params["physical"]["torque_scale"]
    assert k["ci95"][0] <= scale <= k["ci95"][1], k
    assert k["value"] == pytest.approx(scale, rel=0.05)
    # per command unit: the constants times the true scale are the plant's (in N·m)
    for name, truth in log.attrs["truth"]["lumped"].items():
        assert params["combined"][name]["value"] * scale == pytest.approx(truth, rel=0.05)


def test_the_report_re_simulates_in_the_logs_command_units(robot, excited):
    """The session log (launch, settled balancing, falls) reported with the parameters
    identified from the excitation run: the re-simulation runs in N·m with the profile's
    controller and is shown in command units, so the settled torques compare."""
    import json

    from typer.testing import CliRunner

    from ballbot_analysis.cli import app

    _, path, _ = robot
    _, _, robot_toml, d, _, params = excited
    res = CliRunner().invoke(app, ["report", str(path), "--robot", str(robot_toml),
                                   "--params", str(d / "params.json"), "--kind", "balancing",
                                   "--out", str(d / "report")])
    assert res.exit_code == 0, res.output
    setup = json.loads((d / "report" / "metrics.json").read_text())["simulation_setup"]
    k = params["physical"]["torque_scale"]["value"]
    assert f"divided by the identified scale {k:.4g}" in setup["torque"]
    ratio = setup["fidelity"]["rms_ratio"]
    assert 1 / 1.5 < ratio["tau_x"] < 1.5 and 1 / 1.5 < ratio["tau_y"] < 1.5, ratio

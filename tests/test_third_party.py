"""A log of another lab's robot, end to end: irregular rate, degrees, a flipped roll,
no gyro, a PWM torque of hidden scale, an abort flag, an idle start, a launch, two
falls and a re-engagement. Truth: the simulated session it was written from."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import third_party_profile, third_party_text_log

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
    assert bal["engaged_from"] == "enabled column" and bal["torque_unit"] == "command"
    for e, tr in zip(bal["episodes"], made["truth"]["episodes"], strict=True):
        assert e["start_s"] == pytest.approx(tr["start_s"], abs=0.02)
        assert e["end_s"] == pytest.approx(tr["fall_s"], abs=0.02)
    steady = np.zeros(len(made["log"]), bool)
    for a, b in made["truth"]["steady"]:
        steady |= (made["log"]["t"] >= a) & (made["log"]["t"] < b)
    want = np.rad2deg(np.sqrt(np.mean(made["log"]["lean_x"][steady] ** 2)))
    assert bal["lean_x_rms_deg"] == pytest.approx(want, rel=0.5)
    assert bal["whole_log"]["lean_x_rms_deg"] > 20 * bal["lean_x_rms_deg"]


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

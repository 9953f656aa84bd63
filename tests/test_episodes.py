"""Balancing episodes of a session logged the way real robots log: idle start, launch
transient, falls, re-engagement. The truth is the session's construction."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import robot_session

from ballbot_analysis import profiles
from ballbot_analysis.episodes import episodes, settled_mask
from ballbot_analysis.report import build_report


@pytest.fixture(scope="module")
def session():
    return robot_session(seed=2)


def _rms_deg(v):
    return float(np.rad2deg(np.sqrt(np.nanmean(np.asarray(v) ** 2))))


@pytest.mark.parametrize("flag", ["enabled", "torque"])
def test_episodes_start_fall_and_settle_where_the_session_did(session, flag):
    log, truth = session
    if flag == "torque":  # no enable flag: engagement inferred from the torque
        log = log.drop(columns=["enabled"])
    dt = float(np.median(np.diff(log["t"])))
    eps = episodes(log)
    assert len(eps) == 2
    for e, tr in zip(eps, truth["episodes"], strict=True):
        assert e.start_s == pytest.approx(tr["start_s"], abs=1.5 * dt)
        # the firmware drives against the fall until it aborts at 25°: from the flag or
        # from the torque, the episode ends in that fall
        assert e.end_reason == "fall"
        assert e.end_s == pytest.approx(tr["fall_s"], abs=1.5 * dt)
        assert tr["start_s"] + 0.2 < e.settled_from_s < tr["start_s"] + 4.0  # after launch
        assert e.settled_to_s <= tr["motors_off_s"] + 0.3
        assert 0.25 <= e.settle_band_deg < 2.5  # its own band: well inside the launch


def test_settled_metrics_ignore_the_idle_start_the_launch_and_the_falls(session):
    log, truth = session
    steady = np.zeros(len(log), bool)
    for a, b in truth["steady"]:
        steady |= (log["t"] >= a) & (log["t"] < b)
    rep = build_report(log, profiles.load("simbot"), "balancing", simulate=False)
    bal = rep.metrics["balancing"]
    assert bal["episodes_count"] == 2 and bal["falls"] == 2
    for c in ("lean_x", "lean_y"):
        want = _rms_deg(log.loc[steady, c])
        assert bal[f"{c}_rms_deg"] == pytest.approx(want, rel=0.5), c
    # what the whole file gives: the robot lying on the floor at 12° and 85°
    assert _rms_deg(log["lean_x"]) > 20 * bal["lean_x_rms_deg"]
    assert bal["fall_time_s"] == pytest.approx(truth["episodes"][0]["fall_s"], abs=0.01)
    mask = settled_mask(log, episodes(log))
    assert bal["settled_duration_s"] == pytest.approx(mask.sum() * 0.005, rel=0.02)


def test_report_cli_lists_episodes_and_takes_a_time_window(session, tmp_path):
    import json

    from typer.testing import CliRunner

    from ballbot_analysis.cli import app
    from ballbot_analysis.io import write_log

    log, truth = session
    path = write_log(log, tmp_path / "session.parquet", "parquet")
    runner = CliRunner()
    res = runner.invoke(app, ["report", str(path), "--robot", "simbot", "--no-sim", "--kind",
                              "balancing", "--out", str(tmp_path / "all")])
    assert res.exit_code == 0, res.output
    bal = json.loads((tmp_path / "all" / "metrics.json").read_text())["metrics"]["balancing"]
    assert [e["end_reason"] for e in bal["episodes"]] == ["fall", "fall"]
    page = (tmp_path / "all" / "report.html").read_text()
    assert "<h3>episodes</h3>" in page and "<figcaption>" in page
    assert "2 balancing episode(s) (fall, fall)" in page  # the headline comes first
    assert page.index("class='headline'") < page.index("<h2>balancing</h2>")
    a, b = truth["steady"][0]
    res = runner.invoke(app, ["report", str(path), "--robot", "simbot", "--no-sim", "--kind",
                              "balancing", "--start", str(a), "--end", str(b), "--out",
                              str(tmp_path / "win")])
    assert res.exit_code == 0, res.output
    win = json.loads((tmp_path / "win" / "metrics.json").read_text())["metrics"]["balancing"]
    assert win["episodes_count"] == 1 and win["episodes"][0]["end_reason"] == "end of log"
    assert win["falls"] == 0
    res = runner.invoke(app, ["report", str(path), "--robot", "simbot", "--no-sim",
                              "--start", "5", "--end", "4", "--out", str(tmp_path / "bad")])
    assert res.exit_code == 2 and "start < end" in res.output
    assert not (tmp_path / "bad").exists()


def test_resimulation_covers_the_first_episode_and_refuses_an_unstable_controller(session,
                                                                                  tmp_path):
    log, truth = session
    simbot = profiles.load("simbot")
    rep = build_report(log, simbot, "balancing")
    setup = rep.simulation_setup
    first = truth["episodes"][0]
    assert setup["start_s"] == pytest.approx(first["start_s"], abs=0.01)
    assert setup["duration_s"] == pytest.approx(first["fall_s"] - first["start_s"], abs=0.02)
    assert setup["initial_state"]["lean_deg"][0] == pytest.approx(10.0, abs=0.5)  # the launch
    assert rep.simulated is not None and "skipped" not in setup
    # gains that cannot balance the profile's own model: said, not plotted
    text = (profiles.shipped_dir() / "simbot.toml").read_text().replace("kp = 750.0",
                                                                        "kp = 1.0")
    weak = tmp_path / "weak.toml"
    weak.write_text(text)
    rep = build_report(log, profiles.load(weak), "balancing")
    assert rep.simulated is None and "do not stabilise" in rep.simulation_setup["skipped"]


def test_identification_uses_only_the_engaged_ticks(session):
    from ballbot_analysis.identify import plane_data

    log, truth = session
    valid = plane_data(log, profiles.load("simbot"))["x"].usable()
    t = log["t"].to_numpy()
    idle = t < truth["episodes"][0]["start_s"] - 0.01  # lying on the floor, motors off
    assert not valid[idle].any()
    a, b = truth["steady"][0]
    assert valid[(t > a) & (t < b)].mean() > 0.99

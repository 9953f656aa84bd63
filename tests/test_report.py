"""Reports: metrics against truth, re-simulation, files, checks and missing signals."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from typer.testing import CliRunner

from ballbot_analysis import profiles, sim
from ballbot_analysis.cli import app
from ballbot_analysis.errors import ConfigError
from ballbot_analysis.io import write_log
from ballbot_analysis.report import build_report, detect_pushes, write_report
from ballbot_analysis.report.build import headline

PUSHES = [{"t": 3.0, "duration": 2.0, "force": 10.0, "direction_deg": 0.0},
          {"t": 20.0, "duration": 2.0, "force": 8.0, "direction_deg": 90.0},
          {"t": 37.0, "duration": 1.5, "force": 9.0, "direction_deg": 200.0}]


@pytest.fixture(scope="module")
def sk_log(simbot):
    return sim.simulate("station-keeping", simbot, seed=4, duration=50, pushes=PUSHES,
                        cpi_true=simbot.odometry.cpi())


@pytest.mark.slow
def test_three_pushes_detected_and_displacement_within_5_mm(sk_log, simbot):
    rep = build_report(sk_log, simbot)
    assert rep.kind == "station-keeping"
    sk = rep.metrics["station_keeping"]
    assert sk["pushes_detected"] == 3
    t = sk_log["t"].to_numpy()
    for got, want in zip(sk["pushes"], PUSHES, strict=True):
        assert got["t"] == pytest.approx(want["t"], abs=0.01)
        assert got["duration_s"] == pytest.approx(want["duration"], abs=0.01)
        assert got["peak_force_n"] == pytest.approx(want["force"])
        a = int(np.searchsorted(t, want["t"]))
        b = int(np.searchsorted(t, want["t"] + 15.0))
        true = np.hypot(sk_log["true_x"][a:b] - sk_log["true_x"][a],
                        sk_log["true_y"][a:b] - sk_log["true_y"][a]).max()
        assert abs(got["displacement_max_m"] - true) < 0.005
    # the re-simulation sees the same pushes and moves the same way (same plant), with
    # the controller the log records
    assert rep.simulation_setup["controller"] == sk_log.attrs["controller"]
    assert rep.simulation_setup["controller_from"] == "log"
    assert rep.simulation_setup["pushes_replayed"] == 3
    sim_sk = rep.simulated["station_keeping"]
    assert sim_sk["pushes_detected"] == 3
    assert sim_sk["displacement_max_m"] == pytest.approx(sk["displacement_max_m"], rel=0.1)


def _true_displacement(log, t0, window=15.0):
    t = log["t"].to_numpy()
    a, b = int(np.searchsorted(t, t0)), int(np.searchsorted(t, t0 + window))
    return np.hypot(log["true_x"][a:b] - log["true_x"][a],
                    log["true_y"][a:b] - log["true_y"][a]).max()


@pytest.mark.slow
def test_pushes_from_the_momentum_balance_without_a_force_sensor(sk_log, simbot):
    """No force sensor: the ball's momentum balance (torque, lean, gyro, odometry) finds
    the three pushes, their timing, force and direction; the displacement stays within
    5 mm of the truth."""
    log = sk_log.drop(columns=["force_x", "force_y", "mode"])
    log.attrs = dict(sk_log.attrs)
    rep = build_report(log, simbot)  # auto: no sensor, no mode; the pushes say it
    sk = rep.metrics["station_keeping"]
    assert sk["push_source"] == "ball momentum balance" and sk["pushes_detected"] == 3
    for got, want in zip(sk["pushes"], PUSHES, strict=True):
        assert got["t"] == pytest.approx(want["t"], abs=0.05)
        assert got["duration_s"] == pytest.approx(want["duration"], abs=0.1)
        assert got["mean_force_n"] == pytest.approx(want["force"], rel=0.05)
        assert abs((got["direction_deg"] - want["direction_deg"] + 180) % 360 - 180) < 3
        assert abs(got["displacement_max_m"] - _true_displacement(sk_log, want["t"])) < 0.005
    assert rep.simulated["station_keeping"]["pushes_detected"] == 3  # replayed


def test_pushes_from_the_body_balance_without_torque(sk_log, simbot):
    """No torque either: the body's balance gives the timing and direction; the force
    assumes the push at the centre of mass, so it scales by the lever arms."""
    log = sk_log.drop(columns=["force_x", "force_y", "tau_x", "tau_y"])
    log.attrs = dict(sk_log.attrs)
    sk = build_report(log, simbot, kind="station-keeping", simulate=False
                      ).metrics["station_keeping"]
    assert sk["push_source"] == "body momentum balance" and sk["pushes_detected"] == 3
    assert "push_force" in sk["missing"]
    h = sk_log.attrs["truth"]["pushes"][0]["height"]
    r, l_b = simbot.ball.radius, simbot.body.com_distance
    for got, want in zip(sk["pushes"], PUSHES, strict=True):
        assert got["t"] == pytest.approx(want["t"], abs=0.05)
        assert got["mean_force_n"] == pytest.approx(want["force"] * (r + h) / (r + l_b),
                                                    rel=0.06)
        assert abs((got["direction_deg"] - want["direction_deg"] + 180) % 360 - 180) < 3


@pytest.mark.slow
def test_report_files_and_checks(sk_log, simbot, tmp_path):
    rep = build_report(sk_log, simbot, checks=["pushes_detected==3", "lean_max_deg<=0.1"])
    assert [c.passed for c in rep.checks] == [True, False] and not rep.passed
    files = write_report(rep, tmp_path / "r")
    html = (tmp_path / "r" / "report.html").read_text()
    assert "class='bbfig'" in html and "FAIL" in html and "<script>" in html
    assert not list((tmp_path / "r").glob("*.png"))  # PNGs only when asked for
    assert json.loads((tmp_path / "r" / "metrics.json").read_text())["schema"] == \
        "ballbot.metrics/1"
    assert all((tmp_path / "r" / f).exists() for f in files)
    # the result protocol: the file loads to the same report and saves to the same bytes
    from ballbot_analysis.report import Report

    written = (tmp_path / "r" / "metrics.json").read_bytes()
    loaded = Report.load(tmp_path / "r" / "metrics.json")
    assert loaded == rep and not loaded.passed
    assert loaded.save(tmp_path / "again.json").read_bytes() == written
    frame = loaded.to_frame()
    row = frame[frame["metric"] == "pushes_detected"].iloc[0]
    assert row["log"] == 3 and row["simulation"] == rep.simulated["station_keeping"][
        "pushes_detected"]
    assert loaded.plot().axes[0].patches  # one bar per metric both have


def test_balancing_metrics_against_truth(simbot):
    log = sim.simulate("balancing", simbot, seed=2, duration=10)
    from ballbot_analysis.report.build import detect_kind

    assert detect_kind(log.drop(columns=["mode"]), simbot) == "balancing"  # no false pushes
    m = build_report(log, simbot, simulate=False).metrics["balancing"]
    # one episode, the whole log; the metrics cover its settled part, after the start from
    # the scenario's 0.3° lean has decayed
    (ep,) = m["episodes"]
    assert ep["start_s"] == 0.0 and ep["end_reason"] == "end of log"
    assert 0.0 < ep["settled_from_s"] < 1.5 and ep["settled_to_s"] == pytest.approx(10.0)
    settled = log[(log["t"] >= ep["settled_from_s"]) & (log["t"] <= ep["settled_to_s"])]
    assert m["lean_x_max_deg"] == pytest.approx(np.rad2deg(settled["lean_x"].abs().max()))
    assert m["torque_x_max_nm"] == pytest.approx(settled["tau_x"].abs().max())
    assert m["whole_log"]["lean_x_max_deg"] == pytest.approx(
        np.rad2deg(log["lean_x"].abs().max()))
    assert m["fall_time_s"] is None and m["balanced_duration_s"] == pytest.approx(10.0)
    # the motors off throughout: nobody balanced, whatever the lean did
    fall = sim.simulate("fall", simbot, seed=0, initial_lean_deg=1.0)
    rf = build_report(fall, simbot, checks=["lean_x_rms_deg<=100"])
    mf = rf.metrics["balancing"]
    assert mf["balancing_found"] is False and mf["episodes_count"] == 0
    assert "never commanded" in mf["missing"]["episodes"]
    assert mf["lean_x_rms_deg"] is None and rf.simulated is None
    (check,) = rf.checks
    assert not check.passed and check.not_evaluated and not rf.passed


def test_resimulation_starts_from_the_logs_first_state(simbot):
    log = sim.simulate("balancing", simbot, seed=2, duration=3, initial_lean_deg=0.6)
    rep = build_report(log, simbot)
    lean0 = rep.simulation_setup["initial_state"]["lean_deg"]
    np.testing.assert_allclose(lean0, np.rad2deg(log[["lean_x", "lean_y"]].iloc[0]))
    # the simulation starts there (the scenario's own default start is 0.3°)
    assert rep.simulated["balancing"]["whole_log"]["lean_x_max_deg"] >= abs(lean0[0]) - 1e-9 \
        > 0.5


def test_trajectory_metrics(simbot):
    log = sim.simulate("trajectory", simbot, seed=2, duration=14, goal=[0.7, 0.0],
                       cpi_true=simbot.odometry.cpi())
    rep = build_report(log, simbot, simulate=False)
    tr = rep.metrics["trajectory"]
    assert rep.kind == "trajectory"
    assert tr["arrival_time_s"] is not None and tr["lateness_s"] < 5
    assert tr["lean_during_move_max_deg"] > 0.5


def test_third_party_log_without_torque_or_mouse(tmp_path):
    """A text log of another robot: what cannot be computed is said, not faked."""
    from helpers import omniwheel_text_log

    from ballbot_analysis.io import read_log

    omniwheel_text_log(tmp_path / "run.txt", duration=2.0)
    prof = profiles.load("omniwheel_text_example")   # shipped in the wheel
    log = read_log(tmp_path / "run.txt", prof)
    rep = build_report(log, prof, simulate=False)
    m = rep.metrics["balancing"]
    # no yaw: no position; the torque from the wheel commands, in their unit
    assert "position" in m["missing"] and "lean_max_deg" in m
    assert m["torque_unit"] == "command" and "torque_x_max_command" in m
    write_report(rep, tmp_path / "r")
    assert "not computed" in (tmp_path / "r" / "report.html").read_text()


@pytest.mark.slow
def test_report_command_exit_codes(sk_log, tmp_path):
    path = write_log(sk_log.iloc[:2000].copy(), tmp_path / "sk.parquet", "parquet")
    runner = CliRunner()
    ok = runner.invoke(app, ["report", str(path), "--robot", "simbot", "--out",
                             str(tmp_path / "a"), "--check", "pushes_detected>=1", "--no-sim"])
    assert ok.exit_code == 0, ok.output
    man = json.loads((tmp_path / "a" / "manifest.json").read_text())
    from ballbot_analysis.io.provenance.hashing import sha256_path

    assert man["inputs"][0]["sha256"] == sha256_path(path)
    assert man["versions"]["ballbot-analysis"] and man["versions"]["numpy"]
    assert sorted(man["outputs"]) == sorted(p.name for p in (tmp_path / "a").iterdir())
    bad = runner.invoke(app, ["report", str(path), "--robot", "simbot", "--out",
                              str(tmp_path / "b"), "--check", "lean_max_deg<=0.01", "--no-sim"])
    assert bad.exit_code == 1 and "FAIL" in bad.output
    err = runner.invoke(app, ["report", str(path), "--robot", "simbot", "--out",
                              str(tmp_path / "c"), "--check", "wobble<=1"])
    assert err.exit_code == 2 and "no metric 'wobble'" in err.output
    # no force sensor in the file: the push is found from the momentum balance
    nf = sk_log.iloc[:2000].drop(columns=["force_x", "force_y"])
    nf.attrs = dict(sk_log.attrs)
    path = write_log(nf, tmp_path / "nf.mcap", "mcap")
    res = runner.invoke(app, ["report", str(path), "--robot", "simbot", "--kind",
                              "station-keeping", "--out", str(tmp_path / "d"), "--no-sim",
                              "--check", "pushes_detected==1"])
    assert res.exit_code == 0, res.output
    m = json.loads((tmp_path / "d" / "metrics.json").read_text())["metrics"]["station_keeping"]
    assert m["push_source"] == "ball momentum balance"
    assert detect_pushes(sk_log.drop(columns=["force_x", "force_y"])) == []


def test_gaps_do_not_break_push_detection(sk_log, simbot):
    """NaN stretches in counts, lean and torque: no crash, no push invented at a gap,
    the three pushes still found."""
    log = sk_log.drop(columns=["force_x", "force_y"])
    t = log["t"].to_numpy()
    for a, b, col in ((10, 10.3, "mouse0_x"), (30, 30.2, "lean_x"), (45, 45.1, "tau_x")):
        log.loc[(t >= a) & (t < b), col] = np.nan
    log.attrs = dict(sk_log.attrs)
    sk = build_report(log, simbot, kind="station-keeping", simulate=False
                      ).metrics["station_keeping"]
    assert [round(p["t"]) for p in sk["pushes"]] == [3, 20, 37]


def test_a_report_on_untrustworthy_constants_says_so(simbot):
    """Constants whose identification failed its verdict are used, and the headline says
    they failed (the pipeline passes them on rather than dropping the report)."""
    from dataclasses import replace

    from ballbot_analysis import sim
    from ballbot_analysis.identify.result import (
        Body,
        ConstantEstimate,
        EpsBetaCheck,
        IdentificationResult,
        Verdict,
        VerdictCheck,
    )
    from ballbot_analysis.model import PlanarParams
    from ballbot_analysis.report import build_report
    from ballbot_analysis.report.build import headline
    from ballbot_analysis.results import Estimate

    log = sim.simulate("balancing", simbot, seed=3, duration=2)
    lumped = PlanarParams.from_profile(simbot).lumped()
    g = simbot.environment.gravity / simbot.ball.radius
    bad = IdentificationResult(
        {}, {n: ConstantEstimate(float(v)) for n, v in zip(("alpha", "beta", "gamma", "eps"),
                                                           lumped, strict=True)},
        Body(Estimate(simbot.body.mass), Estimate(simbot.body.com_distance),
             Estimate(simbot.body.inertia), {}),
        EpsBetaCheck(g, 1.0, g, 0.0, True), {},
        Verdict((VerdictCheck("plane x: constants identified", False,
                              "beta is not identified"),)))
    rep = build_report(log, simbot, "balancing", params=bad)
    assert rep.simulation_setup["plant"] == "identified"
    assert rep.simulation_setup["body"] == bad.physical.values()
    lines = [x for x in headline(rep) if x.startswith("Plant:")]
    assert len(lines) == 1 and "beta is not identified" in lines[0]
    good = replace(bad, verdict=Verdict((VerdictCheck("plane x: constants identified",
                                                      True),)))
    rep = build_report(log, simbot, "balancing", params=good)
    assert not [x for x in headline(rep) if x.startswith("Plant:")]


def test_a_report_loads_from_its_folder_and_a_folder_is_never_a_traceback(tmp_path):
    """Report.load takes the folder ``ballbot report --out`` wrote as well as its
    metrics.json; a folder where a file is expected is an error naming it."""
    from ballbot_analysis.errors import InputError
    from ballbot_analysis.identify import IdentificationResult
    from ballbot_analysis.report import Report

    simbot = profiles.load("simbot")
    log = sim.simulate("balancing", simbot, seed=1, duration=4.0)
    out = tmp_path / "rep"
    write_report(build_report(log, simbot, "balancing", simulate=False), out)
    assert Report.load(out) == Report.load(out / "metrics.json")
    with pytest.raises(InputError, match=r"a folder without metrics\.json"):
        Report.load(tmp_path)
    with pytest.raises(InputError, match="is a folder; expected a file"):
        IdentificationResult.load(out)


def test_a_notebook_shows_a_result_as_its_table():
    """Jupyter shows ``_repr_html_``: a trajectory as its own table (to_frame, cut to
    pandas' display rows), not the dataclass's dump of every field; a report as its
    headline, checks and interactive figures; an identification as its constants with
    intervals and units, and its verdict."""
    import pandas as pd

    from ballbot_analysis.identify import PlanarIdentifier
    from ballbot_analysis.reconstruct import reconstruct

    simbot = profiles.load("simbot")
    log = sim.simulate("identification", simbot, seed=3, duration=8.0,
                       cpi_true=simbot.odometry.cpi())
    with pd.option_context("display.max_rows", 20):
        traj = reconstruct(log, simbot)
        page = traj._repr_html_()
        assert page.startswith("<p><b>Trajectory (") and "<table" in page
        assert str(traj.to_frame().columns[0]) in page and page.count("<tr") <= 20 + 3
    rep = build_report(log, simbot, "balancing", simulate=False, checks=["falls==0"],
                       figures=["lean"])
    page = rep._repr_html_()
    assert page.startswith("<p><b>balancing report of ") and "falls==0: PASS" in page
    assert "id='fig-lean'" in page and "<script>" in page  # the figure, interactive
    assert headline(rep)[0].split(",")[0] in page
    bare = build_report(log, simbot, "balancing", simulate=False, figures=())._repr_html_()
    assert "<table" in bare and "bbfig" not in bare  # no figures: the metrics' table
    res = PlanarIdentifier(profile=simbot, bootstrap=60).fit([log]).result_
    page = res._repr_html_()
    assert page.startswith("<p><b>IdentificationResult (") and "95 % interval" in page
    for n, e in res.combined.items():
        assert f"<td>{n}</td><td>{e.value:.6g}</td>" in page
    assert "kg·m²" in page and "ε/β" in page
    assert ("<b>trustworthy</b>" in page) is res.trustworthy
    assert all(r in page for r in res.verdict.reasons)


def test_only_the_figures_asked_for_are_drawn(sk_log, tmp_path):
    """--figures chooses the figures (none at all for batch runs) and leaves every number
    as it was; a name that is not a figure is refused before any work, naming the
    option and the names it takes."""
    path = write_log(sk_log.iloc[:2000].copy(), tmp_path / "sk.parquet", "parquet")
    runner = CliRunner()
    outs = {}
    pages = {}
    for name, extra in (("all", ["--png"]), ("two", ["--figures", "lean,torque", "--png"]),
                        ("none", ["--figures", "none"]), ("page", [])):
        res = runner.invoke(app, ["report", str(path), "--robot", "simbot", "--out",
                                  str(tmp_path / name), "--no-sim", *extra])
        assert res.exit_code == 0, res.output
        outs[name] = sorted(p.name for p in (tmp_path / name).glob("*.png"))
        pages[name] = re.findall(r"<div class='bbfig' id='fig-(\w+)'",
                                 (tmp_path / name / "report.html").read_text())
    assert {"lean.png", "torque.png", "position.png"} <= set(outs["all"])
    assert outs["two"] == ["lean.png", "torque.png"] and outs["none"] == outs["page"] == []
    assert sorted(pages["all"]) == sorted(p.removesuffix(".png") for p in outs["all"])
    assert pages["page"] == pages["all"] and pages["two"] == ["lean", "torque"]
    metrics = [json.loads((tmp_path / n / "metrics.json").read_text())["metrics"]
               for n in ("all", "two", "none")]
    assert metrics[0] == metrics[1] == metrics[2]
    page = (tmp_path / "none" / "report.html").read_text()
    assert "<img" not in page and "bbfig" not in page and "<script>" not in page
    bad = runner.invoke(app, ["report", str(path), "--robot", "simbot", "--out",
                              str(tmp_path / "bad"), "--figures", "lean,bogus"])
    assert bad.exit_code == 2 and "option --figures" in bad.output and "'bogus'" in \
        bad.output and "push_force" in bad.output
    assert not (tmp_path / "bad").exists()
    with pytest.raises(ConfigError, match="figures: expected a list"):
        build_report(sk_log.iloc[:2000], profiles.load("simbot"), figures="lean")

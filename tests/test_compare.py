"""``ballbot compare``: the table holds each report's own numbers, the box plots their
quartiles, the overlays each run's log; bad arguments are refused naming the path."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from typer.testing import CliRunner

from ballbot_analysis import profiles, sim
from ballbot_analysis.cli import app
from ballbot_analysis.report import build_report, write_report
from ballbot_analysis.report import plotspec as P
from ballbot_analysis.report.compare import box_figures, load_runs


@pytest.fixture(scope="module")
def reports(tmp_path_factory):
    d = tmp_path_factory.mktemp("cmp")
    for robot, seeds in (("simbot", (1, 2, 3)), ("ball_rider", (4, 5))):
        prof = profiles.load(robot)
        for seed in seeds:
            log = sim.simulate("balancing", prof, seed=seed, duration=3.0)
            rep = build_report(log, prof, "balancing", simulate=False,
                               figures=["lean", "torque"])
            write_report(rep.with_manifest({"robot": robot}), d / robot / f"run{seed}")
    return d


def test_the_table_holds_each_reports_own_numbers(reports, tmp_path):
    res = CliRunner().invoke(app, ["compare", str(reports), "--out", str(tmp_path / "c")])
    assert res.exit_code == 0, res.output
    assert "compared 5 reports" in res.output
    rows = list(csv.DictReader((tmp_path / "c" / "compare.csv").open()))
    assert [r["run"] for r in rows] == ["ball_rider/run4", "ball_rider/run5", "simbot/run1",
                                        "simbot/run2", "simbot/run3"]
    for r in rows:
        m = json.loads((reports / r["run"] / "metrics.json").read_text())["metrics"]
        assert r["robot"] == r["run"].split("/")[0] and r["kind"] == "balancing"
        assert float(r["lean_max_deg"]) == m["balancing"]["lean_max_deg"]
    manifest = json.loads((tmp_path / "c" / "manifest.json").read_text())
    assert len(manifest["inputs"]) == 5 and all(i["sha256"] for i in manifest["inputs"])
    page = (tmp_path / "c" / "compare.html").read_text()
    assert "id='fig-overlay_lean'" in page and "id='fig-box_robot_lean_max_deg'" in page


def test_box_plots_are_the_runs_quartiles(reports):
    runs = load_runs([reports])
    fig = next(f for f in box_figures(runs, "robot") if f["name"] == "box_robot_lean_max_deg")
    panel = fig["panels"][0]
    assert panel["categories"] == ["ball_rider (2)", "simbot (3)"]
    for robot, box in zip(("ball_rider", "simbot"), panel["series"][0]["stats"], strict=True):
        v = [r.metrics["lean_max_deg"] for r in runs if r.robot == robot]
        q1, med, q3 = np.percentile(v, [25, 50, 75])
        assert box["med"] == pytest.approx(med, rel=1e-5) and box["n"] == len(v)
        assert box["q1"] == pytest.approx(q1, rel=1e-5) and box["q3"] == pytest.approx(
            q3, rel=1e-5)
        assert box["lo"] == pytest.approx(min(v), rel=1e-5)  # no outliers in so few


def test_box_stats_set_outliers_apart():
    b = P.box_stats([1.0, 2.0, 3.0, 4.0, 100.0, float("nan"), None, True])
    assert b["n"] == 5 and b["out"] == [100.0] and b["hi"] == 4.0 and b["med"] == 3.0
    assert P.box_stats([None, float("nan")]) is None


def test_bad_arguments_name_the_path(reports, tmp_path):
    runner = CliRunner()
    res = runner.invoke(app, ["compare", str(tmp_path / "nope"), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and "nope" in res.output and "no such folder" in res.output
    (tmp_path / "empty").mkdir()
    res = runner.invoke(app, ["compare", str(tmp_path / "empty"), "--out",
                              str(tmp_path / "o")])
    assert res.exit_code == 2 and "no report in it" in res.output
    assert not (tmp_path / "o").exists()
    bad = tmp_path / "badfig"
    bad.mkdir()
    for f in ("metrics.json",):
        (bad / f).write_bytes((reports / "simbot" / "run1" / f).read_bytes())
    (bad / "figures.json").write_text("{not json")
    res = runner.invoke(app, ["compare", str(bad), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and "figures.json" in res.output and "Traceback" not in res.output

"""The report as a reader sees it: rendered by a headless browser, offline.

Needs Chromium (Debian: ``apt-get install chromium``); skipped without it unless
``BALLBOT_REQUIRE_BROWSER=1`` (CI sets it after installing the browser)."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from ballbot_analysis import profiles, sim
from ballbot_analysis.report import build_report, write_report

BROWSERS = ("chromium", "chromium-browser", "google-chrome", "chrome")


def _browser() -> str:
    for name in BROWSERS:
        if path := shutil.which(name):
            return path
    if os.environ.get("BALLBOT_REQUIRE_BROWSER") == "1":
        pytest.fail("BALLBOT_REQUIRE_BROWSER=1 but no Chromium on PATH")
    pytest.skip("no headless browser (chromium) on PATH")


def _run(browser: str, *args: str) -> subprocess.CompletedProcess:
    # --host-resolver-rules: no name resolves, so any fetch from the network would fail
    return subprocess.run([browser, "--headless", "--no-sandbox", "--disable-gpu",
                           "--host-resolver-rules=MAP * ~NOTFOUND", *args],
                          capture_output=True, text=True, timeout=120, check=True)


@pytest.fixture(scope="module")
def report(tmp_path_factory) -> Path:
    simbot = profiles.load("simbot")
    log = sim.simulate("balancing", simbot, seed=2, duration=6.0, initial_lean_deg=6.0)
    out = tmp_path_factory.mktemp("render") / "report"
    write_report(build_report(log, simbot, "balancing", checks=["lean_max_deg<=20"]), out)
    return out


def test_the_report_renders_offline_with_every_figure(report):
    """The page's script draws every figure (zoom, hover read-out, linked panels and
    reset work, by synthetic events in the page), with no error and nothing fetched."""
    import html
    import json

    browser = _browser()
    page = report / "report.html"
    dom = _run(browser, "--dump-dom", page.as_uri() + "#bbplot-selftest").stdout
    assert "<h1>balancing report</h1>" in dom
    assert "Re-simulation fidelity good" in dom, "headline with the fidelity verdict"
    assert "lean_max_deg&lt;=20: " in dom and "pass" in dom
    figs = re.findall(r"<div class=\"bbfig\" id=\"fig-(\w+)\"", dom)
    assert {"lean", "fidelity", "torque", "lean_spectrum"} <= set(figs)
    assert re.search(r'data-bbplot="(\d+)"', dom).group(1) == str(len(figs))
    assert re.search(r'data-bberrors="([^"]*)"', dom).group(1) == ""
    test = json.loads(html.unescape(re.search(r'data-bbselftest="([^"]*)"', dom).group(1)))
    assert test["zoomed"] == pytest.approx(0.8) and test["linked"] and test["reset"]
    assert "log: " in test["tip"] and "simulation: " in test["tip"], test
    assert dom.count("<svg") >= len(figs) and "<path" in dom
    assert not list(report.glob("*.png")), "PNGs only when asked for"
    assert not re.search(r"(src|href)=\"(https?:)?//", dom), "no network resource"
    # painted, not broken: a tall screenshot holds the plots' blue and orange lines
    shot = report.parent / "shot.png"
    _run(browser, "--window-size=1100,7000", f"--screenshot={shot}", page.as_uri())
    from matplotlib.image import imread

    rgb = (imread(shot)[..., :3] * 255).astype(int)
    blue = np.all(np.abs(rgb - [31, 119, 180]) < 25, axis=-1).sum()
    orange = np.all(np.abs(rgb - [255, 127, 14]) < 25, axis=-1).sum()
    assert blue > 2000 and orange > 2000, (blue, orange)


@pytest.fixture(scope="module")
def index(tmp_path_factory) -> Path:
    """A pipeline's index over four sample logs (reports without re-simulation)."""
    from ballbot_analysis.pipeline import run

    root = Path(__file__).resolve().parents[1] / "sample_data"
    d = tmp_path_factory.mktemp("index")
    (d / "p.toml").write_text(f"""\
schema = "ballbot.pipeline/1"
name = "render"
inputs_root = "{root.as_posix()}"
output = "out"
[inputs.logs]
robot = "simbot"
logs = ["station_keeping_simbot.parquet", "balancing_simbot.parquet",
        "trajectory_simbot.parquet", "fall_simbot.parquet"]
[steps.report]
stage = "report"
inputs = ["logs"]
simulate = false
""")
    import io

    res = run(d / "p.toml", workers=1, stream=io.StringIO())
    assert res.exit_code == 0, res.summary["failures"]
    return d / "out"


def test_the_index_renders_offline_and_sorts(index):
    browser = _browser()
    page = index / "index.html"
    dom = _run(browser, "--dump-dom", page.as_uri()).stdout
    assert "pipeline render: <span class=\"passed\">passed</span>" in dom
    figs = re.findall(r"<div class=\"bbfig\" id=\"fig-(\w+)\"", dom)
    assert "trend_lean" in figs and "overlay_lean" in figs
    assert re.search(r'data-bbplot="(\d+)"', dom).group(1) == str(len(figs))
    assert re.search(r'data-bberrors="([^"]*)"', dom).group(1) == ""
    assert not re.search(r"(src|href)=\"(https?:)?//", dom), "no network resource"
    for link in re.findall(r"href=\"([^\"]*report\.html)\"", dom):
        assert (index / link).is_file()
    assert len(re.findall(r"href=\"[^\"]*report\.html\"", dom)) == 4

    def order(fragment: str) -> list[str]:
        d = _run(browser, "--dump-dom", page.as_uri() + fragment).stdout
        body = d.split("<h2>logs</h2>")[1].split("</table>")[0]
        return re.findall(r"<tr><td>([^<]+)</td>", body)

    import json

    s = json.loads((index / "summary.json").read_text())
    lean = {t["logs"][0]: t["metrics"].get("lean_max_deg") for t in s["tasks"]}
    # the fall log (its controller never commands) has no settled lean: it sorts last
    missing = [k for k, v in lean.items() if v is None]
    assert missing == ["fall_simbot.parquet"], lean
    known = {k: v for k, v in lean.items() if v is not None}
    assert order("#sort=lean_max_deg") == sorted(known, key=known.get) + missing
    assert order("#sort=-lean_max_deg") == sorted(known, key=known.get,
                                                  reverse=True) + missing
    assert order("#sort=log") == sorted(lean)


def test_a_comparison_renders_offline(report, index, tmp_path):
    """``ballbot compare`` over a report folder and a pipeline's tree: every figure drawn,
    no error, nothing fetched."""
    from typer.testing import CliRunner

    from ballbot_analysis.cli import app

    browser = _browser()
    res = CliRunner().invoke(app, ["compare", str(report), str(index), "--out",
                                   str(tmp_path / "cmp")])
    assert res.exit_code == 0, res.output
    dom = _run(browser, "--dump-dom", (tmp_path / "cmp" / "compare.html").as_uri()).stdout
    figs = re.findall(r"<div class=\"bbfig\" id=\"fig-(\w+)\"", dom)
    assert "overlay_lean" in figs and any(f.startswith("box_robot_") for f in figs)
    assert re.search(r'data-bbplot="(\d+)"', dom).group(1) == str(len(figs))
    assert re.search(r'data-bberrors="([^"]*)"', dom).group(1) == ""
    assert not re.search(r"(src|href)=\"(https?:)?//", dom), "no network resource"

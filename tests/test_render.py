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
    browser = _browser()
    page = report / "report.html"
    dom = _run(browser, "--dump-dom", page.as_uri()).stdout
    assert "<h1>balancing report</h1>" in dom
    assert "Re-simulation fidelity good" in dom, "headline with the fidelity verdict"
    assert "lean_max_deg&lt;=20: " in dom and "pass" in dom
    pngs = sorted(p.stem for p in report.glob("*.png"))
    assert {"lean", "fidelity", "torque"} <= set(pngs)
    srcs = re.findall(r"<img [^>]*src=\"([^\"]*)\"", dom)
    alts = re.findall(r"<img alt=\"([^\"]*)\"", dom)
    assert sorted(alts) == pngs and len(srcs) == len(pngs)
    assert all(s.startswith("data:image/png;base64,") for s in srcs)
    assert not re.search(r"(src|href)=\"(https?:)?//", dom), "no network resource"
    # painted, not broken: a tall screenshot holds the plots' blue and orange lines
    shot = report.parent / "shot.png"
    _run(browser, "--window-size=1100,7000", f"--screenshot={shot}", page.as_uri())
    from matplotlib.image import imread

    rgb = (imread(shot)[..., :3] * 255).astype(int)
    blue = np.all(np.abs(rgb - [31, 119, 180]) < 25, axis=-1).sum()
    orange = np.all(np.abs(rgb - [255, 127, 14]) < 25, axis=-1).sum()
    assert blue > 2000 and orange > 2000, (blue, orange)

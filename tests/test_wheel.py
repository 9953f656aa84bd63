"""A normal (non-editable) install works: build the wheel, install it into a fresh
virtual environment, and run the CLI from a folder that is not the repository."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _run(args, cwd, env=None, timeout=600):
    res = subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True,
                         timeout=timeout)
    assert res.returncode == 0, f"{args}\n{res.stdout}\n{res.stderr}"
    return res


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("wheel")
    dist = tmp / "dist"
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
          "-w", str(dist), str(ROOT)], cwd=tmp)
    wheel = next(dist.glob("ballbot_analysis-*.whl"))
    venv = tmp / "venv"
    base = getattr(sys, "_base_executable", sys.executable)
    _run([base, "-m", "venv", "--without-pip", str(venv)], cwd=tmp)
    py = venv / "bin" / "python"
    clean = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}  # no source tree
    _run([sys.executable, "-m", "pip", "--python", str(py), "install", "--no-deps",
          "--no-index", "-q", str(wheel)], cwd=tmp, env=clean)
    # the dependencies come from this environment's site-packages, added as a plain path
    # (its .pth files, among them an editable install of this package, are not run)
    site = Path(subprocess.check_output([str(py), "-c", "import sysconfig; print("
                                         "sysconfig.get_paths()['purelib'])"], text=True).strip())
    (site / "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    work = tmp / "elsewhere"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH",
                                                             "BALLBOT_PROFILE_PATH")}
    env["MPLBACKEND"] = "Agg"
    return {"wheel": wheel, "bin": venv / "bin", "work": work, "env": env, "site": site}


def test_the_wheel_carries_the_profiles(installed):
    names = zipfile.ZipFile(installed["wheel"]).namelist()
    assert "ballbot_analysis/profiles/robots/simbot.toml" in names
    assert "ballbot_analysis/profiles/robots/ball_rider.toml" in names
    # the example of a third-party text-log robot the docs point to
    assert "ballbot_analysis/profiles/robots/omniwheel_text_example.toml" in names
    assert "ballbot_analysis/pipelines/demo.toml" in names  # the demo runs when installed
    assert "ballbot_analysis/report/assets/bbplot.js" in names  # the pages draw figures
    assert not any(n.startswith(("tests/", "sample_data/", "pipelines/")) for n in names)


def test_installed_cli_runs_from_anywhere(installed):
    b, work, env = installed["bin"], installed["work"], installed["env"]
    where = _run([str(b / "python"), "-c", "import ballbot_analysis; "
                  "print(ballbot_analysis.__file__)"], work, env).stdout
    assert str(installed["site"]) in where and str(ROOT) not in where  # not the source tree
    listing = _run([str(b / "ballbot"), "profile", "list"], work, env).stdout
    assert "simbot" in listing and "ball_rider" in listing and str(ROOT) not in listing
    _run([str(b / "ballbot"), "profile", "copy", "omniwheel_text_example", "mine.toml"], work,
         env)
    _run([str(b / "ballbot"), "profile", "check", "mine.toml"], work, env)
    _run([str(b / "ballbot"), "profile", "show", "simbot", "--json"], work, env)
    _run([str(b / "ballbot"), "sample-data", "--out", "samples"], work, env)
    res = _run([str(b / "ballbot"), "demo", "--samples", "samples", "--out", "demo"], work, env)
    assert "identification" in res.stdout
    summary = json.loads((work / "demo" / "summary.json").read_text())
    cal = next(t for t in summary["tasks"] if t["unit"] == "cpi")["metrics"]
    assert summary["status"] == "passed" and max(map(abs, cal["relative_error"])) < 0.01
    assert (work / "demo" / "report" / "station_keeping_simbot.bag" / "report.html").exists()
    # the same files as the samples shipped in the repository
    from helpers import assert_same_sample

    for f in (ROOT / "sample_data").iterdir():
        assert_same_sample(f, work / "samples" / f.name)

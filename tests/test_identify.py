"""Identification (MODEL.md §8) on synthetic truth, and the identify command."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from ballbot_analysis import profiles, sim
from ballbot_analysis.cli import app
from ballbot_analysis.identify import PlanarIdentifier

SCALE = {"m_b": 1.25, "I_b": 0.75, "l_b": 1.2}  # the true robot is 20-30 % off its profile


def test_sixty_second_log_within_one_percent(simbot):
    log = sim.simulate("identification", simbot, seed=3, duration=60, param_scale=SCALE,
                       cpi_true=simbot.odometry.cpi())
    truth = np.array(list(log.attrs["truth"]["lumped"].values()))
    ident = PlanarIdentifier(profile=simbot).fit([log])
    est = ident.result_.lumped()
    std = np.sqrt(np.diag(ident.cov_))
    np.testing.assert_allclose(est, truth, rtol=0.01)
    assert np.all(np.abs(est - truth) < 3 * std)
    assert ident.result_.checks["consistent"]


def test_intervals_cover_the_truth(simbot):
    """95 % intervals from independent short logs contain the truth about 95 % of the time."""
    inside, z = [], []
    for rep in range(6):
        log = sim.simulate("identification", simbot, seed=200 + rep, duration=10,
                           param_scale=SCALE, cpi_true=simbot.odometry.cpi())
        truth = np.array(list(log.attrs["truth"]["lumped"].values()))
        res = PlanarIdentifier(profile=simbot).fit([log]).result_.to_dict()["combined"]
        for i, n in enumerate(("alpha", "beta", "gamma", "eps")):
            lo, hi = res[n]["ci95"]
            inside.append(lo <= truth[i] <= hi)
            z.append((res[n]["value"] - truth[i]) / res[n]["std"])
    assert np.mean(inside) >= 0.8  # 24 intervals: >= 20 inside (P < 3 % at 95 % coverage)
    assert 0.5 < np.sqrt(np.mean(np.square(z))) < 1.6  # neither optimistic nor inflated


def test_identify_command_and_profile(tmp_path, simbot):
    log = sim.simulate("identification", simbot, seed=5, duration=10, param_scale=SCALE,
                       cpi_true=simbot.odometry.cpi())
    from ballbot_analysis.io import write_log

    path = write_log(log, tmp_path / "id.mcap", "mcap")
    runner = CliRunner()
    res = runner.invoke(app, ["identify", str(path), "--robot", "simbot", "--out",
                              str(tmp_path / "params.json"), "--write-profile",
                              str(tmp_path / "mine.toml")])
    assert res.exit_code == 0, res.output
    d = json.loads((tmp_path / "params.json").read_text())
    assert d["schema"] == "ballbot.params/1" and d["inputs"][0]["sha256"]
    mine = profiles.load(tmp_path / "mine.toml")
    truth = log.attrs["truth"]["params"]
    assert mine.body.mass == pytest.approx(truth["m_b"], rel=0.03)
    assert mine.odometry == simbot.odometry  # only the body changed
    short = sim.simulate("balancing", simbot, seed=1, duration=2)
    write_log(short, tmp_path / "short.parquet", "parquet")
    res = runner.invoke(app, ["identify", str(tmp_path / "short.parquet"), "--robot",
                              "simbot", "--out", str(tmp_path / "p2.json")])
    assert res.exit_code == 2 and "longer log is needed" in res.output
    assert not (tmp_path / "p2.json").exists()

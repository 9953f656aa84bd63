"""The re-simulation's fidelity measures, and PID gains given in command units."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from helpers import third_party_profile
from scipy.signal import lfilter
from typer.testing import CliRunner

from ballbot_analysis import profiles, sim
from ballbot_analysis.cli import app
from ballbot_analysis.control import CascadeGains
from ballbot_analysis.errors import ConfigError
from ballbot_analysis.report import build_report
from ballbot_analysis.report.fidelity import fidelity


def _frame(t, x, y):
    return pd.DataFrame({"t": t, "lean_x": x, "lean_y": y})


def test_fidelity_measures_against_hand_made_signals():
    """Signals whose ratios and spectra are known by construction: a copy scaled by 1.3
    (RMS ratio 1.3, spectra 20 log10 1.3 = 2.28 dB apart), a launch transient the copy
    follows with a known error."""
    rng = np.random.default_rng(0)
    t = np.arange(4000) * 0.005
    x = lfilter([1.0], [1.0, -0.9], rng.standard_normal(t.size)) * 1e-3
    y = lfilter([1.0], [1.0, -0.9], rng.standard_normal(t.size)) * 1e-3
    f = fidelity(_frame(t, x, y), _frame(t, 1.3 * x, 1.3 * y), settled_from_s=1.0)
    assert f["rms_ratio"]["lean_x"] == pytest.approx(1.3, rel=1e-9)
    assert f["spectrum_distance_db"] == pytest.approx(20 * np.log10(1.3), rel=1e-6)
    assert f["transient_nrmse"] is None  # no launch: the first second is noise
    assert f["verdict"] == "good"
    # a launch: an 8° decay; the copy decays 20 % slower -> NRMSE from the formula
    launch = np.deg2rad(8) * np.exp(-t / 0.3)
    slow = np.deg2rad(8) * np.exp(-t / 0.36)
    f = fidelity(_frame(t, x + launch, y), _frame(t, x + slow, y), settled_from_s=1.5)
    on = t <= 1.0
    want = np.sqrt(np.mean((slow - launch)[on] ** 2)) / np.sqrt(np.mean((x + launch)[on] ** 2))
    assert f["transient_nrmse"] == pytest.approx(want, rel=1e-6)
    # twice the motion: not a stand-in
    assert fidelity(_frame(t, x, y), _frame(t, 2.5 * x, 2.5 * y), 1.0)["verdict"] == "poor"


@pytest.fixture(scope="module")
def simbot():
    return profiles.load("simbot")


@pytest.mark.slow
def test_the_report_says_when_the_plant_is_not_the_logs(simbot):
    """A launch from 8°: re-simulated with the true plant the transient is followed
    closely; with the body's inertia 3× off in the log's robot, much less so."""
    nrmse = {}
    for name, scale in (("same", {}), ("inertia x3", {"I_b": 3.0})):
        log = sim.simulate("balancing", simbot, seed=3, duration=12.0, param_scale=scale,
                           initial_lean_deg=8.0)
        f = build_report(log, simbot, "balancing").simulation_setup["fidelity"]
        nrmse[name] = f["transient_nrmse"]
        assert (f["verdict"] == "good") is (name == "same"), f
    assert nrmse["same"] < 0.15 and nrmse["inertia x3"] > 3 * nrmse["same"]


def _command_profile(tmp_path, scale: str | None):
    """simbot's robot with a PWM torque log and its PID gains in command units (simbot's
    N·m gains divided by 8 N·m per unit)."""
    path = third_party_profile(tmp_path / f"cmd_{bool(scale)}.toml")
    text = path.read_text()
    text = text.replace("[controller]\n", "[controller]\ngain_unit = \"command\"\n")
    text = text.replace("kp = 750.0\nki = 55.0\nkd = 55.0",
                        f"kp = {750 / 8!r}\nki = {55 / 8!r}\nkd = {55 / 8!r}")
    if scale:
        text = text.replace("[source]\n", f"[source]\ncommand_scale = \"{scale}\"\n")
    path.write_text(text)
    return profiles.load(path)


def test_command_gains_are_scaled_for_analysis_and_simulation(simbot, tmp_path):
    unknown = _command_profile(tmp_path, None)
    with pytest.raises(ConfigError, match="torque scale"):
        CascadeGains.from_profile(unknown)
    g = CascadeGains.from_profile(unknown, torque_scale=8.0)
    assert (g.kp, g.ki, g.kd) == pytest.approx((750.0, 55.0, 55.0), rel=1e-12)
    # the same closed loop as simbot's N·m gains: the same log, tick for tick
    a = sim.simulate("balancing", simbot, seed=5, duration=2.0)
    b = sim.simulate("balancing", unknown, seed=5, duration=2.0, torque_scale=8.0)
    np.testing.assert_allclose(b["lean_x"], a["lean_x"], rtol=0, atol=1e-12)
    with pytest.raises(ConfigError, match="gain_unit"):
        sim.simulate("balancing", unknown, seed=5, duration=2.0)
    known = _command_profile(tmp_path, "8 N*m")
    res = CliRunner().invoke(app, ["profile", "show", profiles.source_of(known)])
    assert res.exit_code == 0 and "cascade stable: True" in res.output, res.output
    assert "PID gains are in command units and were multiplied" in res.output
    res = CliRunner().invoke(app, ["profile", "show", profiles.source_of(unknown)])
    assert res.exit_code == 0 and "cascade: not analysed" in res.output, res.output


def test_command_gains_need_a_command_torque(tmp_path):
    text = (profiles.shipped_dir() / "simbot.toml").read_text().replace(
        "[controller]\n", "[controller]\ngain_unit = \"command\"\n")
    (tmp_path / "bad.toml").write_text(text)
    with pytest.raises(ConfigError, match=r"gain_unit.*found none"):
        profiles.load(tmp_path / "bad.toml")

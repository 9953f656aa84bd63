"""The smoothing differentiator and body rates from the angles (robots without a gyro),
checked against the simulator's own gyro (the truth) and against calculus."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from helpers import identification_log

from ballbot_analysis import profiles, sim
from ballbot_analysis.io import read_log, write_log
from ballbot_analysis.signals import smooth_derivative


def test_derivative_on_jittery_time_stamps_matches_calculus():
    rng = np.random.default_rng(0)
    t = np.cumsum(0.0115 + 0.003 * np.clip(rng.standard_normal(3000), -2, 2))
    v = np.sin(3 * t) + 0.1 * t**2
    d, gain = smooth_derivative(t, v, 0.05)
    exact = 3 * np.cos(3 * t) + 0.2 * t
    assert np.max(np.abs(d - exact)) < 0.01  # the quadratic fit's truncation error
    # the noise gain is the slope's std per unit of noise: check it by Monte Carlo
    sigma = 1e-3
    runs = np.stack([smooth_derivative(t[:200], v[:200] + sigma * rng.standard_normal(200),
                                       0.05)[0] for _ in range(400)])
    std = runs.std(axis=0)
    np.testing.assert_allclose(std[5:-5], sigma * gain[5:195], rtol=0.2)


def test_gaps_make_the_derivative_nan_not_wrong():
    t = np.arange(200) * 0.01
    v = t.copy()
    v[100] = np.nan
    d, _ = smooth_derivative(t, v)
    assert np.isnan(d[98:103]).all() and np.allclose(d[:95], 1.0) and np.allclose(d[106:], 1.0)


def test_a_log_without_gyro_gets_derived_rates_close_to_the_true_ones(tmp_path):
    log = sim.simulate("station-keeping", "simbot", seed=3, duration=6.0, noise=False,
                       pushes=[{"t": 1.0, "duration": 1.0, "force": 12.0,
                                "direction_deg": 30.0}])
    nog = log.drop(columns=["rate_x", "rate_y", "rate_z"])
    nog.attrs = dict(log.attrs)
    path = write_log(nog, tmp_path / "nogyro.csv", "csv")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        df = read_log(path, "simbot")
    assert any("no gyro columns" in str(w.message) for w in caught)
    assert set(df.attrs["derived"]) == {"rate_x", "rate_y", "rate_z"}
    for c in ("rate_x", "rate_y", "rate_z"):
        err = df[c].to_numpy() - log[c].to_numpy()  # the simulator's noise-free gyro
        scale = np.sqrt(np.mean(log[c].to_numpy() ** 2))
        assert np.sqrt(np.mean(err[5:-5] ** 2)) < 0.05 * scale + 1e-4, c
    # with a gyro, nothing is derived
    assert "derived" not in read_log(write_log(log, tmp_path / "g.csv", "csv"),
                                     "simbot").attrs


def test_identification_runs_without_a_gyro_and_says_how_far_to_trust_it():
    simbot = profiles.load("simbot")
    log = identification_log(simbot, seed=11, duration=20.0, noise=False,
                       cpi_true=simbot.odometry.cpi())
    nog = log.drop(columns=["rate_x", "rate_y", "rate_z"])
    nog.attrs = dict(log.attrs)
    from ballbot_analysis.identify import PlanarIdentifier
    from ballbot_analysis.io.ingest.logs import with_derived_rates

    res = PlanarIdentifier(profile=simbot, bootstrap=200).fit([with_derived_rates(nog)]).result_
    truth = log.attrs["truth"]["lumped"]
    for n, v in truth.items():  # noise-free angles: the differentiator's bias only
        assert res.combined[n].value == pytest.approx(v, rel=0.05), n
    assert any("derived from the angles" in w for w in res.warnings)


def test_a_quiet_log_without_a_gyro_is_not_trusted():
    """simbot's identification log leans about 0.09 deg RMS against 0.05 deg of noise:
    without a gyro, the controller's feedback of that noise biases the constants (1-2.5
    std on 30-120 s logs), so the verdict fails it and says why; the same log with its
    gyro has no such check."""
    from ballbot_analysis.identify import PlanarIdentifier
    from ballbot_analysis.io.ingest.logs import with_derived_rates

    simbot = profiles.load("simbot")
    log = identification_log(simbot, seed=4, duration=12.0, cpi_true=simbot.odometry.cpi())
    lean = log[["lean_x", "lean_y"]].to_numpy()   # rad
    snr = float(np.min(np.std(lean, axis=0))) / simbot.imu.lean_noise
    assert snr < 4.0   # the truth of the premise, from the raw columns
    nog = log.drop(columns=["rate_x", "rate_y", "rate_z"])
    nog.attrs = dict(log.attrs)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = PlanarIdentifier(profile=simbot, bootstrap=100).fit(
            [with_derived_rates(nog)]).result_
        with_gyro = PlanarIdentifier(profile=simbot, bootstrap=100).fit([log]).result_
    failed = [c for c in res.verdict.checks if not c.passed]
    assert "without a gyro, the lean moves well above its noise" in [c.check for c in failed]
    assert not res.trustworthy
    assert all("without a gyro" not in c.check for c in with_gyro.verdict.checks)


def test_pushes_are_found_without_a_gyro(tmp_path):
    """Station keeping, noisy sensors, no gyro and no force sensor: the push comes out
    of the momentum balance on the derived rates, when and where it was applied."""
    from ballbot_analysis.report import build_report

    push = {"t": 2.0, "duration": 1.0, "force": 15.0, "direction_deg": 60.0}
    log = sim.simulate("station-keeping", "simbot", seed=5, duration=7.0, pushes=[push])
    drop = [c for c in log.columns if c.startswith(("rate_", "force_"))]
    nog = log.drop(columns=drop)
    nog.attrs = dict(log.attrs)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        df = read_log(write_log(nog, tmp_path / "nogyro.csv", "csv"), "simbot")
    sk = build_report(df, profiles.load("simbot"), "station-keeping",
                      simulate=False).metrics["station_keeping"]
    assert sk["push_source"].endswith("momentum balance") and sk["pushes_detected"] == 1, sk
    p = sk["pushes"][0]
    assert p["t"] == pytest.approx(push["t"], abs=0.2)
    assert abs((p["direction_deg"] - push["direction_deg"] + 180) % 360 - 180) < 15

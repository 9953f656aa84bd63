"""Building blocks of identification (MODEL.md §8) against simulated truth."""

from __future__ import annotations

import numpy as np
import pytest

from ballbot_analysis import sim
from ballbot_analysis.identify import PlaneData, equation_error, fit, plane_data, segments
from ballbot_analysis.model import PlanarParams

SCALE = {"m_b": 1.25, "I_b": 0.75, "l_b": 1.2}


@pytest.fixture(scope="module")
def clean_log(simbot):
    return sim.simulate("identification", simbot, seed=3, duration=10, noise=False,
                        param_scale=SCALE, cpi_true=simbot.odometry.cpi())


def test_plane_signals_follow_the_truth(clean_log, simbot):
    d = plane_data(clean_log, simbot)
    x = d["x"]
    np.testing.assert_allclose(x.phi, clean_log["true_lean_x"], atol=1e-12)
    np.testing.assert_allclose(x.dphi, clean_log["true_dlean_x"], atol=1e-5)
    theta = clean_log["true_theta_x"] - clean_log["true_theta_x"].iloc[0]
    assert np.abs(x.theta - theta).max() < 2e-4  # count quantisation
    np.testing.assert_array_equal(d["y"].torque, -clean_log["tau_x"])


def test_equation_error_on_true_states_and_its_noise_bias(clean_log, simbot):
    truth = np.array(list(clean_log.attrs["truth"]["lumped"].values()))
    X = clean_log[["true_theta_x", "true_lean_x", "true_dtheta_x", "true_dlean_x"]].to_numpy()
    exact = PlaneData("x", clean_log["t"].to_numpy(), *X.T, clean_log["tau_y"].to_numpy(), "t")
    np.testing.assert_allclose(equation_error(exact), truth, rtol=0.05)
    # with theta' from quantised counts the regressors are noisy: biased toward zero
    biased = equation_error(plane_data(clean_log, simbot)["x"])
    assert np.all(biased < truth)


def test_multiple_shooting_recovers_the_truth_noise_free(clean_log, simbot):
    truth = np.array(list(clean_log.attrs["truth"]["lumped"].values()))
    d = plane_data(clean_log, simbot)
    p0 = np.array(PlanarParams.from_profile(simbot).lumped())  # 20-30 % off
    res = fit(segments([d["x"], d["y"]], 0.5), p0, simbot.ball.radius,
              np.array([1.5e-4, np.deg2rad(0.05), np.deg2rad(0.05)]))
    np.testing.assert_allclose(res.params, truth, rtol=2e-3)
    assert res.condition > 1 and res.cov.shape == (4, 4)


def test_planar_identifier_on_a_noisy_log(simbot):
    """20 s with 0.05° lean and 0.05°/s gyro noise, true robot 20-30 % off its profile."""
    from ballbot_analysis.identify import PlanarIdentifier

    log = sim.simulate("identification", simbot, seed=3, duration=20, param_scale=SCALE,
                       cpi_true=simbot.odometry.cpi())
    truth = np.array(list(log.attrs["truth"]["lumped"].values()))
    ident = PlanarIdentifier().fit([log])  # the profile comes from the log's attrs
    res = ident.result_
    std = np.sqrt(np.diag(ident.cov_))
    assert np.all(np.abs(res.lumped() - truth) < 3 * std)
    np.testing.assert_allclose(res.lumped(), truth, rtol=0.02)
    assert res.checks["consistent"]
    phys = log.attrs["truth"]["params"]
    assert res.physical["m_b"] == pytest.approx(phys["m_b"], rel=0.02)
    assert res.physical["l_b"] == pytest.approx(phys["l_b"], rel=0.02)
    d = res.to_dict()
    assert d["schema"] == "ballbot.params/1"
    assert {"value", "std", "ci95"} <= set(d["combined"]["alpha"])
    assert d["validation"]["x"]["nrmse_wheel"] < 0.05

"""CPI and yaw-axis calibration against simulated truth."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ballbot_analysis import profiles, sim
from ballbot_analysis.calibration import (
    Calibration,
    CpiCalibrator,
    YawCalibrator,
    effective_cpi,
    l1_shares,
    pinv_sensitivity,
    turning_points,
)
from ballbot_analysis.calibration.cpi import reconstructed_travel
from ballbot_analysis.errors import ConfigError, InputError


def _true_cpi(simbot, seed):
    rng = np.random.default_rng(seed)
    return simbot.odometry.cpi() * (1 + 0.03 * rng.standard_normal(6))


def _series(simbot, cpi, noise, seed=0, order=(0, 1, 2), **kw):
    return [sim.simulate("cpi-series", simbot, seed=seed + i, facing_sensor=i, noise=noise,
                         cpi_true=cpi, **kw) for i in order]


@pytest.fixture(scope="module")
def clean(simbot):
    cpi = _true_cpi(simbot, 1)
    return cpi, _series(simbot, cpi, noise=False)


def test_noise_free_pinv_within_0p1_percent(simbot, clean):
    cpi, runs = clean
    cal = CpiCalibrator(profile=simbot, ref_distance_m=0.30).fit(runs)
    eff = np.array([s.cpi_effective for s in cal.result_.sensors])
    np.testing.assert_allclose(eff, cpi[0::2], rtol=1e-3)
    setting = np.array([s.cpi_setting for s in cal.result_.sensors])
    np.testing.assert_allclose(setting * eff, cal.result_.cpi_ref**2, rtol=1e-12)
    # the data, not the order of the runs, says which sensor each series faces
    shuffled = CpiCalibrator(profile=simbot, ref_distance_m=0.30).fit(runs[::-1])
    np.testing.assert_allclose([s.cpi_effective for s in shuffled.result_.sensors], eff)
    assert [s.facing_sensor for s in cal.series_] == [0, 1, 2]


def test_l1_equals_its_closed_form(simbot, clean):
    """Shares 1/2, 1/4, 1/4 invert to l_sens = 4 l_avg - sum(l_avg)."""
    _, runs = clean
    cal = CpiCalibrator(profile=simbot, method="l1", ref_distance_m=0.30).fit(runs)
    l_avg = np.array([s.mean_m for s in cal.series_])
    np.testing.assert_allclose([s.distance_m for s in cal.result_.sensors],
                               4 * l_avg - l_avg.sum(), rtol=1e-12)
    np.testing.assert_allclose(l1_shares(simbot, [0, -120, 120]),
                               np.full((3, 3), 0.25) + 0.25 * np.eye(3), atol=1e-12)
    pinv = CpiCalibrator(profile=simbot, ref_distance_m=0.30).fit(runs)
    assert not np.allclose([s.cpi_effective for s in cal.result_.sensors],
                           [s.cpi_effective for s in pinv.result_.sensors], rtol=1e-3)


def test_pinv_sensitivity_is_the_derivative_of_the_reconstruction(simbot):
    for d in (0.0, -120.0, 37.0):
        A = pinv_sensitivity(simbot, [d])[0]
        assert A.sum() == pytest.approx(1.0, abs=1e-12)
        for j in range(3):
            e = np.zeros(3)
            e[j] = 1e-6
            fd = (np.hypot(*reconstructed_travel(simbot, d, 1 + e))
                  - np.hypot(*reconstructed_travel(simbot, d, 1 - e))) / 2e-6
            assert A[j] == pytest.approx(fd, abs=1e-7)


def test_noisy_series_truth_within_3_sigma(simbot):
    zs = []
    for rep in range(4):
        cpi = _true_cpi(simbot, 100 + rep)
        cal = CpiCalibrator(profile=simbot, ref_distance_m=0.30).fit(
            _series(simbot, cpi, noise=True, seed=10 * rep))
        eff = np.array([s.cpi_effective for s in cal.result_.sensors])
        std = np.array([s.cpi_effective_std for s in cal.result_.sensors])
        assert np.all(std > 0)
        zs.append((eff - cpi[0::2]) / std)
    zs = np.array(zs)
    assert np.all(np.abs(zs) < 3.0)
    assert 0.2 < np.sqrt(np.mean(zs**2)) < 2.0  # the reported sigma is the right size


def test_json_schema_round_trip_and_figures(simbot, clean, tmp_path):
    _, runs = clean
    res = CpiCalibrator(profile=simbot, ref_distance_m=0.30).fit(runs).result_
    d = res.to_dict()
    assert d["schema"] == "ballbot.cpi/1" and d["method"] == "pinv"
    assert set(d["series"][0]) >= {"source", "direction_deg", "facing_sensor", "strokes",
                                   "mean_m", "std_m"}
    assert set(d["sensors"][0]) == {"sensor", "axis", "distance_m", "scale", "cpi_effective",
                                    "cpi_effective_std", "cpi_setting"}
    assert abs(d["series"][1]["direction_deg"] + 120) < 2  # sensor 1 sits at -120°
    path = res.save(tmp_path / "cal.json")
    back = Calibration.load(path)
    assert back.to_dict() == json.loads(path.read_text())
    np.testing.assert_allclose(effective_cpi(simbot, path)[0::2],
                               [s.cpi_effective for s in res.sensors])
    figs = res.plot()
    assert len(figs) == 3


def test_turning_points_ignore_noise_near_zero():
    t = np.linspace(0, 4 * np.pi, 2000)
    s = np.cos(t) + 0.01 * np.sin(300 * t)
    turns = turning_points(s)
    assert len(turns) == 5
    np.testing.assert_allclose(np.abs(s[turns]), 1.0, atol=0.02)


def test_yaw_calibration_absolute_and_relative(simbot):
    cpi = _true_cpi(simbot, 3)
    log = sim.simulate("yaw-turns", simbot, seed=4, cpi_true=cpi)
    res = YawCalibrator(simbot).fit([log]).result_
    eff = np.array([s.cpi_effective for s in res.sensors])
    np.testing.assert_allclose(eff, cpi[1::2], rtol=2e-3)
    assert res.absolute is True
    rel = YawCalibrator(simbot).fit([log.drop(columns=["yaw"])]).result_
    assert rel.absolute is False
    want = cpi[1::2] / cpi[1::2].mean()
    np.testing.assert_allclose([s.scale for s in rel.sensors], want, rtol=2e-3)


def test_bad_series(simbot, clean):
    cpi, runs = clean
    cal = CpiCalibrator(profile=simbot, ref_distance_m=0.30)
    one = sim.simulate("cpi-series", simbot, seed=9, facing_sensor=0, strokes=1, noise=False,
                       cpi_true=cpi)
    with pytest.raises(InputError, match=r"found 1 stroke\(s\)"):
        cal.fit([one, *runs[1:]])
    with pytest.raises(InputError, match="both face sensor 0"):
        cal.fit([runs[0], runs[0].assign(), runs[2]])
    with pytest.raises(InputError, match=r"one series per sensor \(3\), found 2"):
        cal.fit(runs[:2])
    with pytest.raises(InputError, match=r"missing column\(s\) mouse2_x needed for the CPI"):
        cal.fit([runs[0].drop(columns=["mouse2_x"]), *runs[1:]])
    zero = runs[0].copy()
    zero[[f"mouse{i}_x" for i in range(3)]] = 0
    with pytest.raises(InputError, match="every rolling-axis count is zero"):
        cal.fit([zero, *runs[1:]])
    wander = sim.simulate("trajectory", simbot, seed=1, duration=8, waypoints=[[0.3, 0],
                                                                              [0.3, 0.3]])
    with pytest.raises(InputError, match="no dominant axis"):
        cal.fit([wander, *runs[1:]])
    with pytest.raises(ConfigError, match="ref_distance_m"):
        CpiCalibrator(profile=simbot).fit(runs)
    with pytest.raises(ConfigError, match="CPI calibration needs mouse sensors"):
        CpiCalibrator(ref_distance_m=0.3, profile="ball_rider").fit(runs)


def test_profile_from_the_runs(clean):
    _, runs = clean
    cal = CpiCalibrator(method="pinv", ref_distance_m=0.30).fit(runs)  # attrs["robot"]
    assert cal.result_.layout["robot"] == "simbot"
    with pytest.raises(ConfigError, match="no robot profile given"):
        CpiCalibrator(ref_distance_m=0.30).fit([_anonymous(runs[0]), *runs[1:]])


def _anonymous(df):
    out = df.copy()
    out.attrs = {k: v for k, v in df.attrs.items() if k != "robot"}
    return out


def test_estimators_follow_scikit_learn():
    """Configuration only in __init__, get/set_params, clone, the fitted check."""
    import inspect

    from sklearn.base import clone
    from sklearn.exceptions import NotFittedError as SkNotFitted
    from sklearn.utils.validation import check_is_fitted

    from ballbot_analysis.identify import PlanarIdentifier

    for est in (CpiCalibrator(ref_distance_m=0.3, method="l1"), YawCalibrator(min_turn_deg=45),
                PlanarIdentifier(bootstrap=300, friction=True)):
        twin = clone(est)
        assert twin is not est and twin.get_params() == est.get_params()
        assert twin.set_params(profile="simbot") is twin and twin.profile == "simbot"
        assert est.profile is None  # the original is untouched
        with pytest.raises(SkNotFitted):
            check_is_fitted(twin)
        assert "profile" not in inspect.signature(type(est).fit).parameters
    assert CpiCalibrator(ref_distance_m=0.3, method="l1").get_params()["method"] == "l1"


def test_a_fitted_estimator_passes_the_check(simbot):
    from sklearn.utils.validation import check_is_fitted

    log = sim.simulate("yaw-turns", simbot, seed=4)
    cal = YawCalibrator(simbot).fit([log])
    check_is_fitted(cal)
    cal.check_fitted()
    assert cal.result_.absolute is True


def test_learned_attributes_before_fit_say_so():
    from ballbot_analysis.errors import NotFittedError

    with pytest.raises(NotFittedError, match="CpiCalibrator is not fitted: call fit"):
        CpiCalibrator().result_  # noqa: B018
    with pytest.raises(NotFittedError, match="YawCalibrator is not fitted"):
        YawCalibrator().result_  # noqa: B018
    with pytest.raises(AttributeError, match="no attribute 'nonsense'"):
        CpiCalibrator().nonsense  # noqa: B018
    with pytest.raises(NotFittedError, match="YawCalibrator is not fitted: call fit"):
        YawCalibrator().check_fitted()


def test_a_cpi_set_that_does_not_fit_the_log_is_caught_by_its_own_odometry():
    """Three mouse sensors over-determine the ball's rotation: CPIs off by known factors
    are named, with the factors the log asks for (truth: true CPI over the CPI used,
    normalised within the rolling axes); the right CPIs pass; encoders are not checked."""
    from ballbot_analysis.calibration.consistency import odometry_consistency

    simbot = profiles.load("simbot")
    log = sim.simulate("identification", simbot, seed=5, duration=20.0)
    true = np.array(log.attrs["truth"]["cpi_true"])
    right = odometry_consistency(log, simbot, true)
    assert right is not None and right.determined and right.mismatched == ()
    rolling = [0, 2, 4]   # the x axes see the rolling; the y axes only the yaw
    np.testing.assert_allclose(np.array(right.correction)[rolling], 1.0, atol=2e-3)
    factors = np.array([0.997, 1.0, 1.035, 1.0, 0.979, 1.0])
    used = true * factors
    off = odometry_consistency(log, simbot, used)
    want = (true / used)[rolling]
    want = want / np.exp(np.mean(np.log(want)))
    np.testing.assert_allclose(np.array(off.correction)[rolling], want, atol=2e-3)
    assert set(off.mismatched) == {"mouse1_x", "mouse2_x"}
    assert "mouse1_x's CPI -" in off.describe() and "mouse2_x's CPI +" in off.describe()
    rider = profiles.load("ball_rider")
    assert odometry_consistency(sim.simulate("identification", rider, seed=5, duration=5.0),
                                rider, np.ones(6)) is None


def test_identification_with_cpis_from_other_sensors_is_not_trustworthy():
    """The profile's CPIs describe other sensors than the log's (a calibration made from
    another sensor set): the verdict fails on the odometry and says which axes."""
    from ballbot_analysis.identify import PlanarIdentifier

    simbot = profiles.load("simbot")
    other = simbot.odometry.cpi() * np.array([0.997, 1.0, 1.035, 1.0, 0.979, 1.0])
    log = sim.simulate("identification", simbot, seed=6, duration=20.0, cpi_true=other)
    with pytest.warns(UserWarning, match="odometry does not fit the CPIs used"):
        res = PlanarIdentifier(profile=simbot, bootstrap=200).fit([log]).result_
    assert not res.trustworthy
    (why,) = [c.why for c in res.verdict.checks if "odometry" in c.check]
    assert "mouse1_x" in why and "mouse2_x" in why
    same = sim.simulate("identification", simbot, seed=6, duration=20.0,
                        cpi_true=simbot.odometry.cpi())
    ok = PlanarIdentifier(profile=simbot, bootstrap=200).fit([same]).result_
    assert [c.passed for c in ok.verdict.checks if "odometry" in c.check] == [True]


def test_a_strokes_end_is_the_plateaus_median_not_its_noisiest_sample():
    """Ten stopper plateaus at known positions, each 400 noisy samples, joined by ramps:
    the median over a plateau is within a small part of the noise of its true position,
    where its extremum (the turning point itself) is some three noise std outward and any
    single sample about one."""
    from ballbot_analysis.calibration.cpi import end_values

    rng = np.random.default_rng(7)
    sigma, hold, ramp = 3e-5, 400, 200
    ends = 0.15 * np.where(np.arange(10) % 2 == 0, 1.0, -1.0) + rng.uniform(-0.01, 0.01, 10)
    parts, prev = [], 0.0
    for e in ends:
        parts += [np.linspace(prev, e, ramp, endpoint=False), np.full(hold, e)]
        prev = e
    truth = np.concatenate(parts)
    s = truth + rng.normal(0.0, sigma, truth.size)
    turns = turning_points(s)
    assert turns.size == ends.size
    got = end_values(s, turns, 10 * sigma)
    assert np.max(np.abs(got - ends)) < 0.3 * sigma
    assert np.min(np.abs(s[turns] - ends)) > 1.5 * sigma   # what a single sample gives

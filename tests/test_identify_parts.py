"""Building blocks of identification against simulated truth."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from helpers import identification_log

from ballbot_analysis import sim
from ballbot_analysis.identify import (
    PlanarIdentifier,
    PlaneData,
    equation_error,
    fit,
    plane_data,
    segments,
)
from ballbot_analysis.model import PlanarParams

SCALE = {"m_b": 1.25, "I_b": 0.75, "l_b": 1.2}


@pytest.fixture(scope="module")
def simbot(simbot_exact_cpi):
    """This module's logs are simulated with the profile's CPIs as the sensors' true ones
    (unless a test says otherwise), so the profile it identifies with states them as
    exact; the CPIs' own uncertainty has its tests apart."""
    return simbot_exact_cpi


@pytest.fixture(scope="module")
def clean_log(simbot):
    return identification_log(simbot, seed=3, duration=10, noise=False,
                        param_scale=SCALE, cpi_true=simbot.odometry.cpi())


def test_plane_signals_follow_the_truth(clean_log, simbot):
    d = plane_data(clean_log, simbot)
    x = d["x"]
    np.testing.assert_allclose(x.phi, clean_log["true_lean_x"], atol=1e-12)
    np.testing.assert_allclose(x.dphi, clean_log["true_dlean_x"], atol=1e-5)
    theta = clean_log["true_theta_x"] - clean_log["true_theta_x"].iloc[0]
    assert np.abs(x.theta - theta).max() < 2e-4  # count quantisation
    np.testing.assert_array_equal(d["y"].torque, -clean_log["tau_x"])


def test_equation_error_on_true_states_and_its_noise_bias(clean_log, simbot, noisy_x):
    truth = np.array(list(clean_log.attrs["truth"]["lumped"].values()))
    X = clean_log[["true_theta_x", "true_lean_x", "true_dtheta_x", "true_dlean_x"]].to_numpy()
    exact = PlaneData("x", clean_log["t"].to_numpy(), *X.T, clean_log["tau_y"].to_numpy(), "t")
    np.testing.assert_allclose(equation_error(exact), truth, rtol=5e-3)
    # quantised counts enter as summed increments: no bias from quantisation
    np.testing.assert_allclose(equation_error(plane_data(clean_log, simbot)["x"]), truth,
                               rtol=5e-3)
    # a shorter window resolves less of the dynamics than a longer one
    err = [np.abs(equation_error(exact, w) / truth - 1).max() for w in (0.5, 2.0)]
    assert err[1] < err[0]
    # lean and gyro noise in the regressors bias it toward zero
    assert np.all(equation_error(noisy_x) < truth)


def test_multiple_shooting_recovers_the_truth_noise_free(clean_log, simbot):
    truth = np.array(list(clean_log.attrs["truth"]["lumped"].values()))
    d = plane_data(clean_log, simbot)
    p0 = np.array(PlanarParams.from_profile(simbot).lumped())  # 20-30 % off
    res = fit(segments([d["x"], d["y"]], 0.5), p0, simbot.ball.radius,
              np.array([1.5e-4, np.deg2rad(0.05), np.deg2rad(0.05)]))
    np.testing.assert_allclose(res.params, truth, rtol=2e-3)
    # an excitation log determines the constants: below the identifier's warning level
    assert 1 <= res.condition < PlanarIdentifier().condition_warn
    assert res.cov.shape == (4, 4)


@pytest.mark.slow
def test_planar_identifier_on_a_noisy_log(simbot, tmp_path):
    """20 s with 0.05° lean and 0.05°/s gyro noise, true robot 20-30 % off its profile."""
    from ballbot_analysis.errors import NotFittedError
    from ballbot_analysis.identify import IdentificationResult, PlanarIdentifier

    with pytest.raises(NotFittedError, match="PlanarIdentifier is not fitted"):
        PlanarIdentifier().result_  # noqa: B018

    log = identification_log(simbot, seed=3, duration=20, param_scale=SCALE,
                       cpi_true=simbot.odometry.cpi())
    truth = np.array(list(log.attrs["truth"]["lumped"].values()))
    ident = PlanarIdentifier().fit([log])  # the profile comes from the log's attrs
    res = ident.result_
    std = np.sqrt(np.diag(ident.cov_))
    assert np.all(np.abs(res.lumped() - truth) < 3 * std)
    np.testing.assert_allclose(res.lumped(), truth, rtol=0.02)
    assert res.checks.consistent
    phys = log.attrs["truth"]["params"]
    assert res.physical.m_b.value == pytest.approx(phys["m_b"], rel=0.02)
    assert res.physical.l_b.value == pytest.approx(phys["l_b"], rel=0.02)
    assert res.physical.I_b.value == pytest.approx(phys["I_b"], rel=0.03)
    for plane in ("x", "y"):  # held out: lean and gyro residuals are the sensor noise
        ratio = res.validation[plane].residual_over_noise
        assert 0.9 < ratio["lean"] < 1.1 and 0.9 < ratio["gyro"] < 1.1
    d = res.to_dict()
    assert d["schema"] == "ballbot.params/1"
    res.save(tmp_path / "p.json")
    loaded = IdentificationResult.load(tmp_path / "p.json")
    assert loaded == res and loaded.to_dict() == d  # typed all the way, and the same JSON
    frame = res.to_frame()
    assert len(frame) == 12 and frame.loc[0, "value"] == res.combined["alpha"].value
    assert res.plot().axes  # intervals per plane and combined
    assert {"value", "std", "ci95"} <= set(d["combined"]["alpha"])
    assert d["validation"]["x"]["nrmse_wheel"] < 0.05


@pytest.fixture(scope="module")
def noisy_x(simbot):
    log = identification_log(simbot, seed=11, duration=10, param_scale=SCALE,
                       cpi_true=simbot.odometry.cpi())
    return plane_data(log, simbot)["x"]


SIGMA = np.array([1.5e-4, np.deg2rad(0.05), np.deg2rad(0.05)])


@pytest.mark.slow
def test_projected_jacobian_is_the_gradient_of_the_profiled_cost(noisy_x, simbot):
    """Variable projection: with the segment states solved for, J_red' r is the
    gradient of the profiled cost; check it against central differences of that cost."""
    from ballbot_analysis.identify.shooting import _Problem

    p0 = np.array(PlanarParams.from_profile(simbot).lumped())
    prob = _Problem(segments([noisy_x], 0.5), p0, simbot.ball.radius, SIGMA, False)

    def cost(z):
        _, r, _ = prob.solve_states(prob.params(z), prob.st.x_meas, tol=1e-11, max_iter=50)
        return 0.5 * np.sum(r**2)

    z = np.array([0.1, 0.15, -0.2, 0.05])
    x, r, Js = prob.solve_states(prob.params(z), prob.st.x_meas, tol=1e-11, max_iter=50)
    J = prob.project(prob.param_jacobian(z, x), Js)
    grad = np.einsum("kmp,km->p", J, r)
    h = 1e-5
    fd = np.array([(cost(z + h * e) - cost(z - h * e)) / (2 * h) for e in np.eye(4)])
    np.testing.assert_allclose(grad, fd, rtol=1e-4)
    # the wheel angle's exact sensitivity equals its finite difference (both residuals
    # evaluated at the same states, not against the inner solve's last residual)
    xs = x.copy()
    xs[:, 0] += 1e-3 * prob.scale_x[0]
    r0 = prob.residual(prob.params(z), x)
    np.testing.assert_allclose((prob.residual(prob.params(z), xs) - r0) / 1e-3, Js[..., 0],
                               atol=1e-6)


def test_one_step_bootstrap_replicates_match_full_refits(noisy_x, simbot):
    """The cheap replicates (a Newton step on re-weighted reduced normal equations) are
    what a full nonlinear refit of the re-drawn segments gives."""
    from ballbot_analysis.identify.shooting import refit_weighted

    seg = segments([noisy_x], 0.5)
    p0 = np.array(PlanarParams.from_profile(simbot).lumped())
    f = fit(seg, p0, simbot.ball.radius, SIGMA)
    A, u, _ = f.reduced
    sd = np.sqrt(np.diag(f.cov))
    rng = np.random.default_rng(1)
    moved = []
    for _ in range(3):
        w = rng.multinomial(seg.count, np.full(seg.count, 1 / seg.count)).astype(float)
        one = f.params * np.exp(-np.linalg.solve(np.einsum("k,kij->ij", w, A), w @ u))
        full = refit_weighted(seg, f.params, simbot.ball.radius, SIGMA, w)
        np.testing.assert_allclose(one, full, atol=0.1 * sd.max(), rtol=0)
        moved.append(np.abs(full - f.params) / sd)
    assert np.max(moved) > 0.5  # the replicates do move: the check has teeth
    lo, hi = f.ci95().T
    assert np.all((lo < f.params) & (f.params < hi))
    np.testing.assert_allclose(np.sqrt(np.diag(f.cov)), np.sqrt(np.diag(f.cov_sandwich)),
                               rtol=0.2)


@pytest.mark.slow
def test_friction_is_identified(simbot):
    """Viscous and Coulomb friction in the true plant: fitted, they are recovered and the
    lumped constants stay within 1 %; left out, the constants are biased by several %."""
    from ballbot_analysis.identify import PlanarIdentifier

    log = identification_log(simbot, seed=7, duration=20, param_scale=SCALE,
                       params={"mu_v": 0.03, "mu_c": 0.02}, cpi_true=simbot.odometry.cpi())
    truth = np.array(list(log.attrs["truth"]["lumped"].values()))
    with_f = PlanarIdentifier(profile=simbot, friction=True).fit([log])
    est, std = with_f.params_, np.sqrt(np.diag(with_f.cov_))
    np.testing.assert_allclose(est[:4], truth, rtol=0.015)
    np.testing.assert_allclose(est[4:], [0.03, 0.02], rtol=0.15)
    assert np.all(np.abs(est[4:] - [0.03, 0.02]) < 3 * std[4:])
    assert set(with_f.result_.combined) == {"alpha", "beta", "gamma", "eps", "mu_v", "mu_c"}
    without = PlanarIdentifier(profile=simbot).fit([log]).params_
    assert np.max(np.abs(without / truth - 1)) > 0.03


def test_projected_jacobian_is_the_derivative_of_the_profiled_residual(clean_log, simbot):
    """Near a noise-free optimum the Kaufman Jacobian (I - P_s) J_p is the total
    derivative of the residual with the states re-solved; J_p alone is not."""
    from ballbot_analysis.identify.shooting import _Problem

    truth = np.array(list(clean_log.attrs["truth"]["lumped"].values()))
    p0 = np.array(PlanarParams.from_profile(simbot).lumped())
    prob = _Problem(segments([plane_data(clean_log, simbot)["x"]], 0.5), p0,
                    simbot.ball.radius, SIGMA, False)

    def solved(z):
        return prob.solve_states(prob.params(z), prob.st.x_meas, tol=1e-11, max_iter=50)

    z = np.log(truth / p0)
    x, _, Js = solved(z)
    Jp = prob.param_jacobian(z, x)
    h = 1e-5
    fd = np.stack([(solved(z + h * e)[1] - solved(z - h * e)[1]) / (2 * h)
                   for e in np.eye(4)], -1)
    assert np.linalg.norm(prob.project(Jp, Js) - fd) < 1e-3 * np.linalg.norm(fd)
    assert np.linalg.norm(Jp - fd) > np.linalg.norm(fd)


@pytest.mark.slow
def test_a_far_off_profile_still_converges(simbot):
    """True body 2.5x heavier, 60 % higher, 60 % less inertia than the profile says."""
    from ballbot_analysis.identify import PlanarIdentifier

    log = identification_log(simbot, seed=9, duration=20,
                       param_scale={"m_b": 2.5, "l_b": 1.6, "I_b": 0.4},
                       cpi_true=simbot.odometry.cpi())
    truth = np.array(list(log.attrs["truth"]["lumped"].values()))
    p0 = np.array(PlanarParams.from_profile(simbot).lumped())
    assert np.max(np.abs(p0 / truth - 1)) > 0.5
    ident = PlanarIdentifier(profile=simbot).fit([log])
    np.testing.assert_allclose(ident.params_, truth, rtol=0.02)
    start = ident.result_.planes["x"].start
    # the better start of the two is used
    cost_e = start.cost_equation_error
    better = "equation-error" if cost_e is not None and cost_e < start.cost_profile \
        else "profile"
    assert start.used == better
    assert set(start.equation_error) == {"alpha", "beta", "gamma", "eps"}


@pytest.mark.slow
def test_a_log_without_excitation_gets_a_warning(simbot):
    """Plain balancing excites the constants little: the identifier says so; an
    excitation log of the same length does not get the warning."""
    import warnings

    from ballbot_analysis.errors import IdentificationWarning
    from ballbot_analysis.identify import PlanarIdentifier

    log = sim.simulate("balancing", simbot, seed=1, duration=20, cpi_true=simbot.odometry.cpi())
    with pytest.warns(IdentificationWarning, match="does not excite") as raised:
        res = PlanarIdentifier(profile=simbot).fit([log]).result_
    assert any("does not excite" in w for w in res.warnings)
    # the same warnings, raised (a notebook shows them) and recorded in the result
    assert sorted(str(w.message) for w in raised
                  if issubclass(w.category, IdentificationWarning)) == sorted(res.warnings)
    exc = identification_log(simbot, seed=1, duration=20, param_scale=SCALE,
                       cpi_true=simbot.odometry.cpi())
    with warnings.catch_warnings():
        warnings.simplefilter("error", IdentificationWarning)  # none is raised
        assert PlanarIdentifier(profile=simbot).fit([exc]).result_.warnings == []


@pytest.mark.slow
def test_imu_lean_offset_and_gyro_bias_are_fitted(simbot):
    """A tilted IMU (lean offset) and an uncalibrated gyro: both are recovered per plane
    and the constants stay within 1 %; not fitted, the biases put ε several % off."""
    from ballbot_analysis.identify import PlanarIdentifier

    imu = simbot.imu.model_copy(update={"lean_bias": np.deg2rad(0.3),
                                        "gyro_bias": np.deg2rad(0.3)})
    biased = simbot.model_copy(update={"imu": imu})
    log = identification_log(biased, seed=12, duration=20, param_scale=SCALE,
                       cpi_true=simbot.odometry.cpi())
    truth = np.array(list(log.attrs["truth"]["lumped"].values()))
    ident = PlanarIdentifier(profile=simbot).fit([log])
    np.testing.assert_allclose(ident.params_, truth, rtol=0.01)
    for plane, lean, true_lean, rate, sign in (("x", "lean_x", "true_lean_x", "rate_y", 1),
                                               ("y", "lean_y", "true_lean_y", "rate_x", -1)):
        b = ident.result_.planes[plane].sensor_bias[0]
        offset = np.rad2deg(np.mean(log[lean] - log[true_lean]))
        gyro = np.rad2deg(np.mean(sign * log[rate] - log[f"true_d{lean}"]))
        assert abs(b.lean_offset_deg - offset) < 4 * b.lean_offset_std_deg + 0.005
        assert abs(b.gyro_bias_deg_s - gyro) < 4 * b.gyro_bias_std_deg_s + 0.005
    # not fitted, the biases put eps off: the shooting fit by several %, the Kalman fit,
    # whose filter absorbs part of a constant offset, by over 1 %; both widen their
    # intervals with the misfit (the Kalman fit through its fitted noise levels), so the
    # truth stays inside
    for method, off in (("shooting", 0.02), ("kalman", 0.01)):
        plain = PlanarIdentifier(profile=simbot, sensor_bias=False, method=method).fit([log])
        assert abs(plain.params_[3] / truth[3] - 1) > off, (method, plain.params_)
        z = (plain.params_[3] - truth[3]) / np.sqrt(plain.cov_[3, 3])
        assert abs(z) < 2, (method, z)


def test_gaps_are_skipped_not_filled(simbot):
    """NaN stretches in lean, counts and torque, and missing ticks: the segments that
    touch them are left out (and counted), the rest identify the robot as before."""
    from ballbot_analysis.identify import PlanarIdentifier

    log = identification_log(simbot, seed=21, duration=20, param_scale=SCALE,
                       cpi_true=simbot.odometry.cpi())
    truth = np.array(list(log.attrs["truth"]["lumped"].values()))
    gappy = log.copy()
    t = gappy["t"].to_numpy()
    for a, b, col in ((3.0, 3.3, "lean_x"), (8.0, 8.1, "mouse0_x"), (14.0, 14.5, "tau_y")):
        gappy.loc[(t >= a) & (t < b), col] = np.nan
    gappy = gappy.drop(index=gappy.index[(t >= 17) & (t < 17.2)]).reset_index(drop=True)
    gappy.attrs = dict(log.attrs)
    ident = PlanarIdentifier(profile=simbot).fit([gappy])
    plane = ident.result_.planes["x"]
    assert plane.segments_with_gaps_skipped >= 4  # one or two per gap
    np.testing.assert_allclose(ident.params_, truth, rtol=0.03)
    assert np.all(np.abs(ident.params_ - truth) < 3 * np.sqrt(np.diag(ident.cov_)))
    # the input is not modified
    assert gappy["lean_x"].isna().sum() == int(np.sum((t >= 3.0) & (t < 3.3)))


def test_logs_of_different_rates_fit_together(simbot):
    """A 100-Hz and a 200-Hz log of the same robot (noise-free): segments keep their own
    time step, and the joint fit recovers the truth."""
    from ballbot_analysis.identify import PlanarIdentifier

    slow = simbot.model_copy(update={"controller": simbot.controller.model_copy(
        update={"rate": 100.0})})
    logs = [identification_log(p, seed=41, duration=10, noise=False,
                         param_scale=SCALE, cpi_true=simbot.odometry.cpi())
            for p in (slow, simbot)]
    assert np.median(np.diff(logs[0]["t"])) == pytest.approx(2 * np.median(np.diff(logs[1]["t"])))
    truth = np.array(list(logs[0].attrs["truth"]["lumped"].values()))
    ident = PlanarIdentifier(profile=simbot).fit(logs)
    np.testing.assert_allclose(ident.params_, truth, rtol=5e-3)


def test_reversed_or_misscaled_torque_is_reported(simbot):
    """Torque with the wrong sign: a clear error naming the profile's sign. Torque in
    mN m: the constants come out 1000x the profile's, and the result warns."""
    from ballbot_analysis.errors import InputError
    from ballbot_analysis.identify import PlanarIdentifier

    log = identification_log(simbot, seed=3, duration=10, param_scale=SCALE,
                       cpi_true=simbot.odometry.cpi())
    flipped = log.assign(tau_x=-log["tau_x"], tau_y=-log["tau_y"])
    with pytest.raises(InputError, match="sign looks reversed"):
        PlanarIdentifier(profile=simbot).fit([flipped])
    milli = log.assign(tau_x=1000 * log["tau_x"], tau_y=1000 * log["tau_y"])
    res = PlanarIdentifier(profile=simbot, bootstrap=200).fit([milli]).result_
    assert any("torque unit and scale" in w for w in res.warnings)
    truth = np.array(list(log.attrs["truth"]["lumped"].values()))
    np.testing.assert_allclose(res.lumped() / truth, 1000, rtol=0.05)


@pytest.mark.slow
def test_uncalibrated_odometry_shows_in_the_residuals(simbot):
    """Mouse CPIs 3 % off their nominal values and no calibration given: the held-out
    gyro residuals exceed the noise and the result says why that may be; with the
    true CPI, no warning."""
    from ballbot_analysis.identify import PlanarIdentifier

    for cpi, warned in ((None, True), (simbot.odometry.cpi(), False)):
        log = identification_log(simbot, seed=4, duration=15, param_scale=SCALE,
                           cpi_true=cpi)
        res = PlanarIdentifier(profile=simbot).fit([log]).result_
        assert any("uncalibrated odometry" in w for w in res.warnings) is warned
        ratio = max(v.residual_over_noise["gyro"] for v in res.validation.values())
        assert (ratio > 1.1) is warned


def _jittery_log(simbot, seed: int = 0, duration: float = 20.0):
    """One plane in closed loop on a controller whose ticks jitter (11.5 ms median,
    8-25 ms steps, like a real robot's loop), torque held over each actual interval,
    integrated by an adaptive solver (not the identifier's RK4 predictor)."""
    from scipy.integrate import solve_ivp

    from ballbot_analysis.control import design_lqr
    from ballbot_analysis.model import accelerations_lumped
    from ballbot_analysis.model.planar import Lumped

    rng = np.random.default_rng(seed)
    true = PlanarParams.from_profile(simbot).scaled(**SCALE)
    lam = Lumped(*true.lumped())
    K = design_lqr(true, np.array([10.0, 100.0, 1.0, 1000.0])).K.ravel()
    steps = np.clip(0.0115 + 0.004 * rng.standard_normal(int(duration / 0.0115)), 0.008,
                    0.025)
    t = np.r_[0.0, np.cumsum(steps)]
    freqs = np.array([0.3, 0.7, 1.3, 2.1, 3.4])
    phases = rng.uniform(0, 2 * np.pi, freqs.size)
    x = np.array([0.0, 0.01, 0.0, 0.0])
    X, T = [x], []
    for k in range(steps.size):
        u = float(np.clip(-K @ x + 1.5 * np.sin(2 * np.pi * freqs * t[k] + phases).sum(),
                          -8, 8))

        def f(_t, y, u=u):
            a = accelerations_lumped(lam, true.r_w, y[1], y[2], y[3], u)
            return [y[2], y[3], float(a[0]), float(a[1])]

        x = solve_ivp(f, (t[k], t[k + 1]), x, method="DOP853", rtol=1e-10, atol=1e-12).y[:, -1]
        X.append(x)
        T.append(u)
    X = np.array(X)
    tq = np.r_[T, T[-1]]
    noisy = X + rng.standard_normal(X.shape) * [2e-5, np.deg2rad(0.01), 0, np.deg2rad(0.02)]
    return t, noisy, X, tq, np.array(true.lumped())


def test_jitter_is_not_a_gap_and_each_torque_is_held_over_its_own_interval(simbot):
    t, meas, X, tq, truth = _jittery_log(simbot)
    d = PlaneData("x", t, meas[:, 0], meas[:, 1], X[:, 2], meas[:, 3], tq, "jittery")
    seg = segments([d], 0.5)
    assert seg.skipped == 0 and seg.count >= 35  # every 0.5-s segment kept
    p0 = np.array(PlanarParams.from_profile(simbot).lumped())
    sigma = np.array([2e-5, np.deg2rad(0.01), np.deg2rad(0.02)])
    res = fit(seg, p0, simbot.ball.radius, sigma, bootstrap=200)
    np.testing.assert_allclose(res.params, truth, rtol=0.01)
    # the same data read as if the steps were regular (median step, torque held for it)
    # fit clearly worse: the actual intervals are what makes the fit right
    regular = PlaneData("x", np.arange(t.size) * np.median(np.diff(t)), meas[:, 0],
                        meas[:, 1], X[:, 2], meas[:, 3], tq, "as if regular")
    wrong = fit(segments([regular], 0.5), p0, simbot.ball.radius, sigma, bootstrap=200)
    assert np.abs(wrong.params / truth - 1).max() > 5 * np.abs(res.params / truth - 1).max()


@pytest.mark.parametrize("path", ["numpy", "numba"])
def test_the_fast_predictor_is_the_models_rk4_step(path, monkeypatch):
    """The identifier's written-out RK4, in numpy and compiled (the ``fast`` extra), gives
    what the model's general functions give."""
    from ballbot_analysis.identify.prediction import predict, predict_reference
    from ballbot_analysis.model import kernels

    if path == "numba":
        pytest.importorskip("numba")
    monkeypatch.setenv(kernels.ENV, "1" if path == "numba" else "0")
    assert (kernels.kernel("predict") is not None) is (path == "numba")

    rng = np.random.default_rng(0)
    K, N = 60, 40
    x0 = rng.normal(0, [1.0, 0.05, 1.0, 0.3], (K, 4))
    tq = rng.normal(0, 0.5, (K, N))
    per_window = rng.uniform([0.07, 0.04, 1.0, 4.0, 0.0, 0.001],
                             [0.09, 0.06, 1.3, 5.0, 0.02, 0.01], (K, 6))
    for p in (np.array([0.08, 0.05, 1.2, 4.5]), per_window, per_window[:, :4]):
        for dt in (0.005, np.full((K, 1), 0.004), rng.uniform(0.004, 0.006, (K, N))):
            fast, ref = predict(p, 0.1, x0, tq, dt), predict_reference(p, 0.1, x0, tq, dt)
            assert fast.shape == (K, N, 4)
            np.testing.assert_allclose(fast, ref, rtol=1e-12, atol=1e-12)
            assert np.ptp(fast[:, -1, 1]) > 0.01  # the windows moved: a real comparison


def test_the_compiled_residuals_are_the_predictions_minus_the_measurements(monkeypatch):
    """The fit's residuals of several variants per window, compiled in one pass (the
    ``fast`` extra), equal the numpy path's (repeated windows through ``predict``) and a
    direct computation from the model's general RK4, to 1e-12."""
    from ballbot_analysis.identify.prediction import predict_reference, residuals
    from ballbot_analysis.model import kernels

    pytest.importorskip("numba")
    rng = np.random.default_rng(1)
    K, N, reps = 30, 25, 3
    x0 = rng.normal(0, [1.0, 0.05, 1.0, 0.3], (K * reps, 4))
    tq = rng.normal(0, 0.5, (K, N))
    steps = rng.uniform(0.004, 0.006, (K, N))
    meas = rng.normal(0, 0.05, (K, N + 1, 3))
    sigma = np.array([1e-3, 2e-3, 5e-3])
    one = np.array([0.08, 0.05, 1.2, 4.5])
    per_variant = rng.uniform([0.07, 0.04, 1.0, 4.0, 0.0, 0.001],
                              [0.09, 0.06, 1.3, 5.0, 0.02, 0.01], (K * reps, 6))
    for p in (one, per_variant):
        got = {}
        for flag in ("1", "0"):
            monkeypatch.setenv(kernels.ENV, flag)
            assert (kernels.kernel("residuals") is not None) is (flag == "1")
            got[flag] = residuals(p, 0.1, x0, tq, steps, meas, sigma, reps)
        pred = predict_reference(p, 0.1, x0, np.repeat(tq, reps, 0), np.repeat(steps, reps, 0))
        traj = np.concatenate([x0[:, None], pred], 1)[:, :, [0, 1, 3]].reshape(K, reps, N + 1, 3)
        direct = ((traj - meas[:, None]) / sigma).reshape(K, reps, -1)
        assert got["1"].shape == (K, reps, (N + 1) * 3)
        assert np.abs(direct).max() > 10  # the windows moved away from the measurements
        for r in got.values():
            np.testing.assert_allclose(r, direct, rtol=1e-12, atol=1e-9)


def test_an_actuation_delay_is_found_with_its_interval(simbot):
    """A robot whose motors act 3 ticks (15 ms) after the command the log records: the
    delay comes out with an interval holding it, and the constants fitted at it are as
    close as without a delay; a prompt robot's delay is 0. The truth is the simulator's
    own late command, never seen by the identifier."""
    from ballbot_analysis.identify import PlanarIdentifier
    from ballbot_analysis.identify.delay import shifted

    late = identification_log(simbot, seed=21, duration=12, param_scale=SCALE,
                              cpi_true=simbot.odometry.cpi(), actuation_delay=0.015)
    assert late.attrs["truth"]["actuation_delay_s"] == 0.015
    truth = np.array(list(late.attrs["truth"]["lumped"].values()))
    res = PlanarIdentifier(profile=simbot, bootstrap=100, delay=True).fit([late]).result_
    for k in ("x", "y", "combined"):
        e = res.delay[k]
        assert e.ci95[0] - 1e-4 <= 0.015 <= e.ci95[1] + 1e-4 and abs(e.value - 0.015) < 2e-3
    np.testing.assert_allclose(res.lumped(), truth, rtol=0.02)
    assert "delay_s" in res.to_dict()
    assert type(res).from_dict(res.to_dict()).delay == res.delay
    # the same log fitted as if prompt explains it worse
    plain = PlanarIdentifier(profile=simbot, bootstrap=50).fit([late]).result_
    assert plain.validation["x"].residual_over_noise["gyro"] > \
        res.validation["x"].residual_over_noise["gyro"]
    prompt = identification_log(simbot, seed=22, duration=10, param_scale=SCALE,
                                cpi_true=simbot.odometry.cpi())
    assert PlanarIdentifier(profile=simbot, bootstrap=50, delay=True).fit(
        [prompt]).result_.delay["combined"].value < 1e-3
    # the shift itself: two and a half ticks late is the mean of the 2- and 3-tick torques
    from ballbot_analysis.identify.data import PlaneData

    t = np.arange(20) * 0.005
    d = PlaneData("x", t, t, t, t, t, np.arange(20.0), "s")
    np.testing.assert_allclose(shifted(d, 2.5, lead=0).torque[3:], np.arange(17) + 0.5)
    assert not shifted(d, 2.5, lead=0).usable()[:3].any()
    # with gaps, every candidate delay keeps the same ticks once common() has masked them
    # (a real log's gaps made the longer delays lose a segment, and the scan crashed)
    from ballbot_analysis.identify.delay import MAX_TICKS, common

    t = np.arange(60) * 0.005
    valid = np.ones(60, bool)
    valid[[20, 41, 42]] = False
    gappy = PlaneData("x", t, t, t, t, t, np.arange(60.0), "s", valid)
    (prep,) = common([gappy])
    masks = [shifted(prep, g, prepared=True).usable() for g in range(MAX_TICKS + 1)]
    assert all((m == masks[0]).all() for m in masks) and 0 < masks[0].sum() < 60 - 9
    # each masked tick's delayed torque is a real one: no tick of a gap feeds it
    for g in range(MAX_TICKS + 1):
        assert valid[np.nonzero(masks[0])[0] - g].all()


def test_a_delay_whose_segments_run_off_is_left_out_of_the_scan(simbot, monkeypatch):
    """A real log's delay scan met a candidate whose held-constant predictions left the
    finite numbers, and the whole identification failed. That candidate is now out of the
    scan (here: the 6-tick one, made to run off) and the delay comes from the others."""
    from ballbot_analysis.identify import PlanarIdentifier
    from ballbot_analysis.identify import identifier as ident
    from ballbot_analysis.identify.shooting import _Diverged

    late = identification_log(simbot, seed=23, duration=10, param_scale=SCALE,
                              cpi_true=simbot.odometry.cpi(), actuation_delay=0.010)
    import threading

    real_scan, real_residuals = ident.scan, ident.fixed_constant_residuals
    here = threading.local()      # the planes' scans run in threads of their own
    dead = []

    def scan(data, costs, logs, seed):
        here.candidate = -1

        def candidate_costs(d):
            here.candidate += 1
            return costs(d)

        return real_scan(data, candidate_costs, logs, seed)

    def residuals(tr, params, *a, **kw):
        if getattr(here, "candidate", None) == 6:
            dead.append(6)
            raise _Diverged("runs off")
        return real_residuals(tr, params, *a, **kw)

    monkeypatch.setattr(ident, "scan", scan)
    monkeypatch.setattr(ident, "fixed_constant_residuals", residuals)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)   # no NaN from the dead candidate
        res = PlanarIdentifier(profile=simbot, bootstrap=50, delay=True).fit([late]).result_
    assert dead == [6, 6]         # both planes met it
    e = res.delay["combined"]
    assert abs(e.value - 0.010) < 2e-3 and np.isfinite(e.std) and e.contains(0.010)


def test_the_simulator_refuses_a_delay_that_is_not_whole_ticks(simbot):
    from ballbot_analysis.errors import ConfigError

    with pytest.raises(ConfigError, match="whole number of control ticks"):
        sim.simulate("balancing", simbot, duration=1.0, actuation_delay=0.0123)


def test_the_segment_length_is_four_time_constants_unless_given(simbot):
    """By default four unstable time constants of the profile's model, computed here from
    the lumped constants independently (the upright model's pole); a given length is
    used as given, and both fits hold the truth within their intervals."""
    from ballbot_analysis.identify import PlanarIdentifier

    log = identification_log(simbot, seed=31, duration=15, cpi_true=simbot.odometry.cpi())
    truth = log.attrs["truth"]["lumped"]
    a, b, g, e = PlanarParams.from_profile(simbot).lumped()
    # linearised: [[a, a+b], [a+b, a+g+2b]] q'' = [T, e phi]: the pole s^2 = a e / det M
    tau = np.sqrt((a * (a + g + 2 * b) - (a + b) ** 2) / (a * e))
    auto = PlanarIdentifier(profile=simbot, bootstrap=200).fit([log]).result_
    given = PlanarIdentifier(profile=simbot, bootstrap=200, segment_s=0.6).fit([log]).result_
    for k in ("x", "y"):
        assert auto.planes[k].segment_s == pytest.approx(4 * tau, rel=1e-9)
        assert given.planes[k].segment_s == 0.6
    for res in (auto, given):
        for n, v in truth.items():
            lo, hi = res.combined[n].ci95
            assert lo <= v <= hi, (n, v, res.combined[n])


def test_no_logs_is_said_as_such():
    from ballbot_analysis.errors import InputError
    from ballbot_analysis.identify import PlanarIdentifier

    with pytest.raises(InputError, match="expected at least one log, found none"):
        PlanarIdentifier().fit([])


def _plane(params, cov, boot, cov_naive=None):
    from types import SimpleNamespace
    return SimpleNamespace(params=np.asarray(params, float), cov=np.asarray(cov, float),
                           boot=np.asarray(boot, float),
                           cov_naive=np.asarray(cov if cov_naive is None else cov_naive, float))


def test_a_plane_whose_bootstrap_diverged_carries_no_weight_in_the_combination():
    from ballbot_analysis.identify.identifier import combine_planes
    rng = np.random.default_rng(0)
    boot = rng.normal([1.0, 2.0, 3.0, 4.0], 0.1, (50, 4))
    good = _plane([1.0, 2.0, 3.0, 4.0], np.cov(boot.T), boot)
    lost = _plane([9.0, 9.0, 9.0, 9.0], np.full((4, 4), np.nan), np.full((50, 4), np.nan))
    value, reps, naive = combine_planes([good, lost])
    np.testing.assert_allclose(value, good.params)
    np.testing.assert_allclose(reps, boot)
    np.testing.assert_allclose(naive, good.cov)
    # neither plane usable: the plain mean, and no replicates to give an interval
    value, reps, naive = combine_planes([lost, _plane([1.0] * 4, lost.cov, lost.boot)])
    np.testing.assert_allclose(value, [5.0] * 4)
    assert np.isnan(reps).all() and np.isnan(naive).all()
    # two usable planes: the inverse-covariance weighted mean; with independent
    # constants each one's weights are 1/var, worked here by hand
    cov_a, cov_b = np.diag([1.0, 4.0, 1.0, 9.0]), np.diag([4.0, 1.0, 1.0, 1.0])
    a = _plane([0.0, 0.0, 0.0, 0.0], cov_a, rng.normal(0.0, 1.0, (50, 4)))
    b = _plane([10.0, 10.0, 10.0, 10.0], cov_b, rng.normal(10.0, 1.0, (50, 4)))
    value, reps, naive = combine_planes([a, b])
    w_b = (1 / np.diag(cov_b)) / (1 / np.diag(cov_a) + 1 / np.diag(cov_b))
    np.testing.assert_allclose(value, 10.0 * w_b)   # [2, 8, 5, 9]
    np.testing.assert_allclose(reps, a.boot * (1 - w_b) + b.boot * w_b)
    np.testing.assert_allclose(np.diag(naive), 1 / (1 / np.diag(cov_a) + 1 / np.diag(cov_b)))


def test_a_singular_curvature_is_an_unknown_interval_not_a_crash():
    from ballbot_analysis.identify.shooting import _jacobian_covariances, _one_step_bootstrap
    J = np.zeros((6, 5, 2))
    J[:, :, 0] = np.arange(30.0).reshape(6, 5)   # the second constant has no effect
    A = np.matmul(J.swapaxes(1, 2), J)
    u = np.ones((6, 2))
    naive, sandwich = _jacobian_covariances(A, u, 1.0)
    assert np.isnan(naive).all() and np.isnan(sandwich).all()
    reps = _one_step_bootstrap(A, u, np.zeros(2), 20, seed=1)
    assert reps.shape == (20, 2) and np.isnan(reps).all()
    # a regular one is solved as before
    J[:, :, 1] = 1.0
    A = np.matmul(J.swapaxes(1, 2), J)
    naive, _ = _jacobian_covariances(A, u, 1.0)
    np.testing.assert_allclose(naive, np.linalg.inv(A.sum(0)))


def test_a_batch_of_systems_with_one_singular_solves_the_others():
    from ballbot_analysis.identify.shooting import _solve

    H = np.array([[[2.0, 0.0], [0.0, 4.0]], [[1.0, 1.0], [1.0, 1.0]], [[1.0, 0.0], [0.0, 1.0]]])
    b = np.array([[[2.0], [8.0]], [[1.0], [1.0]], [[3.0], [5.0]]])
    x = _solve(H, b)
    assert x.shape == (3, 2, 1)
    np.testing.assert_allclose(x[[0, 2], :, 0], [[1.0, 2.0], [3.0, 5.0]])
    assert np.isnan(x[1]).all()
    one = _solve(H[1], np.ones((2, 3)))   # a single singular system, several columns
    assert one.shape == (2, 3) and np.isnan(one).all()


def test_uncalibrated_mouse_sensors_that_break_eps_over_beta_are_named(simbot):
    """Sensors 8 % off their nominal CPIs, identified without a calibration: ε/β fails
    and a warning names the missing calibration as the likely cause; with the true CPIs
    (what a calibration gives) neither."""
    from ballbot_analysis.identify import PlanarIdentifier

    cause = "no CPI calibration was given"
    off = identification_log(simbot, seed=3, duration=20, param_scale=SCALE,
                             cpi_true=simbot.odometry.cpi() * 1.08)
    res = PlanarIdentifier(profile=simbot, bootstrap=300).fit([off]).result_
    assert not res.checks.consistent and not res.trustworthy
    assert sum(cause in w for w in res.warnings) == 1
    good = identification_log(simbot, seed=3, duration=20, param_scale=SCALE,
                              cpi_true=simbot.odometry.cpi())
    res = PlanarIdentifier(profile=simbot, bootstrap=300).fit([good]).result_
    assert res.checks.consistent and not any(cause in w for w in res.warnings)


def _with_cpi(profile, axis: int, factor: float):
    """``profile`` with mouse axis ``axis`` (x0, y0, x1, ...)'s CPI times ``factor``."""
    sensors = list(profile.odometry.sensors)
    i, key = divmod(axis, 2)
    cpi = profile.odometry.cpi()[axis] * factor
    sensors[i] = sensors[i].model_copy(update={("cpi_x", "cpi_y")[key]: cpi})
    return profile.model_copy(update={"odometry": profile.odometry.model_copy(
        update={"sensors": sensors})})


def test_the_cpi_uncertainty_is_what_a_cpi_error_does_to_the_fit(simbot):
    """The intervals' CPI part is the fit's linear response to each axis's CPI error:
    per axis, against two full fits whose odometry counts with that CPI 1 % apart (the
    sensitivity the data's own central difference gives, not the code's)."""
    log = identification_log(simbot, seed=8, duration=20, param_scale=SCALE,
                             cpi_true=simbot.odometry.cpi())
    p0 = np.array(PlanarParams.from_profile(simbot).lumped())
    step = 0.01
    seg = segments([plane_data(log, simbot)["x"]], 0.5)
    plain = fit(seg, p0, simbot.ball.radius, SIGMA, bootstrap=0)
    got, want = {}, {}
    for axis in (0, 2, 3):   # rolling axes (x) and a yaw axis (y)
        tol = np.zeros(simbot.odometry.cpi().size)
        tol[axis] = step
        f = fit(seg, p0, simbot.ball.radius, SIGMA, bootstrap=0, cpi_tolerance=tol)
        moved = [fit(segments([plane_data(log, _with_cpi(simbot, axis, 1 + s))["x"]], 0.5),
                     p0, simbot.ball.radius, SIGMA, bootstrap=0).params for s in (-step / 2,
                                                                                   step / 2)]
        want[axis] = np.abs(moved[1] - moved[0])        # per 1 % of this axis's CPI
        got[axis] = np.sqrt(np.diag(f.cov_cpi))
        # the sampling part is that of a fit without the CPIs' uncertainty
        np.testing.assert_allclose(f.cov - f.cov_cpi, plain.cov, rtol=1e-9)
    scale = np.max([w for w in want.values()], axis=0)
    for axis in got:  # a yaw axis barely moves the wheel angle: left out, as negligible
        assert np.all(np.abs(got[axis] - want[axis]) <= 0.02 * want[axis] + 1e-4 * scale), (
            axis, got[axis], want[axis])


def test_uncalibrated_cpis_widen_the_intervals_to_cover_the_truth(simbot):
    """Three units of the robot, their sensors' true CPIs drawn 3 % about the profile's
    per axis (the simulator's spread; up to 7.5 % off), identified without a
    calibration: from a profile that says its CPIs are exact, some constants come out
    more than 3.3 std off; from the shipped profile (known to 3 %), every truth is
    inside its interval and within 3 std, and the warning says why they widened."""
    from ballbot_analysis import profiles
    from ballbot_analysis.identify import PlanarIdentifier
    from ballbot_analysis.identify.result import logs_truth

    tolerant = profiles.load("simbot")
    assert tolerant.odometry.cpi_tolerance == tolerant.mouse_noise.cpi_spread == 0.03
    worst_exact = 0.0
    for seed in (1, 3, 7):
        unit = tolerant.model_copy(update={"mouse_noise": tolerant.mouse_noise.model_copy(
            update={"unit": seed})})
        log = identification_log(unit, seed=seed, duration=20, param_scale=SCALE)
        truth = logs_truth([log])
        exact = PlanarIdentifier(profile=simbot, bootstrap=400).fit([log]).result_
        worst_exact = max(worst_exact, max(abs(v["z"]) for v in
                                           exact.against_truth(truth).values()))
        res = PlanarIdentifier(profile=tolerant, bootstrap=400).fit([log]).result_
        for n, v in res.against_truth(truth).items():
            assert res.combined[n].contains(truth[n]) and abs(v["z"]) < 3, (seed, n, v)
        assert any("odometry.cpi_tolerance" in w for w in res.warnings)
    assert worst_exact > 3.3  # the case the widening is for

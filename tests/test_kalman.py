"""The Kalman predictor of the prediction-error fit, against a generator of its own."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import solve_continuous_are

from ballbot_analysis import accelerate
from ballbot_analysis.identify.kalman import Stretch, innovations
from ballbot_analysis.model import PlanarParams, kernels

P = PlanarParams(m_b=42.0, l_b=0.68, I_b=12.2, m_w=7.45, r_w=0.1013, I_w=0.05)
LUMPED = np.array(P.lumped(), float)
DT = 0.005


def _closed_loop(seed: int, seconds: float, q_tau: float, q_walk: float, r_th: float,
                 sig_lean: float) -> tuple[np.ndarray, ...]:
    """A balancing planar robot driven by a torque disturbance (white, intensity
    ``q_tau``) under LQR state feedback from the true state, integrated by classic RK4
    over 20 sub-intervals a tick (the disturbance held over each; the filter takes one
    step a tick and a linearised covariance); measured
    wheel angle with a random walk (``q_walk``) and white noise (``r_th``), lean with
    white noise. The filter is never used to make these."""
    a, b, g, e = LUMPED
    M = np.array([[a, a + b], [a + b, a + g + 2 * b]])
    Mi = np.linalg.inv(M)
    Ac = np.zeros((4, 4))
    Ac[0, 2] = Ac[1, 3] = 1
    Ac[2:, 1] = Mi[:, 1] * e
    Bc = np.r_[0, 0, Mi[:, 0]][:, None]
    Kx = np.linalg.solve(np.eye(1), Bc.T @ solve_continuous_are(
        Ac, Bc, np.diag([1.0, 100.0, 1.0, 10.0]), np.eye(1)))[0]
    rng = np.random.default_rng(seed)
    n = int(seconds / DT)
    x = np.array([0.0, 0.002, 0.0, 0.0])
    xs, us = [x], []
    sub = DT / 20

    def rhs(_t: float, s: np.ndarray, T: float) -> np.ndarray:
        ph, dth, dph = s[1], s[2], s[3]
        c, sn = np.cos(ph), np.sin(ph)
        m12, m22 = a + b * c, a + g + 2 * b * c
        r1 = T + b * sn * dph**2
        r2 = b * sn * dph**2 + e * sn
        det = a * m22 - m12**2
        return np.array([dth, dph, (m22 * r1 - m12 * r2) / det, (a * r2 - m12 * r1) / det])

    for _ in range(n - 1):
        u = float(-Kx @ x + 2.0 * np.sin(0.7 * len(us) * DT * 2 * np.pi))
        us.append(u)
        for _s in range(20):
            T = u + rng.normal(0, np.sqrt(q_tau / sub))
            k1 = rhs(0, x, T)
            k2 = rhs(0, x + sub / 2 * k1, T)
            k3 = rhs(0, x + sub / 2 * k2, T)
            k4 = rhs(0, x + sub * k3, T)
            x = x + sub / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        xs.append(x)
    us.append(0.0)
    X = np.array(xs)
    walk = np.cumsum(rng.normal(0, np.sqrt(q_walk * DT), n))
    theta = X[:, 0] + walk + rng.normal(0, np.sqrt(r_th), n)
    lean = X[:, 1] + rng.normal(0, sig_lean, n)
    return theta, lean, np.array(us)


@pytest.fixture(scope="module")
def loop():
    q = dict(q_tau=1e-5, q_walk=1e-7, r_th=1e-9, sig_lean=np.deg2rad(0.05))
    return q, _closed_loop(5, 30.0, **q)


def _stretch(theta: np.ndarray, lean: np.ndarray, u: np.ndarray, sig: float) -> Stretch:
    n = u.size
    y = np.column_stack([theta - theta[0], lean, np.zeros(n)])
    return Stretch(0, y, np.ones(n, bool), np.ones(n, bool), u, np.r_[np.full(n - 1, DT), 0.0],
                   np.array([0.0, lean[0], 0.0, 0.0]),
                   np.array([1e-8, 9 * sig**2, 0.05**2, 0.1**2]))


def test_innovations_at_the_truth_are_white_and_of_unit_variance(loop):
    q, (theta, lean, u) = loop
    sigma = np.array([1.5e-4, q["sig_lean"], np.inf])
    st = _stretch(theta, lean, u, q["sig_lean"])
    noise = np.array([[q["q_tau"], q["q_walk"], q["r_th"], 1.0]])
    w, _ = innovations(np.r_[LUMPED, 0.0, 0.0][None], noise, st, sigma)
    w = w[0, 200:]
    for c in range(2):
        assert abs(np.var(w[:, c]) - 1) < 0.06, (c, np.var(w[:, c]))
        rho = np.corrcoef(w[1:, c], w[:-1, c])[0, 1]
        assert abs(rho) < 0.05, (c, rho)
    # a model 10 % off is less likely by far (the fit's criterion)
    off = np.r_[LUMPED * [1.1, 1.0, 1.0, 1.0], 0.0, 0.0][None]
    p = np.r_[np.r_[LUMPED, 0.0, 0.0][None], off]
    ws, ld = innovations(p, np.repeat(noise, 2, 0), st, sigma)
    nll = 0.5 * (np.sum(ws.reshape(2, -1) ** 2, 1) + ld)
    assert nll[1] - nll[0] > 20


@pytest.mark.skipif(not kernels.enabled(), reason="numba is not installed")
def test_the_numpy_and_compiled_filters_agree(loop):
    q, (theta, lean, u) = loop
    n = 600
    rng = np.random.default_rng(2)
    gyro = rng.normal(0, 1e-3, n)
    st = _stretch(theta[:n], lean[:n], u[:n], q["sig_lean"])
    st = Stretch(0, np.column_stack([st.y[:, :2], gyro]), st.use.copy(), st.fit, st.torque,
                 st.steps * (1 + 0.2 * rng.uniform(-1, 1, n)), st.x0, st.p0)
    st.use[100:150] = False   # predicted through, no update
    p = np.r_[LUMPED, 0.01, 0.0][None] * np.array([[1.0], [1.02]])
    noise = np.array([[1e-3, 1e-7, 1e-9, 1.0], [1e-2, 1e-6, 1e-8, 2.0]])
    for sigma in (np.array([1.5e-4, 1e-3, np.inf]), np.array([1.5e-4, 1e-3, 2e-3])):
        off = np.array([[0.0, 1e-3, 2e-3], [0.0, -1e-3, 0.0]])
        w_c, ld_c = innovations(p, noise, st, sigma, off)
        with accelerate.numpy_only():
            w_n, ld_n = innovations(p, noise, st, sigma, off)
        np.testing.assert_allclose(w_n, w_c, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(ld_n, ld_c, rtol=1e-10)
        assert np.all(w_c[:, 100:150] == 0)


@pytest.fixture(scope="module")
def gyro_log(simbot_exact_cpi):
    from helpers import identification_log

    return identification_log(simbot_exact_cpi, seed=11, duration=30,
                              param_scale={"m_b": 0.8, "l_b": 1.1, "I_b": 1.3},
                              cpi_true=simbot_exact_cpi.odometry.cpi())


def test_the_kalman_fit_is_the_default_with_a_gyro_and_narrower(gyro_log, simbot_exact_cpi):
    """On one 30-s log with a gyro: ``auto`` takes the Kalman fit; it and the shooting fit
    both hold the truth within 3.5 std, the Kalman fit's intervals at least 1.5 times
    narrower for alpha and beta (it keeps the wheel angle's continuity that the segments'
    free starts throw away)."""
    from ballbot_analysis.identify import PlanarIdentifier

    truth = gyro_log.attrs["truth"]["lumped"]
    res = {m: PlanarIdentifier(profile=simbot_exact_cpi, method=m, bootstrap=400
                               ).fit([gyro_log]).result_ for m in ("auto", "shooting")}
    assert {p.method for p in res["auto"].planes.values()} == {"kalman"}
    assert {p.method for p in res["shooting"].planes.values()} == {"shooting"}
    for r in res.values():
        for n, v in truth.items():
            e = r.combined[n]
            assert abs(e.value - v) < 3.5 * e.std, (n, e.value, v, e.std)
            assert e.contains(e.value)
    for n in ("alpha", "beta"):
        assert res["auto"].combined[n].std * 1.5 < res["shooting"].combined[n].std, n


def test_without_a_gyro_auto_is_the_shooting_fit_and_the_method_is_checked(
        gyro_log, simbot_exact_cpi):
    from ballbot_analysis.errors import ConfigError
    from ballbot_analysis.identify import PlanarIdentifier
    from ballbot_analysis.io.ingest.logs import with_derived_rates

    attrs = dict(gyro_log.attrs)
    log = gyro_log.drop(columns=["rate_x", "rate_y", "rate_z"])
    log.attrs = attrs
    log = with_derived_rates(log)
    res = PlanarIdentifier(profile=simbot_exact_cpi, bootstrap=200).fit([log]).result_
    assert {p.method for p in res.planes.values()} == {"shooting"}
    with pytest.raises(ConfigError, match="method: expected one of auto, kalman, shooting"):
        PlanarIdentifier(profile=simbot_exact_cpi, method="ekf").fit([log])


def test_identify_names_a_bad_method_by_its_option(tmp_path):
    from pathlib import Path

    from typer.testing import CliRunner

    from ballbot_analysis.cli import app

    sample = Path(__file__).resolve().parents[1] / "sample_data" / "identification_simbot.parquet"
    res = CliRunner().invoke(app, ["identify", str(sample), "--robot", "simbot", "--out",
                                   str(tmp_path / "p.json"), "--method", "ekf"])
    assert res.exit_code == 2, res.output
    assert "--method" in res.output and "auto, kalman, shooting" in res.output
    assert "Traceback" not in res.output and not (tmp_path / "p.json").exists()


def test_auto_keeps_the_shooting_fit_without_the_compiled_kernels(gyro_log, simbot_exact_cpi,
                                                                    monkeypatch):
    """numpy's filter is a Python loop (minutes a minute of log): ``auto`` then keeps the
    shooting fit, and says why and what to install."""
    from ballbot_analysis.identify import PlanarIdentifier
    from ballbot_analysis.model import kernels as K

    monkeypatch.setattr(K, "enabled", lambda: False)
    with pytest.warns(UserWarning, match=r"fast extra"):
        res = PlanarIdentifier(profile=simbot_exact_cpi, bootstrap=200).fit(
            [gyro_log.iloc[:2400]]).result_
    assert {p.method for p in res.planes.values()} == {"shooting"}
    assert any("pip install 'ballbot-analysis[fast]'" in w for w in res.warnings)


def test_a_log_too_poor_for_the_filter_keeps_the_shooting_fit(simbot):
    """The 6-s station-keeping sample (pushes, no dither, uncalibrated CPIs): the filter's
    fit runs off (alpha to some 50 times its value); the identifier keeps the shooting
    fit, says why, and does not fail in the validation."""
    from pathlib import Path

    from ballbot_analysis.identify import PlanarIdentifier
    from ballbot_analysis.io import read_log

    sample = Path(__file__).resolve().parents[1] / "sample_data" / \
        "station_keeping_simbot.parquet"
    log = read_log(sample, simbot)
    with pytest.warns(UserWarning):
        res = PlanarIdentifier(profile=simbot, bootstrap=50, method="kalman").fit(
            [log]).result_
    notes = [w for w in res.warnings if "the multiple-shooting fit stands" in w]
    assert notes and all("beyond 5 std" in w or "Kalman" in w for w in notes)
    assert {p.method for p in res.planes.values()} <= {"shooting", "kalman"}
    assert "shooting" in {p.method for p in res.planes.values()}

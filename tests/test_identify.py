"""Identification on synthetic truth, and the identify command."""

from __future__ import annotations

import json

import numpy as np
import pytest
from helpers import identification_log, text_profile
from typer.testing import CliRunner

from ballbot_analysis import profiles, sim
from ballbot_analysis.cli import app
from ballbot_analysis.errors import IdentificationWarning
from ballbot_analysis.identify import IdentificationResult, PlanarIdentifier
from ballbot_analysis.io import write_log

SCALE = {"m_b": 1.25, "I_b": 0.75, "l_b": 1.2}  # the true robot is 20-30 % off its profile


@pytest.fixture(scope="module")
def simbot(simbot_exact_cpi):
    """This module's logs are simulated with the profile's CPIs as the sensors' true ones
    (unless a test says otherwise), so the profile it identifies with states them as
    exact; the CPIs' own uncertainty has its tests apart."""
    return simbot_exact_cpi


@pytest.mark.slow
def test_sixty_second_log_within_one_percent(simbot):
    log = identification_log(simbot, seed=3, duration=60, param_scale=SCALE,
                       cpi_true=simbot.odometry.cpi())
    truth = np.array(list(log.attrs["truth"]["lumped"].values()))
    ident = PlanarIdentifier(profile=simbot).fit([log])
    est = ident.result_.lumped()
    std = np.sqrt(np.diag(ident.cov_))
    np.testing.assert_allclose(est, truth, rtol=0.01)
    assert np.all(np.abs(est - truth) < 3 * std)
    checks = ident.result_.checks
    assert checks.consistent
    # the ratio's bootstrap spread agrees with the delta method on the covariance
    g = np.array([0.0, -est[3] / est[1] ** 2, 0.0, 1.0 / est[1]])
    assert checks.eps_over_beta_std == pytest.approx(np.sqrt(g @ ident.cov_ @ g), rel=0.1)
    phys, true_phys = ident.result_.physical, log.attrs["truth"]["params"]
    for k in ("m_b", "l_b", "I_b"):
        e = getattr(phys, k)
        assert abs(e.value - true_phys[k]) < 3 * e.std


@pytest.mark.slow
@pytest.mark.parametrize("method", ["shooting", "kalman"])
def test_intervals_cover_the_truth(simbot, method):
    """Bootstrap 95 % intervals from 8 logs of 12 s with independent noise (one batch
    simulation) contain the truth about 95 % of the time. For the shooting fit,
    Jacobian-only intervals would be clearly optimistic (the closed loop correlates the
    segments' residuals); the Kalman fit's innovations are uncorrelated, so its Jacobian
    intervals are about right too, and its bootstrap intervals are narrower than the
    shooting fit's."""
    from helpers import ID_SUBSTEPS

    inside, z_boot, z_jac = [], [], []
    true = sim.true_params(simbot, param_scale=SCALE)
    batch = sim.simulate_batch("identification", simbot, params=[true] * 8, seed=200,
                               duration=12, cpi_true=simbot.odometry.cpi(), record=None,
                               substeps=ID_SUBSTEPS)
    for rep in range(8):
        log = batch.log(rep)
        truth = np.array(list(log.attrs["truth"]["lumped"].values()))
        res = PlanarIdentifier(profile=simbot, method=method).fit([log]).result_
        assert {p.method for p in res.planes.values()} == {method}
        for plane in ("x", "y"):  # the planes' data are independent
            for i, n in enumerate(("alpha", "beta", "gamma", "eps")):
                e = res.estimate(n, plane)
                inside.append(e.contains(truth[i]))
                z_boot.append((e.value - truth[i]) / e.std)
                z_jac.append((e.value - truth[i]) / e.std_jacobian)
    rms_boot, rms_jac = (np.sqrt(np.mean(np.square(z))) for z in (z_boot, z_jac))
    assert np.mean(inside) >= 0.85  # 64 intervals (16 independent plane fits)
    assert 0.7 < rms_boot < 1.35  # neither inflated nor much too optimistic
    if method == "shooting":
        assert rms_jac > 1.15 * rms_boot
    else:
        assert 0.6 < rms_jac < 1.35


@pytest.mark.slow
def test_several_logs_fit_together(simbot):
    """Two logs of one robot: one fit over both, tighter than either alone."""
    logs = [identification_log(simbot, seed=s, duration=12, param_scale=SCALE,
                         cpi_true=simbot.odometry.cpi()) for s in (31, 32)]
    truth = np.array(list(logs[0].attrs["truth"]["lumped"].values()))
    both = PlanarIdentifier(profile=simbot).fit(logs)
    one = PlanarIdentifier(profile=simbot).fit(logs[:1])
    assert both.result_.planes["x"].segments == 2 * one.result_.planes["x"].segments
    assert np.all(np.sqrt(np.diag(both.cov_)) < np.sqrt(np.diag(one.cov_)))
    assert np.all(np.abs(both.params_ - truth) < 3 * np.sqrt(np.diag(both.cov_)))


@pytest.mark.slow
def test_identify_command_and_profile(tmp_path, simbot):
    log = identification_log(simbot, seed=5, duration=10, param_scale=SCALE,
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
    assert d["manifest"]["versions"]["scipy"] and d["manifest"]["options"]["bootstrap"] == 2000
    assert (tmp_path / "params.png").read_bytes()[:4] == b"\x89PNG"
    first = (tmp_path / "params.json").read_bytes()
    # a rerun onto its own previous outputs is allowed and gives the same bytes
    again = runner.invoke(app, ["identify", str(path), "--robot", "simbot", "--out",
                                str(tmp_path / "params.json"), "--write-profile",
                                str(tmp_path / "mine.toml")])
    assert again.exit_code == 0, again.output
    assert (tmp_path / "params.json").read_bytes() == first
    # the result protocol: what the command wrote loads and saves to the same bytes
    loaded = IdentificationResult.load(tmp_path / "params.json")
    assert loaded.manifest == d["manifest"] and loaded.inputs == d["inputs"]
    assert loaded.save(tmp_path / "again.json").read_bytes() == first
    alpha = loaded.estimate("alpha")
    assert alpha.value == d["combined"]["alpha"]["value"] and alpha.contains(alpha.value)
    assert loaded.estimate("beta", "y").std == d["planes"]["y"]["beta"]["std"]
    # the report takes it: the re-simulation runs the identified body
    res = runner.invoke(app, ["report", str(path), "--robot", "simbot", "--params",
                              str(tmp_path / "params.json"), "--out", str(tmp_path / "rp")])
    assert res.exit_code == 0, res.output
    setup = json.loads((tmp_path / "rp" / "metrics.json").read_text())["simulation_setup"]
    assert setup["plant"] == "identified"
    # the report's result protocol: metrics.json and its manifest load and save to the
    # same bytes
    from ballbot_analysis.report import Report

    rep = Report.load(tmp_path / "rp" / "metrics.json")
    assert rep.manifest["command"] == "report" and rep.kind == "balancing"
    rep.save(tmp_path / "rp2" / "metrics.json")
    for name in ("metrics.json", "manifest.json"):
        assert (tmp_path / "rp2" / name).read_bytes() == (tmp_path / "rp" / name).read_bytes()
    assert setup["body"] == {k: d["physical"][k] for k in ("m_b", "l_b", "I_b")}
    # a file of another schema is refused, exit 2
    bad = tmp_path / "cal_like.json"
    bad.write_text(json.dumps({"schema": "ballbot.cpi/1"}))
    res = runner.invoke(app, ["report", str(path), "--robot", "simbot", "--params", str(bad),
                              "--out", str(tmp_path / "rep"), "--no-sim"])
    assert res.exit_code == 2 and "ballbot.params/1" in res.output
    assert not (tmp_path / "rep").exists()
    mine = profiles.load(tmp_path / "mine.toml")
    truth = log.attrs["truth"]["params"]
    assert mine.body.mass == pytest.approx(truth["m_b"], rel=0.03)
    assert mine.odometry == profiles.load("simbot").odometry  # only the body changed
    res = runner.invoke(app, ["identify", str(path), "--robot", "simbot", "--friction",
                              "--bootstrap", "200", "--out", str(tmp_path / "pf.json"),
                              "--write-profile", str(tmp_path / "mine_f.toml")])
    assert res.exit_code == 0, res.output
    assert "mu_v" in res.output
    pf = json.loads((tmp_path / "pf.json").read_text())["combined"]
    assert profiles.load(tmp_path / "mine_f.toml").friction.viscous == pytest.approx(
        max(0.0, pf["mu_v"]["value"]))
    short = sim.simulate("balancing", simbot, seed=1, duration=2)
    write_log(short, tmp_path / "short.parquet", "parquet")
    res = runner.invoke(app, ["identify", str(tmp_path / "short.parquet"), "--robot",
                              "simbot", "--out", str(tmp_path / "p2.json")])
    assert res.exit_code == 2 and "longer log is needed" in res.output
    assert not (tmp_path / "p2.json").exists()
    write_log(log.drop(columns=["tau_x", "tau_y"]), tmp_path / "no_tau.parquet", "parquet")
    res = runner.invoke(app, ["identify", str(tmp_path / "no_tau.parquet"), "--robot",
                              "simbot", "--out", str(tmp_path / "p3.json")])
    assert res.exit_code == 2 and "tau_x, tau_y" in res.output and "no_tau" in res.output
    assert not (tmp_path / "p3.json").exists()


@pytest.mark.slow
def test_an_omniwheel_robot_is_identified_too(ball_rider):
    """Another robot, other odometry (omniwheel encoders), other controller: the same
    identifier, configured by the profile alone."""
    log = identification_log(ball_rider, seed=3, duration=20,
                       param_scale={"m_b": 1.2, "I_b": 0.8})
    truth = np.array(list(log.attrs["truth"]["lumped"].values()))
    ident = PlanarIdentifier(profile=ball_rider).fit([log])
    np.testing.assert_allclose(ident.params_, truth, rtol=0.01)
    assert np.all(np.abs(ident.params_ - truth) < 3 * np.sqrt(np.diag(ident.cov_)))
    assert ident.result_.checks.consistent


def test_verdict_checks_fail_where_the_fit_cannot_be_trusted():
    from ballbot_analysis.identify.result import (
        Body,
        ConstantEstimate,
        EpsBetaCheck,
        PlaneFit,
        StartChoice,
        verdict,
    )
    from ballbot_analysis.results import Estimate

    def plane(value=1.0, ci=(0.9, 1.1), std=0.05, start=2.0, cond=400.0):
        return PlaneFit({n: ConstantEstimate(value, std, ci) for n in
                         ("alpha", "beta", "gamma", "eps")}, 40, 0, cond,
                        StartChoice({}, "profile", None, 1.0, (start,) * 4))

    def body(m_b=40.0, l_b=0.7, I_b=12.0):
        return Body(Estimate(m_b), Estimate(l_b), Estimate(I_b), {})

    def eps_beta(ratio=96.0, std=1.0):
        g = 96.8
        return EpsBetaCheck(ratio, std, g, ratio / g - 1, abs(ratio - g) < 3 * std + 1e-3 * g)

    ok = verdict({"x": plane(), "y": plane()}, body(), eps_beta())
    assert ok.trustworthy and not ok.reasons and len(ok.checks) == 10
    cases = {
        "moved from its start": ({"x": plane(start=1.0)}, body(), eps_beta()),
        # a relative change of 6e-6 passes a fixed 1e-6 tolerance, but is 1e-4 of a std
        "from its start": ({"x": plane(start=1.0 + 6e-6)}, body(), eps_beta()),
        "centres on the estimate": ({"x": plane(ci=(0.99, 1.4))}, body(), eps_beta()),
        "well-conditioned": ({"x": plane(cond=1e12)}, body(), eps_beta()),
        "constants identified": ({"x": plane(std=0.9)}, body(), eps_beta()),
        "physically valid body": ({"x": plane()}, body(I_b=-3.0), eps_beta()),
        # consistent by 3 sigma only because the interval is huge: not a pass
        "eps/beta consistent": ({"x": plane()}, body(), eps_beta(140.0, 40.0)),
        # far off with a wide interval (a real log: 4.8 ± 0.96 against 81): not "cannot
        # tell", which it said before
        "std off": ({"x": plane()}, body(), eps_beta(4.8, 0.96)),
    }
    assert [eps_beta(*a).outcome for a in ((96.0, 1.0), (140.0, 40.0), (4.8, 0.96))] == [
        "consistent", "cannot tell", "not consistent"]
    assert eps_beta(4.8, 0.96).to_dict()["result"] == "not consistent"
    assert "95.8 std off" in verdict({"x": plane()}, body(), eps_beta(4.8, 0.96)).reasons[0]
    # a log without a gyro whose lean barely moves above its noise: the closed loop's
    # noise feedback biases the fit, so it is not trusted; well above it, it may be
    quiet = verdict({"x": plane()}, body(), eps_beta(), lean_snr=1.8)
    assert not quiet.trustworthy and len(quiet.reasons) == 1
    assert "1.8x its noise" in quiet.reasons[0] and "log the gyro" in quiet.reasons[0]
    assert verdict({"x": plane()}, body(), eps_beta(), lean_snr=6.0).trustworthy
    for what, (planes, b, checks) in cases.items():
        v = verdict(planes, b, checks)
        assert not v.trustworthy and len(v.reasons) == 1, (what, v.reasons)
        assert what in v.reasons[0]
        # the JSON form says the same, and reads back to the same verdict
        d = v.to_dict()
        assert d["trustworthy"] is False and d["reasons"] == v.reasons
        assert type(v).from_dict(d) == v


def test_identify_cli_exits_1_and_writes_nothing_for_a_failed_fit(tmp_path, simbot):
    """Uncalibrated mouse sensors (the simulator's true CPIs differ from the profile's):
    the verdict fails on the odometry, identify exits 1 with the reasons and writes
    nothing; --write-failed writes the result with its verdict."""
    log = sim.simulate("balancing", simbot, seed=3, duration=15.0)
    path = write_log(log, tmp_path / "bal.parquet", "parquet")
    runner = CliRunner()
    out = tmp_path / "res" / "params.json"
    args = ["identify", str(path), "--robot", "simbot", "--out", str(out), "--bootstrap", "200"]
    res = runner.invoke(app, args)
    assert res.exit_code == 1, res.output
    assert "not trustworthy" in res.output and "odometry's CPIs fit" in res.output
    assert not (tmp_path / "res").exists()
    res = runner.invoke(app, [*args, "--write-failed"])
    assert res.exit_code == 1, res.output
    d = json.loads(out.read_text())
    assert d["verdict"]["trustworthy"] is False and d["verdict"]["reasons"]


@pytest.mark.slow
def test_torque_in_command_units_with_an_unknown_scale(simbot):
    """The robot logs T / k (a normalised command, k hidden): the constants come out per
    command unit, the scale k from the ball and the body mass, within its interval."""
    k_true = 12.5
    log = identification_log(simbot, seed=21, duration=30.0,
                       param_scale={"l_b": 1.15, "I_b": 0.85}, cpi_true=simbot.odometry.cpi())
    truth = log.attrs["truth"]
    cmd = log.assign(tau_x=log["tau_x"] / k_true, tau_y=log["tau_y"] / k_true)
    cmd.attrs = {**log.attrs, "torque_unit": "command"}
    res = PlanarIdentifier(profile=simbot, bootstrap=500).fit([cmd]).result_
    k = res.physical.torque_scale
    assert k.value == pytest.approx(k_true, rel=0.03)
    assert k.contains(k_true)
    for n in ("alpha", "beta", "gamma", "eps"):  # per command unit
        assert res.combined[n].value * k_true == pytest.approx(truth["lumped"][n], rel=0.03)
    assert res.physical.l_b.value == pytest.approx(truth["params"]["l_b"], rel=0.04)
    assert res.physical.I_b.value == pytest.approx(truth["params"]["I_b"], rel=0.06)
    assert res.checks.consistent and any("command units" in w for w in res.warnings)
    with pytest.raises(Exception, match="mix torque"):
        PlanarIdentifier(profile=simbot, bootstrap=50).fit([cmd, log])


def test_ingest_keeps_a_command_torque_or_scales_it(tmp_path):
    from ballbot_analysis.io import read_log

    n = 50
    t = np.arange(n) * 0.01
    u = np.sin(t)
    (tmp_path / "run.txt").write_text("t pitch roll ux uy\n" + "".join(
        f"{float(a)!r} 0.5 -0.25 {float(b)!r} {-float(b)!r}\n" for a, b in zip(t, u, strict=True)))
    maps = [{"column": "lean_x", "field": "pitch", "unit": "deg"},
            {"column": "lean_y", "field": "roll", "unit": "deg"},
            {"column": "tau_x", "field": "ux", "unit": "command"},
            {"column": "tau_y", "field": "uy", "unit": "command"}]
    prof = text_profile(tmp_path / "cmd.toml", 'time_column = "t"\n', maps)
    df = read_log(tmp_path / "run.txt", profiles.load(prof))
    assert df.attrs["torque_unit"] == "command"
    np.testing.assert_allclose(df["tau_x"], u, atol=1e-12)
    text_profile(prof, 'time_column = "t"\ncommand_scale = "12 N*m"\n', maps)
    df = read_log(tmp_path / "run.txt", profiles.load(prof))
    assert df.attrs["torque_unit"] == "N*m"
    np.testing.assert_allclose(df["tau_x"], 12 * u, atol=1e-12)


def test_a_fit_whose_held_out_prediction_fails_is_not_trusted():
    """The real duty-command logs: the constants sat at their start with held-out lean
    residuals hundreds of times the noise and NRMSE over 10. Such a fit is never
    trustworthy, whatever its intervals say; a noise-level residual passes."""
    from ballbot_analysis.identify.result import (
        NRMSE_MAX,
        RESIDUAL_MAX,
        Body,
        ConstantEstimate,
        EpsBetaCheck,
        PlaneFit,
        StartChoice,
        Validation,
        verdict,
    )
    from ballbot_analysis.results import Estimate

    plane = PlaneFit({n: ConstantEstimate(1.0, 0.05, (0.9, 1.1)) for n in
                      ("alpha", "beta", "gamma", "eps")}, 40, 0, 400.0,
                     StartChoice({}, "profile", None, 1.0, (2.0,) * 4))
    body = Body(Estimate(40.0), Estimate(0.7), Estimate(12.0), {})
    checks = EpsBetaCheck(96.0, 1.0, 96.8, 96.0 / 96.8 - 1, True)
    good = Validation(12, 0.46, 0.002, {"lean": 0.97, "gyro": 1.01, "wheel": 0.25})
    assert verdict({"x": plane}, body, checks, {"x": good}).trustworthy
    for bad in (Validation(33, 11.7, 0.5, {"lean": 562.0, "gyro": 129.0}),
                Validation(33, 0.4, 0.01, {"lean": RESIDUAL_MAX * 1.01, "gyro": 1.0}),
                Validation(33, NRMSE_MAX * 1.01, 0.01, {"lean": 1.0, "gyro": 1.0})):
        v = verdict({"x": plane}, body, checks, {"x": bad})
        (why,) = v.reasons
        assert "held-out prediction explains the data" in why and "at most 3x" in why


def test_a_voltage_drive_is_identified_with_its_back_emf(tmp_path):
    """A duty-command robot: its torque per unit falls with the wheels' speed (the plant
    damps the rolling by k_e = 0.05 N·m·s/rad, the log holds T / k_u, k_u = 2). With
    drive.command = "voltage" the fit explains the log and recovers k_u, k_e and the
    constants; the same log read as a torque drive does not, and is not trusted."""
    rider = profiles.load("ball_rider")
    volt = rider.model_copy(update={"drive": rider.drive.model_copy(
        update={"command": "voltage"})})
    k_u, k_e = 2.0, 0.05
    log = identification_log(rider, seed=4, duration=30.0, params={"mu_v": k_e})
    cmd = log.assign(tau_x=log["tau_x"] / k_u, tau_y=log["tau_y"] / k_u)
    cmd.attrs = {**log.attrs, "torque_unit": "command"}
    truth = log.attrs["truth"]["lumped"]
    res = PlanarIdentifier(profile=volt, bootstrap=300).fit([cmd]).result_
    emf, scale = res.physical.back_emf, res.physical.torque_scale
    assert emf.contains(k_e) and emf.value == pytest.approx(k_e, rel=0.02)
    assert scale.value == pytest.approx(k_u, rel=0.01)
    for n in ("alpha", "beta", "gamma", "eps"):
        assert res.combined[n].value * k_u == pytest.approx(truth[n], rel=0.01), n
    assert res.trustworthy and all(v.nrmse_lean < 0.2 for v in res.validation.values())
    assert type(res).from_dict(res.to_dict()).physical.back_emf == emf
    as_torque = PlanarIdentifier(profile=rider, bootstrap=300).fit([cmd]).result_
    assert not as_torque.trustworthy and as_torque.physical.back_emf is None
    worse = [as_torque.validation[k].residual_over_noise["gyro"]
             > 2 * res.validation[k].residual_over_noise["gyro"] for k in ("x", "y")]
    assert all(worse)
    # the re-simulation and the tuning damp the rolling as the fit found
    from ballbot_analysis.report import build_report

    assert res.plant_values()["mu_v"] == emf.value
    assert "mu_v" not in as_torque.plant_values()
    rep = build_report(cmd, volt, "balancing", params=res)
    assert rep.simulation_setup["back_emf"] == pytest.approx(emf.value)
    from dataclasses import replace

    undamped = replace(res, physical=replace(res.physical, back_emf=None))
    costs = []
    for name, params in (("volt", res), ("undamped", undamped)):
        params.save(tmp_path / f"{name}.json")
        out = CliRunner().invoke(app, ["tune", "--robot", "ball_rider", "--trials", "2",
                                       "--params", str(tmp_path / f"{name}.json"),
                                       "--out", str(tmp_path / f"tune_{name}")])
        assert out.exit_code == 0, out.output
        costs.append(json.loads((tmp_path / f"tune_{name}" / "tuning.json").read_text())[
            "history"][0]["cost"])
    assert costs[0] != pytest.approx(costs[1], rel=1e-3)  # the same body, damped or not


def test_a_known_back_emf_is_held_and_damps_the_model_everywhere(tmp_path):
    """drive.back_emf (k_e per wheel) known: its rolling damping is, for three wheels at
    zenith z on a ball of radius R with wheels of radius r, 1.5 k_e (R / r)² cos² z per
    plane (the wheel rates' Jacobian, written out here by hand). The simulator damps the
    plant by it, identify holds it instead of fitting it, and the controller analysis's
    linear model has it."""
    from ballbot_analysis.derived import derived
    from ballbot_analysis.model import PlanarParams

    rider = profiles.load("ball_rider")
    k_e = 0.015
    volt = rider.model_copy(update={"drive": rider.drive.model_copy(
        update={"command": "voltage", "back_emf": k_e})})
    R, r, z = rider.ball.radius, rider.drive.wheel_radius, rider.drive.zenith
    damping = 1.5 * k_e * (R / r) ** 2 * np.cos(z) ** 2
    assert PlanarParams.from_profile(volt).mu_v == pytest.approx(damping, rel=1e-12)
    log = identification_log(volt, seed=5, duration=30.0)
    assert log.attrs["truth"]["params"]["mu_v"] == pytest.approx(damping, rel=1e-12)
    truth = log.attrs["truth"]["lumped"]
    res = PlanarIdentifier(profile=volt, bootstrap=300).fit([log]).result_
    emf = res.physical.back_emf
    assert res.physical.back_emf_held and emf.std is None
    assert emf.value == pytest.approx(damping, rel=1e-12)
    assert "mu_v" not in res.combined            # held, not a fitted constant
    for n in ("alpha", "beta", "gamma", "eps"):
        assert res.combined[n].contains(truth[n]), n
    assert res.trustworthy
    back = type(res).from_dict(json.loads(json.dumps(res.to_dict())))
    assert back.physical.back_emf_held and back.physical.back_emf == emf
    # the same log fitted as if the motors had no back-EMF misses the damping
    with pytest.warns(IdentificationWarning, match="held-out residuals exceed"):
        free = PlanarIdentifier(profile=rider, bootstrap=100).fit([log]).result_
    assert max(v.residual_over_noise["gyro"] for v in free.validation.values()) > 1.5 * max(
        v.residual_over_noise["gyro"] for v in res.validation.values())
    # the controller analysis: the damping moves the closed loop's poles
    lqr_free, lqr_volt = (np.array(derived(p)["lqr"]["closed_loop_poles"]) for p in
                          (rider, volt))
    assert not np.allclose(lqr_free, lqr_volt)
    # and the CLI says it held it
    log_path = tmp_path / "volt.parquet"
    write_log(log, log_path, "parquet")
    prof_path = tmp_path / "volt.toml"
    text = (profiles.shipped_dir() / "ball_rider.toml").read_text()
    prof_path.write_text(text.replace('signs = [1, 1, 1]\n', 'signs = [1, 1, 1]\ncommand = '
                                      '"voltage"\nback_emf = "0.015 N*m*s/rad"\n'))
    out = CliRunner().invoke(app, ["identify", str(log_path), "--robot", str(prof_path),
                                   "--bootstrap", "50", "--out", str(tmp_path / "p.json")])
    assert out.exit_code == 0, out.output
    assert f"back-EMF damping {damping:.4g} N·m·s/rad per plane, held" in out.output
    saved = json.loads((tmp_path / "p.json").read_text())["physical"]["back_emf"]
    assert saved["source"] == "profile" and saved["value"] == pytest.approx(damping)


def test_the_residuals_largest_feature_is_named():
    """Held-out lean residuals (in noise units) built with one feature each: a run-off
    along the segments, a residual where the torque saturates or is small (a dead band), a
    drift over the log; white noise names none, a broad misfit says none stands out."""
    from ballbot_analysis.identify.result import residual_feature

    rng = np.random.default_rng(0)
    K, n = 40, 60
    t = np.arange(K) * 1.0
    noise = rng.standard_normal((K, n))
    torque = rng.uniform(-0.5, 0.5, (K, n))
    assert residual_feature(noise, torque, t, 1.0) is None
    grow = noise * 300 * np.exp(np.linspace(0, 2, n))[None, :]
    assert "diverge" in residual_feature(grow, torque, t, 1.0)
    sat_torque = torque.copy()
    sat_torque[::5] = 1.0                      # every fifth segment pinned at the limit
    sat = noise.copy()
    sat[::5] *= 20
    assert residual_feature(sat, sat_torque, t, 1.0).startswith("saturation")
    drift = noise + 0.5 * t[:, None]
    assert residual_feature(drift, torque, t, 1.0).startswith("a trend")
    dead = noise * np.where(np.abs(torque) < 0.1, 20.0, 1.0)  # misfit at small commands
    assert residual_feature(dead, torque, t, 1.0).startswith("a dead band")
    # ten times the noise everywhere: a misfit no feature explains is said to be one
    assert residual_feature(10 * noise, torque, t, 1.0).startswith("none stands out")

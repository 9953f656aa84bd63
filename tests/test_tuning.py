"""Gain tuning by Bayesian optimisation against the simulator, and on real trials."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from ballbot_analysis import profiles, sim
from ballbot_analysis.errors import ConfigError
from ballbot_analysis.tuning import BayesOpt, CostConfig, evaluate, log_cost, tune

pytest.importorskip("sklearn")


def _bowl(x: np.ndarray) -> float:
    """A smooth test function of three positive parameters, minimum 1 at (3, 0.2, 40):
    a bowl in their logarithms, with a ridge so that random points rarely land low."""
    u = np.log(x / np.array([3.0, 0.2, 40.0]))
    return float(1.0 + 4 * u[0] ** 2 + 2 * u[1] ** 2 + 3 * (u[2] - 0.5 * u[0]) ** 2)


def _run(opt: BayesOpt, f, n: int) -> float:
    for _ in range(n):
        p = opt.ask()
        opt.tell(p, f(np.array([p[k] for k in opt.names])))
    return opt.best()["cost"]


def test_the_optimiser_is_reproducible_and_beats_random_search():
    lo, hi = np.array([0.5, 0.02, 5.0]), np.array([20.0, 2.0, 400.0])
    names = ("a", "b", "c")
    runs = [_run(BayesOpt(names, lo, hi, seed=s), _bowl, 25) for s in (0, 1, 2)]
    again = _run(BayesOpt(names, lo, hi, seed=0), _bowl, 25)
    assert again == runs[0]  # same seed, same points, same costs
    rng = np.random.default_rng(0)
    random_best = [min(_bowl(np.exp(rng.uniform(np.log(lo), np.log(hi)))) for _ in range(25))
                   for _ in range(20)]
    assert max(runs) < np.median(random_best)
    assert np.median(runs) < 1.1  # close to the minimum of 1


def test_bounds_widen_when_the_optimum_sits_on_one():
    """The minimum at a = 3 lies below the starting bounds [6, 60]: the lower bound of
    a widens and the optimiser gets there."""
    opt = BayesOpt(("a", "b", "c"), np.array([6.0, 0.02, 5.0]), np.array([60.0, 2.0, 400.0]),
                   seed=0)
    best = _run(opt, _bowl, 40)
    assert any(w["param"] == "a" and w["side"] == "lower" for w in opt.widened)
    assert opt.lower[0] < 3.0
    assert opt.best()["params"]["a"] < 5.0 and best < 1.5


def test_bad_bounds_and_costs_are_refused():
    with pytest.raises(ConfigError, match="bounds of a"):
        BayesOpt(("a",), np.array([1.0]), np.array([0.5]))
    opt = BayesOpt(("a",), np.array([1.0]), np.array([2.0]))
    with pytest.raises(ConfigError, match="finite"):
        opt.tell({"a": 1.5}, float("nan"))
    state = opt.to_dict()
    del state["names"]
    with pytest.raises(ConfigError, match="malformed"):
        BayesOpt.from_dict(state)


def test_cost_config_errors_name_the_file_and_key(tmp_path):
    f = tmp_path / "cost.toml"
    f.write_text("lean = 1.0\nlean_ratee = 0.1\n")
    with pytest.raises(ConfigError, match=r"cost.toml: key 'lean_ratee': unknown"):
        CostConfig.load(f)
    f.write_text("runs = 0\n")
    with pytest.raises(ConfigError, match=r"key 'runs': expected a count >= 1, found 0"):
        CostConfig.load(f)
    f.write_text("torque = -1\n")
    with pytest.raises(ConfigError, match="key 'torque'"):
        CostConfig.load(f)
    f.write_text("lean = 2.0\npushes = true\n")
    cfg = CostConfig.load(f)
    assert cfg.lean == 2.0 and cfg.pushes


@pytest.fixture(scope="module")
def tuned():
    prof = profiles.load("simbot")
    return prof, tune(prof, "pid", evaluations=14, seed=3)


def test_tuned_gains_beat_the_sources_on_held_out_trials_without_oscillating(tuned):
    """On simbot the tuned PID gains reach a lower cost than the source's (kp 750,
    ki 55, kd 55) on trials with seeds the search never saw, and the lean does not
    oscillate: its spectrum above 10 Hz holds no more of the lean's power than the
    source gains' does (and under 5 %)."""
    prof, t = tuned
    d = t.to_dict()
    assert d["baseline"]["gains"] == {"kp": 750.0, "ki": 55.0, "kd": 55.0}
    assert d["best"]["cost"] < d["baseline"]["cost"]
    assert d["loop"]["best"]["stable"]
    share = {}
    for name, g in (("best", d["best"]["gains"]), ("baseline", d["baseline"]["gains"])):
        res = sim.simulate_batch("balancing", prof, size=4, seed=99, duration=8.0,
                                 gains=[g] * 4, initial_lean_deg=0.5)
        lean = res.signals["state"][:, 200:, 1]  # after the first second
        spec = np.abs(np.fft.rfft(lean - lean.mean(1, keepdims=True), axis=1)) ** 2
        f = np.fft.rfftfreq(lean.shape[1], 1 / prof.controller.rate)
        share[name] = float(spec[:, f > 10].sum() / spec.sum())
    assert share["best"] < 0.05
    assert share["best"] <= 1.5 * share["baseline"] + 1e-4


def test_the_gp_beats_random_search_on_the_simulator(tuned):
    """With the same budget of gain sets, random search over the same bounds finds a
    higher cost than the GP's best (on the same trials)."""
    prof, t = tuned
    cfg = CostConfig()
    rng = np.random.default_rng(3)
    lo, hi = t.opt.lower, t.opt.upper
    sets = [dict(zip(t.opt.names, np.exp(rng.uniform(np.log(lo), np.log(hi))).tolist(),
                     strict=True)) for _ in range(len(t.opt.history))]
    random_costs = evaluate(prof, "pid", sets, cfg, seed=3)
    assert t.opt.best()["cost"] < random_costs.min()


def test_tune_cli_is_reproducible_and_writes_a_valid_profile(tmp_path):
    from ballbot_analysis.cli import app

    runner = CliRunner()
    args = ["tune", "--robot", "simbot", "--controller", "lqr", "--trials", "4",
            "--write-profile"]
    res = runner.invoke(app, [*args, "--out", str(tmp_path / "a")])
    assert res.exit_code == 0, res.output
    res = runner.invoke(app, [*args, "--out", str(tmp_path / "b")])
    assert res.exit_code == 0, res.output
    a = (tmp_path / "a" / "tuning.json").read_bytes()
    assert a == (tmp_path / "b" / "tuning.json").read_bytes()
    data = json.loads(a)
    assert data["schema"] == "ballbot.tuning/1" and len(data["history"]) == 4
    assert set(data["best"]["gains"]) == {"q_theta", "q_phi", "q_dtheta", "q_dphi"}
    names = {p.name for p in (tmp_path / "a").iterdir()}
    assert {"tuning.json", "state.json", "tuning.html", "cost_history.png",
            "sensitivity.png", "simbot_tuned.toml", "manifest.json"} <= names
    tuned = profiles.load(str(tmp_path / "a" / "simbot_tuned.toml"))
    assert np.allclose(np.diag(tuned.controller.lqr.q_matrix()),
                       [data["best"]["gains"][k] for k in ("q_theta", "q_phi", "q_dtheta",
                                                           "q_dphi")])
    res = runner.invoke(app, ["tune", "--robot", "simbot", "--controller", "mpc",
                              "--trials", "4", "--out", str(tmp_path / "c")])
    assert res.exit_code == 2 and "--controller" in res.output
    assert not (tmp_path / "c").exists()


def test_ask_and_tell_tune_a_real_robot_from_its_logs(tmp_path):
    """--ask suggests the profile's gains first, --tell scores the trial's log and
    feeds it back, the next --ask suggests new gains; the state lives in --out."""
    from ballbot_analysis.cli import app
    from ballbot_analysis.io import write_log

    runner = CliRunner()
    out = tmp_path / "real"
    res = runner.invoke(app, ["tune", "--robot", "simbot", "--tell",
                              str(tmp_path / "x.parquet"), "--out", str(out)])
    assert res.exit_code == 2
    res = runner.invoke(app, ["tune", "--robot", "simbot", "--ask", "--out", str(out)])
    assert res.exit_code == 0, res.output
    first = json.loads((out / "next.json").read_text())["gains"]
    assert first == {"kp": 750.0, "ki": 55.0, "kd": 55.0}
    log = sim.simulate("balancing", "simbot", seed=5, duration=4)
    path = write_log(log, tmp_path / "trial.parquet", "parquet")
    res = runner.invoke(app, ["tune", "--robot", "simbot", "--tell", str(path), "--out",
                              str(out)])
    assert res.exit_code == 0, res.output
    state = json.loads((out / "state.json").read_text())
    assert state["pending"] is None and len(state["optimiser"]["history"]) == 1
    from ballbot_analysis.io import read_log

    told = state["optimiser"]["history"][0]["cost"]
    assert told == pytest.approx(log_cost(read_log(path, "simbot"), CostConfig()))
    res = runner.invoke(app, ["tune", "--robot", "simbot", "--ask", "--out", str(out)])
    assert res.exit_code == 0
    nxt = json.loads((out / "next.json").read_text())
    assert nxt["evaluation"] == 2 and nxt["gains"] != first
    res = runner.invoke(app, ["tune", "--robot", "simbot", "--ask", "--tell", str(path),
                              "--out", str(out)])
    assert res.exit_code == 2 and "--ask" in res.output
    for args, key in ((["--robot", "ball_rider"], "'robot'"),
                      (["--robot", "simbot", "--controller", "lqr"], "'controller'")):
        res = runner.invoke(app, ["tune", *args, "--ask", "--out", str(out)])
        assert res.exit_code == 2 and key in res.output and "state.json" in res.output


def test_a_logs_cost_needs_its_columns():
    log = sim.simulate("balancing", "simbot", seed=5, duration=1).drop(columns=["tau_x"])
    with pytest.raises(ConfigError, match="tau_x"):
        log_cost(log, CostConfig())


def test_tuning_against_an_identified_plant(tmp_path):
    """With --params the trials run on the identified body (here a heavier, longer one
    than the profile's), so the costs differ from the profile plant's, and tuning.json
    says which plant it was."""
    from ballbot_analysis.cli import app
    from ballbot_analysis.identify import PlanarIdentifier

    prof = profiles.load("simbot")
    log = sim.simulate("identification", prof, seed=3, duration=30,
                       param_scale={"m_b": 1.3, "l_b": 1.2}, cpi_true=prof.odometry.cpi())
    PlanarIdentifier(profile=prof, bootstrap=100).fit([log]).result_.save(
        tmp_path / "params.json")
    runner = CliRunner()
    for name, extra in (("id", ["--params", str(tmp_path / "params.json")]), ("prof", [])):
        res = runner.invoke(app, ["tune", "--robot", "simbot", "--trials", "3", "--out",
                                  str(tmp_path / name), *extra])
        assert res.exit_code == 0, res.output
    a = json.loads((tmp_path / "id" / "tuning.json").read_text())
    b = json.loads((tmp_path / "prof" / "tuning.json").read_text())
    assert a["plant"] == "identified" and b["plant"] == "profile"
    assert a["history"][0]["params"] == b["history"][0]["params"]  # the same first gains
    assert a["history"][0]["cost"] != pytest.approx(b["history"][0]["cost"], rel=1e-3)
    man = json.loads((tmp_path / "id" / "manifest.json").read_text())
    assert any(str(i.get("path", "")).endswith("params.json") for i in man["inputs"])


def test_the_gain_margin_is_where_the_loop_goes_unstable():
    """Scaling the LQR's gain by the reported gain margin puts a closed-loop pole on the
    unit circle (an independent check of the frequency sweep), and the profile's design
    is stable with a positive phase margin."""
    from ballbot_analysis.control.lqr import design_lqr
    from ballbot_analysis.model import PlanarParams, discretize, linearize
    from ballbot_analysis.tuning import loop_analysis

    prof = profiles.load("simbot")
    q = np.diag(prof.controller.lqr.q_matrix())
    gains = dict(zip(("q_theta", "q_phi", "q_dtheta", "q_dphi"), q.tolist(), strict=True))
    res = loop_analysis(prof, "lqr", gains)
    assert res["stable"] and res["phase_margin_deg"] > 0
    p = PlanarParams.from_profile(prof)
    Ad, Bd = discretize(*linearize(p), 1 / prof.controller.rate)
    K = np.asarray(design_lqr(p, np.diag(q), prof.controller.lqr.r).K).reshape(1, -1)
    k = 10 ** (res["gain_margin_db"] / 20)
    radius = [np.abs(np.linalg.eigvals(Ad - Bd @ (f * K))).max() for f in (k, 1.0)]
    assert radius[0] == pytest.approx(1.0, abs=5e-3)
    assert radius[1] < 1.0


def test_with_pushes_the_station_keeping_is_tuned_and_scored():
    """With pushes the station keeping's gains are tuned too, and a gain set without
    station keeping (it drifts away after the push) costs more than the profile's."""
    from dataclasses import replace

    from ballbot_analysis.tuning import search_space

    prof = profiles.load("simbot")
    cfg = replace(CostConfig(), pushes=True, runs=2, duration=6.0)
    names, base, _, _ = search_space(prof, "pid", cfg)
    assert names == ("kp", "ki", "kd", "kp_s", "kd_s")
    loose = {**base, "kp_s": base["kp_s"] / 30, "kd_s": base["kd_s"] / 30}
    costs = evaluate(prof, "pid", [base, loose], cfg, seed=1)
    assert costs[1] > 1.5 * costs[0]


def test_telling_a_damaged_log_changes_nothing(tmp_path):
    """A corrupt trial log is refused with its name and exit code 2; the optimiser's
    state (the pending suggestion included) stays as it was."""
    from ballbot_analysis.cli import app

    runner = CliRunner()
    out = tmp_path / "real"
    assert runner.invoke(app, ["tune", "--robot", "simbot", "--ask", "--out",
                               str(out)]).exit_code == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    broken = tmp_path / "trial.mcap"
    broken.write_bytes(b"\x89MCAP0\r\n" + bytes(range(256)) * 4)
    res = runner.invoke(app, ["tune", "--robot", "simbot", "--tell", str(broken), "--out",
                              str(out)])
    assert res.exit_code == 2 and str(broken) in res.output
    assert "Traceback" not in res.output
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before

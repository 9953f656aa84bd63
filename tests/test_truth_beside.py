"""The identified constants beside the truth a synthetic log carries: in the library, on
the command line, in a report's re-simulation set-up and in the pipeline's index. The
errors are checked against the log's own truth and the printed numbers."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from typer.testing import CliRunner

from ballbot_analysis import profiles, sim
from ballbot_analysis.cli import app
from ballbot_analysis.identify import PlanarIdentifier
from ballbot_analysis.identify.result import logs_truth
from ballbot_analysis.io import write_log
from ballbot_analysis.pipeline.index import constant_cell

NAMES = ("alpha", "beta", "gamma", "eps")


@pytest.fixture(scope="module")
def fitted():
    simbot = profiles.load("simbot")
    log = sim.simulate("identification", simbot, seed=2, duration=12.0,
                       cpi_true=simbot.odometry.cpi(), param_scale={"m_b": 1.1})
    res = PlanarIdentifier(profile=simbot, bootstrap=100).fit([log]).result_
    return simbot, log, res


def test_against_truth_is_the_error_and_its_z_score(fitted):
    _, log, res = fitted
    truth = logs_truth([log])
    assert truth == {n: pytest.approx(log.attrs["truth"]["lumped"][n]) for n in NAMES}
    cmp = res.against_truth(truth)
    for n in NAMES:
        e = res.combined[n]
        assert cmp[n]["relative_error"] == pytest.approx(e.value / truth[n] - 1)
        assert cmp[n]["z"] == pytest.approx((e.value - truth[n]) / e.std)
    # logs of different bodies, or a torque of unknown scale: no single truth
    other = log.copy()
    other.attrs = {**log.attrs, "truth": {"lumped": {n: 1.0 for n in NAMES}}}
    assert logs_truth([log, other]) is None
    command = log.copy()
    command.attrs = {**log.attrs, "torque_unit": "command"}
    assert logs_truth([command]) is None and logs_truth([]) is None


def _identify_cli(log, tmp_path, bootstrap):
    """``ballbot identify`` on ``log`` written to Parquet, a failed fit written too."""
    path = write_log(log, tmp_path / "id.parquet", "parquet")
    return CliRunner().invoke(app, ["identify", str(path), "--robot", "simbot", "--out",
                                    str(tmp_path / "p.json"), "--bootstrap", str(bootstrap),
                                    "--write-failed"])


def test_identify_prints_the_error_beside_each_constant(fitted, tmp_path):
    _, log, _ = fitted
    res = _identify_cli(log, tmp_path, 100)
    assert res.exit_code in (0, 1), res.output
    params = json.loads((tmp_path / "p.json").read_text())
    truth = log.attrs["truth"]["lumped"]
    for n in NAMES:
        m = re.search(rf"^{n}\s.*truth (\S+): error ([+-]\d+\.\d+) %", res.output, re.M)
        assert m, res.output
        want = 100 * (params["combined"][n]["value"] / truth[n] - 1)
        assert float(m.group(2)) == pytest.approx(want, abs=0.006)
    assert re.search(r"eps/beta \S+ ± \S+ vs g/r_w", res.output)


def test_a_report_with_parameters_compares_them_with_the_logs_truth(fitted):
    from ballbot_analysis.report import build_report

    simbot, _, res = fitted
    bal = sim.simulate("balancing", simbot, seed=4, duration=6.0, param_scale={"m_b": 1.1})
    rep = build_report(bal, simbot, "balancing", params=res)
    cmp = rep.simulation_setup["constants_against_truth"]
    for n in NAMES:
        want = 100 * (res.combined[n].value / bal.attrs["truth"]["lumped"][n] - 1)
        assert cmp[n]["error_pct"] == pytest.approx(want)


def test_an_index_cell_of_a_real_fit_never_breaks():
    assert "- ± - [-, -]" in constant_cell({"value": None, "ci95": None})
    cell = constant_cell({"value": 2.0, "std": 1e95, "ci95": [float("-inf"), 3.0]}, 0.05, 4.0)
    assert "[-, 3]" in cell and "truth: +5.00 % (+4.0 std)" in cell and "fail" in cell
    ok = constant_cell({"value": 1.0, "std": 0.1, "ci95": [0.8, 1.2]}, -0.01, -0.5)
    assert "class='truth'" in ok and np.isfinite(float(re.search(r"data-v='(.*?)'",
                                                                  ok).group(1)))


def test_advice_fits_the_robot_and_a_vague_constant_is_not_identified():
    """The residual advice names this robot's odometry (no CPI calibration for wheel
    encoders) and, for a duty command, a voltage drive; a constant whose std exceeds its
    value is 'not identified', never a percentage like 5.4e95 %."""
    from types import SimpleNamespace

    ident = PlanarIdentifier()
    val = SimpleNamespace(residual_over_noise={"lean": 2000.0, "gyro": 1.0})
    (w,) = ident._residual_warnings("x", val, profiles.load("ball_rider"), command=True)
    assert "CPI" not in w and "wheel geometry" in w and "voltage drive" in w
    (w,) = ident._residual_warnings("x", val, profiles.load("simbot"))
    assert "pass the CPI calibration" in w and "voltage" not in w
    fit = SimpleNamespace(condition=1.0, params=np.array([1.0, 1.0, 1.0, 1.0]), n_segments=20,
                          cov=np.diag([1e-6, 1e-6, 1e-6, (5.4e93) ** 2]),
                          cov_cpi=np.zeros((4, 4)))
    (w,) = ident._excitation_warnings("y", fit, 0.5)
    assert "eps is not identified" in w and "e+" not in w and "%" not in w.split("(")[0]
    # the part the uncalibrated CPIs make is said apart, and is not taken for too little
    # excitation: a 3 % part of a 3.2 % spread leaves the excitation warning out
    fit = SimpleNamespace(condition=1.0, params=np.ones(4), n_segments=20,
                          cov=np.diag([0.032**2] * 4), cov_cpi=np.diag([0.03**2] * 4))
    (w,) = ident._excitation_warnings("y", fit, 0.5)
    assert "odometry.cpi_tolerance" in w and "alpha ±3.0%" in w


def test_identify_says_where_it_is_off_a_terminal(fitted, tmp_path):
    """Off a terminal, a time-stamped line per stage on stderr (a bar on a terminal)."""
    _, log, _ = fitted
    res = _identify_cli(log, tmp_path, 60)
    lines = [ln for ln in res.output.splitlines() if " identify [" in ln]
    # a start, the Kalman fit (the log has a gyro) and two ends per plane, and the
    # combination
    assert len(lines) == 9 and lines[-1].endswith("planes combined, verdict made"), res.output
    assert sum("the Kalman predictor's fit" in ln for ln in lines) == 2
    assert all(re.match(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ identify \[\d/5, ", ln)
               for ln in lines)


@pytest.mark.slow
def test_a_quiet_log_says_how_many_seconds_its_constants_need():
    """The warning's seconds follow from the log's own information (std ~ 1/sqrt(time)
    of the same excitation); a log of that length, simulated anew, brings the worst
    constant near the target: not far below it (the estimate is a lower bound) and
    within a few times it."""
    simbot = profiles.load("simbot")
    short = sim.simulate("balancing", simbot, seed=5, duration=6.0)
    res = PlanarIdentifier(profile=simbot, bootstrap=100).fit([short]).result_
    w = next(w for w in res.warnings if w.startswith("plane x") and "needs at least" in w)
    need = float(re.search(r"needs at least about (\S+) s", w).group(1))
    assert need > 20
    long = sim.simulate("balancing", simbot, seed=6, duration=need / 0.8)  # 4/5 fitted
    pl = PlanarIdentifier(profile=simbot, bootstrap=100).fit([long]).result_.planes["x"]
    worst = max(pl[n].std / abs(pl[n].value) for n in NAMES)
    assert 0.5 * 0.05 < worst < 3 * 0.05, worst


def test_identification_names_a_loop_rate_other_than_the_profiles(fitted):
    simbot, log, _ = fitted
    slow = log.copy()
    slow.attrs = {**log.attrs, "measured_rate_hz": 171.3, "source": "slow.txt"}
    res = PlanarIdentifier(profile=simbot, bootstrap=60).fit([slow]).result_
    assert any("slow.txt ticks at 171.3 Hz" in w and "set controller.rate" in w
               for w in res.warnings), res.warnings
    same = log.copy()
    same.attrs = {**log.attrs, "measured_rate_hz": 199.0}
    res = PlanarIdentifier(profile=simbot, bootstrap=60).fit([same]).result_
    assert not any("controller.rate" in w for w in res.warnings)

"""What the tool decides about a real robot's log: its episodes (an idle start with the
abort flag already clear, a launch that rings, a fall the firmware aborts per axis, a
re-engagement beyond the combined limit), logs with no balancing at all (a dead robot,
a person tilting it with the motors off), the text layouts of real loggers, and a
pipeline index of failed fits. The logs are made segment by segment (``rob_logs``):
the truth is their construction, computed here with numpy from the raw columns."""

from __future__ import annotations

import json

import numpy as np
import pytest
import rob_logs
from typer.testing import CliRunner

from ballbot_analysis import profiles
from ballbot_analysis.cli import app
from ballbot_analysis.episodes import episodes
from ballbot_analysis.errors import InputError
from ballbot_analysis.io import read_log
from ballbot_analysis.report import build_report

pytestmark = pytest.mark.filterwarnings("ignore:.*derived from the angles")


def _session(seed: int = 0) -> rob_logs.Session:
    """Idle 1.5 s (abort 0, motors off), launched and balancing 20 s, a fall of the roll
    axis aborted at 25°, caught and re-engaged at a combined 26° (each axis under 25°),
    balancing 15 s to the end of the log."""
    s = rob_logs.Session(seed)
    s.idle(1.5)
    s.balance(20.0, launch_deg=9.0, ring_s=4.0, rms_deg=0.8)
    s.fall(axis=0)
    s.caught(0.5, to_deg=(-19.0, 17.0))
    s.balance(15.0, ring_s=3.0, rms_deg=1.2, start_deg=(-19.0, 17.0))
    s.end_settled()
    return s


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    d = tmp_path_factory.mktemp("rob")
    s = _session()
    raw = s.frame()
    path = rob_logs.write(raw, d / "main_control_3.txt")
    prof = profiles.load(rob_logs.profile(d / "robot.toml"))
    return s.truth, raw, path, prof, d


def _rms(raw, col, a, b):
    t = raw["t_now"].to_numpy()
    v = raw[col].to_numpy()[(t >= a) & (t <= b)]
    return float(np.sqrt(np.mean(v**2)))


def test_episodes_start_with_the_motors_and_a_reengagement_is_not_a_fall(made):
    truth, _raw, path, prof, _ = made
    log = read_log(path, prof)
    off = log.attrs["time_offset_s"]
    eps = episodes(log, prof)
    assert len(eps) == 2, eps
    dt = 1 / 86.9 * 1.2
    for e, tr in zip(eps, truth["episodes"], strict=True):
        # not from the first row, where abort is already 0: from the first command
        assert e.start_s + off == pytest.approx(tr["start_s"], abs=3 * dt)
        assert e.end_s + off == pytest.approx(tr["end_s"], abs=2 * dt)
    assert [e.end_reason for e in eps] == ["fall", "end of log"]
    # the re-engagement at 26° combined: the per-axis rule of the firmware, not a fall
    assert eps[1].end_s - eps[1].start_s > 14.0


def test_settled_metrics_leave_out_the_launch_and_the_falls_onset(made):
    truth, raw, path, prof, _ = made
    log = read_log(path, prof)
    off = log.attrs["time_offset_s"]
    rep = build_report(log, prof, "balancing", simulate=False)
    bal = rep.metrics["balancing"]
    assert bal["balancing_found"] and bal["episodes_count"] == 2 and bal["falls"] == 1
    for e, (a, b) in zip(bal["episodes"], truth["settled"], strict=True):
        # the ringing is left out (it lasts ring_s from the release), the onset too
        assert a - 1.0 <= e["settled_from_s"] + off <= a + 2.5
        assert b - 1.5 <= e["settled_to_s"] + off <= b + 0.1
    # the settled RMS against the raw columns over the known settled stretches
    t = raw["t_now"].to_numpy()
    keep = np.zeros(t.size, bool)
    for a, b in truth["settled"]:
        keep |= (t >= a) & (t <= b)
    want_x = float(np.sqrt(np.mean(raw["theta_y"].to_numpy()[keep] ** 2)))
    assert bal["lean_x_rms_deg"] == pytest.approx(want_x, rel=0.12)
    # the launch (9° on theta_x) and the fall would have counted
    e0 = truth["episodes"][0]
    t_ep = (t >= e0["start_s"]) & (t <= e0["end_s"])
    assert bal["lean_y_max_deg"] < 0.6 * np.abs(raw["theta_x"].to_numpy()[t_ep]).max()
    # time at the duty cap (0.96, source.command_limit): the fall's saturation
    assert bal["torque_y_saturated_episodes_s"] > 0.05
    assert "torque_x_max_command" in bal and not any(k.endswith("_nm") for k in bal)


def test_a_combined_rule_would_end_the_reengagement_only_after_a_real_crossing(made):
    """With the combined rule the second episode starts beyond 25° combined: still not a
    fall on its first tick (the lean has to come inside first)."""
    _truth, _raw, path, _, d = made
    prof = profiles.load(rob_logs.profile(d / "combined.toml", fall_test="combined"))
    eps = episodes(read_log(path, prof), prof)
    assert len(eps) == 2 and eps[1].end_reason == "end of log"


def _no_balancing(tmp_path, build, name):
    s = rob_logs.Session(3)
    build(s)
    path = rob_logs.write(s.frame(), tmp_path / f"{name}.txt")
    prof = rob_logs.profile(tmp_path / "robot.toml")
    res = CliRunner().invoke(app, ["report", str(path), "--robot", str(prof), "--out",
                                   str(tmp_path / name), "--check", "lean_x_rms_deg<=2"])
    metrics = json.loads((tmp_path / name / "metrics.json").read_text())
    return res, metrics


@pytest.mark.parametrize("name,build,why", [
    ("dead", lambda s: s.idle(30.0, command=0.002), "the lean never moved"),
    ("hand", lambda s: (s.idle(2.0), s.hand_tilt(20.0)), "never commanded"),
    ("hand_pid", lambda s: (s.idle(2.0), s.hand_tilt(30.0, amplitude_deg=20.0,
                                                      commands=True)),
     "in none did the tilt settle"),
])
def test_no_balancing_found_and_no_check_passes(tmp_path, name, build, why):
    res, m = _no_balancing(tmp_path, build, name)
    assert res.exit_code == 1, res.output
    assert "NOT EVALUATED lean_x_rms_deg<=2" in res.output
    bal = m["metrics"]["balancing"]
    assert bal["balancing_found"] is False
    # an engagement may be listed (the PID ran while a person moved the robot), never
    # one that settled
    assert all(e["settled_s"] == 0 for e in bal["episodes"]) and bal["settled_duration_s"] == 0
    assert why in bal["missing"]["episodes"]
    assert bal["lean_x_rms_deg"] is None and m["passed"] is False
    assert m["checks"][0]["not_evaluated"] and m["simulation"] is None
    assert "frames" not in bal["missing"]  # no frame advice from a robot that never ran
    page = (tmp_path / name / "report.html").read_text()
    assert "No balancing found: " in page and why in page


def test_a_brief_catch_is_not_an_episode(tmp_path):
    s = rob_logs.Session(5)
    s.idle(1.0)
    s.balance(12.0, ring_s=2.0)
    s.fall(axis=1)
    s.caught(0.4, to_deg=(10.0, -12.0))
    s.balance(0.8, start_deg=(10.0, -12.0), ring_s=0.8)  # a catch that fails at once
    s.fall(axis=1)
    path = rob_logs.write(s.frame(), tmp_path / "run.txt")
    prof = profiles.load(rob_logs.profile(tmp_path / "robot.toml"))
    log = read_log(path, prof)
    bal = build_report(log, prof, "balancing", simulate=False).metrics["balancing"]
    assert bal["episodes_count"] == 1 and bal["brief_engagements"] == 1


# ------------------------------------------------------------------- text layouts
def test_a_headerless_log_is_refused_until_the_profile_names_its_columns(made, tmp_path):
    _truth, raw, _, _, _ = made
    path = rob_logs.write(raw, tmp_path / "noheader.txt", header=False)
    plain = rob_logs.profile(tmp_path / "plain.toml")
    with pytest.raises(InputError, match=r"line 1 is numbers .*source.columns"):
        read_log(path, plain)
    names = rob_logs.profile(tmp_path / "named.toml",
                             source_extra=f"columns = {json.dumps(rob_logs.COLUMNS)}")
    log = read_log(path, names)
    assert len(log) == len(raw)
    np.testing.assert_allclose(np.rad2deg(log["lean_x"]), raw["theta_y"], atol=1e-9)
    # a header with the wrong names, replaced
    wrong = rob_logs.write(raw, tmp_path / "wrong.txt",
                           columns=[f"c{i}" for i in range(len(rob_logs.COLUMNS))])
    replace = rob_logs.profile(tmp_path / "replace.toml", source_extra=(
        f"header = \"replace\"\ncolumns = {json.dumps(rob_logs.COLUMNS)}"))
    np.testing.assert_allclose(read_log(wrong, replace)["lean_x"], log["lean_x"])
    with pytest.raises(InputError, match=r"line 1 is not numbers .*header = \"replace\""):
        read_log(wrong, names)


def test_rows_of_the_wrong_length_name_their_line(made, tmp_path):
    _truth, raw, path, prof, _ = made
    lines = path.read_text().splitlines()
    lines[40] += " 7.0 8.0"
    longer = tmp_path / "longer.txt"
    longer.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match=r"line 41 has 23 values, expected 21.*extra_values"):
        read_log(longer, prof)
    keep = profiles.load(rob_logs.profile(tmp_path / "keep.toml",
                                          source_extra='extra_values = "ignore"'))
    assert len(read_log(longer, keep)) == len(raw)
    lines[40] = " ".join(lines[40].split()[:10])
    shorter = tmp_path / "shorter.txt"
    shorter.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match=r"line 41 has 10 values, expected 21"):
        read_log(shorter, keep)


def test_files_of_one_run_are_joined_on_their_tick(made, tmp_path):
    _truth, raw, _, _, _ = made
    states = ["i", "t_now", "theta_x", "theta_y", "theta_z", "abort"]
    effort = ["i", "Tx", "Ty", "Tz"]
    for name, cols in (("run_states.txt", states), ("run_effort.txt", effort)):
        rows = raw[cols] if name.endswith("states.txt") else raw[cols].iloc[::-1]
        (tmp_path / name).write_text(" ".join(cols) + "\n" + "\n".join(
            " ".join(repr(float(v)) for v in r) for r in rows.to_numpy()) + "\n")
    prof = profiles.load(rob_logs.profile(tmp_path / "two.toml", source_extra=(
        'suffix = "_states.txt"\n\n[[source.files]]\nsuffix = "_effort.txt"\njoin = "i"')))
    log = read_log(tmp_path / "run_states.txt", prof)
    np.testing.assert_allclose(log["tau_y"], -raw["Tx"])  # joined row by row, any order
    assert log.attrs["joined_files"][0]["path"].endswith("run_effort.txt")
    lines = (tmp_path / "run_effort.txt").read_text().splitlines()
    (tmp_path / "run_effort.txt").write_text("\n".join(lines[:-5]) + "\n")
    with pytest.raises(InputError, match=r"rows disagree on 'i': 5 rows of the first"):
        read_log(tmp_path / "run_states.txt", prof)


# ------------------------------------------------------------------- pipeline index
def test_index_renders_failed_and_huge_interval_fits():
    from ballbot_analysis.pipeline.index import interval_points, trend_figures

    def ident(i, consts):
        return {"stage": "identify", "robot": "r", "status": "check-failed", "unit": f"l{i}",
                "metrics": {"constants": consts}}

    bad = {"alpha": {"value": 0.768, "ci95": [0.0002, 0.27]},      # excludes its value
           "beta": {"value": 1.0, "ci95": [-1e95, 1e95]},          # huge
           "gamma": {"value": 2.0, "ci95": None},                   # none
           "eps": {"value": float("nan"), "ci95": [0.0, 1.0]}}      # no value
    good = {n: {"value": 1.0, "ci95": [0.9, 1.1]} for n in ("alpha", "beta", "gamma", "eps")}
    import json

    from ballbot_analysis.io.writers.figures import png_bytes
    from ballbot_analysis.report.plotspec import html_figure, to_matplotlib

    figs = trend_figures({"tasks": [ident(0, bad), ident(1, good)]})
    assert [f["name"] for f in figs] == ["trend_constants"]
    panels = {p["title"].split()[0]: p["series"][0] for p in figs[0]["panels"]}
    assert panels["alpha"]["lo"] == [0.0002, 0.9] and panels["eps"]["y"] == [1.0]
    assert "NaN" not in html_figure(figs[0]) and json.dumps(figs[0], allow_nan=False)
    assert png_bytes(to_matplotlib(figs[0]))[:8] == b"\x89PNG\r\n\x1a\n"
    xs, v, lo, hi = interval_points([0, 1], [bad["alpha"], bad["eps"]])
    assert xs == [0] and v == [0.768] and (lo, hi) == ([0.0002], [0.27])


# ------------------------------------------------------------- gains, rate, wheels
GAIN_MAP = "".join(f'''
[[source.map]]
column = "{k}_{ax}"
field = "{k}_{fx}"
''' for ax, fx in (("x", "y"), ("y", "x")) for k in ("kp", "ki", "kd"))


def test_gains_that_change_split_the_report_into_stretches(tmp_path):
    s = rob_logs.Session(7)
    s.idle(1.0)
    s.balance(8.0, ring_s=2.0, rms_deg=0.5)
    s.set_gains(8.7, 0.1, 0.02)
    s.balance(6.0, ring_s=0.1, rms_deg=1.5, start_deg=(0.5, 0.5))
    s.end_settled()
    raw = s.frame()
    path = rob_logs.write(raw, tmp_path / "autotune.txt")
    prof = profiles.load(rob_logs.profile(tmp_path / "robot.toml", map_extra=GAIN_MAP))
    log = read_log(path, prof)
    rep = build_report(log, prof, "balancing", simulate=False)
    bal = rep.metrics["balancing"]
    assert bal["gains_from"] == "log" and bal["gain_changes"] == 1
    first, second = bal["gain_stretches"]
    assert (first["kp_x"], second["kp_x"], second["kd_y"]) == (8.5, 8.7, 0.02)
    t = raw["t_now"].to_numpy()
    change = float(t[np.argmax(raw["kp_x"].to_numpy() == 8.7)])
    assert second["start_s"] + log.attrs["time_offset_s"] == pytest.approx(change)
    assert second["lean_x_rms_deg"] > 2 * first["lean_x_rms_deg"]  # 1.5° against 0.5°
    assert "gains" in rep.figures


def test_the_measured_loop_rate_is_checked_and_used(made, tmp_path):
    _truth, _raw, path, _, _ = made
    text = rob_logs.profile(tmp_path / "fast.toml").read_text().replace(
        'rate = "87 Hz"\ntorque_max', 'rate = "100 Hz"\ntorque_max')
    (tmp_path / "fast.toml").write_text(text)
    with pytest.warns(Warning, match=r"ticks at 86.\d+ Hz .* controller.rate is 100 Hz \(-13 %\)"):
        log = read_log(path, tmp_path / "fast.toml")
    assert log.attrs["measured_rate_hz"] == pytest.approx(86.9, rel=0.01)


def test_body_torques_from_the_wheel_commands_alone(made, tmp_path):
    _truth, raw, path, prof, _ = made
    text = rob_logs.profile(tmp_path / "wheels.toml").read_text()
    text = text.split("[[source.map]]\ncolumn = \"tau_x\"")[0] + "".join(
        f'[[source.map]]\ncolumn = "u{i}"\nfield = "u{i + 1}"\n\n' for i in range(3)) + \
        '[[source.map]]\ncolumn = "enabled"\nfield = "abort"\ntransform = "not"\n'
    (tmp_path / "wheels.toml").write_text(text)
    wheels = profiles.load(tmp_path / "wheels.toml")
    log = read_log(path, wheels)
    assert log.attrs["torque_unit"] == "command" and "wheel commands" in log.attrs["torque_from"]
    # against the drive geometry written out: G rows c_i x d_i, tau = G^T u
    a = np.deg2rad([90.0, 210.0, 330.0])
    z = np.deg2rad(45.0)
    c = np.c_[np.sin(z) * np.cos(a), np.sin(z) * np.sin(a), np.full(3, np.cos(z))]
    d = np.c_[-np.sin(a), np.cos(a), np.zeros(3)]
    u = raw[["u1", "u2", "u3"]].to_numpy()
    np.testing.assert_allclose(log[["tau_x", "tau_y", "tau_z"]].to_numpy(),
                               u @ np.cross(c, d), atol=1e-12)
    eps = episodes(log, wheels)  # engagement from these torques: the same episodes
    assert [round(e.start_s, 2) for e in eps] == [
        round(e.start_s, 2) for e in episodes(read_log(path, prof), prof)]


def test_each_stretch_of_gains_is_re_simulated_with_its_own(tmp_path):
    """A log whose gains change (here: the derivative gain turned negative half-way,
    as the firmware's auto-tuner did): each stretch re-simulated with its own gains; the
    model balances with the first and falls with the second."""
    from ballbot_analysis import sim

    simbot = profiles.load("simbot")
    log = sim.simulate("balancing", simbot, seed=3, duration=12.0)
    pid = simbot.controller.pid
    half = log["t"].to_numpy() >= 6.0
    log = log.assign(kp_x=pid.kp, ki_x=pid.ki, kd_x=np.where(half, -pid.kd, pid.kd),
                     kp_y=pid.kp, ki_y=pid.ki, kd_y=np.where(half, -pid.kd, pid.kd))
    rep = build_report(log, simbot, "balancing")
    rows = rep.simulation_setup["gain_stretches"]
    assert [r["kd"] for r in rows] == [pid.kd, -pid.kd]
    assert rows[0]["sim_falls"] is False and rows[1]["sim_falls"] is True
    assert rows[0]["sim_lean_x_rms_deg"] < 5 * rows[0]["log_lean_x_rms_deg"]
    assert rep.simulation_setup["gains_from"].startswith("log")
    assert rep.metrics["balancing"]["gain_changes"] == 1


def test_identification_of_a_robot_that_never_ran_says_so(tmp_path):
    from ballbot_analysis.identify import PlanarIdentifier

    s = rob_logs.Session(9)
    s.idle(20.0, command=0.001)
    path = rob_logs.write(s.frame(), tmp_path / "dead.txt")
    wheels = "".join(f'\n[[source.map]]\ncolumn = "wheel{i}"\nfield = "psi_{i + 1}"\n'
                     for i in range(3))
    prof = profiles.load(rob_logs.profile(tmp_path / "robot.toml", map_extra=wheels))
    with pytest.raises(InputError, match="no balancing episode to identify from"):
        PlanarIdentifier(profile=prof).fit([read_log(path, prof)])


@pytest.mark.parametrize("seconds,peak,count", [(0.3, 28.0, 1), (0.7, 35.0, 2)])
def test_a_knock_mid_run_does_not_end_the_analysis(tmp_path, seconds, peak, count):
    """Engagement from the torque alone (no abort flag mapped): a brief knock past the
    limit is no fall (it does not stay past it for safety.fall_hold); a longer one is,
    and the balancing after it is an episode of its own. Either way it is counted."""
    s = rob_logs.Session(11)
    s.idle(1.0)
    s.balance(10.0, ring_s=2.0)
    s.disturbance(seconds, peak_deg=peak)
    s.balance(40.0, ring_s=1.5, start_deg=(3.0, 1.0))
    s.end_settled()
    raw = s.frame()
    path = rob_logs.write(raw, tmp_path / "knock.txt")
    prof = profiles.load(rob_logs.profile(tmp_path / "robot.toml", enabled=False))
    log = read_log(path, prof)
    bal = build_report(log, prof, "balancing", simulate=False).metrics["balancing"]
    assert bal["engaged_from"] == "torque"
    assert bal["episodes_count"] == count
    assert bal["episodes"][0]["end_reason"] == ("fall" if count == 2 else "end of log")
    total = s.truth["episodes"][-1]["end_s"] - s.truth["episodes"][0]["start_s"]
    assert bal["balanced_duration_s"] > total - 1.0
    assert bal["settled_duration_s"] > 40.0


def test_inspect_maps_the_flag_names_the_rate_and_checks_no_dead_robot(made, tmp_path):
    _, _, path, prof, _ = made
    res = CliRunner().invoke(app, ["inspect", str(path), "--robot", profiles.source_of(prof)])
    assert res.exit_code == 0, res.output
    assert "ok enabled        <- abort" in res.output  # a 'not' flag is a plain column
    assert "loop rate: 86." in res.output and "controller.rate 87 Hz" in res.output
    s = rob_logs.Session(4)
    s.idle(20.0)
    dead = rob_logs.write(s.frame(), tmp_path / "dead.txt")
    res = CliRunner().invoke(app, ["inspect", str(dead), "--robot", profiles.source_of(prof)])
    assert "cannot check: no balancing found" in res.output and "warning: the lean" not in \
        res.output


def test_a_flag_logged_as_true_false_reads_as_one_zero(made, tmp_path):
    _, _, path, prof, _ = made
    lines = path.read_text().splitlines()
    j = rob_logs.COLUMNS.index("abort")
    out = [lines[0]]
    for line in lines[1:]:
        cells = line.split()
        cells[j] = "True" if float(cells[j]) else "False"
        out.append(" ".join(cells))
    text = tmp_path / "bools.txt"
    text.write_text("\n".join(out) + "\n")
    np.testing.assert_array_equal(read_log(text, prof)["enabled"],
                                  read_log(path, prof)["enabled"])


def test_pushes_are_sought_only_while_settled_and_not_from_a_command_of_unknown_scale(made):
    """A launch and a fall's onset are no pushes; and a duty command of unknown scale is
    no torque in N·m, so the ball's momentum balance is not used."""
    from ballbot_analysis.report.metrics import find_pushes

    _, _, path, _, d = made
    wheels = "".join(f'\n[[source.map]]\ncolumn = "wheel{i}"\nfield = "psi_{i + 1}"\n'
                     for i in range(3))
    prof = profiles.load(rob_logs.profile(d / "wheels.toml", map_extra=wheels))
    log = read_log(path, prof)
    eps = episodes(log, prof)
    pushes, source, why = find_pushes(log, prof, eps=eps)
    assert source == "body momentum balance", why
    for p in pushes:
        assert any(e.settled_from_s <= p["t"] <= e.settled_to_s for e in eps), p


def test_a_spreadsheet_csv_with_a_bom_and_quoted_names_reads(made, tmp_path):
    """What a spreadsheet or pandas writes: a byte-order mark, quoted names, CRLF."""
    _, raw, path, _, d = made
    csv_path = tmp_path / "run.csv"
    head = ",".join(f'"{c}"' for c in rob_logs.COLUMNS)
    body = "\r\n".join(",".join(repr(float(v)) for v in r) for r in raw.to_numpy(float))
    csv_path.write_bytes(("\ufeff" + head + "\r\n" + body + "\r\n").encode("utf-8"))
    text = rob_logs.profile(d / "csv.toml").read_text().replace(
        'format = "text"', 'format = "text"\ndelimiter = ","')
    (tmp_path / "csv.toml").write_text(text)
    log = read_log(csv_path, tmp_path / "csv.toml")
    np.testing.assert_allclose(log["lean_x"], read_log(path, profiles.load(d / "csv.toml")
                                                       )["lean_x"])

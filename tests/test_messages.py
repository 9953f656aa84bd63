"""The readers' error messages themselves, one test per message (as rosbags tests its
errors): each builds the smallest input that must give it and checks the words — the
file, the key or offset, what was expected and what was found — through ``ingest``
(exit 2, no traceback, nothing written) or, where only the library reaches it, the
public function. Messages met elsewhere in the suite (tests/test_bad_input.py, the
fuzz tests) are not repeated here."""

from __future__ import annotations

import shutil
import sqlite3
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from ballbot_analysis import profiles, sim
from ballbot_analysis.cli import app
from ballbot_analysis.errors import BallbotError
from ballbot_analysis.io import read_log, write_log
from ballbot_analysis.io.provenance.hashing import sha256_path

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "sample_data"
EXAMPLE = profiles.shipped_dir() / "omniwheel_text_example.toml"
DB3_BAG = SAMPLES / "station_keeping_simbot_ros2_sqlite3"
runner = CliRunner()


def _bag2(tmp: Path, edit: Callable[[str], str] | None = None) -> Path:
    """A copy of the shipped rosbag2 (sqlite3) bag, its metadata.yaml edited."""
    dst = tmp / "bag2"
    shutil.copytree(DB3_BAG, dst)
    if edit is not None:
        meta = dst / "metadata.yaml"
        new = edit(meta.read_text())
        assert new != meta.read_text()
        meta.write_text(new)
    return dst


def _db3(tmp: Path, sql: list[str]) -> Path:
    p = tmp / "x.db3"
    con = sqlite3.connect(p)
    for q in sql:
        con.execute(q)
    con.commit()
    con.close()
    return p


def _text(tmp: Path, body: str | bytes, name: str = "run.txt") -> Path:
    p = tmp / name
    p.write_bytes(body.encode() if isinstance(body, str) else body)
    return p


HEAD = "time_ms pitch_deg roll_deg enc0 enc1 enc2 cmd0 cmd1 cmd2 abort\n"
ROW = "{t} 0.1 0.2 0 0 0 0.0 0.0 0.0 0\n"


def _rows(n: int, start: int = 0) -> str:
    return "".join(ROW.format(t=5 * (start + i)) for i in range(n))


def _bad_counts(tmp: Path) -> Path:
    log = sim.simulate("balancing", "simbot", seed=1, duration=0.2)
    log["mouse0_x"] = log["mouse0_x"].astype(np.int64)
    log.loc[5, "mouse0_x"] = 1_500_000_000
    p = tmp / "counts.mcap"
    write_log(log, p, "mcap")
    return p


# (id, build(tmp) -> the log to ingest, robot, the words the message must hold)
CASES: list[tuple[str, Callable[[Path], Path], str, list[str]]] = [
    ("db3 without the rosbag2 tables",
     lambda t: _db3(t, ["CREATE TABLE other (a INTEGER)"]), "simbot",
     ["x.db3", "not a rosbag2 sqlite3 file", "expected tables topics and messages"]),
    ("db3 topics row without a name",
     lambda t: _db3(t, ["CREATE TABLE topics (id INTEGER, name TEXT, type TEXT, "
                        "serialization_format TEXT, offered_qos_profiles TEXT)",
                        "CREATE TABLE messages (id INTEGER, topic_id INTEGER, timestamp "
                        "INTEGER, data BLOB)",
                        "INSERT INTO topics VALUES (1, NULL, 'sensor_msgs/msg/Imu', 'cdr', '')"]),
     "simbot", ["x.db3", "table 'topics' has a malformed row", "(1, None"]),
    ("metadata.yaml that is not YAML",
     lambda t: _bag2(t, lambda s: "rosbag2_bagfile_information: [unclosed\n"), "simbot",
     ["metadata.yaml", "not a rosbag2 metadata file"]),
    ("relative_file_paths not a list",
     lambda t: _bag2(t, lambda s: s.replace(
         "relative_file_paths:\n  - station_keeping_simbot_ros2_sqlite3.db3",
         "relative_file_paths: 7")), "simbot",
     ["metadata.yaml", "key 'relative_file_paths'", "expected a list", "7"]),
    ("compression_mode unknown",
     lambda t: _bag2(t, lambda s: s.replace("compression_mode: ''",
                                            "compression_mode: sometimes")), "simbot",
     ["metadata.yaml", "key 'compression_mode'", "expected file, message", "sometimes"]),
    ("compression_format unknown",
     lambda t: _bag2(t, lambda s: s.replace("compression_format: ''",
                                            "compression_format: rar").replace(
         "compression_mode: ''", "compression_mode: file")), "simbot",
     ["metadata.yaml", "key 'compression_format'", "'rar'"]),
    ("storage file missing",
     lambda t: _bag2(t, lambda s: s.replace("  - station_keeping_simbot_ros2_sqlite3.db3",
                                            "  - gone.db3")), "simbot",
     ["storage file gone.db3 listed in metadata.yaml is missing"]),
    ("no storage files",
     lambda t: _bag2(t, lambda s: s.replace(
         "relative_file_paths:\n  - station_keeping_simbot_ros2_sqlite3.db3",
         "relative_file_paths: []")), "simbot",
     ["metadata.yaml", "lists no storage files"]),
    ("count increment out of range", _bad_counts, "simbot",
     ["counts.mcap", "count increment 1500000000 at row", "out of range",
      "expected at most 1e+09"]),
    ("text log without rows", lambda t: _text(t, "# only a comment\n\n"),
     str(EXAMPLE), ["run.txt", "the text log has no rows"]),
    ("text log with a header and no rows", lambda t: _text(t, HEAD),
     str(EXAMPLE), ["run.txt", "the text log has a header but no rows"]),
    ("text log whose first line is numbers", lambda t: _text(t, _rows(3)),
     str(EXAMPLE), ["run.txt", "line 1 is numbers (0 0.1 0.2 0 ...)",
                    "not a header naming the columns", "source.columns", "(10 names"]),
    ("text log with a short row",
     lambda t: _text(t, HEAD + _rows(2) + "10 0.1 0.2\n" + _rows(2, 3)),
     str(EXAMPLE), ["run.txt", "line 4 has 3 values, expected 10", "the header line"]),
    ("text log with a long row",
     lambda t: _text(t, HEAD + _rows(2) + ROW.format(t=10).strip() + " 99\n"),
     str(EXAMPLE), ["run.txt", "line 4 has 11 values, expected 10",
                    "source.extra_values = \"ignore\""]),
    ("text log not UTF-8",
     lambda t: _text(t, ("# Gr\xf6\xdfe\n" + HEAD + _rows(3)).encode("latin-1")),
     str(EXAMPLE), ["run.txt", "not a readable text log", "not UTF-8 text"]),
    ("a folder where a metadata file should be",
     lambda t: (lambda b: ((b / "metadata.yaml").unlink(), (b / "metadata.yaml").mkdir(),
                           b)[2])(_bag2(t)), "simbot",
     ["metadata.yaml", "is a folder; expected a file"]),
    ("a metadata file far too large",
     lambda t: _bag2(t, lambda s: s + "#" * (17 << 20) + "\n"), "simbot",
     ["metadata.yaml", "bytes; a file of this kind is expected to hold at most"]),
]


@pytest.mark.parametrize("build,robot,words", [c[1:] for c in CASES],
                         ids=[c[0] for c in CASES])
def test_each_message_says_what_happened(tmp_path, build, robot, words):
    log = build(tmp_path)
    before = sha256_path(log) if log.is_file() else sorted(
        (p.name, sha256_path(p)) for p in log.iterdir() if p.is_file())
    out = tmp_path / "ingested"
    res = runner.invoke(app, ["ingest", str(log), "--robot", robot, "--out", str(out)])
    assert res.exit_code == 2, res.output
    assert "Traceback" not in res.output
    text = " ".join(res.output.split())  # the terminal's wrapping undone
    for w in words:
        assert w in text, f"{w!r} not in: {text}"
    assert "()" not in text and ": ;" not in text  # no empty part
    assert not out.exists()
    after = sha256_path(log) if log.is_file() else sorted(
        (p.name, sha256_path(p)) for p in log.iterdir() if p.is_file())
    assert after == before


def test_a_compressed_storage_file_with_another_name(tmp_path):
    bag = _bag2(tmp_path, lambda s: s.replace("compression_mode: ''", "compression_mode: file")
                .replace("compression_format: ''", "compression_format: zstd")
                .replace("  - station_keeping_simbot_ros2_sqlite3.db3",
                         "  - station_keeping_simbot_ros2_sqlite3.zst"))
    (bag / "station_keeping_simbot_ros2_sqlite3.db3").rename(
        bag / "station_keeping_simbot_ros2_sqlite3.zst")
    with pytest.raises(BallbotError, match=r"a compressed storage file should be "
                       r"NAME\.db3\.zstd or NAME\.mcap\.zstd, found "
                       r"'station_keeping_simbot_ros2_sqlite3\.zst'"):
        read_log(bag, "simbot")


def test_an_unknown_log_format_for_write_log(tmp_path):
    log = sim.simulate("balancing", "simbot", seed=1, duration=0.1)
    with pytest.raises(BallbotError, match=r"format 'xyz': expected one of .*mcap"):
        write_log(log, tmp_path / "x.xyz", "xyz")
    assert not (tmp_path / "x.xyz").exists()


def _profile(tmp: Path, old: str, new: str) -> Path:
    text = (ROOT / "ballbot_analysis/profiles/robots/simbot.toml").read_text()
    assert old in text
    p = tmp / "p.toml"
    p.write_text(text.replace(old, new, 1))
    return p


@pytest.mark.parametrize("old,new,words", [
    ('field = "angular_velocity.x"', 'field = "header.frame_id"',
     ["field 'header.frame_id'", "is not numeric"]),
    ('field = "orientation"\ntransform = "quat_lean_x"',
     'field = "angular_velocity"\ntransform = "quat_lean_x"',
     ["field 'angular_velocity'", "is not a quaternion (no angular_velocity.w)"]),
])
def test_a_field_the_profile_maps_that_cannot_be_that_column(tmp_path, old, new, words):
    """A profile mapping a string field, or a vector as a quaternion: the file, the
    topic and the field are named, and what the field lacks."""
    prof = _profile(tmp_path, old, new)
    res = runner.invoke(app, ["ingest", str(SAMPLES / "station_keeping_simbot.mcap"),
                              "--robot", str(prof), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2, res.output
    text = " ".join(res.output.split())
    assert "Traceback" not in text and "/imu/data" in text, text
    for w in words:
        assert w in text, text
    assert not (tmp_path / "o").exists()


def test_a_parquet_log_with_a_column_twice(tmp_path):
    """Parquet allows two columns of one name (a flipped byte in the schema can make
    one): the column is named, not an AttributeError traceback."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    t = np.arange(5) * 0.005
    table = pa.table([pa.array(t), pa.array(np.zeros(5)), pa.array(np.ones(5))],
                     names=["t", "rate_z", "rate_z"])
    p = tmp_path / "twice.parquet"
    pq.write_table(table, p)
    for args in (["ingest", str(p), "--robot", "simbot", "--out", str(tmp_path / "o")],
                 ["inspect", str(p)]):  # inspect checks what ingest checks, in its words
        res = runner.invoke(app, args)
        assert res.exit_code == 2, res.output
        text = " ".join(res.output.split())
        assert "twice.parquet: column(s) rate_z appear more than once" in text, text


SIMBOT_TOML = ROOT / "ballbot_analysis/profiles/robots/simbot.toml"
RIDER_TOML = ROOT / "ballbot_analysis/profiles/robots/ball_rider.toml"

# (id, profile file, text replaced, by, the words the message must hold)
PROFILE_MESSAGES = [
    ("wheel signs, too few", RIDER_TOML, "signs = [1, 1, 1]", "signs = [1, 1]",
     ["drive", "signs: expected 3 entries (one per wheel), found 2"]),
    ("wheel signs, not unit", RIDER_TOML, "signs = [1, 1, 1]", "signs = [1, 2, 1]",
     ["signs: expected +1 or -1 per wheel, found [1, 2, 1]"]),
    ("back-EMF on a torque drive", RIDER_TOML, "signs = [1, 1, 1]",
     'signs = [1, 1, 1]\nback_emf = "0.1 N*m*s/rad"',
     ["back_emf: a torque drive (command = 'torque') has no back-EMF"]),
    ("sensor direction not unit", SIMBOT_TOML, "direction = [1.0, 0.0, 0.0]",
     "direction = [2.0, 0.0, 0.0]", ["direction: expected a unit vector, found norm 2"]),
    ("LQR weights of the wrong shape", SIMBOT_TOML, "q = [10.0, 100.0, 1.0, 1000.0]",
     "q = [10.0, 100.0, 1.0]",
     ["controller.lqr.q", "expected 4 diagonal weights or a 4x4 matrix, found shape (3,)"]),
    ("LQR weights not positive", SIMBOT_TOML, "q = [10.0, 100.0, 1.0, 1000.0]",
     "q = [10.0, -100.0, 1.0, 1000.0]",
     ["controller.lqr.q", "expected a symmetric positive semi-definite weight"]),
    ("a map scale of zero", SIMBOT_TOML, 'field = "angular_velocity.x"',
     'field = "angular_velocity.x"\nscale = 0.0',
     ["source.map", "scale: column 'rate_x' would be all zeros"]),
    ("a map to a column that is not canonical", SIMBOT_TOML, 'column = "rate_x"',
     'column = "speed"', ["source.map", "column: 'speed' is not a canonical column"]),
    ("'not' onto a column other than enabled", SIMBOT_TOML, 'field = "angular_velocity.x"',
     'field = "angular_velocity.x"\ntransform = "not"',
     ["transform: 'not' inverts a flag and maps only to 'enabled', found column 'rate_x'"]),
    ("a quaternion transform in degrees", SIMBOT_TOML, 'transform = "quat_lean_x"',
     'transform = "quat_lean_x"\nunit = "deg"',
     ["unit: a quaternion transform gives radians, found 'deg'"]),
]


@pytest.mark.parametrize("path,old,new,words", [c[1:] for c in PROFILE_MESSAGES],
                         ids=[c[0] for c in PROFILE_MESSAGES])
def test_each_profile_message(tmp_path, path, old, new, words):
    text = path.read_text()
    assert old in text
    p = tmp_path / "robot.toml"
    p.write_text(text.replace(old, new, 1))
    res = runner.invoke(app, ["profile", "check", str(p)])
    assert res.exit_code == 2, res.output
    out = " ".join(res.output.split())
    assert "Traceback" not in out and "robot.toml" in out, out
    for w in words:
        assert w in out, f"{w!r} not in: {out}"


# library calls: (id, call, the words; none of them names a command-line option)
def _sim(**kw):
    return lambda: sim.simulate("balancing", "simbot", **{"duration": 0.1, **kw})


def _batch(**kw):
    return lambda: sim.simulate_batch(kw.pop("scenario", "balancing"), "simbot",
                                      duration=0.1, **kw)


LIBRARY_MESSAGES = [
    ("unknown scenario", lambda: sim.simulate("juggling", "simbot"),
     ["scenario 'juggling': expected one of", "station-keeping"]),
    ("negative seed", _sim(seed=-1), ["seed: expected a non-negative integer, found -1"]),
    ("zero duration", _sim(duration=0.0), ["duration (seconds)", "expected a positive"]),
    ("negative body mass", _sim(params={"m_b": -3.0}), ["params['m_b']", "-3"]),
    ("an unknown parameter", _sim(params={"m_q": 3.0}), ["params / param_scale", "m_q"]),
    ("zero scale", _sim(param_scale={"m_b": 0.0}), ["param_scale['m_b']"]),
    ("a delay past a second", _sim(actuation_delay=2.0),
     ["actuation_delay: expected 0 to 1 s, found 2.0"]),
    ("no substeps", _sim(substeps=0), ["substeps: expected an integer from 1 to 1000, found 0"]),
    ("an unknown integrator", _sim(integrator="euler"),
     ["integrator: expected 'rk4' or 'dop853', found 'euler'"]),
    ("a batch of nothing", _batch(params=[]),
     ["simulate_batch: expected at least one parameter set, found none"]),
    ("a batch with too many gain sets", _batch(size=2, gains=[{}, {}, {}]),
     ["simulate_batch: 'gains' has 3 entries, expected 2"]),
    ("a batch of a kinematic scenario", _batch(scenario="cpi-series"),
     ["scenario 'cpi-series' is kinematic; use simulate() per run"]),
]


def _identify(**kw):
    from ballbot_analysis.identify import PlanarIdentifier

    log = sim.simulate("identification", "simbot", seed=1, duration=2.0)
    return lambda: PlanarIdentifier("simbot", **kw).fit([log])


def _no_logs():
    from ballbot_analysis.identify import PlanarIdentifier

    PlanarIdentifier("simbot").fit([])


def _bayes(**kw):
    from ballbot_analysis.tuning.bayesopt import BayesOpt

    return lambda: BayesOpt(**{"names": ("kp", "kd"), "lower": [1.0, 1.0],
                               "upper": [2.0, 2.0], **kw})


def _tune(controller, evaluations):
    from ballbot_analysis.tuning import tune

    tune(_shipped("simbot"), controller, evaluations)


def _control(kind):
    from ballbot_analysis.control.runtime import control_law_from_profile

    control_law_from_profile(_shipped("simbot"), kind)


def _checks(checks):
    from ballbot_analysis.report import parse_checks

    parse_checks(checks)


def _shipped(name):
    from ballbot_analysis import profiles

    return profiles.load(name)


def _table(**cols):
    import pandas as pd

    from ballbot_analysis.schema import check_table

    return lambda: check_table(pd.DataFrame(cols), "tbl")


LIBRARY_MESSAGES += [
    ("identify: too few replicates", _identify(bootstrap=3),
     ["bootstrap: expected 50 to", "replicates, found 3"]),
    ("identify: a negative seed", _identify(seed=-2),
     ["seed: expected a whole number of at least 0, found -2"]),
    ("identify: segments too long", _identify(segment_s=500.0),
     ["segment_s: expected at most", "found 500"]),
    ("identify: a zero segment", _identify(segment_s=0.0), ["segment_s (seconds)"]),
    ("identify: noise levels of the wrong shape", _identify(sigma=[1.0, 2.0]),
     ["sigma: expected three positive noise levels", "found [1.0, 2.0]"]),
    ("identify: no logs", lambda: _no_logs(),
     ["identification: expected at least one log, found none"]),
    ("tuning: bounds of the wrong length", _bayes(lower=[1.0]),
     ["bounds: expected 2 lower and upper values"]),
    ("tuning: a negative seed", _bayes(seed=-1), ["seed: expected an integer >= 0, found -1"]),
    ("tuning: no evaluation yet", lambda: _bayes()().best(),
     ["the optimiser has no evaluations yet"]),
    ("tuning: an unknown controller", lambda: _tune("mpc", 4),
     ["controller: expected pid or lqr, found 'mpc'"]),
    ("tuning: one evaluation", lambda: _tune("pid", 1),
     ["evaluations: expected 2 to 500 gain sets, found 1"]),
    ("control: an unknown controller", lambda: _control("mpc"),
     ["controller: expected 'pid', 'lqr' or 'lqr_reduced', found 'mpc'"]),
    ("report: a malformed check", lambda: _checks(["lean<=e"]),
     ["check 'lean<=e': expected NAME<=NUMBER"]),
    ("table: no time column", _table(lean_x=[0.0]),
     ["tbl: no column 't' (every canonical log needs it)"]),
    ("table: time in text", _table(t=["a", "b"]),
     ["tbl: column 't': non-numeric cells", "expected seconds"]),
]




@pytest.mark.parametrize("call,words", [c[1:] for c in LIBRARY_MESSAGES],
                         ids=[c[0] for c in LIBRARY_MESSAGES])
def test_each_library_message(call, words):
    with pytest.raises(BallbotError) as info:
        call()
    text = str(info.value)
    for w in words:
        assert w in text, f"{w!r} not in: {text}"
    assert "option --" not in text  # the library's words, not the command line's


STATES = ["i", "t_now", "theta_x", "theta_y", "theta_z", "abort"]
EFFORT = ["i", "Tx", "Ty", "Tz"]


def _run_files(tmp: Path, states: list[str] = STATES, effort: list[str] = EFFORT,
               effort_rows: list[int] | None = None) -> None:
    n = 40
    rows = {"i": np.arange(n), "t_now": np.arange(n) * 0.005, "abort": np.zeros(n)}

    def table(cols: list[str], order: list[int]) -> str:
        lines = [" ".join(cols)]
        for k in order:
            lines.append(" ".join(repr(float(rows[c][k] if c in rows else 0.01 * k))
                                  for c in cols))
        return "\n".join(lines) + "\n"

    (tmp / "run_states.txt").write_text(table(states, list(range(n))))
    (tmp / "run_effort.txt").write_text(table(effort, effort_rows or list(range(n))[::-1]))


JOINED = 'suffix = "_states.txt"\n\n[[source.files]]\nsuffix = "_effort.txt"\njoin = "i"'


@pytest.mark.parametrize("make,main,words", [
    (lambda t: (_run_files(t), (t / "run_effort.txt").unlink()), "run_states.txt",
     ["run_effort.txt: no such file, which", "key 'source.files[0]' (suffix '_effort.txt') "
      "joins to run_states.txt"]),
    (lambda t: _run_files(t, effort=["j", "Tx", "Ty", "Tz"]), "run_states.txt",
     ["run_effort.txt: no column 'i' to join on", "columns: j, Tx, Ty, Tz"]),
    (lambda t: _run_files(t, effort_rows=[0, 1, 1, *range(3, 40)]), "run_states.txt",
     ["run_effort.txt: column 'i' repeats the value 1.0"]),
    (lambda t: _run_files(t, effort=["i", "Tx", "Ty", "Tz", "theta_x"]), "run_states.txt",
     ["run_effort.txt: columns theta_x are in run_states.txt too"]),
    (lambda t: (_run_files(t), (t / "run_states.txt").rename(t / "run.txt")), "run.txt",
     ["key 'source.suffix': the main file run.txt does not end with '_states.txt'"]),
], ids=["companion missing", "no join column", "join value twice", "a column in both",
        "main file of another name"])
def test_each_joined_files_message(tmp_path, make, main, words):
    import rob_logs

    make(tmp_path)
    prof = rob_logs.profile(tmp_path / "two.toml", source_extra=JOINED)
    res = runner.invoke(app, ["ingest", str(tmp_path / main), "--robot", str(prof), "--out",
                              str(tmp_path / "o")])
    assert res.exit_code == 2, res.output
    text = " ".join(res.output.split())
    assert "Traceback" not in text
    for w in words:
        assert w in text, f"{w!r} not in: {text}"
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("name,words", [
    ("x" * 252 + ".parquet", ["the file name is 260 bytes long; at most 255 are allowed"]),
    ("folder.parquet", ["folder.parquet: is an existing folder that is not a previous output "
                        "of this command; it is not replaced"]),
])
def test_each_output_path_message(tmp_path, name, words):
    (tmp_path / "folder.parquet").mkdir()
    out = tmp_path / name
    res = runner.invoke(app, ["simulate", "balancing", "--robot", "simbot", "--duration",
                              "0.1", "--out", str(out)])
    assert res.exit_code == 2, res.output
    text = " ".join(res.output.split())
    for w in words:
        assert w in text, f"{w!r} not in: {text}"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["folder.parquet"]


@pytest.mark.parametrize("kw,words", [
    ({"workers": 0}, ["workers: expected at least 1, found 0"]),
    ({"workers": 2, "scheduler": "tcp://127.0.0.1:9"},
     ["workers and scheduler: give one; the cluster's workers run the tasks"]),
    ({"inputs": "no_such_archive"}, ["inputs 'no_such_archive': no such folder"]),
])
def test_each_pipeline_run_message(tmp_path, monkeypatch, kw, words):
    """``pipeline.run``'s own words (the CLI adds the option: 'option --workers: ...')."""
    from ballbot_analysis import pipeline

    monkeypatch.chdir(tmp_path)
    with pytest.raises(BallbotError) as info:
        pipeline.run(ROOT / "pipelines" / "demo.toml", tmp_path / "out", **kw)
    text = str(info.value)
    for w in words:
        assert w in text, f"{w!r} not in: {text}"
    assert "option --" not in text and not (tmp_path / "out").exists()


@pytest.mark.parametrize("name, cut", [("station_keeping_simbot.mcap", 0.6),
                                       ("station_keeping_simbot.bag", 0.97),
                                       ("station_keeping_simbot.csv", None)])
def test_a_damaged_file_says_how_to_read_what_is_intact_in_python_too(tmp_path, name, cut):
    """Read from Python, a damaged file's message gives the keyword (recover=True) beside
    the command line's option, and reading it so works."""
    data = (SAMPLES / name).read_bytes()
    bad = tmp_path / name
    bad.write_bytes(data[:int(cut * len(data))] if cut else data.rstrip(b"\n"))
    if name.endswith(".csv"):
        shutil.copy(SAMPLES / f"{name}.meta.json", tmp_path / f"{name}.meta.json")
    prof = profiles.load("simbot")
    with pytest.raises(BallbotError) as err:
        read_log(bad, prof)
    assert "recover=True" in str(err.value) and "--recover" in str(err.value), err.value
    with pytest.warns(Warning):
        assert len(read_log(bad, prof, recover=True)) > 100

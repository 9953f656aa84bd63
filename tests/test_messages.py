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

from ballbot_analysis import sim
from ballbot_analysis.cli import app
from ballbot_analysis.errors import BallbotError
from ballbot_analysis.io import read_log, write_log
from ballbot_analysis.io.provenance.hashing import sha256_path

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "sample_data"
EXAMPLE = ROOT / "pipelines" / "robots" / "omniwheel_text_example.toml"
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
    res = runner.invoke(app, ["ingest", str(p), "--robot", "simbot", "--out",
                              str(tmp_path / "o")])
    assert res.exit_code == 2, res.output
    text = " ".join(res.output.split())
    assert "twice.parquet: column(s) rate_z appear more than once" in text, text

"""Every command on a table of bad inputs: exit 2 (1 for a failed fit), a message that
names the file / key / option, no traceback, nothing left at --out, inputs unchanged.
And the outputs' own safety: an --out that is an input, lies inside one, is a device,
is someone else's folder or file, is never written."""

from __future__ import annotations

import json
import os
import shutil
import sqlite3
import stat
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from ballbot_analysis import sim
from ballbot_analysis.cli import app
from ballbot_analysis.io import write_log
from ballbot_analysis.io.provenance.hashing import sha256_path

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "sample_data"
SIMBOT = ROOT / "ballbot_analysis" / "profiles" / "robots" / "simbot.toml"
runner = CliRunner()


def _tree(path: Path) -> dict[str, str]:
    """Name -> content hash of everything under ``path`` (or of the file)."""
    if not path.exists():
        return {}
    if path.is_file():
        return {path.name: sha256_path(path)}
    return {str(p.relative_to(path)): (sha256_path(p) if p.is_file() else "dir")
            for p in sorted(path.rglob("*"))}


def _check_refused(args: list[str], match: str, out: Path, inputs: list[Path],
                   code: int = 2) -> str:
    before = {str(p): _tree(p) for p in inputs}
    out_before = _tree(out)
    res = runner.invoke(app, args)
    text = res.output
    assert res.exit_code == code, text
    assert not isinstance(res.exception, Exception) or isinstance(res.exception, SystemExit), \
        f"traceback: {res.exception!r}"
    assert "Traceback" not in text
    assert match in text, text
    assert _tree(out) == out_before, f"{out} changed"
    assert inputs  # the loop below checks something
    for p in inputs:
        assert _tree(p) == before[str(p)], f"input {p} changed"
    if out.parent.exists():  # no partial / staging files left beside it
        assert not [q for q in out.parent.iterdir() if q.name.endswith(".partial")]
    return text


@pytest.fixture(scope="module")
def bad(tmp_path_factory):
    """A folder of broken inputs of every kind, made from the shipped samples."""
    d = tmp_path_factory.mktemp("bad")
    sk = SAMPLES / "station_keeping_simbot"
    f: dict[str, Path] = {}
    for suffix in (".bag", ".mcap", ".db3", ".parquet", ".csv"):
        (d / f"empty{suffix}").write_bytes(b"")
        f[f"empty{suffix}"] = d / f"empty{suffix}"
        rng = np.random.default_rng(len(suffix))
        (d / f"random{suffix}").write_bytes(rng.integers(0, 256, 4000, np.uint8).tobytes())
        f[f"random{suffix}"] = d / f"random{suffix}"
    for name in ("bag", "mcap", "csv", "parquet"):
        data = Path(f"{sk}.{name}").read_bytes()
        (d / f"cut.{name}").write_bytes(data[:len(data) * 2 // 3])
        f[f"cut.{name}"] = d / f"cut.{name}"
    # an MCAP with one flipped bit inside a chunk's compressed data
    data = bytearray(Path(f"{sk}.mcap").read_bytes())
    data[len(data) // 3] ^= 0x10
    (d / "flip.mcap").write_bytes(bytes(data))
    f["flip.mcap"] = d / "flip.mcap"
    # rosbag2 folders with broken metadata
    src = SAMPLES / "station_keeping_simbot_ros2_sqlite3"
    for name, text in (("meta_null", "rosbag2_bagfile_information: null\n"),
                       ("meta_scalar", "42\n"),
                       ("meta_topics", "rosbag2_bagfile_information:\n  relative_file_paths: "
                                       "[station_keeping_simbot_ros2_sqlite3.db3]\n"
                                       "  topics_with_message_count: [1, 2]\n"),
                       ("meta_outside", "rosbag2_bagfile_information:\n  relative_file_paths: "
                                        "[../outside.db3]\n")):
        shutil.copytree(src, d / name)
        (d / name / "metadata.yaml").write_text(text)
        f[name] = d / name
    shutil.copy(src / "station_keeping_simbot_ros2_sqlite3.db3", d / "outside.db3")
    # db3 files with NULL / text cells and an empty table
    loose = ("CREATE TABLE m2 AS SELECT * FROM messages; DROP TABLE messages; "
             "ALTER TABLE m2 RENAME TO messages; ")  # the same table without its constraints
    for name, sql in (("null.db3", loose + "UPDATE messages SET data = NULL WHERE id % 5 = 0"),
                      ("text.db3",
                       "UPDATE messages SET timestamp = 'soon' WHERE id BETWEEN 3 AND 12"),
                      ("nomsg.db3", "DELETE FROM messages")):
        shutil.copy(src / "station_keeping_simbot_ros2_sqlite3.db3", d / name)
        con = sqlite3.connect(d / name)
        con.executescript(sql)
        con.commit()
        con.close()
        f[name] = d / name
    # text logs with bad cells
    lines = Path(f"{sk}.csv").read_text().splitlines()
    head, rows = lines[0], lines[1:]
    cols = head.split(",")
    it, im = cols.index("t"), cols.index("mouse0_x")

    def edit(i_row: int, i_col: int, value: str) -> str:
        cells = rows[i_row].split(",")
        cells[i_col] = value
        return "\n".join([head, *rows[:i_row], ",".join(cells), *rows[i_row + 1:]]) + "\n"

    for name, text in (("time_text.csv", edit(5, it, "noon")),
                       ("time_back.csv", edit(5, it, "0.0")),
                       ("cell_inf.csv", edit(7, cols.index("lean_x"), "inf")),
                       ("frac_count.csv", edit(9, im, "1.5")),
                       ("huge_count.csv", edit(9, im, "1e20")),
                       ("nul.csv", "t,lean_x\n0,\x00\x00\n")):
        (d / name).write_text(text)
        f[name] = d / name
    # profiles
    (d / "latin1.toml").write_bytes(SIMBOT.read_text().replace("SIMbot", "SIMböt")
                                    .encode("latin-1", "replace"))
    (d / "binary.toml").write_bytes(bytes(range(256)))
    (d / "nan.toml").write_text(SIMBOT.read_text().replace('mass = "41.975 kg"', "mass = nan"))
    (d / "rate.toml").write_text(SIMBOT.read_text().replace('rate = "200 Hz"\ntorque_max',
                                                            'rate = "1e9 Hz"\ntorque_max'))
    (d / "bare.toml").write_text(SIMBOT.read_text().replace('elevation = "40 deg"',
                                                            "elevation = 40"))
    enc = SIMBOT.read_text().replace('type = "mouse"\nresolution_register = 0x44',
                                     'type = "encoders"\nticks_per_rev = 4096')
    enc = enc[:enc.index("[[odometry.sensors]]")] + enc[enc.index("[imu]"):]
    enc = "".join(ln for ln in enc.splitlines(keepends=True)  # a mouse key
                  if not ln.startswith("cpi_tolerance"))
    (d / "enc_sim.toml").write_text(enc)
    text = SIMBOT.read_text()
    (d / "deep.toml").write_text(text + "\n[deep]\nx = " + "[" * 3000 + "]" * 3000 + "\n")
    (d / "nest20.toml").write_text(text + "\n[deep]\nx = " + "[" * 20 + "1" + "]" * 20
                                   + "\n")
    (d / "bigint.toml").write_text(text.replace('mass = "41.975 kg"', "mass = " + "9" * 5000))
    (d / "int30.toml").write_text(text.replace("resolution_register = 0x44",
                                               "resolution_register = " + "7" * 30))
    for k in ("latin1.toml", "binary.toml", "nan.toml", "rate.toml", "bare.toml",
              "enc_sim.toml", "deep.toml", "nest20.toml", "bigint.toml", "int30.toml"):
        f[k] = d / k
    (d / "heavy.toml").write_text(text.replace('mass = "41.975 kg"', 'mass = "1e300 kg"'))
    (d / "register.toml").write_text(text.replace("resolution_register = 0x44",
                                                  "resolution_register = 0xFFFFFFFFFFFF"))
    for k in ("heavy.toml", "register.toml"):
        f[k] = d / k
    (d / "cost_huge.toml").write_text("torque = 1e308\n")
    f["cost_huge.toml"] = d / "cost_huge.toml"
    (d / "pipe_deep.toml").write_text("x = " + "[" * 3000 + "]" * 3000 + "\n")
    f["pipe_deep.toml"] = d / "pipe_deep.toml"

    # JSON inputs that are not what they claim
    (d / "list.json").write_text("[1, 2, 3]")
    (d / "latin1.json").write_bytes('{"schema": "é"}'.encode("latin-1"))
    (d / "nokey.json").write_text('{"schema": "ballbot.params/1"}')
    (d / "cal_nokey.json").write_text('{"schema": "ballbot.cpi/1"}')
    for k in ("list.json", "latin1.json", "nokey.json", "cal_nokey.json"):
        f[k] = d / k
    os.mkfifo(d / "fifo.csv")
    f["fifo.csv"] = d / "fifo.csv"
    f["sk.mcap"] = Path(f"{sk}.mcap")
    f["sk.csv"] = Path(f"{sk}.csv")
    return f


LOG_CASES = [
    ("empty.bag", "the file is empty"), ("empty.mcap", "the file is empty"),
    ("empty.db3", "the file is empty"), ("empty.parquet", "not a Parquet file"),
    ("empty.csv", "the file is empty"),
    ("random.bag", "not a ROS 1 bag"), ("random.mcap", "not a MCAP file"),
    ("random.db3", "not a rosbag2 sqlite3 file"), ("random.csv", "not a text log"),
    ("random.parquet", "not a Parquet file"),
    ("cut.bag", "--recover"), ("cut.mcap", "--recover"), ("cut.csv", "--recover"),
    ("cut.parquet", "not a readable Parquet file"),
    ("flip.mcap", "--recover"),
    ("meta_null", "rosbag2_bagfile_information"), ("meta_scalar", "rosbag2_bagfile_information"),
    ("meta_topics", "topics_with_message_count"), ("meta_outside", "outside the bag folder"),
    ("null.db3", "--recover"), ("text.db3", "--recover"),
    ("nomsg.db3", "no samples"),
    ("time_text.csv", "column 't': non-numeric value 'noon'"),
    ("time_back.csv", "time goes backwards"), ("cell_inf.csv", "column 'lean_x'"),
    ("frac_count.csv", "integer count increments"), ("huge_count.csv", "out of range"),
    ("nul.csv", "not a text log"), ("fifo.csv", "not a regular file"),
]


@pytest.mark.parametrize("name,match", LOG_CASES, ids=[c[0] for c in LOG_CASES])
@pytest.mark.parametrize("command", ["ingest", "inspect", "reconstruct", "identify", "report",
                                     "calibrate", "export"])
def test_every_command_refuses_a_bad_log(bad, tmp_path, command, name, match):
    if command == "export" and not name.endswith((".bag", ".mcap", ".db3")) \
            and not name.startswith("meta_"):
        match = ""  # export reads ROS containers only: any clear refusal naming the file
    if command == "inspect" and name == "nomsg.db3":
        pytest.skip("inspect describes a readable file's content: a db3 without messages "
                    "lists its topics with no messages")
    log = bad[name]
    out = tmp_path / "out"
    args = {"ingest": ["ingest", str(log), "--robot", "simbot", "--out", str(out)],
            "inspect": ["inspect", str(log), "--robot", "simbot"],
            "reconstruct": ["reconstruct", str(log), "--robot", "simbot", "--out",
                            str(out.with_suffix(".parquet"))],
            "identify": ["identify", str(log), "--robot", "simbot", "--out",
                         str(out.with_suffix(".json"))],
            "report": ["report", str(log), "--robot", "simbot", "--out", str(out)],
            "calibrate": ["calibrate", "yaw", str(log), "--robot", "simbot", "--out",
                          str(out.with_suffix(".json"))],
            "export": ["export", str(log), "--topic", "/imu/data", "--out",
                       str(out.with_suffix(".parquet"))]}[command]
    if command == "export" and name == "nomsg.db3":
        pytest.skip("an empty topic is a valid (empty) export")
    if name in ("meta_topics",) and command == "inspect":
        match = "topics_with_message_count"
    text = _check_refused(args, match, out, [log])
    assert str(log) in text or log.name in text


def test_a_broken_sample_fails_alone(bad, tmp_path):
    """A pipeline over the samples with one bit-flipped MCAP: that log's task fails with
    a message naming it (exit 2, no traceback), the others are written, nothing of the
    broken one is, and no input changes."""
    samples = tmp_path / "samples"
    samples.mkdir()
    for name in ("station_keeping_simbot.mcap", "station_keeping_simbot.bag",
                 "station_keeping_simbot.mcap.meta.json", "station_keeping_simbot.bag.meta.json"):
        shutil.copy(SAMPLES / name, samples / name)
    shutil.copy(bad["flip.mcap"], samples / "station_keeping_simbot.mcap")
    (tmp_path / "p.toml").write_text(
        'schema = "ballbot.pipeline/1"\nname = "p"\ninputs_root = "samples"\noutput = "out"\n'
        '[inputs.sk]\nrobot = "simbot"\nlogs = ["*.mcap", "*.bag"]\n'
        '[steps.ingest]\nstage = "ingest"\ninputs = ["sk"]\n')
    before = _tree(samples)
    res = runner.invoke(app, ["run", str(tmp_path / "p.toml"), "--workers", "1"])
    assert res.exit_code == 2 and "Traceback" not in res.output, res.output
    assert "FAILED ingest/station_keeping_simbot.mcap" in res.output
    assert (tmp_path / "out/ingest/station_keeping_simbot.bag/log.parquet").is_file()
    assert not (tmp_path / "out/ingest/station_keeping_simbot.mcap").exists()
    assert not list(tmp_path.rglob("*.partial"))
    assert _tree(samples) == before


def test_recover_reports_the_loss_in_outputs_and_stderr(bad, tmp_path):
    """--recover reads the intact chunks of a bit-flipped MCAP; stderr and every output
    say what was lost (which chunk, how many messages, which time range)."""
    import json

    out = tmp_path / "ing"
    res = runner.invoke(app, ["ingest", str(bad["flip.mcap"]), "--robot", "simbot", "--out",
                              str(out), "--recover"])
    assert res.exit_code == 0, res.output
    assert "data lost" in res.output and "damaged chunk" in res.output
    man = json.loads((out / "manifest.json").read_text())
    lost = man["inputs"][0]["lost"]["damaged_chunks"]
    assert lost and lost[0]["messages"] and lost[0]["end_ns"] > lost[0]["start_ns"]
    assert "CRC" in lost[0]["error"] or "decompress" in lost[0]["error"]
    res = runner.invoke(app, ["reconstruct", str(bad["flip.mcap"]), "--robot", "simbot",
                              "--out", str(tmp_path / "t.parquet"), "--recover"])
    assert res.exit_code == 0, res.output
    assert "data lost" in res.output
    traj = json.loads((tmp_path / "t.json").read_text())
    assert traj["manifest"]["inputs"][0]["lost"]["damaged_chunks"] == lost


PROFILE_CASES = [("deep.toml", "nested thousands of levels deep"),
                 ("nest20.toml", "key 'deep.x[0][0]"),
                 ("bigint.toml", "an integer of thousands of digits"),
                 ("int30.toml", "key 'odometry.resolution_register': the integer has 30"),
                 ("heavy.toml", "key 'body.mass': Input should be less than or equal to "
                                "10000"),
                 ("register.toml", "key 'odometry.resolution_register': Input should be less "
                                   "than or equal to 65535"),
                 ("latin1.toml", "not UTF-8"), ("binary.toml", "not UTF-8"),
                 ("nan.toml", "key 'body.mass'"), ("rate.toml", "key 'controller.rate'"),
                 ("bare.toml", "key 'drive.elevation': expected a quantity with a unit"),
                 ("enc_sim.toml", "wheel encoders need omniwheels")]


@pytest.mark.parametrize("name,match", PROFILE_CASES, ids=[c[0] for c in PROFILE_CASES])
@pytest.mark.parametrize("command", ["check", "show", "simulate", "ingest", "tune",
                                     "validate-model"])
def test_bad_profiles_are_refused_on_load(bad, tmp_path, command, name, match):
    prof = bad[name]
    out = tmp_path / "o.parquet"
    args = {"check": ["profile", "check", str(prof)], "show": ["profile", "show", str(prof)],
            "simulate": ["simulate", "balancing", "--robot", str(prof), "--out", str(out)],
            "ingest": ["ingest", str(bad["sk.csv"]), "--robot", str(prof), "--out",
                       str(tmp_path / "ing")],
            "tune": ["tune", "--robot", str(prof), "--trials", "2", "--out", str(out)],
            "validate-model": ["validate-model", "--robot", str(prof), "--out",
                               str(out)]}[command]
    _check_refused(args, match, out, [prof])


JSON_CASES = [("list.json", "expected a JSON object, found a list"),
              ("latin1.json", "not UTF-8"), ("nokey.json", "malformed"),
              ("cal_nokey.json", "missing or has a bad key")]


@pytest.mark.parametrize("name,match", JSON_CASES, ids=[c[0] for c in JSON_CASES])
def test_bad_json_inputs(bad, tmp_path, name, match):
    js = bad[name]
    opt = "--calibration" if name.startswith(("cal_", "list", "latin1")) else "--params"
    for command in (["report", str(bad["sk.mcap"]), "--robot", "simbot", "--out",
                     str(tmp_path / "rep"), "--no-sim", opt, str(js)],
                    ["reconstruct", str(bad["sk.mcap"]), "--robot", "simbot", "--out",
                     str(tmp_path / "t.parquet"), "--calibration", str(js)]):
        if command[0] == "reconstruct" and opt == "--params":
            continue
        _check_refused(command, match, tmp_path / "rep", [js, bad["sk.mcap"]])


OPTION_CASES = [
    (["simulate", "balancing", "--out", "{o}.csv", "--duration", "nan"], "finite"),
    (["simulate", "balancing", "--out", "{o}.csv", "--duration", "1e9"], "memory"),
    (["simulate", "balancing", "--out", "{o}.csv", "--seed", "-1"], "--seed"),
    (["simulate", "balancing", "--out", "{o}.csv", "--controller", "foo"], "--controller"),
    (["simulate", "balancing", "--out", "{o}.bag", "--format", "csv"], "disagree"),
    (["simulate", "balancing", "--out", "{o}.csv", "--param-scale", "m_b=nan"], "m_b"),
    (["simulate", "balancing", "--out", "{o}.csv", "--param", "l_b=-1"],
     "option --param: params['l_b']: expected a positive number, found -1"),
    (["simulate", "balancing", "--out", "{o}.csv", "--duration", "0"],
     "option --duration: duration (seconds): expected a positive number, found 0"),
    (["report", "{sk}", "--robot", "simbot", "--out", "{o}", "--check", "lean_max_deg<=e"],
     "--check"),
    (["report", "{sk}", "--robot", "simbot", "--out", "{o}", "--kind", "dance"], "--kind"),
    (["identify", "{sk}", "--robot", "simbot", "--out", "{o}.json", "--segment", "inf"],
     "option --segment: segment_s (seconds): expected a finite number, found inf"),
    (["identify", "{sk}", "--robot", "simbot", "--out", "{o}.json", "--bootstrap",
      "100000000"], "--bootstrap"),
    (["identify", "{sk}", "--robot", "simbot", "--out", "{o}.txt"], "expected a .json"),
    (["calibrate", "cpi", "{sk}", "--robot", "simbot", "--out", "{o}.json",
      "--ref-distance", "0.3", "--stopper-spacing", "0.5", "--offset", "0.1"], "conflict"),
    (["calibrate", "cpi", "{sk}", "--robot", "simbot", "--out", "{o}.json",
      "--stopper-spacing", "0.1", "--offset", "0.1"], "positive length"),
    (["calibrate", "cpi", "{sk}", "--robot", "simbot", "--out", "{o}.json",
      "--ref-distance", "nan"], "--ref-distance"),
    (["calibrate", "cpi", "{sk}", "--robot", "simbot", "--out", "{o}.json", "--method", "l2"],
     "--method"),
    (["tune", "--robot", "simbot", "--out", "{o}", "--trials", "1"], "--trials"),
    (["tune", "--robot", "simbot", "--out", "{o}", "--seed", "-3"], "--seed"),
    (["tune", "--robot", "simbot", "--out", "{o}", "--controller", "mpc"], "--controller"),
    (["tune", "--robot", "simbot", "--out", "{o}", "--cost", "{sk}"], "not a readable TOML"),
    (["tune", "--robot", "simbot", "--out", "{o}", "--cost", "{cost_huge}"],
     "key 'torque': expected a number from 0 to 1e+09"),
    (["run", "{pipe_deep}", "--out", "{o}"], "nested thousands of levels deep"),
    (["simulate", "cpi-series", "--out", "{o}.csv", "--set", "ref_distance=abc"],
     "option 'ref_distance': expected a number, found 'abc'"),
    (["simulate", "cpi-series", "--out", "{o}.csv", "--set", "strokes=0"],
     "option 'strokes': expected a whole number of at least 1"),
    (["identify", "{sk}", "--robot", "simbot", "--out", "{o}.json", "--seed", "-1"],
     "--seed"),
    (["simulate", "station-keeping", "--out", "{o}.csv", "--duration", "3", "--push",
      "t=1,duration=-1,force=10"], "'duration' = -1 s; expected a positive duration"),
    (["simulate", "station-keeping", "--out", "{o}.csv", "--duration", "3", "--push",
      "t=-1,duration=1,force=10"], "'t' = -1 s; a push starts at 0 s or later"),
    (["simulate", "station-keeping", "--out", "{o}.csv", "--duration", "3", "--push",
      "t=1,duration=1,force=10,height=-0.5"], "at or above the ball's centre"),
    (["simulate", "station-keeping", "--out", "{o}.csv", "--duration", "3", "--push",
      "t=9,duration=1,force=10"], "after the run ends (3 s): it would never act"),
    (["calibrate", "yaw", "{bal}", "--robot", "simbot", "--out", "{o}.json"],
     "a yaw calibration needs turns on the spot of at least 30°"),
    (["tune", "--robot", "simbot", "--out", "{o}", "--tell", "{sk}"], "run --ask first"),
    (["validate-model", "--robot", "simbot", "--out", "{o}", "--duration-scale", "nan"],
     "--duration-scale"),
    (["validate-model", "--robot", "simbot", "--out", "{o}", "--controller", "x"],
     "--controller"),
]


@pytest.mark.parametrize("args,match", OPTION_CASES, ids=[" ".join(c[0][:2]) + f" {i}"
                                                          for i, c in enumerate(OPTION_CASES)])
def test_bad_options(bad, tmp_path, args, match):
    o = tmp_path / "out"
    args = [a.format(o=o, sk=bad["sk.mcap"], cost_huge=bad["cost_huge.toml"],
                     pipe_deep=bad["pipe_deep.toml"],
                     bal=SAMPLES / "balancing_simbot.parquet") for a in args]
    _check_refused(args, match, o, [bad["sk.mcap"]])
    for suffix in (".csv", ".bag", ".json", ".txt"):
        assert not o.with_suffix(suffix).exists()


# --------------------------------------------------------------------------- outputs
@pytest.fixture()
def log_file(tmp_path):
    src = SAMPLES / "station_keeping_simbot.mcap"
    dst = tmp_path / "in" / "run.mcap"
    dst.parent.mkdir()
    shutil.copy(src, dst)
    return dst


def test_out_onto_an_input_is_refused(log_file, tmp_path):
    for args, match in (
            (["identify", str(log_file), "--robot", "simbot", "--out",
              str(log_file.with_suffix(".json")), "--write-profile", str(SIMBOT)],
             "is the input"),
            (["ingest", str(log_file), "--robot", "simbot", "--out", str(log_file)],
             "is the input"),
            (["ingest", str(log_file), "--robot", "simbot", "--out",
              str(log_file / "inside")], "is a file, not a folder"),
            (["export", str(log_file), "--topic", "/imu/data", "--out", str(log_file)],
             "expected a .parquet or .csv"),
            (["export", str(log_file.parent), "--topic", "/imu/data", "--out",
              str(log_file.parent / "x.csv")], "is inside the input"),
    ):
        _check_refused(args, match, tmp_path / "none", [log_file, SIMBOT])
    cal = tmp_path / "cal.json"
    cal.write_text('{"schema": "ballbot.yaw/1"}')
    # reconstruct's JSON sidecar would land on the calibration given as input
    _check_refused(["reconstruct", str(log_file), "--robot", "simbot", "--calibration",
                    str(cal), "--out", str(tmp_path / "cal.parquet")], "is the input",
                   tmp_path / "cal.parquet", [log_file, cal])


def test_out_inside_an_input_rosbag2_folder_is_refused(tmp_path):
    bag = tmp_path / "bag"
    shutil.copytree(SAMPLES / "station_keeping_simbot_ros2_sqlite3", bag)
    _check_refused(["report", str(bag), "--robot", "simbot", "--no-sim", "--out",
                    str(bag / "report")], "inside the input", bag / "report", [bag])


def test_existing_folders_and_files_are_never_destroyed(tmp_path, log_file):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("years of work")
    for args in (["ingest", str(log_file), "--robot", "simbot", "--out", str(mine)],
                 ["report", str(log_file), "--robot", "simbot", "--no-sim", "--out", str(mine)],
                 ["simulate", "balancing", "--duration", "1", "--out", str(mine),
                  "--format", "ros2-sqlite3"],
                 ["reconstruct", str(log_file), "--robot", "simbot", "--out",
                  str(mine / "thesis.tex").replace(".tex", ".parquet")]):
        if args[0] == "reconstruct":
            (mine / "thesis.parquet").write_bytes(b"not mine")
        _check_refused(args, "", mine, [log_file])
    # with --overwrite, only the command's own files are written; the others stay
    res = runner.invoke(app, ["ingest", str(log_file), "--robot", "simbot", "--out", str(mine),
                              "--overwrite"])
    assert res.exit_code == 0, res.output
    assert (mine / "thesis.tex").read_text() == "years of work"
    assert (mine / "run.parquet").exists() and (mine / "manifest.json").exists()
    # a folder that is a previous output of the same command is rerun without --overwrite
    res = runner.invoke(app, ["ingest", str(log_file), "--robot", "simbot", "--out", str(mine)])
    assert res.exit_code == 0, res.output
    assert (mine / "thesis.tex").read_text() == "years of work"


@pytest.mark.skipif(os.geteuid() != 0, reason="/dev/null is only replaceable by root")
def test_dev_null_is_never_replaced():
    before = os.stat("/dev/null")
    res = runner.invoke(app, ["simulate", "balancing", "--duration", "1", "--out", "/dev/null",
                              "--format", "csv"])
    assert res.exit_code == 2 and "not a regular file" in res.output
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode) and os.stat("/dev/null").st_ino == \
        before.st_ino


def test_unwritable_targets_are_clear_errors(tmp_path, log_file):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        if os.access(ro, os.W_OK):
            pytest.skip("running with permissions that ignore a read-only folder")
        _check_refused(["reconstruct", str(log_file), "--robot", "simbot", "--out",
                        str(ro / "t.parquet")], "cannot write", ro / "t.parquet", [log_file])
    finally:
        ro.chmod(0o700)
    _check_refused(["reconstruct", str(log_file), "--robot", "simbot", "--out",
                    str(tmp_path / ("x" * 300 + ".parquet"))], "255", tmp_path / "n",
                   [log_file])
    _check_refused(["reconstruct", str(log_file), "--robot", "simbot", "--out",
                    "/proc/self/ballbot.parquet"], "/proc", tmp_path / "n", [log_file])


def test_failure_half_way_leaves_nothing(tmp_path, log_file, monkeypatch):
    """identify writes three files; a failure in the last one (the plot) leaves none."""
    from ballbot_analysis.identify import IdentificationResult

    def broken(self, ax=None):
        raise RuntimeError("disk full while plotting")

    monkeypatch.setattr(IdentificationResult, "plot", broken)
    log = write_log(__import__("ballbot_analysis").sim.simulate(
        "identification", "simbot", seed=3, duration=6.0), tmp_path / "id.parquet", "parquet")
    out = tmp_path / "res" / "params.json"
    with pytest.raises(RuntimeError):
        runner.invoke(app, ["identify", str(log), "--robot", "simbot", "--out", str(out),
                            "--bootstrap", "50", "--write-failed", "--write-profile",
                            str(tmp_path / "res" / "mine.toml")],
                      catch_exceptions=False)
    assert not (tmp_path / "res").exists()


@pytest.fixture(scope="module")
def semantic(tmp_path_factory):
    """Logs that parse but cannot be right: a lean in degrees labelled radians, counts
    that would roll the ball at 1000 m/s, torque in mN·m labelled N·m."""
    from ballbot_analysis import sim

    d = tmp_path_factory.mktemp("sem")
    base = sim.simulate("station-keeping", "simbot", seed=1, duration=3.0,
                        pushes=[{"t": 0.5, "duration": 0.5, "force": 10.0}])
    out = {}
    for name, edit in (("deg_lean", lambda c: c.assign(lean_x=np.rad2deg(c["lean_x"]) * 100)),
                       ("fast_counts", lambda c: c.assign(mouse0_x=c["mouse0_x"] * 10**5)),
                       ("mnm_torque", lambda c: c.assign(tau_x=c["tau_x"] * 1e5))):
        df = edit(base.copy())
        df.attrs = dict(base.attrs)
        out[name] = write_log(df, d / f"{name}.parquet", "parquet")
    return out


def test_impossible_values_are_named(semantic, tmp_path):
    for cmd in ("reconstruct", "report", "identify"):
        out = tmp_path / ("o.parquet" if cmd == "reconstruct" else "o.json" if cmd ==
                          "identify" else "o")
        _check_refused([cmd, str(semantic["deg_lean"]), "--robot", "simbot", "--out", str(out)],
                       "column 'lean_x'", out, [semantic["deg_lean"]])
    _check_refused(["reconstruct", str(semantic["fast_counts"]), "--robot", "simbot", "--out",
                    str(tmp_path / "t.parquet")], "m/s", tmp_path / "t.parquet",
                   [semantic["fast_counts"]])
    res = runner.invoke(app, ["ingest", str(semantic["mnm_torque"]), "--robot", "simbot",
                              "--out", str(tmp_path / "ing")])
    assert res.exit_code == 0 and "column 'tau_x' reaches" in res.output, res.output


@pytest.mark.slow
def test_no_third_party_warning_reaches_the_terminal(tmp_path):
    """With every warning switched on, stderr holds only the project's own lines: a log
    with gaps and a lean axis that is all NaN (numpy warns "All-NaN slice" on such
    columns unless the code guards them) through reconstruct, report, identify."""
    import subprocess
    import sys

    from ballbot_analysis import sim

    log = sim.simulate("identification", "simbot", seed=4, duration=8.0)
    log.loc[300:340, ["lean_x", "mouse0_x", "mouse1_x"]] = np.nan
    path = write_log(log, tmp_path / "gappy.parquet", "parquet")
    log["lean_y"] = np.nan
    import warnings

    from ballbot_analysis import profiles
    from ballbot_analysis.report import build_report

    with warnings.catch_warnings():  # the library itself leaks no numpy warning
        warnings.simplefilter("error", RuntimeWarning)
        build_report(log, profiles.load("simbot"), simulate=False)
    nan_lean = write_log(log, tmp_path / "nan_lean.parquet", "parquet")
    env = {**os.environ, "PYTHONWARNINGS": "always", "MPLBACKEND": "Agg"}
    for args in (["reconstruct", str(path), "--robot", "simbot", "--out",
                  str(tmp_path / "t.parquet")],
                 ["report", str(nan_lean), "--robot", "simbot", "--out", str(tmp_path / "r")],
                 ["identify", str(nan_lean), "--robot", "simbot", "--out",
                  str(tmp_path / "p.json"), "--bootstrap", "50"]):
        res = subprocess.run([sys.executable, "-W", "always", "-m", "ballbot_analysis", *args],
                             capture_output=True, text=True, env=env, timeout=300)
        assert res.returncode in (0, 1, 2), res.stderr
        lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
        assert all(ln.startswith(("warning: ", "error: ")) for ln in lines), res.stderr
        assert "Traceback" not in res.stderr and "RuntimeWarning" not in res.stderr
        if args[0] == "reconstruct":  # the project's own warning, once
            assert sum("ticks have no odometry" in ln for ln in lines) == 1, res.stderr
    # the report of a log whose lean_y is all NaN is still strict JSON (no bare NaN)
    import json

    def no_constants(name):
        raise AssertionError(f"metrics.json holds a bare {name}")

    metrics = json.loads((tmp_path / "r" / "metrics.json").read_text(),
                         parse_constant=no_constants)
    assert metrics["metrics"]["balancing"]["lean_y_rms_deg"] is None


def test_special_names_and_files_are_read_as_themselves(tmp_path):
    """A '%41' in a .db3 name is the name's own (not 'A'); /dev/zero is refused at once."""
    from ballbot_analysis.errors import InputError
    from ballbot_analysis.io import read_log, read_topic

    db = SAMPLES / "station_keeping_simbot_ros2_sqlite3" / \
        "station_keeping_simbot_ros2_sqlite3.db3"
    shutil.copy(db, tmp_path / "run%41.db3")
    (tmp_path / "runA.db3").write_bytes(b"SQLite format 3\x00" + bytes(200))  # a decoy
    imu = read_topic(tmp_path / "run%41.db3", "/imu/data")
    assert len(imu) == len(read_topic(db, "/imu/data"))
    with pytest.raises(InputError, match="not a regular file"):
        read_log("/dev/zero", "simbot")


def test_parameter_plot_survives_an_estimate_outside_its_interval(tmp_path):
    """A failed fit (estimate outside its own 95 % interval) used to crash the plot."""
    from ballbot_analysis.identify import IdentificationResult

    names = ("alpha", "beta", "gamma", "eps")
    est = {n: {"value": 1.0, "std": 0.1, "ci95": [1.1, 1.3]} for n in names}
    body = {"m_b": 1.0, "l_b": 1.0, "I_b": 1.0, "assumed": {}}
    checks = {"eps_over_beta": 1.0, "eps_over_beta_std": 0.1, "g_over_r_w": 1.0,
              "relative_difference": 0.0, "consistent": True}
    res = IdentificationResult.from_dict({
        "schema": "ballbot.params/1", "planes": {"x": est, "y": est}, "combined": est,
        "physical": body, "checks": checks})
    # the verdict, computed on load (the file has none), says what the plot shows
    assert not res.trustworthy and any("centres on the estimate" in r
                                       for r in res.verdict.reasons)
    fig = res.plot()
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert any("outside its interval" in t for t in labels)


def test_a_result_whose_companion_file_is_missing_or_broken_names_it(tmp_path):
    """A trajectory's table without its JSON summary, a report whose manifest beside it
    is not JSON, a trajectory table that is not Parquet: each error names the file."""
    import pandas as pd

    from ballbot_analysis.errors import BallbotError
    from ballbot_analysis.report import CheckOutcome, Report
    from ballbot_analysis.results import Trajectory

    path = pd.DataFrame({"t": [0.0, 0.1, 0.2], "x": [0.0, 0.1, 0.3], "y": [0.0, 0.0, 0.1]})
    traj = Trajectory.from_frame(path, robot="simbot", odometry="mouse")
    saved = traj.save(tmp_path / "t.parquet")
    assert Trajectory.load(saved) == traj
    (tmp_path / "t.json").unlink()
    with pytest.raises(BallbotError, match=r"t\.json"):
        Trajectory.load(saved)
    traj.save(tmp_path / "u.parquet")
    (tmp_path / "u.parquet").write_bytes(b"not parquet")
    with pytest.raises(BallbotError, match=r"u\.parquet"):
        Trajectory.load(tmp_path / "u.parquet")
    rep = Report("balancing", {"balancing": {"lean_max_deg": 0.2}}, None,
                 (CheckOutcome("lean_max_deg<=1", 0.2, True),), source="run.bag",
                 manifest={"schema": "ballbot.manifest/1", "command": "report"})
    rep.save(tmp_path / "r" / "metrics.json")
    loaded = Report.load(tmp_path / "r" / "metrics.json")
    assert loaded == rep and loaded.manifest["outputs"] == ["metrics.json", "manifest.json"]
    (tmp_path / "r" / "manifest.json").write_text("{bad")
    with pytest.raises(BallbotError, match=r"manifest\.json"):
        Report.load(tmp_path / "r" / "metrics.json")


# --------------------------------------------------------------------------- a full disk
def _fill_then_fail(path_of):
    """A writer that puts 3 MiB at the path it was given (``path_of(args)``), then finds
    the disk full, as a real one does (those bytes are what the message reports)."""
    import errno

    def full(*args, **kw):
        p = Path(path_of(args))
        p.parent.mkdir(parents=True, exist_ok=True)
        with open(p, "wb") as fh:
            fh.write(b"\0" * 3 * 2**20)
        raise OSError(errno.ENOSPC, "No space left on device")

    return full


def _parquet():
    import pyarrow.parquet as pq

    return pq, "write_table", lambda a: a[1]


def _csv():
    import pandas as pd

    return pd.DataFrame, "to_csv", lambda a: a[1]


def _files():
    return Path, "write_bytes", lambda a: a[0]


FULL_DISK_CASES = [
    # (command, where the write meets the full disk, the output named)
    (["simulate", "balancing", "--robot", "simbot", "--duration", "2", "--out", "{o}.parquet"],
     _parquet, "{o}.parquet"),
    (["simulate", "balancing", "--robot", "simbot", "--duration", "2", "--out", "{o}.csv",
      "--format", "csv"], _csv, "{o}.csv"),
    (["ingest", "{sk}", "--robot", "simbot", "--out", "{o}"], _parquet, "{o}"),
    (["reconstruct", "{sk}", "--robot", "simbot", "--out", "{o}.parquet"], _parquet,
     "{o}.parquet"),
    (["report", "{sk}", "--robot", "simbot", "--out", "{o}"], _files, "{o}"),
    (["sample-data", "--out", "{o}"], _parquet, "{o}"),
    (["identify", "{sk}", "--robot", "simbot", "--out", "{o}.json", "--bootstrap", "50",
      "--write-failed"], _files, "{o}.json"),
    (["export", "{sk}", "--topic", "/imu/data", "--out", "{o}.csv"], _csv, "{o}.csv"),
    (["profile", "copy", "simbot", "{o}.toml"], _files, "{o}.toml"),
]


@pytest.mark.parametrize("args,where,named", FULL_DISK_CASES,
                         ids=[c[0][0] + ("-" + c[0][-1] if c[0][-2] == "--format" else "")
                              for c in FULL_DISK_CASES])
def test_a_full_disk_is_a_clear_error_that_leaves_nothing(bad, tmp_path, monkeypatch, args,
                                                           where, named):
    """Every writing command meeting a full disk (an injected ENOSPC where it writes):
    exit 2, the output's own path (not the staging one), the free space and what had
    been written, nothing left behind, inputs unchanged."""
    owner, attr, path_of = where()
    monkeypatch.setattr(owner, attr, _fill_then_fail(path_of))
    o = tmp_path / "out"
    args = [a.format(o=o, sk=bad["sk.mcap"]) for a in args]
    text = _check_refused(args, "the disk is full", Path(named.format(o=o)),
                          [bad["sk.mcap"]])
    assert f"output {named.format(o=o)}:" in text and "MiB free in" in text
    assert "had written 3.0 MiB" in text
    assert ".partial" not in text
    assert [q.name for q in tmp_path.iterdir()] == []


def test_a_full_sqlite_database_is_a_clear_error(bad, tmp_path, monkeypatch):
    """sqlite says "database or disk is full" (a ROS 2 sqlite3 bag): the same message."""
    import sqlite3 as sq

    from ballbot_analysis.io.writers import ros

    def full(df, path, storage="sqlite3"):
        Path(path).mkdir(parents=True)
        (Path(path) / "bag.db3").write_bytes(b"\0" * 2**20)
        raise sq.OperationalError("database or disk is full")

    monkeypatch.setattr(ros, "write_rosbag2", full)
    o = tmp_path / "bag"
    text = _check_refused(["simulate", "balancing", "--robot", "simbot", "--duration", "2",
                           "--out", str(o), "--format", "ros2-sqlite3"], "the disk is full",
                          o, [SIMBOT])
    assert f"output {o}:" in text


def test_a_calibration_naming_a_sensor_the_robot_lacks(bad, tmp_path):
    """A CPI calibration edited to name sensor 7 of a three-sensor robot, or an axis z:
    refused naming the file and the key, before any work."""
    cal = tmp_path / "cal.json"
    res = runner.invoke(app, ["calibrate", "cpi", *(str(SAMPLES / f"cpi_series_simbot_sensor"
                                                        f"{i}.parquet") for i in range(3)),
                              "--robot", "simbot", "--ref-distance", "0.3", "--out", str(cal)])
    assert res.exit_code == 0, res.output
    data = json.loads(cal.read_text())
    for key, value, match in (("sensor", 7, "'sensors[2]'.sensor: expected a sensor of the "
                                             "robot 'simbot' (0 to 2), found 7"),
                              ("axis", "z", "'sensors[2]'.axis: expected 'x' or 'y', "
                                            "found 'z'")):
        edited = tmp_path / f"cal_{key}.json"
        data2 = json.loads(json.dumps(data))
        data2["sensors"][2][key] = value
        edited.write_text(json.dumps(data2))
        for cmd in (["reconstruct", str(bad["sk.mcap"]), "--robot", "simbot", "--out",
                     str(tmp_path / "t.parquet"), "--calibration", str(edited)],
                    ["identify", str(bad["sk.mcap"]), "--robot", "simbot", "--out",
                     str(tmp_path / "p.json"), "--calibration", str(edited)]):
            text = _check_refused(cmd, match, Path(cmd[cmd.index("--out") + 1]),
                                  [edited, bad["sk.mcap"]])
            assert str(edited) in text


# --------------------------------------------------------------------------- silent loss
@pytest.fixture(scope="module")
def long_bag(tmp_path_factory):
    """A 10-s station-keeping bag (several chunks) and its intact ingest."""
    d = tmp_path_factory.mktemp("long")
    bag = d / "sk.bag"
    res = runner.invoke(app, ["simulate", "station-keeping", "--robot", "simbot", "--duration",
                              "10", "--out", str(bag), "--format", "ros1"])
    assert res.exit_code == 0, res.output
    return bag


def test_a_flip_in_a_bags_index_is_never_read_as_fewer_messages(long_bag, tmp_path):
    """4 bytes flipped anywhere in the last 60 bytes of a ROS 1 bag (its chunk-info
    records: connection ids, message counts, lengths): refused naming what the index
    says against what the chunk holds, never exit 0 with fewer ticks, never "out of
    memory"."""
    data = long_bag.read_bytes()
    for k in range(1, 60, 4):
        d = bytearray(data)
        for i in range(4):
            d[-k - i] ^= 0xFF
        bad_bag = tmp_path / f"flip{k}.bag"
        bad_bag.write_bytes(bytes(d))
        text = _check_refused(["ingest", str(bad_bag), "--robot", "simbot", "--out",
                               str(tmp_path / f"ing{k}")], "damaged", tmp_path / f"ing{k}",
                              [bad_bag])
        assert "memory" not in text and "()" not in text
        assert "index" in text


def test_a_db3_whose_rows_name_unknown_topics_is_refused_or_reported(tmp_path):
    """10 % of a db3's rows name a topic id the topics table lacks: refused without
    --recover; with it, the rows are reported lost (per unknown id) in the manifest."""
    src = SAMPLES / "station_keeping_simbot_ros2_sqlite3" / \
        "station_keeping_simbot_ros2_sqlite3.db3"
    db = tmp_path / "orphans.db3"
    shutil.copy(src, db)
    con = sqlite3.connect(db)
    (total,) = con.execute("SELECT count(*) FROM messages").fetchone()
    con.execute("UPDATE messages SET topic_id = 99 WHERE id % 10 = 3")
    (moved,) = con.execute("SELECT count(*) FROM messages WHERE topic_id = 99").fetchone()
    con.commit()
    con.close()
    out = tmp_path / "ing"
    text = _check_refused(["ingest", str(db), "--robot", "simbot", "--out", str(out)],
                          f"{moved} of {total} rows", out, [db])
    assert "topic ids that table 'topics' does not list (99" in text
    res = runner.invoke(app, ["ingest", str(db), "--robot", "simbot", "--out", str(out),
                              "--recover"])
    assert res.exit_code == 0, res.output
    assert "data lost" in res.output
    lost = json.loads((out / "manifest.json").read_text())["inputs"][0]["lost"]
    assert lost["damaged_chunks"][0]["messages"] == {"unknown topic id 99": moved}


def test_recovered_ticks_past_a_streams_end_are_gaps_not_zeros(long_bag, tmp_path):
    """A bag cut at two thirds, read with --recover: the ticks after a topic's last
    intact message hold NaN (unknown), not zero counts or the previous torque held; the
    ticks before are the intact bag's own."""
    import pandas as pd

    data = long_bag.read_bytes()
    cut = tmp_path / "cut.bag"
    cut.write_bytes(data[:len(data) * 2 // 3])
    for name, src, extra in (("cut", cut, ["--recover"]), ("full", long_bag, [])):
        res = runner.invoke(app, ["ingest", str(src), "--robot", "simbot", "--out",
                                  str(tmp_path / name), *extra])
        assert res.exit_code == 0, res.output
    a = pd.read_parquet(next((tmp_path / "cut").glob("*.parquet")))
    b = pd.read_parquet(next((tmp_path / "full").glob("*.parquet")))
    assert 0 < len(a) < len(b) and not b.isna().any().any()
    for col in ("mouse0_x", "mouse1_x", "mouse2_x", "tau_x", "tau_y", "lean_x"):
        got, want = a[col].to_numpy(float), b[col].to_numpy(float)[:len(a)]
        known = ~np.isnan(got)
        np.testing.assert_array_equal(got[known], want[known])  # never a made-up value
        # the tail a stream lost is NaN: wherever the cut log differs from the intact one
        assert np.isnan(got[got != want]).all()
    assert a[["mouse0_x", "tau_x"]].iloc[-1].isna().all()


def test_a_plant_that_is_not_a_body_is_refused_by_tune_and_report(tmp_path):
    """An identification result whose body mass is -40 kg: tune and a re-simulating
    report refuse it naming the file, before any work (report had refused it by a
    simulator option's name, tune had tuned that plant)."""
    pj = tmp_path / "p.json"
    res = runner.invoke(app, ["identify", str(SAMPLES / "identification_simbot.parquet"),
                              "--robot", "simbot", "--out", str(pj), "--bootstrap", "50",
                              "--write-failed"])
    assert res.exit_code in (0, 1), res.output
    data = json.loads(pj.read_text())
    data["physical"]["m_b"] = -40.0
    neg = tmp_path / "neg.json"
    neg.write_text(json.dumps(data))
    for cmd, out in ((["tune", "--robot", "simbot", "--params", str(neg), "--trials", "2"],
                      tmp_path / "tune"),
                     (["report", str(SAMPLES / "balancing_simbot.parquet"), "--robot",
                       "simbot", "--params", str(neg)], tmp_path / "rep")):
        text = _check_refused([*cmd, "--out", str(out)], "not a body (m_b = -40)", out, [neg])
        assert f"option --params {neg}" in text


def test_a_tuning_state_with_a_nan_cost_is_refused(tmp_path):
    """The optimiser's state edited to hold a NaN or a negative cost: the next --ask
    refuses it naming the key (it had been accepted and written back as null)."""
    out = tmp_path / "ask"
    res = runner.invoke(app, ["tune", "--robot", "simbot", "--ask", "--out", str(out)])
    assert res.exit_code == 0, res.output
    data = json.loads((out / "state.json").read_text())
    names = data["optimiser"]["names"]
    for cost in (float("nan"), -1.0):
        data["optimiser"]["history"] = [{"params": {k: 1.0 for k in names}, "cost": cost}]
        (out / "state.json").write_text(json.dumps(data))
        _check_refused(["tune", "--robot", "simbot", "--ask", "--out", str(out)],
                       "key 'history[0]'.cost: expected a positive finite cost", out,
                       [SIMBOT])


def test_a_flipped_mcap_chunk_length_is_caught(tmp_path):
    """An MCAP chunk record's own length field is covered by no CRC; a bit flipped in it
    is refused (it disagrees with the summary's chunk index), not read past silently."""
    from mcap.reader import make_reader

    src = SAMPLES / "station_keeping_simbot.mcap"
    data = src.read_bytes()
    with open(src, "rb") as fh:
        ci = make_reader(fh).get_summary().chunk_indexes[1]
    d = bytearray(data)
    d[ci.chunk_start_offset + 1 + 6] ^= 0x40   # the record length's seventh byte
    bad_file = tmp_path / "len.mcap"
    bad_file.write_bytes(bytes(d))
    out = tmp_path / "ing"
    claimed = int.from_bytes(d[ci.chunk_start_offset + 1:ci.chunk_start_offset + 9],
                             "little") + 9
    _check_refused(["ingest", str(bad_file), "--robot", "simbot", "--out", str(out)],
                   f"the chunk record says it is {claimed} bytes long, the summary's chunk "
                   f"index {ci.chunk_length}", out, [bad_file])


def test_a_storage_file_listed_twice_is_refused_by_ingest_and_inspect(tmp_path):
    """metadata.yaml naming its storage file twice: read twice, every message would be
    doubled (inspect had crashed on the repeated stamps)."""
    src = SAMPLES / "station_keeping_simbot_ros2_sqlite3"
    bag = tmp_path / "twice"
    shutil.copytree(src, bag)
    meta = bag / "metadata.yaml"
    name = "station_keeping_simbot_ros2_sqlite3.db3"
    text = meta.read_text()
    assert f"relative_file_paths:\n  - {name}" in text
    meta.write_text(text.replace(f"relative_file_paths:\n  - {name}",
                                 f"relative_file_paths:\n  - {name}\n  - {name}"))
    for cmd in (["ingest", str(bag), "--robot", "simbot", "--out", str(tmp_path / "o")],
                ["inspect", str(bag)], ["inspect", str(bag), "--robot", "simbot"]):
        _check_refused(cmd, f"key 'relative_file_paths': lists '{name}' 2 times",
                       tmp_path / "o", [bag])


def test_inspect_describes_repeated_stamps_without_crashing():
    from ballbot_analysis.io.ingest.logs import find_gaps

    t = np.repeat(np.arange(0.0, 1.0, 0.005), 2)
    t[100:] += 0.5                      # one real gap among repeated stamps
    (gap,) = find_gaps(t)
    assert gap["missing_ticks"] == 100 and abs(gap["duration_s"] - 0.505) < 1e-9


@pytest.mark.parametrize("old,new,match", [
    ("  message_count: 4207\n  relative", "  message_count: 5000\n  relative",
     "key 'message_count' says 5000, the storage holds 4207 messages"),
    ("storage_identifier: sqlite3", "storage_identifier: mcap",
     "key 'storage_identifier' says 'mcap', the storage files are sqlite3"),
    ("serialization_format: cdr", "serialization_format: json",
     "serialization_format says 'json', the storage holds 'cdr'"),
])
def test_metadata_that_contradicts_its_storage_is_said(tmp_path, old, new, match):
    """metadata.yaml contradicting its storage: read from the storage, with a warning
    naming the key (it had been read without a word)."""
    bag = tmp_path / "bag"
    shutil.copytree(SAMPLES / "station_keeping_simbot_ros2_sqlite3", bag)
    meta = bag / "metadata.yaml"
    text = meta.read_text()
    assert old in text
    meta.write_text(text.replace(old, new, 1))
    res = runner.invoke(app, ["ingest", str(bag), "--robot", "simbot", "--out",
                              str(tmp_path / "o")])
    assert res.exit_code == 0, res.output
    assert match in res.output
    man = json.loads((tmp_path / "o" / "manifest.json").read_text())
    assert any(match in w for w in man["inputs"][0]["warnings"])


def test_the_ingest_manifest_says_what_the_data_was_checksummed_with(tmp_path):
    """Formats with checksums name them; formats without (uncompressed ROS 1, SQLite,
    text) say the data was not checksummed, and why."""
    want = {"station_keeping_simbot.mcap": "chunk CRCs",
            "station_keeping_simbot_ros2_mcap": "chunk CRCs",
            "station_keeping_simbot.bag": "none: uncompressed and lz4 ROS 1 chunks",
            "station_keeping_simbot_ros2_sqlite3": "none: SQLite has no checksums",
            "station_keeping_simbot.csv": "none: a text log carries no checksums",
            "station_keeping_simbot.parquet": "page checksums"}
    out = tmp_path / "ing"
    res = runner.invoke(app, ["ingest", *(str(SAMPLES / n) for n in want), "--robot",
                              "simbot", "--out", str(out)])
    assert res.exit_code == 0, res.output
    entries = json.loads((out / "manifest.json").read_text())["inputs"]
    assert len(entries) == len(want)
    for e in entries:
        assert e["checksums"].startswith(want[Path(e["input"]).name]), e


def _spliced(tmp_path: Path, name: str, data: bytes, at: int, new: bytes) -> Path:
    """A copy of ``data`` with ``new`` written over it at byte ``at``."""
    path = tmp_path / name
    path.write_bytes(data[:at] + new + data[at + len(new):])
    return path


def _ingest_refused(path: Path, tmp_path: Path, match: str, *extra: str) -> str:
    out = tmp_path / "ing"
    return _check_refused(["ingest", str(path), "--robot", "simbot", "--out", str(out),
                           *extra], match, out, [path])


def _mcap_summary():
    from mcap.reader import make_reader

    src = SAMPLES / "station_keeping_simbot.mcap"
    with open(src, "rb") as fh:
        return src.read_bytes(), make_reader(fh).get_summary()


@pytest.mark.parametrize("old,new,match", [
    (b"float64 theta_x", b"float74 theta_x", "has a field of type"),
    (b"float64 rot_y", b"float64 rot_z", "is not a valid type"),
])
def test_a_damaged_message_definition_is_named(tmp_path, old, new, match):
    """A flip in the summary's schema text (no CRC covers it): an unknown field type or
    two fields of one name is the file's error naming the type, not a KeyError or a
    rosbags TypesysError traceback."""
    data, _ = _mcap_summary()
    at = data.rfind(old)
    assert at > 0
    text = _ingest_refused(_spliced(tmp_path, "schema.mcap", data, at, new), tmp_path, match)
    assert "ballbot_msgs/msg/Truth" in text


def test_an_index_that_promises_other_counts_is_refused_or_reported(tmp_path):
    """The summary's statistics promise one message more than the chunks hold (a flip in
    a count no CRC covers): refused; with --recover the disagreement is in the manifest."""
    import struct

    data, s = _mcap_summary()
    cid, n = next(iter(s.statistics.channel_message_counts.items()))
    topic = s.channels[cid].topic
    key = struct.pack("<HQ", cid, n)
    at = data.find(key, data.find(struct.pack("<Q", s.statistics.message_count),
                                  len(data) // 2))
    assert at > 0
    bad_file = _spliced(tmp_path, "stats.mcap", data, at, struct.pack("<HQ", cid, n + 1))
    _ingest_refused(bad_file, tmp_path, f"topic '{topic}': the file's index promises {n + 1} "
                    f"messages, {n} were read")
    out = tmp_path / "ing"
    res = runner.invoke(app, ["ingest", str(bad_file), "--robot", "simbot", "--out", str(out),
                              "--recover"])
    assert res.exit_code == 0, res.output
    lost = json.loads((out / "manifest.json").read_text())["inputs"][0]["lost"]
    assert lost["messages_promised"] == {topic: n + 1} and lost["messages_read"] == {topic: n}


@pytest.mark.parametrize("field,match", [
    ("nsec", "disagrees with its message record"),
    ("conn", "in this chunk, its own index holds 0")])  # the chunk info's counts catch it
def test_a_bags_index_data_must_agree_with_its_message_records(long_bag, tmp_path, field,
                                                               match):
    """The index-data records after each chunk repeat every message's time and
    connection outside the chunk (and outside a bz2 chunk's CRC): a flip there would give
    a message another time or topic. It is refused naming what disagrees, and skipped
    (and reported) with --recover."""
    import struct

    from ballbot_analysis.io.containers import bag1

    data = long_bag.read_bytes()
    idx = bag1.read_index(long_bag)
    pos = idx.chunks[1][0]
    with open(long_bag, "rb") as fh:
        ci = bag1.chunk_index(fh, pos)
    cid, entries = ci.parts[0]
    e = entries[3]
    if field == "nsec":
        old = struct.pack("<III", e["sec"], e["nsec"], e["offset"])
        new = struct.pack("<III", e["sec"], e["nsec"] ^ 0x10, e["offset"])
    else:  # the index-data record's header names another connection
        old = b"conn=" + struct.pack("<I", cid)
        other = next(c for c in idx.connections if c != cid)
        new = b"conn=" + struct.pack("<I", other)
    at = data.find(old, ci.data_pos + ci.size)
    assert at > 0
    bad_bag = _spliced(tmp_path, "idx.bag", data, at, new)
    text = _ingest_refused(bad_bag, tmp_path, match)
    assert f"chunk at byte {pos}" in text
    out = tmp_path / "ing"
    res = runner.invoke(app, ["ingest", str(bad_bag), "--robot", "simbot", "--out", str(out),
                              "--recover"])
    assert res.exit_code == 0, res.output
    lost = json.loads((out / "manifest.json").read_text())["inputs"][0]["lost"]
    assert [c["offset"] for c in lost["damaged_chunks"]] == [pos]


def test_recover_names_the_damaged_chunk_that_held_all_of_a_topic(tmp_path):
    """A short MCAP (one chunk) with that chunk damaged: --recover has nothing of the
    tick topic left, and the message names the chunk it skipped (it had said only
    'no samples')."""
    from mcap.reader import make_reader

    log = sim.simulate("balancing", "simbot", seed=2, duration=0.3)
    src = tmp_path / "one.mcap"
    write_log(log, src, "mcap")
    with open(src, "rb") as fh:
        (ci,) = make_reader(fh).get_summary().chunk_indexes
    d = bytearray(src.read_bytes())
    d[ci.chunk_start_offset + ci.chunk_length - 40] ^= 0x04   # inside its records
    bad_file = tmp_path / "bad.mcap"
    bad_file.write_bytes(bytes(d))
    out = tmp_path / "ing"
    _check_refused(["ingest", str(bad_file), "--robot", "simbot", "--out", str(out),
                    "--recover"],
                   f"every message of it lay in the damaged parts that --recover skipped "
                   f"(chunk at byte {ci.chunk_start_offset})", out, [bad_file])


def test_a_summary_pointing_at_another_channels_message_index_is_refused(tmp_path):
    """A chunk index in the MCAP summary (no CRC over it) that lists channel A's message
    index for channel B would read A's messages as B's topic: refused, naming both."""
    import struct

    data, s = _mcap_summary()
    ci = s.chunk_indexes[0]
    (a, off_a), (b, off_b) = list(ci.message_index_offsets.items())[:2]
    key = struct.pack("<HQ", b, off_b)
    at = data.find(key, s.chunk_indexes[0].chunk_start_offset + ci.chunk_length)
    assert at > 0
    _ingest_refused(_spliced(tmp_path, "swap.mcap", data, at, struct.pack("<HQ", b, off_a)),
                    tmp_path, f"the message index at byte {off_a} is channel {a}'s, the "
                    f"summary lists it for channel {b}")

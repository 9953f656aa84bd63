"""The real CLI, in-process: commands, outputs, and bad input -> exit 2 with a message."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from helpers import identification_log
from typer.testing import CliRunner

from ballbot_analysis.cli import app
from ballbot_analysis.errors import ConfigError
from ballbot_analysis.io import read_csv, read_parquet

runner = CliRunner()
ROOT = Path(__file__).resolve().parents[1]


def _ok(args):
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    return res


def _fails(args, pattern):
    res = runner.invoke(app, args)
    assert res.exit_code == 2, res.output
    assert pattern in res.output
    assert "Traceback" not in res.output
    return res


def test_profile_show_list_check(tmp_path):
    out = _ok(["profile", "show", "simbot"]).output
    assert "alpha" in out and "LQR K" in out and "S⁺" in out
    data = json.loads(_ok(["profile", "show", "ball_rider", "--json"]).output)
    assert data["derived"]["controllable"] and "omniwheels" in data["derived"]
    assert "simbot" in _ok(["profile", "list"]).output
    _ok(["profile", "check", str(ROOT / "ballbot_analysis/profiles/robots/simbot.toml")])
    bad = tmp_path / "bad.toml"
    bad.write_text((ROOT / "ballbot_analysis/profiles/robots/simbot.toml").read_text().replace(
        'inertia = "0.05 kg*m^2"', 'inertia = "0.05 kg"'))
    res = _fails(["profile", "check", str(bad)], "key 'ball.inertia'")
    assert str(bad) in res.output


@pytest.mark.parametrize("fmt,name", [("csv", "a.csv"), ("parquet", "a.parquet"),
                                      ("mcap", "a.mcap"), ("ros1", "a.bag"),
                                      ("ros2-sqlite3", "r2s"), ("ros2-mcap", "r2m")])
def test_simulate_every_format(tmp_path, fmt, name):
    out = tmp_path / name
    args = ["simulate", "station-keeping", "--robot", "simbot", "--out", str(out), "--seed",
            "3", "--duration", "0.3", "--push", "t=0.1,duration=0.1,force=10,direction_deg=90"]
    if fmt.startswith("ros2"):
        args += ["--format", fmt]
    res = _ok(args)
    assert "wrote" in res.output and out.exists()
    # truth: in the file's metadata for Parquet, in a sidecar for the others
    assert Path(f"{out}.meta.json").exists() == (fmt != "parquet")
    if fmt == "csv":
        df = read_csv(out)
        assert len(df) == 61 and df.attrs["truth"]["pushes"][0]["direction_deg"] == 90.0
    if fmt == "parquet":
        assert read_parquet(out).attrs["seed"] == 3


def test_simulate_options_reach_the_simulator(tmp_path):
    out = tmp_path / "id.parquet"
    _ok(["simulate", "identification", "--out", str(out), "--duration", "0.2",
         "--param-scale", "m_b=1.25", "--set", "torque_dither=1.0", "--no-noise"])
    df = read_parquet(out)
    assert df.attrs["noise"] is False
    assert df.attrs["truth"]["excitation"]["torque_amplitude"] == 1.0
    assert df.attrs["truth"]["params"]["m_b"] == pytest.approx(1.25 * 41.975)


def test_simulate_reports_a_fall(tmp_path):
    res = runner.invoke(app, ["simulate", "fall", "--out", str(tmp_path / "f.csv")])
    assert res.exit_code == 0 and "fell at t =" in res.output


def test_simulate_bad_input(tmp_path):
    out = tmp_path / "x.csv"
    _fails(["simulate", "dance", "--out", str(out)], "'dance' is not one of")
    _fails(["simulate", "balancing", "--out", str(tmp_path / "x.txt")], "--format")
    _fails(["simulate", "balancing", "--out", str(out), "--format", "hdf5"], "--format")
    _fails(["simulate", "balancing", "--out", str(out), "--set", "oops"], "KEY=VALUE")
    _fails(["simulate", "station-keeping", "--out", str(out), "--push", "t=1"], "missing")
    _fails(["simulate", "balancing", "--robot", "nobody", "--out", str(out)], "'nobody'")
    _fails(["simulate", "balancing", "--out", str(out), "--set", "wobble=1"], "wobble")
    assert list(tmp_path.iterdir()) == []  # nothing half-written


@pytest.mark.slow
def test_demo_runs_the_pipeline_on_the_sample_data(tmp_path):
    """``ballbot demo`` is pipelines/demo.toml over the samples; every stage is compared
    with the samples' ground truth (from the simulator)."""
    from ballbot_analysis.demo import demo_pipeline, formats_agree

    assert (ROOT / "pipelines" / "demo.toml").read_bytes() == demo_pipeline().read_bytes()
    out = tmp_path / "demo"
    res = _ok(["demo", "--out", str(out), "--samples", str(ROOT / "sample_data")])
    assert "station_keeping_simbot.bag" in res.output and "CPI calibration" in res.output
    assert max(formats_agree(out).values()) < 1e-12
    assert len(formats_agree(out)) == 6
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "passed" and s["counts"]["tasks"] == 20
    by = {t["unit"]: t["metrics"] for t in s["tasks"]}
    cal = by["cpi"]
    assert max(abs(e) for e in cal["relative_error"]) < 1e-3
    assert by["reconstruct/trajectory_simbot.parquet"]["max_error_m"] < 1e-3
    assert by["ingest/fall_simbot.parquet"]["fall_time_s"] > 0
    ident = by["identify/identification_simbot.parquet"]  # 30 s: about a percent
    assert max(abs(e) for e in ident["relative_error"]) < 0.03
    assert max(abs(z) for z in ident["error_over_std"]) < 3
    assert by["report/station_keeping_simbot.bag"]["pushes_detected"] == 1
    manifest = json.loads((out / "manifest.json").read_text())
    assert len(manifest["inputs"]) == 14 and all(len(i["sha256"]) == 64
                                                 for i in manifest["inputs"])
    assert manifest["outputs"]  # the loop below checks something
    for name in manifest["outputs"]:
        assert (out / name).exists()
    assert (out / "report" / "station_keeping_simbot.bag" / "report.html").exists()
    res = _ok(["demo", "--out", str(out), "--samples", str(ROOT / "sample_data")])
    assert "(0 ran, 20 cached)" in res.output  # the second demo is instant
    _fails(["demo", "--samples", str(tmp_path / "none")], "no such folder")
    _ci_commands_run(out, tmp_path / "ci")


def _ci_commands_run(demo_out, work):
    """docs/ci.md's commands, run as written from a checkout (the pipeline and samples
    linked in; the demo's output tree restored as a CI cache would be): exit 0, the
    index and JUnit written, and a restored cache means nothing re-runs."""
    import os
    import re
    import shlex
    import shutil
    import xml.etree.ElementTree as ET

    doc = (ROOT / "docs" / "ci.md").read_text()
    block = re.search(r"<!-- ci-commands -->\s*```sh\n(.*?)```", doc, re.S).group(1)
    commands = [shlex.split(ln) for ln in block.splitlines() if ln.startswith("ballbot ")]
    assert commands
    work.mkdir()
    for name in ("pipelines", "sample_data"):
        (work / name).symlink_to(ROOT / name)
    shutil.copytree(demo_out, work / "reports" / "ci")
    old = os.getcwd()
    os.chdir(work)
    try:
        for cmd in commands:
            res = _ok(cmd[1:])
            assert "(0 ran, 20 cached)" in res.output
    finally:
        os.chdir(old)
    assert ET.parse(work / "reports/ci/junit.xml").getroot().get("failures") == "0"
    assert (work / "reports/ci/index.html").is_file()


@pytest.mark.slow
def test_sample_data_regenerates_to_the_shipped_files(tmp_path):
    """The same bytes where the machine rounds as the one that made them, the same
    content to within rounding elsewhere (:func:`helpers.assert_same_sample`)."""
    from helpers import assert_same_sample

    from ballbot_analysis.sample_data import size_of

    _ok(["sample-data", "--out", str(tmp_path / "sd")])
    shipped = ROOT / "sample_data"
    names = sorted(p.name for p in shipped.iterdir())
    assert names == sorted(p.name for p in (tmp_path / "sd").iterdir())
    for name in names:
        assert_same_sample(shipped / name, tmp_path / "sd" / name)
    assert sum(size_of(shipped / n) for n in names) < 6 * 1024 * 1024  # small: a clone stays quick


def test_ingest_inspect_export(tmp_path):
    from ballbot_analysis.io.provenance.hashing import sha256_path

    sample = ROOT / "sample_data"
    inputs = [sample / "station_keeping_simbot.mcap", sample / "station_keeping_simbot.bag",
              sample / "station_keeping_simbot_ros2_sqlite3"]
    before = [sha256_path(p) for p in inputs]
    out = tmp_path / "ing"
    _ok(["ingest", *map(str, inputs), "--robot", "simbot", "--out", str(out)])
    manifest = json.loads((out / "manifest.json").read_text())
    assert [e["sha256"] for e in manifest["inputs"]] == before
    assert manifest["robot_profile"]["name"] == "simbot"
    assert manifest["inputs"]  # the loop below checks something
    for e in manifest["inputs"]:
        assert read_parquet(out / e["output"])["mouse2_y"].dtype == "int64"
    assert [sha256_path(p) for p in inputs] == before

    res = _ok(["inspect", str(inputs[1]), "--robot", "simbot"])
    assert "/ballbot/mouse" in res.output and "ok mouse0_x" in res.output
    info = json.loads(_ok(["inspect", str(inputs[0]), "--json"]).output)
    imu = next(t for t in info["topics"] if t["topic"] == "/imu/data")
    assert imu["count_read"] == 601 and abs(imu["log_time"]["rate_hz"] - 200) < 1e-6
    assert abs(imu["stamp_to_log_offset_s"]["median"] - 0.0005) < 1e-9

    bag = ROOT / "tests/data/robot_localization/test2.bag"
    _ok(["export", str(bag), "--topic", "/imu/data", "--out", str(tmp_path / "imu.parquet")])
    df = read_parquet(tmp_path / "imu.parquet")
    assert len(df) == 3061 and "orientation_covariance[8]" in df.columns
    _ok(["export", str(bag), "--topic", "/imu/data", "--out", str(tmp_path / "imu.csv")])
    assert (tmp_path / "imu.csv").read_text().startswith("log_time_ns,header.seq")


def test_ingest_failure_leaves_nothing(tmp_path):
    bad = tmp_path / "bad.mcap"
    data = (ROOT / "sample_data" / "station_keeping_simbot.mcap").read_bytes()
    bad.write_bytes(data[: len(data) // 3])
    out = tmp_path / "ing"
    res = _fails(["ingest", str(ROOT / "sample_data" / "station_keeping_simbot.bag"), str(bad),
                  "--robot", "simbot", "--out", str(out)], "bad.mcap")
    assert "--recover" in res.output
    assert not out.exists()  # not even the first, good log's output, nor the folder
    _fails(["export", str(bad), "--topic", "/imu/data", "--out", str(tmp_path / "x.parquet")],
           "truncated")
    _fails(["inspect", str(tmp_path / "nothing.bag")], "no such file")
    _fails(["ingest", str(ROOT / "tests/data/robot_localization/test2.bag"), "--robot",
            "simbot", "--out", str(out)], "missing topic")
    assert not out.exists()
    res = _ok(["ingest", str(bad), "--robot", "simbot", "--out", str(out), "--recover"])
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["inputs"][0]["lost"]["file_bytes"] == len(data) // 3


def test_calibrate_and_reconstruct_commands(tmp_path):
    cpi = "[3300,3400,3500,3400,3450,3400]"
    runs = []
    for i in range(3):
        out = tmp_path / f"s{i}.mcap"
        _ok(["simulate", "cpi-series", "--out", str(out), "--seed", str(i), "--set",
             f"facing_sensor={i}", "--set", f"cpi_true={cpi}", "--set", "strokes=3",
             "--set", "speed=0.3"])
        runs.append(str(out))
    cal = tmp_path / "cal.json"
    res = _ok(["calibrate", "cpi", *runs, "--robot", "simbot", "--stopper-spacing", "0.5",
               "--offset", "0.1", "--out", str(cal)])
    assert "cpi_effective" in res.output
    data = json.loads(cal.read_text())
    assert data["schema"] == "ballbot.cpi/1" and data["ref_distance_m"] == pytest.approx(0.3)
    got = [s["cpi_effective"] for s in data["sensors"]]
    assert got == pytest.approx([3300, 3500, 3450], rel=2e-3)
    assert data["figures"]  # the loop below checks something
    for f in data["figures"]:
        assert (tmp_path / f).stat().st_size > 1000
    assert [len(i["sha256"]) for i in data["manifest"]["inputs"]] == [64] * 3
    turns = tmp_path / "turns.parquet"
    _ok(["simulate", "yaw-turns", "--out", str(turns), "--set", f"cpi_true={cpi}"])
    yaw = tmp_path / "yaw.json"
    _ok(["calibrate", "yaw", str(turns), "--robot", "simbot", "--out", str(yaw)])
    assert json.loads(yaw.read_text())["absolute"] is True
    # the result protocol: each calibration file loads, as its own type, and saves to the
    # same bytes (manifest and figure names included)
    from ballbot_analysis.calibration import Calibration, CpiCalibration, YawCalibration

    for path, kind in ((cal, CpiCalibration), (yaw, YawCalibration)):
        loaded = Calibration.load(path)
        assert type(loaded) is kind and loaded.manifest["command"].startswith("calibrate")
        assert loaded.save(tmp_path / f"re_{path.name}").read_bytes() == path.read_bytes()
    assert CpiCalibration.load(cal).figures == json.loads(cal.read_text())["figures"]
    with pytest.raises(ConfigError, match=r"expected ballbot\.cpi/1"):
        CpiCalibration.load(yaw)
    drive = tmp_path / "drive.bag"
    _ok(["simulate", "trajectory", "--out", str(drive), "--duration", "6", "--set",
         f"cpi_true={cpi}", "--set", "goal=[0.8,0.3]"])
    traj = tmp_path / "traj.parquet"
    _ok(["reconstruct", str(drive), "--robot", "simbot", "--calibration", str(cal),
         "--calibration", str(yaw), "--out", str(traj)])
    tr, truth = read_parquet(traj), read_csv_truth(drive)
    assert abs(tr["x"].iloc[-1] - truth["true_x"].iloc[-1]) < 2e-3
    assert (tmp_path / "traj.png").exists() and (tmp_path / "traj.json").exists()
    man = json.loads((tmp_path / "traj.json").read_text())["manifest"]
    assert [i["path"] for i in man["inputs"]] == [str(drive), str(cal), str(yaw)]
    # the trajectory's result protocol: table and summary load and save to the same bytes
    from ballbot_analysis.results import Trajectory

    loaded = Trajectory.load(traj)
    assert loaded.calibrated and loaded.manifest == man and loaded.source == str(drive)
    again = loaded.save(tmp_path / "again" / "traj.parquet")
    assert again.read_bytes() == traj.read_bytes()
    assert again.with_suffix(".json").read_bytes() == (tmp_path / "traj.json").read_bytes()
    assert loaded.to_frame().equals(tr) and loaded == Trajectory.load(again)
    with pytest.raises(ConfigError, match=r"traj\.json: key 'schema'"):
        (tmp_path / "cal_traj.parquet").write_bytes(traj.read_bytes())
        (tmp_path / "cal_traj.json").write_bytes(cal.read_bytes())
        Trajectory.load(tmp_path / "cal_traj.parquet")
    # bad input: too few series, wrong format, a calibration for another layout
    _fails(["calibrate", "cpi", runs[0], "--robot", "simbot", "--ref-distance", "0.3",
            "--out", str(tmp_path / "x.json")], "one series per sensor")
    _fails(["calibrate", "cpi", *runs, "--robot", "simbot", "--out", str(tmp_path / "x.json")],
           "--ref-distance")
    other = json.loads(cal.read_text())
    other["layout"]["n_sensors"] = 4
    (tmp_path / "other.json").write_text(json.dumps(other))
    _fails(["reconstruct", str(drive), "--robot", "simbot", "--calibration",
            str(tmp_path / "other.json"), "--out", str(tmp_path / "t2.parquet")],
           "different sensor layout")
    assert not (tmp_path / "x.json").exists() and not (tmp_path / "t2.parquet").exists()


def read_csv_truth(path):
    from ballbot_analysis.io import read_log

    return read_log(path, "simbot")


@pytest.mark.slow
def test_ingest_then_identify_and_report_on_a_log_with_gaps(tmp_path, simbot):
    """Ingest writes gaps as NaN; the Parquet it wrote goes on through identify and report
    (the canonical table accepts NaN gaps and reports them)."""
    from ballbot_analysis.io import write_log

    log = identification_log(simbot, seed=8, duration=20.0,
                       cpi_true=simbot.odometry.cpi())
    log.loc[1000:1100, ["tau_x", "lean_y"]] = np.nan
    log.loc[2000:2040, "mouse0_x"] = np.nan
    write_log(log, tmp_path / "gappy.csv", "csv")
    _ok(["ingest", str(tmp_path / "gappy.csv"), "--robot", "simbot", "--out",
         str(tmp_path / "ing")])
    man = json.loads((tmp_path / "ing" / "manifest.json").read_text())
    gaps = {g["column"] for g in man["inputs"][0]["gaps"] if "column" in g}
    assert {"tau_x", "lean_y", "mouse0_x"} <= gaps
    parquet = tmp_path / "ing" / "gappy.parquet"
    res = _ok(["identify", str(parquet), "--robot", "simbot", "--out",
               str(tmp_path / "p.json"), "--bootstrap", "200"])
    d = json.loads((tmp_path / "p.json").read_text())
    assert sum(p["segments_with_gaps_skipped"] for p in d["planes"].values()) > 0
    # a gyro: the Kalman fit by default, through the gaps (its stretches break at them)
    assert {p["method"] for p in d["planes"].values()} == {"kalman"}
    assert "fit: the Kalman predictor's" in res.output
    truth = log.attrs["truth"]["lumped"]
    for n, v in truth.items():
        assert d["combined"][n]["value"] == pytest.approx(v, rel=0.03), n
    _ok(["report", str(parquet), "--robot", "simbot", "--params", str(tmp_path / "p.json"),
         "--out", str(tmp_path / "rep")])


def test_the_command_table_is_the_commands():
    """``ballbot --help`` lists the commands from a table without importing them: each
    entry must name the command's module and the first paragraph of its own help."""
    from ballbot_analysis.cli.app import COMMANDS, load_command

    for name, (_module, first) in COMMANDS.items():
        cmd = load_command(name)
        assert cmd.name == name
        own = " ".join((cmd.help or "").split("\n\n")[0].split())
        assert own == first, f"{name}: the table says {first!r}, the command {own!r}"
    listed = _ok(["--help"]).output
    assert all(name in listed for name in COMMANDS)


HEAVY = ("pandas", "scipy", "sklearn", "matplotlib", "pyarrow", "numba", "mujoco", "numpy")


@pytest.mark.parametrize("args", [["--help"], ["--version"], ["profile", "list"]])
def test_the_quick_commands_import_no_heavy_library(args):
    """The root help, the version and the profile list start at once: nothing of pandas,
    scipy, scikit-learn, matplotlib, pyarrow, numba, MuJoCo or numpy is imported (a fresh
    interpreter, as the console script runs; typer itself loads pydantic)."""
    import subprocess
    import sys

    code = ("import sys\nfrom ballbot_analysis.cli import app\n"
            "try:\n    app(" + repr(args) + ")\nexcept SystemExit:\n    pass\n"
            f"print(sorted({{m.split('.')[0] for m in sys.modules}} & set({HEAVY!r})))")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=ROOT)
    assert res.stdout.strip().splitlines()[-1] == "[]", res.stdout[-500:]


def test_help_fits_80_columns_without_breaking_words():
    """Every command's help at 80 columns: no line wider, no metavar of choices broken
    inside it (the choices go to the help text), and a docstring paragraph is one
    paragraph (not its source lines wrapped again into orphan words)."""
    import re

    from ballbot_analysis.cli.app import COMMANDS, reflow

    runner = CliRunner()
    names = [[c] for c in COMMANDS if c not in ("calibrate", "profile")]
    names += [["calibrate", "cpi"], ["calibrate", "yaw"], ["profile", "show"]]
    for args in names:
        res = runner.invoke(app, [*args, "--help"], env={"COLUMNS": "80"})
        assert res.exit_code == 0, (args, res.output)
        for line in res.output.splitlines():
            assert len(line) <= 80, (args, line)
            assert not re.search(r"<[^>\s]*\|[^>]*$", line), (args, line)  # <a|b|... cut
    res = runner.invoke(app, ["report", "--help"], env={"COLUMNS": "80"})
    assert "episodes (the idle start" in " ".join(res.output.split())
    assert "One of: auto, balancing, station-keeping, trajectory." in " ".join(
        res.output.replace("│", " ").split())
    text = "a b\nc d\n\n  ex 1\n  ex 2\n\n- x\n- y"
    assert reflow(text) == "a b c d\n\n  ex 1\n  ex 2\n\n- x\n- y"

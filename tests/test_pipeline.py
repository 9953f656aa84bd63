"""Batch pipelines: config validation, content-hash caching, failure isolation, the
three executors giving the same bytes, and the overview files (summary, JUnit, index).

The archive is made of the shipped sample logs (synthetic, with ground truth) and a
short identification run simulated here; the truth the tests compare with comes from
the simulator's attrs, not from the code under test."""

from __future__ import annotations

import io
import json
import os
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from ballbot_analysis import sim
from ballbot_analysis.cli import app
from ballbot_analysis.io import write_log
from ballbot_analysis.io.provenance.hashing import sha256_path

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "sample_data"
runner = CliRunner()

PIPELINE = """\
schema = "ballbot.pipeline/1"
name = "lab"
inputs_root = "archive"
output = "out"

[inputs.sk]
robot = "simbot"
logs = ["sk_*.parquet"]

[inputs.cpi]
robot = "simbot"
logs = ["cpi/*.parquet"]

[inputs.id]
robot = "simbot"
logs = ["id_*.parquet"]

[steps.ingest]
stage = "ingest"
inputs = ["sk", "id"]

[steps.cpi]
stage = "calibrate-cpi"
inputs = ["cpi"]
ref_distance = "30 cm"

[steps.identify]
stage = "identify"
inputs = ["id"]
calibration = ["cpi"]
bootstrap = 60

[steps.report]
stage = "report"
inputs = ["sk"]
calibration = ["cpi"]
params = "identify"
simulate = false

[checks]
station-keeping = ["pushes_detected>=1"]
balancing = ["lean_max_deg<=5"]
"""


def _drop_table(text: str, head: str) -> str:
    """``text`` without the TOML table whose header line is ``head`` (if it has one)."""
    if not head.startswith("[") or head not in text:
        return text
    start = text.index(head)
    end = text.find("\n[", start + 1)
    return text[:start] + text[end + 1:]


def _small(simulate: bool, png: bool = False) -> str:
    """The pipeline without identification (the slowest stage), on one log; with
    ``png`` its reports write their figures as PNGs too."""
    small = _drop_table(_drop_table(PIPELINE, "[inputs.id]"), "[steps.identify]")
    return (small.replace('inputs = ["sk", "id"]', 'inputs = ["sk"]')
            .replace('params = "identify"\nsimulate = false\n',
                     ("png = true\n" if png else "")
                     + ("" if simulate else "simulate = false\n"))
            .replace('logs = ["sk_*.parquet"]', 'logs = ["sk_push.parquet"]'))


def _tree(root: Path) -> dict[str, str]:
    """Every file's hash under ``root`` but the run's log, and JUnit's without its
    ``time`` attributes (the two files with this run's times)."""
    import hashlib
    import re

    def digest(p: Path) -> str:
        if p.name == "junit.xml":
            return hashlib.sha256(re.sub(rb' time="[0-9.]+"', b"", p.read_bytes())).hexdigest()
        return sha256_path(p)

    return {p.relative_to(root).as_posix(): digest(p) for p in sorted(root.rglob("*"))
            if p.is_file() and p.name != "pipeline.log"}


@pytest.fixture(scope="module")
def archive(tmp_path_factory):
    """A lab's folder: pipeline file, archive of logs (no output yet)."""
    d = tmp_path_factory.mktemp("lab")
    a = d / "archive"
    (a / "cpi").mkdir(parents=True)
    for i in range(3):
        shutil.copy(SAMPLES / f"cpi_series_simbot_sensor{i}.parquet", a / "cpi")
    shutil.copy(SAMPLES / "station_keeping_simbot.parquet", a / "sk_push.parquet")
    shutil.copy(SAMPLES / "balancing_simbot.parquet", a / "sk_still.parquet")
    log = sim.simulate("identification", "simbot", seed=7, duration=12,
                       param_scale={"m_b": 1.1})
    write_log(log, a / "id_short.parquet", "parquet")
    (d / "lab.toml").write_text(PIPELINE, encoding="utf-8")
    return d


def _copy(archive: Path, tmp: Path) -> Path:
    dst = tmp / "lab"
    shutil.copytree(archive, dst, symlinks=True)
    return dst


def _run(args: list[str], code: int = 0):
    res = runner.invoke(app, ["run", *map(str, args)])
    assert res.exit_code == code, res.output
    assert "Traceback" not in res.output
    return res


@pytest.fixture(scope="module")
def ran(archive, tmp_path_factory):
    """The pipeline run once, in this process."""
    lab = _copy(archive, tmp_path_factory.mktemp("ran"))
    res = _run([lab / "lab.toml", "--workers", "1"])
    return lab, res


@pytest.mark.slow
def test_a_run_writes_every_stage_and_the_overview(ran):
    lab, _ = ran
    out = lab / "out"
    s = json.loads((out / "summary.json").read_text())
    assert s["schema"] == "ballbot.pipeline-summary/1" and s["status"] == "passed"
    assert s["exit_code"] == 0 and s["counts"]["tasks"] == 7 == s["counts"]["passed"]
    units = [t["unit"] for t in s["tasks"]]
    assert units == ["ingest/sk_push.parquet", "ingest/sk_still.parquet",
                     "ingest/id_short.parquet", "cpi", "identify/id_short.parquet",
                     "report/sk_push.parquet", "report/sk_still.parquet"]
    for t in s["tasks"]:
        assert t["outputs"]  # the loop below checks something
        for o in t["outputs"]:
            assert (out / t["unit"] / o).is_file(), (t["unit"], o)
        m = json.loads((out / t["unit"] / "manifest.json").read_text())
        assert len(m["cache_key"]) == 64 and m["result"]["status"] == t["status"]
        assert all(len(i["sha256"]) == 64 for i in m["inputs"])
    by = {t["unit"]: t for t in s["tasks"]}
    # against the simulator's truth
    assert max(abs(e) for e in by["cpi"]["metrics"]["relative_error"]) < 1e-3
    ident = by["identify/id_short.parquet"]["metrics"]
    assert max(abs(e) for e in ident["relative_error"]) < 0.1
    assert max(abs(z) for z in ident["error_over_std"]) < 4
    # the report used the identified constants and the calibration, and the kind's checks
    rep = by["report/sk_push.parquet"]
    assert rep["metrics"]["kind"] == "station-keeping"
    assert [c["check"] for c in rep["checks"]] == ["pushes_detected>=1"]
    assert by["report/sk_still.parquet"]["metrics"]["kind"] == "balancing"
    m = json.loads((out / "report/sk_push.parquet/metrics.json").read_text())
    assert m["kind"] == "station-keeping"
    man = json.loads((out / "report/sk_push.parquet/manifest.json").read_text())
    assert set(man["cache"]["upstream"]) == {"cpi", "identify/id_short.parquet"}
    # the root's manifest: every log's hash, the versions
    root_man = json.loads((out / "manifest.json").read_text())
    assert root_man["command"] == "pipeline" and root_man["versions"]["ballbot-analysis"]
    assert {i["path"] for i in root_man["inputs"]} == {
        "sk_push.parquet", "sk_still.parquet", "id_short.parquet",
        *(f"cpi/cpi_series_simbot_sensor{i}.parquet" for i in range(3))}
    assert "pipeline lab" in (out / "pipeline.log").read_text()


def test_junit_and_index(ran):
    lab, _ = ran
    out = lab / "out"
    tree = ET.parse(out / "junit.xml").getroot()
    assert tree.tag == "testsuites"
    cases = tree.findall(".//testcase")
    # a 'run' case per task, a case per check (2 reports, the identification verdict)
    assert len(cases) == 7 + 2 + 1 == int(tree.get("tests"))
    assert tree.get("failures") == "0" and tree.get("errors") == "0"
    assert {s.get("name") for s in tree.findall("testsuite")} == {"ingest", "cpi", "identify",
                                                                  "report"}
    # every task ran in this run: its 'run' case took time, its checks none, and the
    # suites and the whole sum their cases
    for suite in tree.findall("testsuite"):
        runs = [float(c.get("time")) for c in suite.findall("testcase[@name='run']")]
        checks = [float(c.get("time")) for c in suite.findall("testcase")
                  if c.get("name") != "run"]
        assert runs and all(t > 0 for t in runs) and all(t == 0 for t in checks)
        assert float(suite.get("time")) == pytest.approx(sum(runs), abs=0.002 * len(runs))
    assert float(tree.get("time")) == pytest.approx(
        sum(float(s.get("time")) for s in tree.findall("testsuite")), abs=0.01)
    page = (out / "index.html").read_text()
    # nothing fetched: no address but the SVG namespace the page script names its elements by
    bare = page.replace("http://www.w3.org/2000/svg", "")
    assert "http://" not in bare and "https://" not in bare and "<script src" not in page
    for link in ("report/sk_push.parquet/report.html", "report/sk_still.parquet/report.html"):
        assert f"href='{link}'" in page and (out / link).is_file()
    # the lean RMS and constants trends, interactive; the two reports compared
    assert "id='fig-trend_lean'" in page and "id='fig-trend_constants'" in page
    assert "comparison of the reports" in page and "id='fig-overlay_lean'" in page
    assert "identified constants" in page and "sortable" in page
    assert "kg·m²" in page and " N·m" in page  # the constants' units (a torque in N·m)
    assert "::after{content:' \\25B2'}" in page  # the sorted column's arrow
    assert page.count("<div class='wide'><table") == page.count("<table")


def test_the_log_table_as_csv(ran):
    import csv

    lab, _ = ran
    out = lab / "out"
    rows = list(csv.DictReader((out / "logs.csv").open(encoding="utf-8")))
    summary = json.loads((out / "summary.json").read_text())
    reports = {t["logs"][0]: t for t in summary["tasks"] if t["stage"] == "report"}
    assert sorted(r["log"] for r in rows) == sorted(
        {t["logs"][0] for t in summary["tasks"] if len(t["logs"]) == 1})
    assert "logs.csv" in (out / "index.html").read_text()
    for r in rows:
        rep = reports.get(r["log"])
        assert r["report"] == (rep["status"] if rep else "")
        for k in ("lean_x_rms_deg", "displacement_max_m"):
            want = rep["metrics"].get(k) if rep else None
            assert (r[k] == "") if want is None else float(r[k]) == want  # full precision
    root = json.loads((out / "manifest.json").read_text())
    assert root["output_sha256"]["logs.csv"] == sha256_path(out / "logs.csv")


def test_a_cached_rerun_runs_nothing_and_changes_no_byte(ran, tmp_path):
    lab, _ = ran
    before = _tree(lab / "out")
    junit = (lab / "out" / "junit.xml").read_bytes()
    res = _run([lab / "lab.toml", "--workers", "1"])
    assert "(0 ran, 7 cached)" in res.output
    assert _tree(lab / "out") == before
    assert (lab / "out" / "junit.xml").read_bytes() == junit  # its times too: not rewritten
    # the archive copied elsewhere (--inputs) and its files touched: still all cached
    moved = tmp_path / "elsewhere"
    shutil.copytree(lab / "archive", moved)
    for p in moved.rglob("*.parquet"):
        os.utime(p, (1e9, 1e9))
    res = _run([lab / "lab.toml", "--inputs", moved, "--dry-run"])
    assert "0 of 7 tasks would run" in res.output


def test_what_changed_re_runs_and_nothing_else(ran, tmp_path):
    lab = _copy(ran[0], tmp_path)
    toml = lab / "lab.toml"
    # a log's content changed: its ingest and report, nothing else
    shutil.copy(SAMPLES / "trajectory_simbot.parquet", lab / "archive" / "sk_still.parquet")
    res = _run([toml, "--dry-run"])
    lines = {ln.split()[1]: ln for ln in res.output.splitlines() if ln.startswith(
        ("ingest", "cpi", "identify", "report"))}
    assert "run" in lines["sk_still.parquet"] and "input sk_still.parquet changed" in \
        lines["sk_still.parquet"]
    assert "4 of 7 tasks would run" not in res.output and "2 of 7 tasks would run" in res.output
    assert _tree(lab / "out") == _tree(ran[0] / "out")  # a dry run writes nothing
    res = _run([toml, "--workers", "1"])
    assert "(2 ran, 5 cached)" in res.output
    s = json.loads((lab / "out" / "summary.json").read_text())
    assert {t["unit"]: t for t in s["tasks"]}["report/sk_still.parquet"]["metrics"][
        "kind"] == "trajectory"
    # an upstream step's options changed: it and every reader re-run
    toml.write_text(PIPELINE.replace('ref_distance = "30 cm"', 'ref_distance = "0.3 m"\n'
                                     'method = "l1"'))
    res = _run([toml, "--dry-run"])
    assert "4 of 7 tasks would run" in res.output
    assert "the step's options changed" in res.output and "an upstream result changed" in \
        res.output
    # a missing output is re-made; --force re-runs everything
    (lab / "out/report/sk_push.parquet/report.html").unlink()
    toml.write_text(PIPELINE)
    res = _run([toml, "--dry-run"])
    assert "output report.html is missing" in res.output and "1 of 7 tasks would run" in \
        res.output
    assert "7 of 7 tasks would run" in _run([toml, "--dry-run", "--force"]).output
    # a hand-edited manifest whose result cannot be read back is re-made, not trusted
    man = lab / "out/ingest/sk_push.parquet/manifest.json"
    m = json.loads(man.read_text())
    m["result"] = {"status": "sort of"}
    man.write_text(json.dumps(m))
    res = _run([toml, "--dry-run"])
    assert "its manifest's result is unreadable" in res.output


def test_the_cache_verifies_itself(ran, tmp_path):
    """A cached output edited by hand is re-made (the manifest holds every output's
    hash); a damaged task or root manifest is a reason to re-run, never a failure;
    --force always works; a task that fails this run loses its old folder, and the
    folder of a log no longer in the archive is removed, both listed in the summary."""
    lab = _copy(ran[0], tmp_path)
    toml, out = lab / "lab.toml", lab / "out"
    clean = _tree(ran[0] / "out")
    rep = out / "report/sk_push.parquet/report.html"
    rep.write_text(rep.read_text().replace("</body>", "tampered</body>"))
    res = _run([toml, "--dry-run"])
    assert "output report.html was changed since it was written" in res.output
    assert "1 of 7 tasks would run" in res.output
    res = _run([toml, "--workers", "1"])
    assert "(1 ran, 6 cached)" in res.output and _tree(out) == clean
    # damaged manifests: the task's, then the root's
    (out / "ingest/sk_push.parquet/manifest.json").write_text("{not json")
    (out / "manifest.json").write_bytes(b"\x00\x01")
    res = _run([toml, "--workers", "1"])
    assert "(1 ran, 6 cached)" in res.output  # the ingest whose manifest was damaged
    mended = _tree(out)
    assert set(mended) == set(clean)
    res = _run([toml, "--workers", "1", "--force"])
    assert "(7 ran, 0 cached)" in res.output
    forced = _tree(out)   # what a full run writes here (an ingest names its path)
    mine = [k for k in mended if k.startswith("ingest/sk_push.parquet/")]
    assert mine and all(forced[k] == mended[k] for k in mine)
    # a log damaged between runs: its tasks fail and their old folders go
    (lab / "archive/sk_still.parquet").write_bytes(b"PAR1 not really")
    res = _run([toml, "--workers", "1"], code=2)
    assert "removed ingest/sk_still.parquet: its task failed this run" in res.output
    assert not (out / "ingest/sk_still.parquet").exists()
    assert not (out / "report/sk_still.parquet").exists()
    # a log gone from the archive: its folders go too
    (lab / "archive/sk_still.parquet").unlink()
    _run([toml, "--workers", "1"])
    shutil.copy(SAMPLES / "balancing_simbot.parquet", lab / "archive/sk_new.parquet")
    _run([toml, "--workers", "1"])
    (lab / "archive/sk_new.parquet").unlink()
    res = _run([toml, "--workers", "1"])
    s = json.loads((out / "summary.json").read_text())
    assert {r["unit"] for r in s["removed"]} == {"ingest/sk_new.parquet",
                                                 "report/sk_new.parquet"}
    assert "no longer has this task" in s["removed"][0]["why"]
    assert not (out / "ingest/sk_new.parquet").exists()
    assert (out / "ingest/sk_push.parquet").is_dir()


def test_a_refused_scheduler_leaves_nothing(archive, tmp_path):
    lab = _copy(archive, tmp_path)
    res = runner.invoke(app, ["run", str(lab / "lab.toml"), "--scheduler",
                              "tcp://127.0.0.1:9"])
    assert res.exit_code == 2, res.output
    assert not (lab / "out").exists()


def test_one_bad_log_does_not_stop_the_others(ran, tmp_path):
    lab = _copy(ran[0], tmp_path)
    bad = lab / "archive" / "sk_broken.parquet"
    bad.write_bytes(np.random.default_rng(3).integers(0, 256, 3000, np.uint8).tobytes())
    before = bad.read_bytes()
    res = _run([lab / "lab.toml", "--workers", "1"], code=2)
    assert "sk_broken.parquet" in res.output
    s = json.loads((lab / "out" / "summary.json").read_text())
    assert s["status"] == "failed" and s["exit_code"] == 2
    fails = {f["unit"]: f for f in s["failures"]}
    assert set(fails) == {"ingest/sk_broken.parquet", "report/sk_broken.parquet"}
    assert "sk_broken.parquet" in fails["ingest/sk_broken.parquet"]["reason"]
    assert s["counts"]["passed"] == 7 and s["counts"]["failed"] == 2
    assert not (lab / "out" / "ingest" / "sk_broken.parquet").exists()  # nothing half-made
    assert not list((lab / "out").rglob("*.partial"))
    assert bad.read_bytes() == before
    tree = ET.parse(lab / "out" / "junit.xml").getroot()
    assert tree.get("errors") == "2"
    # --fail-fast: after the first failure the later steps do not run
    res = _run([lab / "lab.toml", "--workers", "1", "--fail-fast", "--force"], code=2)
    s = json.loads((lab / "out" / "summary.json").read_text())
    skipped = [t["unit"] for t in s["tasks"] if t["status"] == "skipped"]
    assert "cpi" in skipped and "report/sk_push.parquet" in skipped
    assert all("--fail-fast" in t["reason"] for t in s["tasks"] if t["status"] == "skipped")


def test_a_failed_check_exits_1_and_is_a_junit_failure(ran, tmp_path):
    lab = _copy(ran[0], tmp_path)
    (lab / "lab.toml").write_text(PIPELINE.replace('"lean_max_deg<=5"', '"lean_max_deg<=0.01"'))
    res = _run([lab / "lab.toml", "--workers", "1"], code=1)
    assert "FAIL report/sk_still.parquet: lean_max_deg<=0.01" in res.output
    assert "(2 ran, 5 cached)" in res.output  # the reports (their checks changed), no more
    tree = ET.parse(lab / "out" / "junit.xml").getroot()
    assert tree.get("failures") == "1" and tree.get("errors") == "0"
    failed = [c for c in tree.iter("testcase") if c.find("failure") is not None]
    assert failed[0].get("name") == "lean_max_deg<=0.01"
    # the file's extension is not a class for JUnit viewers, which split at the last dot
    assert failed[0].get("classname") == "lab.report.sk_still_parquet"


BAD_CONFIGS = [
    ("wobble = 1", "unknown key", "wobble"),
    ('[inputs.sk]\nrobot = "simbot"\nlogs = ["sk_*.parquet"]\nsurprise = 2', "unknown key",
     "inputs.sk.surprise"),
    ('[steps.report]\nstage = "report"\ninputs = ["nope"]', "input group 'nope'", "steps"),
    ('[steps.report]\nstage = "report"\ninputs = ["sk"]\nparams = "cpi"',
     "params 'cpi' is not an identify step", "steps"),
    ('[steps.report]\nstage = "report"\ninputs = ["sk"]\ncheck = ["lean<<1"]', "lean<<1",
     "steps"),
    ('[steps.report]\nstage = "report"\ninputs = ["sk"]\nfigures = ["lean", "wobble"]',
     "'wobble'", "steps.report.figures"),
    ('[steps.cpi]\nstage = "calibrate-cpi"\ninputs = ["cpi"]\nref_distance = 0.3',
     "bare number", "steps.cpi"),
    ('[steps.cpi]\nstage = "calibrate-cpi"\ninputs = ["cpi"]\nref_distance = "-3 cm"',
     "greater than 0", "steps.cpi.ref_distance"),
    ('[steps.cpi]\nstage = "calibrate-cpi"\ninputs = ["cpi"]\nref_distance = "3 kg"',
     "dimension", "steps.cpi.ref_distance"),
    ('[steps.id]\nstage = "identify"\ninputs = ["id"]\nbootstrap = 1e9', "bootstrap",
     "steps.id.bootstrap"),
    ('[steps.x]\nstage = "smooth"\ninputs = ["sk"]', "stage", "steps.x"),
    ('[inputs.sk]\nrobot = "simbot"\nlogs = ["nothing_*.mcap"]', "matches no log",
     "inputs.sk.logs"),
    ('[inputs.sk]\nrobot = "no_such_robot"\nlogs = ["sk_*.parquet"]', "no_such_robot",
     "inputs.sk.robot"),
]


@pytest.mark.parametrize(("extra", "match", "key"), BAD_CONFIGS)
def test_bad_configs_name_file_and_key_and_write_nothing(archive, tmp_path, extra, match, key):
    lab = _copy(archive, tmp_path)
    head = extra.split("\n", 1)[0]
    base = _drop_table(PIPELINE, head)  # the table is replaced by the bad one
    text = (extra + "\n" + base) if not head.startswith("[") else (base + "\n" + extra + "\n")
    (lab / "lab.toml").write_text(text)
    res = _run([lab / "lab.toml"], code=2)
    assert match in res.output and key in res.output and "lab.toml" in res.output, res.output
    assert not (lab / "out").exists()


@pytest.mark.parametrize("content", [b"\xff\xfe not utf-8", b"name = [unclosed", b""])
def test_unreadable_config(tmp_path, content):
    p = tmp_path / "p.toml"
    p.write_bytes(content)
    res = _run([p], code=2)
    assert "p.toml" in res.output


def test_the_output_root_is_checked_before_any_work(archive, tmp_path):
    lab = _copy(archive, tmp_path)
    other = lab / "someone_elses"
    other.mkdir()
    (other / "thesis.tex").write_text("precious")
    res = _run([lab / "lab.toml", "--out", other], code=2)
    assert "not a previous output" in res.output
    assert [p.name for p in other.iterdir()] == ["thesis.tex"]
    log = lab / "archive" / "sk_push.parquet"
    before = sha256_path(log)
    res = _run([lab / "lab.toml", "--out", log], code=2)  # a log as the output root
    assert "sk_push.parquet" in res.output and sha256_path(log) == before
    res = _run([lab / "lab.toml", "--out", log / "o"], code=2)
    assert "is a file" in res.output and sha256_path(log) == before
    _run([lab / "lab.toml", "--workers", "1", "--scheduler", "tcp://127.0.0.1:1"], code=2)


def test_outputs_inside_the_archive_are_never_read_as_logs(archive, tmp_path):
    lab = _copy(archive, tmp_path)
    (lab / "p.toml").write_text(PIPELINE.replace('logs = ["sk_*.parquet"]',
                                                 'logs = ["**/sk_*.parquet"]')
                                .replace('output = "out"', 'output = "archive/results"')
                                .replace("[steps.report]", "[steps.unused]\nstage = "
                                         '"ingest"\ninputs = ["id"]\n\n[steps.report]'))
    _run([lab / "p.toml", "--dry-run"])
    (lab / "archive" / "results" / "ingest" / "sk_push.parquet").mkdir(parents=True)
    (lab / "archive" / "results" / "ingest" / "sk_push.parquet" / "x.txt").write_text("x")
    res = _run([lab / "p.toml", "--dry-run"], code=2)  # not an output of ours yet
    assert "not a previous output" in res.output
    shutil.rmtree(lab / "archive" / "results")
    res = _run([lab / "p.toml", "--dry-run"])
    assert "8 of 8 tasks would run" in res.output


@pytest.mark.slow
def test_the_three_executors_write_the_same_bytes(archive, tmp_path):
    """In this process, two local processes and a two-worker Dask LocalCluster."""
    distributed = pytest.importorskip("distributed")
    lab = _copy(archive, tmp_path)
    # the report re-simulated, its figures as PNGs too
    (lab / "small.toml").write_text(_small(simulate=True, png=True))
    _run([lab / "small.toml", "--out", tmp_path / "one", "--workers", "1"])
    _run([lab / "small.toml", "--out", tmp_path / "two", "--workers", "2"])
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        res = _run([lab / "small.toml", "--out", tmp_path / "dask", "--scheduler",
                    cluster.scheduler_address])
    assert "Dask scheduler" in (tmp_path / "dask" / "pipeline.log").read_text()
    assert "(3 ran, 0 cached)" in res.output
    one = _tree(tmp_path / "one")
    assert len(one) > 20
    assert _tree(tmp_path / "two") == one
    assert _tree(tmp_path / "dask") == one


def test_the_bytes_do_not_depend_on_how_the_paths_are_spelled(archive, tmp_path, monkeypatch):
    """The same archive given as a relative and as an absolute path (the pipeline file,
    --inputs and --out alike) gives the same files: outputs name logs relative to the
    inputs' root; the sources inside the tables and calibrations too."""
    lab = _copy(archive, tmp_path)
    (lab / "small.toml").write_text(_small(simulate=False))
    monkeypatch.chdir(lab)
    _run(["small.toml", "--inputs", "archive", "--out", "rel", "--workers", "1"])
    monkeypatch.chdir(tmp_path)
    _run([lab.resolve() / "small.toml", "--inputs", (lab / "archive").resolve(), "--out",
          (lab / "abs").resolve(), "--workers", "1"])
    rel, ab = _tree(lab / "rel"), _tree(lab / "abs")
    assert len(rel) > 10 and rel == ab
    for p in (lab / "rel").rglob("*"):
        if p.is_file() and p.suffix in {".json", ".parquet", ".html", ".xml"}:
            assert str(tmp_path).encode() not in p.read_bytes(), p


@pytest.mark.slow
def test_dask_workers_in_another_folder_read_a_relative_inputs_root(archive, tmp_path,
                                                                     monkeypatch):
    """Workers started in a folder of their own get absolute paths: a pipeline whose
    inputs_root, file and output are all relative to the submitting process's folder
    runs on them as it does in this process, byte for byte."""
    distributed = pytest.importorskip("distributed")
    lab = _copy(archive, tmp_path)
    (lab / "small.toml").write_text(_small(simulate=False))
    elsewhere = tmp_path / "workers"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)  # the worker processes start (and stay) here
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        monkeypatch.chdir(lab)
        res = _run(["small.toml", "--out", "dask", "--scheduler", cluster.scheduler_address])
    assert "3 passed, 0 with a failed check, 0 failed" in res.output, res.output
    _run(["small.toml", "--out", "local", "--workers", "1"])
    assert _tree(lab / "dask") == _tree(lab / "local")
    assert not [p for p in elsewhere.rglob("*") if p.name in ("log.parquet", "cal.json",
                                                              "manifest.json")]


def test_a_report_step_draws_only_the_figures_it_names(archive, tmp_path):
    lab = _copy(archive, tmp_path)
    (lab / "small.toml").write_text(_small(simulate=False).replace(
        "[steps.report]\n", "[steps.report]\nfigures = []\n"))
    _run([lab / "small.toml", "--workers", "1"])
    rep = lab / "out" / "report" / "sk_push.parquet"
    assert (rep / "report.html").is_file() and not list(rep.glob("*.png"))


def test_a_failed_task_names_its_log_as_the_summary_does():
    from ballbot_analysis.pipeline.tasks import Task, named_as_shown

    t = Task(step="ingest", stage="ingest", unit="ingest/a.bag", robot="simbot",
             logs=("/data/lab/archive/a.bag", "/data/lab/archive/a.bag.x"),
             names=("a.bag", "a.bag.x"), options={})
    assert named_as_shown("/data/lab/archive/a.bag.x: truncated; "
                          "/data/lab/archive/a.bag: no topic", t) == \
        "a.bag.x: truncated; a.bag: no topic"


def test_progress_bar_on_a_terminal_and_lines_in_ci():
    import io

    from ballbot_analysis.pipeline.execute import Progress
    from ballbot_analysis.pipeline.tasks import Outcome

    for tty in (True, False):
        out, log = io.StringIO(), io.StringIO()
        p = Progress(out, log, tty=tty)
        p.start("report", "report", 4, 1)
        for i in range(4):
            p.done(f"report/log{i}", Outcome("failed" if i == 2 else "passed", seconds=0.1))
        p.finish()
        text = out.getvalue()
        if tty:
            assert "\r" in text and "ETA" in text and "4/4" in text and "1 failed" in text
            assert "report/log2: failed" in text
        else:
            lines = text.splitlines()
            assert "\r" not in text and len(lines) == 5
            assert all(ln[:4].isdigit() and ln[19] == "Z" for ln in lines)  # time stamps
        assert log.getvalue().count("\n") == 5  # the log file gets every line either way


def test_a_dead_worker_fails_its_task_not_the_run():
    from concurrent.futures import Future
    from concurrent.futures.process import BrokenProcessPool

    from ballbot_analysis.pipeline.execute import _result

    f: Future = Future()
    f.set_exception(BrokenProcessPool("A process in the process pool was terminated"))
    out = _result(f)
    assert out.status == "failed" and "worker process died" in out.reason


def test_an_output_root_that_is_the_archive_is_named_as_such(tmp_path):
    """output = the inputs' root: every log lies in the output root and is left out, so
    the message says that, not that the pattern matches no log."""
    lab = tmp_path / "lab"
    (lab / "archive").mkdir(parents=True)
    shutil.copy(SAMPLES / "balancing_simbot.parquet", lab / "archive")
    toml = lab / "p.toml"
    toml.write_text('schema = "ballbot.pipeline/1"\nname = "x"\ninputs_root = "archive"\n'
                    'output = "archive"\n\n[inputs.a]\nrobot = "simbot"\nlogs = '
                    '["*.parquet"]\n\n[steps.ingest]\nstage = "ingest"\ninputs = ["a"]\n')
    res = runner.invoke(app, ["run", str(toml), "--workers", "1"])
    assert res.exit_code == 2, res.output
    assert "is (or holds) the inputs' root" in res.output and "matches no log" not in \
        res.output
    assert sorted(p.name for p in (lab / "archive").iterdir()) == ["balancing_simbot.parquet"]


@pytest.mark.parametrize("edit,match", [
    (('inputs = ["sk", "id"]', 'inputs = ["nope"]'),
     "key 'steps.ingest': input group 'nope' is not in [inputs]"),
    (('stage = "calibrate-cpi"\n', ''), "key 'steps.cpi.stage': required key is missing"),
])
def test_pipeline_errors_never_dump_the_parsed_file(archive, tmp_path, edit, match):
    """A check of the whole pipeline, or a table without its kind, names the key; the
    message never holds the whole parsed file (it had: '(found {schema: ..., ...})')."""
    lab = _copy(archive, tmp_path)
    toml = lab / "lab.toml"
    assert edit[0] in PIPELINE
    toml.write_text(PIPELINE.replace(edit[0], edit[1], 1))
    res = runner.invoke(app, ["run", str(toml)])
    assert res.exit_code == 2, res.output
    assert match in res.output
    assert "'schema'" not in res.output and "ballbot.pipeline/1" not in res.output
    assert len(res.output) < 400




@pytest.fixture(scope="module")
def fuzz_lab(archive, tmp_path_factory):
    """The archive with one station-keeping log, run once; its tree kept aside."""
    lab = tmp_path_factory.mktemp("fuzz") / "lab"
    shutil.copytree(archive, lab)
    (lab / "fuzz.toml").write_text(_small(simulate=False), encoding="utf-8")
    _run([lab / "fuzz.toml", "--workers", "1"])
    shutil.copytree(lab / "out", lab.parent / "pristine")
    return lab, _tree(lab / "out")


def _damage_tree(out: Path, pick: int, how: str, where: float) -> str:
    files = sorted(p for p in out.rglob("*") if p.is_file() and p.name != "pipeline.log")
    path = files[pick % len(files)]
    data = bytearray(path.read_bytes())
    i = min(int(where * len(data)), max(len(data) - 1, 0))
    if how == "flip" and data:
        data[i] ^= 0x20
        path.write_bytes(bytes(data))
    elif how == "truncate":
        path.write_bytes(bytes(data[:i]))
    elif how == "empty":
        path.write_bytes(b"")
    elif how == "delete":
        path.unlink()
    elif how == "delete-folder":
        shutil.rmtree(path.parent)
    return f"{how} {path.relative_to(out)} at {i}"


@pytest.mark.slow
@settings(max_examples=12, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.integers(0, 10_000), st.sampled_from(["flip", "truncate", "empty", "delete",
                                                 "delete-folder"]), st.floats(0.0, 1.0))
def test_any_damage_to_the_output_tree_is_mended_by_a_rerun(fuzz_lab, pick, how, where):
    """Random damage to one file (or its folder) of a finished run's tree, then a plain
    rerun: the rerun succeeds and gives the clean run's tree, byte for byte."""
    lab, clean = fuzz_lab
    out = lab / "out"
    shutil.rmtree(out)
    shutil.copytree(lab.parent / "pristine", out)  # the same path: the same bytes
    what = _damage_tree(out, pick, how, where)
    res = runner.invoke(app, ["run", str(lab / "fuzz.toml"), "--workers", "1"])
    assert res.exit_code == 0, f"{what}: {res.output}"
    assert "Traceback" not in res.output
    assert _tree(out) == clean, what


def test_the_run_result_is_a_table_and_cannot_be_changed(archive, tmp_path):
    """``pipeline.run`` returns a frozen result; its table has a row per task with how
    it went in this run (ran and why, or cached), as a notebook shows it."""
    import dataclasses

    from ballbot_analysis import pipeline

    lab = _copy(archive, tmp_path)
    (lab / "small.toml").write_text(_small(simulate=False))
    first = pipeline.run(lab / "small.toml", workers=1, stream=io.StringIO())
    again = pipeline.run(lab / "small.toml", workers=1, stream=io.StringIO())
    with pytest.raises(dataclasses.FrozenInstanceError):
        first.root = tmp_path  # type: ignore[misc]
    frame = first.to_frame()
    assert list(frame["unit"]) == [t["unit"] for t in first.summary["tasks"]]
    assert set(frame["status"]) == {"passed"} and "no previous output" in set(frame["ran"])
    assert set(again.to_frame()["ran"]) == {"cached"}
    rep = frame[frame["step"] == "report"].iloc[0]
    want = next(t for t in first.summary["tasks"] if t["step"] == "report")["metrics"]
    assert rep["lean_max_deg"] == want["lean_max_deg"]
    page = first._repr_html_()
    assert page.startswith("<p><b>RunResult: pipeline lab, passed") and "<table" in page

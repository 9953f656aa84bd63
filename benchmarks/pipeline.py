"""A lab's archive through the full pipeline: 1 and 2 local workers, a 2-worker Dask
LocalCluster, a cached re-run; against the obvious baseline, one ``ballbot`` command
per log and stage from a shell loop.

    python benchmarks/pipeline.py [--logs 100] [--baseline-logs 5] [--work DIR]

The archive: N synthetic identification runs (8 s at 200 Hz of multisine torque on the
balancing robot, the body varied from log to log, alternately MCAP and Parquet) and
three CPI series. Steps:
ingest every log, one CPI calibration, then per log reconstruct, identify (bootstrap
200) and a report re-simulated with that log's identified constants. The three runs'
output trees are compared file by file (they must be identical). The baseline runs
``ballbot ingest``, ``reconstruct``, ``identify`` and ``report`` per log as separate
processes on the first ``--baseline-logs`` logs; its time is scaled to N.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

PIPELINE = """\
schema = "ballbot.pipeline/1"
name = "bench"
inputs_root = "archive"
output = "out"

[inputs.runs]
robot = "simbot"
logs = ["run_*"]

[inputs.cpi]
robot = "simbot"
logs = ["cpi/*.parquet"]

[steps.ingest]
stage = "ingest"
inputs = ["runs"]

[steps.cpi]
stage = "calibrate-cpi"
inputs = ["cpi"]
ref_distance = "0.3 m"

[steps.reconstruct]
stage = "reconstruct"
inputs = ["runs"]
calibration = ["cpi"]

[steps.identify]
stage = "identify"
inputs = ["runs"]
calibration = ["cpi"]
bootstrap = 200

[steps.report]
stage = "report"
inputs = ["runs"]
calibration = ["cpi"]
params = "identify"

[checks]
balancing = ["lean_max_deg<=5"]
"""


def make_archive(work: Path, n: int) -> None:
    import numpy as np

    from ballbot_analysis import profiles, sim
    from ballbot_analysis.io import write_log

    a = work / "archive"
    (a / "cpi").mkdir(parents=True)
    simbot = profiles.load("simbot")
    for i in range(3):
        df = sim.simulate("cpi-series", simbot, seed=200 + i, facing_sensor=i)
        write_log(df, a / "cpi" / f"s{i}.parquet", "parquet")
    rng = np.random.default_rng(0)
    for i in range(n):
        scale = {k: float(rng.uniform(0.85, 1.15)) for k in ("m_b", "I_b")}
        df = sim.simulate("identification", simbot, seed=1000 + i, duration=8.0,
                          param_scale=scale)
        fmt = "mcap" if i % 2 else "parquet"
        write_log(df, a / f"run_{i:03d}.{fmt}", fmt)
    (work / "bench.toml").write_text(PIPELINE, encoding="utf-8")


def tree(root: Path) -> dict[str, str]:
    from ballbot_analysis.io.provenance.hashing import sha256_path

    return {p.relative_to(root).as_posix(): sha256_path(p) for p in sorted(root.rglob("*"))
            if p.is_file() and p.name != "pipeline.log"}


def timed_run(work: Path, out: str, **kw: object) -> float:
    import io

    from ballbot_analysis.pipeline import run

    t0 = time.perf_counter()
    res = run(work / "bench.toml", work / out, stream=io.StringIO(), **kw)  # type: ignore[arg-type]
    dt = time.perf_counter() - t0
    c = res.summary["counts"]
    print(f"  {out:<10} {dt:8.1f} s  ran {res.ran:4d}  passed {c['passed']}  "
          f"check-failed {c['check-failed']}  failed {c['failed']}", flush=True)
    return dt


def baseline(work: Path, k: int) -> tuple[float, float]:
    """One process per command, per log: what a shell loop over the archive does.
    Returns the calibration's time and the mean time per log."""
    exe = str(Path(sys.executable).with_name("ballbot"))
    a, b = work / "archive", work / "baseline"
    b.mkdir()
    logs = sorted(a.glob("run_*"))[:k]

    def sh(*args: str) -> None:
        subprocess.run([exe, *args], check=False, capture_output=True)

    t0 = time.perf_counter()
    cpis = [str(p) for p in sorted((a / "cpi").glob("*.parquet"))]
    sh("calibrate", "cpi", *cpis, "--robot", "simbot", "--ref-distance", "0.3",
       "--out", str(b / "cal.json"))
    t_cal = time.perf_counter() - t0
    t0 = time.perf_counter()
    for p in logs:
        s = p.name.replace(".", "_")
        sh("ingest", str(p), "--robot", "simbot", "--out", str(b / s / "ingest"))
        sh("reconstruct", str(p), "--robot", "simbot", "--calibration", str(b / "cal.json"),
           "--out", str(b / s / "traj.parquet"))
        sh("identify", str(p), "--robot", "simbot", "--calibration", str(b / "cal.json"),
           "--bootstrap", "200", "--write-failed", "--out", str(b / s / "params.json"))
        sh("report", str(p), "--robot", "simbot", "--calibration", str(b / "cal.json"),
           "--params", str(b / s / "params.json"), "--out", str(b / s / "report"))
    return t_cal, (time.perf_counter() - t0) / len(logs)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--logs", type=int, default=100)
    ap.add_argument("--baseline-logs", type=int, default=5)
    ap.add_argument("--work", type=Path, default=None)
    args = ap.parse_args()
    work = args.work or Path(tempfile.mkdtemp(prefix="ballbot-bench-"))
    n = args.logs
    print(f"archive: {n} logs + 3 CPI series in {work}", flush=True)
    make_archive(work, n)
    print("runs:", flush=True)
    t1 = timed_run(work, "one", workers=1)
    t_cached = timed_run(work, "one", workers=1)
    t2 = timed_run(work, "two", workers=2)
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        t_dask = timed_run(work, "dask", scheduler=cluster.scheduler_address)
    same = tree(work / "one") == tree(work / "two") == tree(work / "dask")
    print(f"outputs identical in the three modes: {same} ({len(tree(work / 'one'))} files)")
    t_cal, per_log = baseline(work, args.baseline_logs)
    t_base = t_cal + per_log * n
    print(f"\n{'run':<34}{'wall':>10}{'vs 1 worker':>14}")
    print(f"{'1 worker (in process)':<34}{t1:9.1f}s{1.0:13.2f}x")
    print(f"{'2 local processes':<34}{t2:9.1f}s{t1 / t2:13.2f}x")
    print(f"{'Dask LocalCluster, 2 workers':<34}{t_dask:9.1f}s{t1 / t_dask:13.2f}x")
    print(f"{'cached re-run':<34}{t_cached:9.1f}s   {t_cached / t1:.2%} of the first run "
          f"(goal < 2 %)")
    print(f"{'baseline: a ballbot command per':<34}{t_base:9.1f}s   (scaled from "
          f"{args.baseline_logs} logs)")
    print(f"{'  log and stage, one process each':<34}{'':>10}  pipeline (2 processes) "
          f"{t_base / t2:.2f}x faster")
    if args.work is None:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()

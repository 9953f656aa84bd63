"""A report's end-to-end wall time (a fresh ``ballbot report`` process, as a user or a
batch job runs it) on the shipped sample logs: the default page with interactive figures,
no figures at all (the batch fast path), and the baseline, every figure rendered to a
PNG by matplotlib (what every report did before, and what ``--png`` still does).

Each case runs ``--repeat`` times; the median is printed, with the baseline's ratio.

    python benchmarks/report_time.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LOGS = ("station_keeping_simbot.mcap", "station_keeping_simbot.parquet",
        "balancing_simbot.parquet", "trajectory_simbot.parquet")
CASES = {"interactive": [], "no figures": ["--figures", "none"], "PNG (baseline)": ["--png"]}


def _median_s(log: Path, extra: list[str], repeat: int) -> float:
    times = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(repeat):
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "ballbot_analysis", "report", str(log),
                            "--robot", "simbot", "--out", f"{tmp}/r{i}", *extra],
                           check=True, capture_output=True)
            times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    floor = statistics.median(
        [_timed([sys.executable, "-c", "pass"]) for _ in range(args.repeat)])
    print(f"python -c pass: {floor:.2f} s")
    for name in LOGS:
        t = {case: _median_s(ROOT / "sample_data" / name, extra, args.repeat)
             for case, extra in CASES.items()}
        print(f"{name:32s} " + ", ".join(f"{c} {v:.2f} s" for c, v in t.items())
              + f"; baseline / interactive {t['PNG (baseline)'] / t['interactive']:.2f}x")


def _timed(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True)
    return time.perf_counter() - t0


if __name__ == "__main__":
    main()

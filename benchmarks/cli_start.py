"""How long the quick commands take to start: the lazy command table against loading
every command up front (what the CLI did before), and a bare interpreter.

Each case runs in a fresh interpreter (as the console script does), ``--repeat`` times;
the median wall time is printed, with the ratio of the eager baseline to the project.

- project: ``ballbot --help``, ``ballbot --version``, ``ballbot profile list``;
- baseline: the same commands after importing every command's module first (the cost
  each of them paid when the CLI registered all commands at import);
- floor: ``python -c pass``.

    python benchmarks/cli_start.py [--repeat 7]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time

CASES = {"--help": ["--help"], "--version": ["--version"], "profile list": ["profile", "list"]}


def _code(args: list[str], eager: bool) -> str:
    load = ("from ballbot_analysis.cli.app import COMMANDS, load_command\n"
            "for name in COMMANDS:\n    load_command(name)\n") if eager else ""
    return (f"{load}from ballbot_analysis.cli import app\n"
            f"try:\n    app({args!r})\nexcept SystemExit:\n    pass\n")


def _median_s(code: str, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], check=True, capture_output=True)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=7)
    a = ap.parse_args()
    floor = _median_s("pass", a.repeat)
    print(f"python -c pass: {floor:.3f} s")
    print(f"{'command':<14} {'project':>9} {'eager':>9} {'ratio':>7}")
    for name, args in CASES.items():
        mine = _median_s(_code(args, eager=False), a.repeat)
        eager = _median_s(_code(args, eager=True), a.repeat)
        print(f"{name:<14} {mine:8.3f}s {eager:8.3f}s {eager / mine:6.1f}x")


if __name__ == "__main__":
    main()

"""Text-log reading: the layout-checking reader (every row's length checked against the
names, a first line of numbers refused) against pandas' ``read_csv`` on the same file
(the obvious baseline, which checks neither). ``python benchmarks/text_logs.py [ROWS]``."""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

from ballbot_analysis.io.ingest.text_layout import read_table


def best_of(f, n: int = 3) -> float:
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    rows = int(sys.argv[1]) if len(sys.argv) > 1 else 200_000
    rng = np.random.default_rng(0)
    d = pd.DataFrame(rng.standard_normal((rows, 20)), columns=[f"c{i}" for i in range(20)])
    with tempfile.TemporaryDirectory() as tmp:
        for name, sep, delim, engine in (("whitespace", " ", "whitespace", "python"),
                                         ("whitespace", " ", "whitespace", "c"),
                                         ("csv", ",", ",", "c")):
            path = Path(tmp) / f"log.{name}"
            d.to_csv(path, sep=sep, index=False)
            ours = best_of(lambda p=path, dl=delim: read_table(p, dl, "#", "first-line", None,
                                                              "error", "bench"))
            pattern = r"\s+" if sep == " " else sep
            base = best_of(lambda p=path, s=pattern, e=engine: pd.read_csv(
                p, sep=s, comment="#", engine=e))
            print(f"{name:<10} {rows} rows x 20: read_table {ours:.2f} s, pandas read_csv "
                  f"({engine} engine) {base:.2f} s, ratio {base / ours:.2f}x")


if __name__ == "__main__":
    main()

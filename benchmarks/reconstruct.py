"""Vectorised reconstruction vs a per-tick Python loop, on 1M ticks.

    python benchmarks/reconstruct.py [--ticks 1000000]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import pandas as pd

from ballbot_analysis import profiles
from ballbot_analysis.frames import rotation
from ballbot_analysis.reconstruct import relative_rotation_increments, trajectory


def synthetic_log(n: int) -> pd.DataFrame:
    rng = np.random.default_rng(0)
    t = np.arange(n) / 200.0
    cols = {"t": t, "lean_x": 0.03 * np.sin(0.7 * t), "lean_y": 0.02 * np.cos(0.5 * t),
            "yaw": 0.05 * t, "rate_x": rng.normal(0, 0.01, n), "rate_y": rng.normal(0, 0.01, n),
            "rate_z": np.full(n, 0.05)}
    for i in range(3):
        for a in "xy":
            cols[f"mouse{i}_{a}"] = rng.integers(-40, 40, n)
    return pd.DataFrame(cols)


def loop(log: pd.DataFrame, prof: profiles.Profile) -> np.ndarray:
    """The obvious per-tick loop: one rotation matrix and one update per tick."""
    d_rel = relative_rotation_increments(log, prof)
    t = log["t"].to_numpy()
    yaw, lx, ly = (log[c].to_numpy() for c in ("yaw", "lean_x", "lean_y"))
    w = log[["rate_x", "rate_y", "rate_z"]].to_numpy()
    r = prof.ball.radius
    pos = np.zeros((t.size, 2))
    for k in range(1, t.size):
        R = rotation(0.5 * (yaw[k] + yaw[k - 1]), 0.5 * (lx[k] + lx[k - 1]),
                     0.5 * (ly[k] + ly[k - 1])).as_matrix().reshape(3, 3)
        d = R @ (d_rel[k] + 0.5 * (w[k] + w[k - 1]) * (t[k] - t[k - 1]))
        pos[k] = pos[k - 1] + r * np.array([d[1], -d[0]])
    return pos


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=1_000_000)
    ap.add_argument("--loop-ticks", type=int, default=20_000)
    args = ap.parse_args()
    prof = profiles.load("simbot")
    log = synthetic_log(args.ticks)
    trajectory(log.iloc[:1000], prof)  # warm up imports and caches (both sides)
    times = []
    for _ in range(3):  # best of three: the first touches a GB of fresh memory
        t0 = time.perf_counter()
        tr = trajectory(log, prof)
        times.append(time.perf_counter() - t0)
    t_vec = min(times)
    small = log.iloc[: args.loop_ticks].reset_index(drop=True)
    t0 = time.perf_counter()
    pos = loop(small, prof)
    t_loop = (time.perf_counter() - t0) / args.loop_ticks * args.ticks
    ref = trajectory(small, prof)
    agree = float(np.max(np.hypot(ref["x"] - pos[:, 0], ref["y"] - pos[:, 1])))
    print(f"vectorised trajectory(): {args.ticks} ticks in {t_vec:.2f} s best of 3 "
          f"({', '.join(f'{x:.2f}' for x in times)}; {args.ticks / t_vec / 1e6:.2f} M ticks/s);"
          f" rows {len(tr)}")
    print(f"per-tick loop (timed on {args.loop_ticks}, scaled): {t_loop:.1f} s")
    print(f"speed-up: {t_loop / t_vec:.0f}x; loop vs vectorised on {args.loop_ticks} ticks "
          f"differ by {agree * 1e6:.2f} µm (mid-tick rotation: slerp vs mean angles)")


if __name__ == "__main__":
    main()

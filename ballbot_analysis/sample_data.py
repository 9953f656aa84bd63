"""The shipped sample data: specs, and one function that regenerates it all.

Every file comes from the project's own simulator with a fixed seed, so
``ballbot sample-data --out DIR`` reproduces ``sample_data/`` byte for byte.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from . import profiles
from .io import write_log
from .sim import simulate


@dataclass(frozen=True)
class Sample:
    name: str
    scenario: str
    robot: str
    fmt: str
    seed: int
    duration: float | None
    options: dict[str, Any] = field(default_factory=dict)
    note: str = ""


def _cpi_true_simbot() -> list[float]:
    """The shipped simbot's true CPIs (its own sensors, which every simulated run of it
    has: the calibration series calibrate the other logs)."""
    from .sensors.mouse import robot_cpi

    return [float(c) for c in robot_cpi(profiles.load("simbot"))]


_PUSH = [{"t": 0.5, "duration": 1.0, "force": 10.0, "direction_deg": 0.0, "height": 0.5}]
_SK = "station keeping, one 10 N push for 1 s at t = 0.5 s; the same run in every format"


def samples() -> list[Sample]:
    cpi = _cpi_true_simbot()
    same = {"cpi_true": cpi}  # one robot: the calibration series calibrate the other logs
    out = [Sample("balancing_simbot.parquet", "balancing", "simbot", "parquet", 101, 8.0,
                  dict(same), note="inner PID loop only, from a 0.3° / -0.15° initial lean")]
    for fmt, name in (("csv", "station_keeping_simbot.csv"),
                      ("parquet", "station_keeping_simbot.parquet"),
                      ("mcap", "station_keeping_simbot.mcap"),
                      ("ros1", "station_keeping_simbot.bag"),
                      ("ros2-sqlite3", "station_keeping_simbot_ros2_sqlite3"),
                      ("ros2-mcap", "station_keeping_simbot_ros2_mcap")):
        out.append(Sample(name, "station-keeping", "simbot", fmt, 102, 3.0,
                          {"pushes": _PUSH, **same}, note=_SK))
    out.append(Sample("trajectory_simbot.parquet", "trajectory", "simbot", "parquet", 103, 8.0,
                      {"goal": [0.5, 0.0], "t_start": 1.0, **same},
                      note="point to point 0.5 m along x"))
    for i in range(3):
        out.append(Sample(f"cpi_series_simbot_sensor{i}.parquet", "cpi-series", "simbot",
                          "parquet", 110 + i, None,
                          {"facing_sensor": i, "ref_distance": 0.3, "strokes": 3,
                           "speed": 0.25, "cpi_true": cpi},
                          note=f"CPI series facing sensor {i}, 0.30 m strokes, true CPI shared"))
    out.append(Sample("identification_simbot.parquet", "identification", "simbot", "parquet",
                      104, 30.0, {"param_scale": {"m_b": 1.2, "I_b": 0.8}, **same},
                      note="multisine torque excitation; true m_b ×1.2, I_b ×0.8 vs profile"))
    out.append(Sample("fall_simbot.parquet", "fall", "simbot", "parquet", 105, 3.0, dict(same),
                      note="motor off from 1° lean; the log ends at the fall"))
    out.append(Sample("step_ball_rider.parquet", "step", "ball_rider", "parquet", 106, 5.0,
                      note="ball rider, reduced LQR, 0.2 m position step at t = 1 s"))
    return out


def run_sample(s: Sample) -> pd.DataFrame:
    opts = dict(s.options)
    sim_kw = {k: opts.pop(k) for k in ("cpi_true", "param_scale", "params") if k in opts}
    return simulate(s.scenario, s.robot, seed=s.seed, duration=s.duration, **sim_kw, **opts)


def size_of(path: Path) -> int:
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file()) if path.is_dir() \
        else path.stat().st_size


def make_sample_data(out: str | os.PathLike[str], overwrite: bool = False
                     ) -> list[dict[str, Any]]:
    """(Re)generate every sample file into ``out`` and its README; returns the index.

    The files appear together when all are written; a folder that holds other files is
    refused unless ``overwrite`` (then only the sample files are replaced)."""
    from .io.provenance.atomic import staged_outputs

    with staged_outputs("sample-data", folder=out, overwrite=overwrite) as stage:
        return _make_sample_data(stage.dir)


def _make_sample_data(out: Path) -> list[dict[str, Any]]:
    index = []
    cache: dict[tuple[Any, ...], pd.DataFrame] = {}
    for s in samples():
        key = (s.scenario, s.robot, s.seed, s.duration, json.dumps(s.options, sort_keys=True))
        if key not in cache:
            cache[key] = run_sample(s)
        df = cache[key]
        path = write_log(df, out / s.name, s.fmt)
        truth = df.attrs["truth"]
        index.append({"file": s.name, "format": s.fmt, "scenario": s.scenario,
                      "robot": s.robot, "seed": s.seed, "ticks": len(df),
                      "duration_s": float(df["t"].iloc[-1]), "note": s.note,
                      "truth": {k: truth[k] for k in sorted(truth) if k != "options"}})
        _ = path
    (out / "README.md").write_text(_readme(index), encoding="utf-8")
    return index


def _readme(index: list[dict[str, Any]]) -> str:
    lines = ["# Sample data", "",
             "Synthetic logs made by this project's simulator. Regenerate them, byte for "
             "byte, with `make sample-data` (or `ballbot sample-data --out sample_data "
             "--overwrite`).",
             "Ground truth is in the `true_*` columns of canonical files, in the "
             "`/ballbot/truth` topic of ROS files, and in full (parameters, true CPI, pushes, "
             "falls) in the Parquet files' metadata or, for the other formats, in a "
             "`<file>.meta.json` sidecar.",
             "", "| file | format | scenario | robot | seed | ticks | what |",
             "|---|---|---|---|---|---|---|"]
    for e in index:
        lines.append(f"| `{e['file']}` | {e['format']} | {e['scenario']} | {e['robot']} | "
                     f"{e['seed']} | {e['ticks']} | {e['note']} |")
    lines += ["", "## Ground truth per file", ""]
    for e in index:
        t = e["truth"]
        parts = [f"lumped (α, β, γ, ε) = ({', '.join(f'{v:.6g}' for v in t['lumped'].values())})"]
        if "cpi_true" in t:
            parts.append("true CPI (x0, y0, x1, y1, x2, y2) = "
                         + ", ".join(f"{c:.6g}" for c in t["cpi_true"]))
        for k in ("pushes", "plan", "step", "ref_distance_m", "facing_sensor",
                  "direction_body_deg", "excitation", "fall"):
            if t.get(k) is not None:
                parts.append(f"{k} = {json.dumps(t[k], sort_keys=True)}")
        lines.append(f"- `{e['file']}`: " + "; ".join(parts))
    return "\n".join(lines) + "\n"

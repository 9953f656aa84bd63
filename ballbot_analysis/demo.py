"""The demo: the main job on the shipped sample data, as a pipeline.

``pipelines/demo.toml`` (shipped with the package) ingests every sample log, calibrates
the mouse sensors' CPI, reconstructs a drive with that calibration, identifies the
planar model's constants and writes reports (station keeping, balancing, the ball
rider) re-simulated with them. The sample logs are synthetic, so every stage's result
is compared with its ground truth;
the demo adds one comparison of its own: every format of the same station-keeping run
must ingest to the same table.
"""

from __future__ import annotations

import os
from importlib.resources import files
from pathlib import Path
from typing import IO, Any

import numpy as np

from .pipeline import RunResult, run

SK = "station_keeping_simbot"


def demo_pipeline() -> Path:
    """The demo's pipeline file (inside the installed package)."""
    return Path(str(files("ballbot_analysis") / "pipelines" / "demo.toml"))


def run_demo(samples: str | os.PathLike[str], out: str | os.PathLike[str], *,
             workers: int | None = None, force: bool = False,
             stream: IO[str] | None = None) -> tuple[RunResult, dict[str, Any]]:
    """Run the demo pipeline over the folder ``samples`` into ``out``; return the run and
    the demo's comparison of the ingested formats (largest absolute difference of each
    format's table from the CSV's, over their shared columns)."""
    res = run(demo_pipeline(), out, inputs=samples, workers=workers, force=force,
              stream=stream)
    return res, {"formats_agree_max_abs": formats_agree(Path(out))}


def formats_agree(root: Path) -> dict[str, float]:
    import pandas as pd

    folders = sorted(p for p in (root / "ingest").glob(f"{SK}*") if (p / "log.parquet").is_file())
    tables = {p.name: pd.read_parquet(p / "log.parquet") for p in folders}
    ref = tables.get(f"{SK}.csv")
    if ref is None:
        return {}
    out = {}
    for name, df in tables.items():
        cols = [c for c in df.columns if c in ref.columns and c != "mode"]
        out[name] = float(max(np.max(np.abs(df[c].to_numpy(float) - ref[c].to_numpy(float)))
                              for c in cols))
    return out

"""The demo: the main job on the shipped sample data.

1. ingest every sample log (each format of the same station-keeping run must agree);
2. calibrate the mouse sensors' CPI from the three calibration series;
3. reconstruct the trajectory run with that calibration and compare with its truth;
4. identify the planar model's constants from the identification run (vs its truth);
5. write a station-keeping report, re-simulated with the identified constants;
6. summarise every sample log.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from . import __version__, profiles
from .calibration import CpiCalibrator
from .identify import PlanarIdentifier
from .io import read_log, write_json, write_parquet
from .io.figures import write_png
from .io.manifest import manifest
from .reconstruct import plot_trajectory, trajectory
from .report import build_report, write_report_files
from .summary import log_summary

SK = "station_keeping_simbot"


def run_demo(samples: str | Path, out: str | Path, overwrite: bool = False) -> dict[str, Any]:
    """Run the demo on the folder ``samples``; the run folder ``out`` gets every file at
    once when all succeeded (a previous demo folder is replaced file by file)."""
    from .io.atomic import staged_outputs

    samples = Path(samples)
    with staged_outputs("demo", folder=out, inputs=[samples], overwrite=overwrite) as stage:
        return _run_demo(samples, stage.dir)


def _run_demo(samples: Path, out: Path) -> dict[str, Any]:
    simbot = profiles.load("simbot")
    files = sorted(p for p in samples.iterdir() if p.name != "README.md"
                   and not p.name.endswith(".meta.json"))
    logs = {p.name: read_log(p, "ball_rider" if "ball_rider" in p.name else simbot)
            for p in files}
    ref = logs[f"{SK}.csv"]
    agree = {}
    for name, df in logs.items():
        if name.startswith(SK):
            cols = [c for c in df.columns if c in ref.columns and c != "mode"]
            agree[name] = float(max(np.max(np.abs(df[c].to_numpy(float) - ref[c].to_numpy(float)))
                                    for c in cols))
    series = [logs[f"cpi_series_simbot_sensor{i}.parquet"] for i in range(3)]
    cal = CpiCalibrator(method="pinv", ref_distance_m=0.30, profile=simbot).fit(series).result_
    true_cpi = np.asarray(series[0].attrs["truth"]["cpi_true"])[0::2]
    cpi_err = [s.cpi_effective / t - 1 for s, t in zip(cal.sensors, true_cpi, strict=True)]
    cal.save(out / "cal.json")
    for fig, name in zip(cal.plot(), ("paths", "strokes", "sensors"), strict=True):
        write_png(fig, out / f"cal_{name}.png", dpi=80)
    drive = logs["trajectory_simbot.parquet"]
    traj = trajectory(drive, simbot, calibration=cal)
    traj_raw = trajectory(drive, simbot)
    err = float(np.max(np.hypot(traj["x"] - drive["true_x"], traj["y"] - drive["true_y"])))
    err_raw = float(np.max(np.hypot(traj_raw["x"] - drive["true_x"],
                                    traj_raw["y"] - drive["true_y"])))
    write_parquet(traj, out / "trajectory.parquet")
    write_png(plot_trajectory(traj, drive), out / "trajectory.png", dpi=80)
    ident_log = logs["identification_simbot.parquet"]
    ident = PlanarIdentifier(profile=simbot).fit([ident_log], calibration=cal).result_
    params = ident.to_dict()
    write_json(out / "params.json", params)
    names = ("alpha", "beta", "gamma", "eps")
    truth = np.array([ident_log.attrs["truth"]["lumped"][n] for n in names])
    id_err = (ident.lumped() / truth - 1).tolist()
    id_z = [(params["combined"][n]["value"] - v) / params["combined"][n]["std"]
            for n, v in zip(names, truth, strict=True)]
    rep = build_report(logs[f"{SK}.bag"], simbot, calibration=cal, params=params)
    rep.source = str(samples / f"{SK}.bag")
    (out / "report").mkdir()
    write_report_files(rep, out / "report", None)
    summary = {"schema": "ballbot.demo/2", "package_version": __version__,
               "formats_agree_max_abs": agree,
               "calibration": {"cpi_effective": [s.cpi_effective for s in cal.sensors],
                               "cpi_true": true_cpi.tolist(), "relative_error": cpi_err},
               "reconstruction": {"max_error_m_calibrated": err,
                                  "max_error_m_nominal_cpi": err_raw,
                                  "path_length_m": traj.attrs["path_length_m"]},
               "identification": {"duration_s": float(np.ptp(ident_log["t"])),
                                  "relative_error": id_err, "error_over_std": id_z,
                                  "checks": ident.checks, "warnings": ident.warnings},
               "report": {"kind": rep.kind, "metrics": rep.metrics},
               "logs": {name: log_summary(df) for name, df in logs.items()}}
    write_json(out / "summary.json", summary)
    write_json(out / "manifest.json", manifest(
        "demo", [{"path": p.name, "sha256": logs[p.name].attrs["sha256"]} for p in files],
        outputs=["summary.json", "cal.json", "cal_paths.png", "cal_strokes.png",
                 "cal_sensors.png", "trajectory.parquet", "trajectory.png", "params.json",
                 "report/"], package_version=__version__))
    return summary

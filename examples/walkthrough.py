"""A walk through the library, as an analyst would use it in a notebook.

Run it from a checkout (it reads the shipped sample logs, which are synthetic and carry
their ground truth, so every step can be compared with the truth):

    python examples/walkthrough.py --out walkthrough_out

Each numbered section is one stage; the same stages run over a whole archive with
``ballbot run`` (section 7 does that from Python).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # no window: figures are saved

import numpy as np
from matplotlib.figure import Figure

from ballbot_analysis import pipeline, profiles
from ballbot_analysis.calibration import CpiCalibrator
from ballbot_analysis.identify import PlanarIdentifier
from ballbot_analysis.io import read_log
from ballbot_analysis.reconstruct import trajectory
from ballbot_analysis.report import build_report, write_report


def main(samples: Path, out: Path) -> dict[str, float]:
    out.mkdir(parents=True, exist_ok=True)
    simbot = profiles.load("simbot")                 # or profiles.load("my_robot.toml")

    # 1. Ingest: any container (ROS 1 bag, rosbag2, MCAP, CSV, Parquet) to one canonical
    #    table (SI units, the profile's frames), with what was found on the way in attrs.
    log = read_log(samples / "station_keeping_simbot.bag", simbot)
    print(f"1. ingested {len(log)} ticks, columns {list(log.columns)[:6]} ...")

    # 2. Calibrate the mouse sensors' counts per inch from one series per sensor.
    series = [read_log(samples / f"cpi_series_simbot_sensor{i}.parquet", simbot)
              for i in range(3)]
    cal = CpiCalibrator(method="pinv", ref_distance_m=0.30, profile=simbot).fit(series).result_
    true_cpi = np.asarray(series[0].attrs["truth"]["cpi_true"])[0::2]
    cpi_error = max(abs(s.cpi_effective / t - 1) for s, t in zip(cal.sensors, true_cpi,
                                                                  strict=True))
    print(f"2. CPI {[round(s.cpi_effective, 1) for s in cal.sensors]}, "
          f"largest error vs truth {cpi_error:.2%}")
    cal.save(out / "cal.json")

    # 3. Reconstruct the ball's path with that calibration.
    drive = read_log(samples / "trajectory_simbot.parquet", simbot)
    path = trajectory(drive, simbot, calibration=[cal])
    path_error = float(np.max(np.hypot(path["x"] - drive["true_x"],
                                       path["y"] - drive["true_y"])))
    print(f"3. path {path.attrs['path_length_m']:.3f} m, max error {path_error * 1000:.2f} mm")

    # 4. Identify the planar model's lumped constants, with bootstrap intervals.
    ident_log = read_log(samples / "identification_simbot.parquet", simbot)
    result = PlanarIdentifier(profile=simbot, bootstrap=200).fit(
        [ident_log], calibration=[cal]).result_
    frame = result.to_frame()                         # one row per plane and constant
    print(frame[frame["estimate"] == "combined"].to_string(index=False))
    truth = ident_log.attrs["truth"]["lumped"]
    id_error = max(abs(result.combined[n].value / truth[n] - 1)
                   for n in ("alpha", "beta", "gamma", "eps"))
    print(f"4. identified; largest error vs truth {id_error:.2%}, verdict "
          f"{'trustworthy' if result.trustworthy else result.verdict.reasons}")

    # 5. Report: metrics, checks, and the log beside its re-simulation with the
    #    identified constants.
    rep = build_report(log, simbot, calibration=[cal], params=result,
                       checks=["pushes_detected>=1"],
                       source=str(samples / "station_keeping_simbot.bag"))
    write_report(rep, out / "report")
    sk = rep.metrics["station_keeping"]
    print(f"5. {rep.kind} report: {sk['pushes_detected']} push(es), checks "
          f"{'passed' if rep.passed else 'FAILED'}; {out / 'report' / 'report.html'}")

    # 6. Plot anything from the tables with matplotlib.
    fig = Figure(figsize=(6, 3))
    ax = fig.add_subplot()
    ax.plot(log["t"], np.rad2deg(log["lean_x"]), label="lean x")
    ax.plot(log["t"], np.rad2deg(log["lean_y"]), label="lean y")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("lean [deg]")
    ax.legend()
    fig.savefig(out / "lean.png", dpi=80)
    print(f"6. plotted {out / 'lean.png'}")

    # 7. The same over an archive: a pipeline file, run from Python (cached on re-runs).
    (out / "archive.toml").write_text(f"""\
schema = "ballbot.pipeline/1"
name = "walkthrough"
inputs_root = "{samples.resolve().as_posix()}"
output = "pipeline"

[inputs.sk]
robot = "simbot"
logs = ["station_keeping_simbot.*"]
exclude = ["*.meta.json"]

[steps.ingest]
stage = "ingest"
inputs = ["sk"]
""", encoding="utf-8")
    res = pipeline.run(out / "archive.toml", workers=1)
    print(f"7. pipeline: {res.summary['status']}, {res.summary['counts']}; "
          f"{res.root / 'index.html'}")
    return {"cpi_error": cpi_error, "path_error_m": path_error, "id_error": id_error,
            "pipeline_exit": res.exit_code, "pushes": sk["pushes_detected"]}


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--samples", type=Path, default=Path(__file__).parents[1] / "sample_data")
    p.add_argument("--out", type=Path, default=Path("walkthrough_out"))
    a = p.parse_args()
    main(a.samples, a.out)

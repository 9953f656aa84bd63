"""``ballbot reconstruct``: the ball's path in the world frame."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import typer

from .. import profiles
from ..errors import ConfigError
from ..io import read_log
from ..io.provenance.atomic import staged_outputs
from ..io.provenance.manifest import input_entry, manifest
from ..io.writers.figures import write_png
from .options import (
    calibration_option,
    input_paths,
    load_calibrations,
    overwrite_option,
    recover_option,
    robot_option,
)


def reconstruct(log: Path = typer.Argument(...),
                robot: str = robot_option(),
                out: Path = typer.Option(..., "--out", help="Trajectory .parquet "
                                         "(plot beside it)."),
                calibration: list[Path] | None = calibration_option(),
                recover: bool = recover_option(),
                overwrite: bool = overwrite_option()) -> None:
    """Global position of the ball from odometry and orientation."""
    from ..reconstruct import reconstruct as reconstruct_path

    if out.suffix != ".parquet":
        raise ConfigError(f"option --out {out}: expected a .parquet file")
    prof = profiles.load(robot)
    png, js = out.with_suffix(".png"), out.with_suffix(".json")
    with staged_outputs("reconstruct", [out, png, js],
                        inputs=input_paths(prof, log, calibration),
                        overwrite=overwrite) as stage:
        cal = load_calibrations(calibration, prof)
        df = read_log(log, prof, recover=recover)
        traj = replace(reconstruct_path(df, prof, calibration=cal), source=str(log),
                       manifest=manifest("reconstruct", [
                           input_entry(log, df), *(input_entry(c) for c in calibration or [])],
                           prof, {"recover": recover}, outputs=[out.name, png.name, js.name]))
        traj.save(stage.path(out))
        write_png(traj.plot(df), stage.path(png))
    typer.echo(f"wrote {out}, {png.name} and {js.name}: path {traj.path_length_m:.3f} m, "
               f"patch radius {traj.patch_radius_m:.3f} m, small-angle difference up to "
               f"{traj.small_angle_diff_max_m * 1000:.2f} mm")


def register(root: typer.Typer) -> None:
    root.command(epilog="Examples:\n\n  ballbot reconstruct run.bag --robot simbot --out "
                        "traj.parquet\n\n  ballbot reconstruct run.mcap --robot simbot "
                        "--calibration cal.json --calibration yaw.json --out traj.parquet"
                 )(reconstruct)

"""``ballbot calibrate cpi|yaw`` and ``ballbot reconstruct``."""

from __future__ import annotations

import math
from enum import StrEnum
from pathlib import Path

import typer

from .. import profiles
from ..calibration import CpiCalibrator, YawCalibrator
from ..errors import ConfigError
from ..io import read_log
from ..io.provenance.atomic import Stage, staged_outputs
from ..io.provenance.manifest import input_entry, manifest
from ..io.writers.figures import write_png
from .options import (
    input_paths,
    overwrite_option,
    recover_option,
    robot_option,
)


class CpiMethod(StrEnum):
    pinv = "pinv"
    l1 = "l1"


app = typer.Typer(no_args_is_help=True, help="Mouse-sensor calibration.\n\nExamples:\n\n"
                  "  ballbot calibrate cpi s0.bag s1.bag s2.bag --robot simbot "
                  "--ref-distance 0.30 --out cal.json\n\n"
                  "  ballbot calibrate yaw turns.mcap --robot simbot --out yaw.json")


CPI_FIGURES = ("paths", "strokes", "sensors")


def _figure_paths(out: Path) -> list[Path]:
    return [out.with_name(f"{out.stem}_{name}.png") for name in CPI_FIGURES]


def _save_figures(figs: list, stage: Stage, targets: list[Path]) -> list[str]:
    return [write_png(fig, stage.path(t)).name for fig, t in zip(figs, targets, strict=False)]


@app.command()
def cpi(runs: list[Path] = typer.Argument(..., help="One back-and-forth series per sensor."),
        robot: str = robot_option(),
        out: Path = typer.Option(..., "--out", help="Calibration JSON (figures beside it)."),
        ref_distance: float | None = typer.Option(None, "--ref-distance",
                                                  help="Reference travel l_ref (m)."),
        stopper_spacing: float | None = typer.Option(None, "--stopper-spacing",
                                                     help="Stopper spacing L (m)."),
        offset: float | None = typer.Option(None, "--offset", help="Ball-centre-to-stopper "
                                            "offset l_x (m): l_ref = L - 2 l_x."),
        cpi_ref: float | None = typer.Option(None, "--cpi-ref",
                                             help="CPI_ref (default: the nominal CPI)."),
        method: CpiMethod = typer.Option(CpiMethod.pinv, "--method",
                                         help="pinv (exact) or l1 (report)."),
        recover: bool = recover_option(),
        overwrite: bool = overwrite_option()) -> None:
    """CPI calibration of the rolling axes, JSON schema ballbot.cpi/1."""
    if ref_distance is not None and (stopper_spacing is not None or offset is not None):
        raise ConfigError("options --ref-distance and --stopper-spacing/--offset conflict: "
                          "give either the reference travel or the stopper geometry")
    if ref_distance is None:
        if stopper_spacing is None or offset is None:
            raise ConfigError("give --ref-distance, or --stopper-spacing and --offset")
        ref_distance = stopper_spacing - 2 * offset
        if not ref_distance > 0:
            raise ConfigError(f"options --stopper-spacing {stopper_spacing} and --offset "
                              f"{offset}: the reference travel L - 2 l_x = {ref_distance:g} m; "
                              "expected a positive length")
    for name, v in (("--ref-distance", ref_distance), ("--cpi-ref", cpi_ref)):
        if v is not None and not (math.isfinite(v) and v > 0):
            raise ConfigError(f"option {name}: expected a positive finite number, found {v}")
    prof = profiles.load(robot)
    figs = _figure_paths(out)
    with staged_outputs("calibrate cpi", [out, *figs], inputs=input_paths(prof, runs),
                        overwrite=overwrite) as stage:
        logs = [read_log(r, prof, recover=recover) for r in runs]
        cal = CpiCalibrator(method=method.value, cpi_ref=cpi_ref,
                            ref_distance_m=ref_distance, profile=prof).fit(logs)
        res = cal.result_
        figures = _save_figures(res.plot(), stage, figs)
        res.with_manifest(manifest(
            "calibrate cpi", [input_entry(r, d) for r, d in zip(runs, logs, strict=True)], prof,
            {"ref_distance_m": ref_distance, "cpi_ref": cpi_ref, "method": method.value,
             "recover": recover}, outputs=[out.name, *figures]), figures=figures
        ).save(stage.path(out))
    for s in res.sensors:
        typer.echo(f"sensor {s.sensor} {s.axis}: cpi_effective {s.cpi_effective:.1f} ± "
                   f"{s.cpi_effective_std:.1f}  cpi_setting {s.cpi_setting:.1f}  "
                   f"(scale {s.scale:.5f})")
    typer.echo(f"wrote {out} and {', '.join(figures)}")


@app.command()
def yaw(runs: list[Path] = typer.Argument(..., help="Logs of turns on the spot."),
        robot: str = robot_option(),
        out: Path = typer.Option(..., "--out", help="Yaw calibration JSON (ballbot.yaw/1)."),
        recover: bool = recover_option(),
        overwrite: bool = overwrite_option()) -> None:
    """Yaw-axis scales: relative always, absolute from the IMU yaw when logged."""
    prof = profiles.load(robot)
    with staged_outputs("calibrate yaw", [out], inputs=input_paths(prof, runs),
                        overwrite=overwrite) as stage:
        logs = [read_log(r, prof, recover=recover) for r in runs]
        res = YawCalibrator(prof).fit(logs).result_
        res.with_manifest(manifest(
            "calibrate yaw", [input_entry(r, d) for r, d in zip(runs, logs, strict=True)], prof,
            {"recover": recover}, outputs=[out.name])).save(stage.path(out))
    kind = "absolute (IMU yaw)" if res.absolute else "relative only (no IMU yaw)"
    for s in res.sensors:
        typer.echo(f"sensor {s.sensor} y: scale {s.scale:.5f}  cpi_effective "
                   f"{s.cpi_effective:.1f}")
    typer.echo(f"{kind}; wrote {out}")


def register(root: typer.Typer) -> None:
    root.add_typer(app, name="calibrate")

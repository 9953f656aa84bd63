"""``ballbot report``: balancing, station-keeping and trajectory reports."""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import Any

import typer

from .. import profiles
from ..errors import ConfigError
from ..io import read_log
from ..io.provenance.atomic import staged_outputs
from ..io.provenance.manifest import input_entry, manifest
from .options import (
    calibration_option,
    input_paths,
    load_calibrations,
    options_named,
    overwrite_option,
    plant_of,
    recover_option,
    robot_option,
)


def time_window(df: Any, start: float | None, end: float | None, source: Path) -> Any:
    """The rows of ``df`` with ``start <= t <= end`` (attrs kept, the window recorded)."""
    from ..errors import InputError

    t = df["t"].to_numpy(float)
    keep = (t >= (start if start is not None else -float("inf"))) & \
        (t <= (end if end is not None else float("inf")))
    if keep.sum() < 2:
        raise InputError(f"{source}: options --start/--end keep {int(keep.sum())} ticks of the "
                         f"log's {t[0]:g}-{t[-1]:g} s; expected a window inside it")
    out = df[keep].reset_index(drop=True)
    out.attrs = {**df.attrs, "window_s": [start, end]}
    return out


class ReportKind(StrEnum):
    auto = "auto"
    balancing = "balancing"
    station_keeping = "station-keeping"
    trajectory = "trajectory"


def report(log: Path = typer.Argument(...),
           robot: str = robot_option(),
           out: Path = typer.Option(..., "--out", help="Report folder."),
           kind: ReportKind = typer.Option(ReportKind.auto, "--kind",
                                           help="What the log shows (auto: decided from "
                                                "the log)."),
           calibration: list[Path] | None = calibration_option(),
           params: Path | None = typer.Option(None, "--params",
                                              help="params.json from ballbot identify"),
           check: list[str] | None = typer.Option(None, "--check",
                                                  help="NAME<=NUMBER; failing checks "
                                                       "exit with code 1"),
           no_sim: bool = typer.Option(False, "--no-sim", help="Skip the re-simulation."),
           figures: str | None = typer.Option(
               None, "--figures", help="Comma-separated figures to draw (default: all the "
               "log has data for: lean, gains, lean_spectrum, torque, position, "
               "displacement, push_force, fidelity); 'none' draws none, the fastest for "
               "batch runs."),
           png: bool = typer.Option(False, "--png", help="Also write each figure as "
                                    "NAME.png (for a paper; the page's figures are "
                                    "interactive either way)."),
           start: float | None = typer.Option(None, "--start", help="Analyse the log from "
                                              "this time on (s, the log's t); default: "
                                              "the episodes found in it."),
           end: float | None = typer.Option(None, "--end", help="... up to this time (s)."),
           recover: bool = recover_option(),
           overwrite: bool = overwrite_option()) -> None:
    """Balancing / station-keeping / trajectory report, log beside simulation.

    Metrics are computed over the settled parts of the log's balancing episodes (the
    idle start, the launch transient and the falls are left out and listed);
    --start/--end restrict the analysis to a time window."""
    from ..limits import finite_number

    for name, v in (("--start", start), ("--end", end)):
        if v is not None:
            finite_number(v, f"option {name}")
    if start is not None and end is not None and not start < end:
        raise ConfigError(f"options --start {start} and --end {end}: expected start < end")
    from ..report import build_report, parse_checks, write_report_files
    from ..report.figures import figure_selection

    checks = list(check or [])
    chosen = None if figures is None else [] if figures.strip() == "none" else [
        f.strip() for f in figures.split(",") if f.strip()]
    with options_named({"check": "--check", "figures": "--figures"}):
        parse_checks(checks)  # a malformed --check fails before any work
        figure_selection(chosen)
    prof = profiles.load(robot)
    with staged_outputs("report", folder=out,
                        inputs=input_paths(prof, log, calibration, params),
                        overwrite=overwrite) as stage:
        cal = load_calibrations(calibration, prof)
        par = None
        if params is not None:
            from ..identify import IdentificationResult

            par = IdentificationResult.load(params)
            if not no_sim:  # the re-simulation runs on it: a body, checked before any work
                plant_of(par, params, "; or report without the re-simulation (--no-sim)")
        df = read_log(log, prof, recover=recover)
        if start is not None or end is not None:
            df = time_window(df, start, end, log)
        rep = build_report(df, prof, kind.value, cal, par, checks, simulate=not no_sim,
                           source=str(log), figures=chosen)
        inputs = [input_entry(log, df),
                  *(input_entry(p) for p in [*(calibration or []),
                                             *([params] if params else [])])]
        rep = rep.with_manifest(manifest("report", inputs, prof, {
            "kind": kind.value, "check": checks, "simulate": not no_sim,
            "start_s": start, "end_s": end, "recover": recover, "figures": chosen,
            "png": png}))
        files = write_report_files(rep, stage.dir, png=png)
    typer.echo(f"{rep.kind} report: wrote {', '.join(files)} in {out}")
    for c in rep.checks:
        typer.echo(f"{c.status} {c.check} " + (f"({c.not_evaluated})" if c.not_evaluated
                                                 else f"(value {c.value})"))
    if not rep.passed:
        raise typer.Exit(code=1)


def register(root: typer.Typer) -> None:
    root.command(epilog="Examples:\n\n  ballbot report sk.bag --robot simbot --out reports/sk"
                    "\n\n  ballbot report run.mcap --robot simbot --params params.json "
                    "--out reports/run --check 'lean_max_deg<=0.5' --check "
                    "'pushes_detected>=1'\n\n  ballbot report sk.bag --robot simbot --out "
                    "reports/sk --figures lean,torque")(report)

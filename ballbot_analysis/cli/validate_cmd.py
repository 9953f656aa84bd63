"""``ballbot validate-model``: the planar models against a 3-D model in MuJoCo."""

from __future__ import annotations

import sys
from pathlib import Path

import typer

from .. import profiles
from ..errors import ConfigError
from ..io.provenance.atomic import staged_outputs
from ..io.provenance.manifest import manifest
from ..limits import finite_number
from .options import input_paths, overwrite_option, robot_option


def validate_model(robot: str = robot_option(),
                   out: Path = typer.Option(..., "--out", help="Output folder."),
                   export_mjcf: bool = typer.Option(
                       False, "--export-mjcf", help="Also write the robot's MJCF "
                       "(PROFILE.xml), to open in MuJoCo's viewer."),
                   open_loop_only: bool = typer.Option(
                       False, "--open-loop-only", help="Skip the closed-loop runs."),
                   duration_scale: float = typer.Option(
                       1.0, "--duration-scale", help="Scale the closed-loop runs' lengths "
                       "(balance 5 s, push 25 s, move 20 s)."),
                   controller: list[str] | None = typer.Option(
                       None, "--controller", help="pid, lqr or lqr_reduced (repeatable; "
                       "default all three)."),
                   overwrite: bool = overwrite_option()) -> None:
    """Linear and nonlinear planar models against a 3-D rigid-body model in MuJoCo.

    Open loop: a fall from 0.1°, a 1 N·m torque step, a push, and a fall in both planes;
    the lean errors where the nonlinear lean crosses 5°, 10° and 45°. Closed loop: each
    controller balancing, after a push and following a move, planar beside 3-D. Writes
    validation.json (ballbot.validation/1), validation.html, the figures and
    manifest.json.
    """
    from ..validation import run
    from ..validation.run import CONTROLLERS

    ctls = tuple(controller or CONTROLLERS)
    bad = [c for c in ctls if c not in CONTROLLERS]
    if bad:
        raise ConfigError(f"option --controller: expected {', '.join(CONTROLLERS)}, found "
                          f"{', '.join(bad)}")
    scale = finite_number(duration_scale, "option --duration-scale", positive=True)
    if not 0.2 <= scale <= 10:
        raise ConfigError(f"option --duration-scale: expected 0.2 to 10, found {scale:g}")
    prof = profiles.load(robot)
    with staged_outputs("validate-model", folder=out, inputs=input_paths(prof),
                        overwrite=overwrite) as stage:
        def say(msg: str) -> None:
            print(msg, file=sys.stderr)

        v = run.validate_model(prof, closed=not open_loop_only, duration_scale=scale,
                               controllers=ctls, progress=say)
        files = run.write_files(v, stage.dir, export_mjcf, manifest(
            "validate-model", [], prof, {"export_mjcf": export_mjcf,
                                         "open_loop_only": open_loop_only,
                                         "duration_scale": scale, "controller": list(ctls)}))
    typer.echo(f"validate-model: wrote {', '.join(files)} in {out}")
    data = v.to_dict()
    for name, s in data["scenarios"].items():
        last = s["crossings"][-1] if s["crossings"] else None
        if last:
            typer.echo(f"  {name}: at {last['lean_deg']:g}° (t = {last['t_s']:.3f} s) linear "
                       f"{last['err_linear_pct']:+.2f} %, MuJoCo {last['err_mujoco_pct']:+.3f} %")
    for ctl, cases in data["closed_loop"].items():
        fell = [n for n, c in cases.items() if c["mujoco"]["fell"]]
        typer.echo(f"  {ctl}: " + ("balances the 3-D model in every case" if not fell
                                   else f"the 3-D model fell in {', '.join(fell)}"))


def register(root: typer.Typer) -> None:
    root.command("validate-model", epilog="Examples:\n\n  ballbot validate-model --robot "
                 "simbot --out validation/simbot --export-mjcf\n\n  ballbot validate-model "
                 "--robot ball_rider --out v --open-loop-only")(validate_model)

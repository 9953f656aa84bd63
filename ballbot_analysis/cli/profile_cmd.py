"""``ballbot profile``: list, show and check robot profiles."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import typer

from .. import profiles
from ..errors import ConfigError

app = typer.Typer(no_args_is_help=True, help="Robot profiles: list, show (with derived "
                  "quantities) and check.\n\nExamples:\n\n  ballbot profile list\n\n"
                  "  ballbot profile show simbot\n\n  ballbot profile copy simbot my_robot.toml\n\n"
                  "  ballbot profile check my_robot.toml")


@app.command(epilog="Example:\n\n  ballbot profile copy simbot my_robot.toml")
def copy(name: str = typer.Argument(..., help="A shipped profile's name."),
         dest: Path = typer.Argument(..., help="The new .toml file (must not exist)."),
         ) -> None:
    """Copy a shipped profile to a file of your own, to edit for your robot."""
    from ..io.provenance.atomic import staged_outputs

    prof = profiles.load(name)
    if dest.suffix != ".toml":
        raise ConfigError(f"{dest}: expected a .toml file name")
    src = Path(profiles.source_of(prof))
    with staged_outputs("profile copy", [dest], inputs=[src]) as stage:
        stage.path(dest).write_bytes(src.read_bytes())
    typer.echo(f"wrote {dest} (from {name}); edit it, then: ballbot profile check {dest}")


@app.command("list")
def list_() -> None:
    """List the profiles found by name ($BALLBOT_PROFILE_PATH, ./pipelines/robots, shipped)."""
    for name, path in profiles.available().items():
        typer.echo(f"{name}\t{path}")


def _fmt(a: object) -> str:
    import numpy as np

    return np.array2string(np.asarray(a, float), precision=5, suppress_small=True,
                           max_line_width=100)


@app.command()
def show(name_or_path: str = typer.Argument(..., metavar="NAME|PATH"),
         as_json: bool = typer.Option(False, "--json", help="Machine-readable output.")) -> None:
    """Print the resolved profile with derived quantities (α, β, γ, ε, poles, LQR, S⁺)."""
    from ..derived import derived

    prof = profiles.load(name_or_path)
    data: dict[str, Any] = {"profile": prof.model_dump(mode="json", by_alias=True),
            "source": profiles.source_of(prof), "derived": derived(prof)}
    if as_json:
        typer.echo(json.dumps(data, indent=2, sort_keys=True))
        return
    d = data["derived"]
    typer.echo(f"# {prof.name} {prof.version} — {prof.description}")
    typer.echo(f"# from {data['source']}")
    typer.echo(json.dumps(data["profile"], indent=2))
    lp = d["lumped"]
    typer.echo("\nDerived (planar model):")
    for k in ("alpha", "beta", "gamma", "eps"):
        typer.echo(f"  {k:<6} = {lp[k]:.6g}")
    typer.echo(f"  eps/beta = {d['eps_over_beta']:.6g}  (g/r_w = {d['g_over_r_w']:.6g})")
    typer.echo(f"  open-loop poles = {_fmt([p[0] for p in d['open_loop_poles']])} 1/s, "
               f"unstable time constant {d['unstable_time_constant_s']:.4g} s, "
               f"controllable: {d['controllable']}")
    typer.echo(f"  LQR K = {_fmt(d['lqr']['K'])}, V = {d['lqr']['V']:.5g}")
    typer.echo(f"  reduced LQR K = {_fmt(d['lqr_reduced']['K'])}, V = {d['lqr_reduced']['V']:.5g}")
    cas = d["cascade"]
    if cas["stable"] is None:
        typer.echo(f"  cascade: not analysed — {cas['unknown']}")
    else:
        typer.echo(f"  cascade stable: {cas['stable']}, max discrete pole radius "
                   f"{cas['discrete_pole_radius_max']:.6f}")
    if any(m.unit == "command" for m in prof.source.map):
        scale = prof.source.command_scale
        typer.echo("  note: this robot logs its torque as a command ("
                   + (f"{scale:g} N·m per unit" if scale is not None else "scale unknown: "
                      "ballbot identify estimates it")
                   + ("); the PID gains are in command units and were multiplied by the scale"
                      if prof.controller.command_gains else
                      "); the gains and poles above take the profile's PID gains as N·m — if "
                      "they are the firmware's command gains, set controller.gain_unit = "
                      "\"command\""))
    if "stators" in d:
        typer.echo(f"  stator T =\n{_fmt(d['stators']['T'])}")
        typer.echo(f"  per-axis torque max = {_fmt(d['stators']['axis_torque_max'])} N m")
    if "omniwheels" in d:
        typer.echo(f"  omniwheel J =\n{_fmt(d['omniwheels']['J'])}")
    if "mouse" in d:
        typer.echo(f"  mouse S⁺ =\n{_fmt(d['mouse']['S_pinv'])}")


@app.command()
def check(path: str = typer.Argument(..., metavar="PATH")) -> None:
    """Validate a profile file; exit code 2 with the file and key of every problem."""
    prof = profiles.load(path)
    typer.echo(f"ok: {profiles.source_of(prof)} is a valid {profiles.SCHEMA} profile "
               f"('{prof.name}' {prof.version})")


def register(root: typer.Typer) -> None:
    root.add_typer(app, name="profile")

"""``ballbot simulate``: run a scenario and write a synthetic log with ground truth."""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import get_args

import typer

from ..control.runtime import Kind
from ..errors import ConfigError
from ..io import FORMATS, write_log
from ..io.provenance.atomic import staged_outputs
from ..io.writers.canonical import sidecar_path
from ..sim import SCENARIOS, simulate
from .options import (
    input_paths,
    options_named,
    overwrite_option,
    parse_pairs,
    parse_push,
    robot_option,
)
from .progress import progress_bar

Scenario = StrEnum("Scenario", {s.replace("-", "_"): s for s in SCENARIOS})  # type: ignore[misc]
LogFormat = StrEnum("LogFormat", {f.replace("-", "_"): f for f in FORMATS})  # type: ignore[misc]
ControllerKind = StrEnum("ControllerKind", {k: k for k in get_args(Kind)})  # type: ignore[misc]

_BY_SUFFIX = {".csv": "csv", ".parquet": "parquet", ".mcap": "mcap", ".bag": "ros1"}


def infer_format(out: Path, fmt: str | None) -> str:
    if fmt is not None:
        if fmt not in FORMATS:
            raise ConfigError(f"option --format: expected one of {', '.join(FORMATS)}, "
                              f"found {fmt!r}")
        implied = _BY_SUFFIX.get(out.suffix)
        if implied is not None and implied != fmt:
            raise ConfigError(f"options --format {fmt} and --out {out} disagree: the suffix "
                              f"'{out.suffix}' means {implied}; rename the output or drop "
                              "--format")
        if fmt.startswith("ros2") and out.suffix:
            raise ConfigError(f"option --out {out}: --format {fmt} writes a folder; give a "
                              "name without a suffix")
        return fmt
    if out.suffix in _BY_SUFFIX:
        return _BY_SUFFIX[out.suffix]
    if out.suffix and out.suffix != ".db3":
        raise ConfigError(f"option --out {out}: suffix '{out.suffix}' names no format; use "
                          f"{', '.join(_BY_SUFFIX)}, or a folder name with --format "
                          "ros2-sqlite3 / ros2-mcap")
    raise ConfigError(f"option --out {out}: cannot tell the format from the name; give --format "
                      f"({', '.join(FORMATS)})")


def simulate_(
    scenario: Scenario = typer.Argument(..., help="What to simulate."),
    robot: str = robot_option("simbot"),
    out: Path = typer.Option(..., "--out", help="Output file (rosbag2: folder)."),
    fmt: LogFormat | None = typer.Option(None, "--format",
                                         help="Output format (default: from the suffix of "
                                              "--out)."),
    seed: int = typer.Option(0, "--seed", min=0, help="Seed of every random draw."),
    duration: float | None = typer.Option(None, "--duration", help="Seconds."),
    controller: ControllerKind | None = typer.Option(None, "--controller",
                                                     help="Controller (default: the "
                                                          "profile's)."),
    noise: bool = typer.Option(True, "--noise/--no-noise", help="Sensor noise."),
    push: list[str] | None = typer.Option(None, "--push", help="A push: t=..,duration=..,"
                                          "force=..[,direction_deg=..][,height=..]; "
                                          "repeat for more."),
    param_scale: list[str] | None = typer.Option(None, "--param-scale",
                                                 help="True plant = profile × factor, "
                                                      "e.g. m_b=1.25; repeatable."),
    param: list[str] | None = typer.Option(None, "--param", help="True plant parameter, "
                                           "e.g. l_b=0.7; repeatable."),
    set_: list[str] | None = typer.Option(None, "--set", help="Scenario option KEY=VALUE "
                                          "(JSON values); repeatable."),
    overwrite: bool = overwrite_option(),
) -> None:
    """Simulate SCENARIO in closed loop and write the synthetic log with ground truth."""
    fmt_ = infer_format(out, fmt.value if fmt is not None else None)
    options = parse_pairs(set_, "--set")
    if push:
        options["pushes"] = [parse_push(p) for p in push]
    from .. import profiles

    prof = profiles.load(robot)
    files = [out] if fmt_ == "parquet" else [out, sidecar_path(out)]
    with staged_outputs("simulate", files, inputs=input_paths(prof),
                        overwrite=overwrite) as stage, \
            progress_bar(f"simulating {scenario}") as bar, options_named(
                {"seed": "--seed", "duration": "--duration", "params": "--param",
                 "param_scale": "--param-scale", "controller": "--controller"}):
        df = simulate(scenario.value, prof, seed=seed, duration=duration,
                      controller=controller.value if controller else None,  # type: ignore[arg-type]
                      noise=noise, params=parse_pairs(param, "--param"),
                      param_scale=parse_pairs(param_scale, "--param-scale"),
                      progress=bar, **options)
        write_log(df, stage.path(out), fmt_)
    path = out
    fall = df.attrs["truth"].get("fall")
    typer.echo(f"wrote {path} ({fmt_}): {len(df)} ticks, {df['t'].iloc[-1]:.2f} s, "
               f"robot {df.attrs['robot']}, seed {seed}")
    if fall:
        typer.echo(f"the robot fell at t = {fall['time']:.3f} s (plane {fall['plane']}); "
                   "the log ends there", err=True)


def register(root: typer.Typer) -> None:
    root.command("simulate",
             epilog="Examples:\n\n  ballbot simulate balancing --robot simbot --out bal.csv"
                    "\n\n  ballbot simulate station-keeping --robot simbot --out sk.mcap "
                    "--push t=5,duration=2,force=10,direction_deg=90 --seed 3\n\n"
                    "  ballbot simulate cpi-series --robot simbot --out s1.parquet "
                    "--set facing_sensor=1 --set ref_distance=0.3\n\n"
                    "  ballbot simulate identification --robot simbot --out id --format "
                    "ros2-sqlite3 --param-scale m_b=1.25 --duration 60")(simulate_)

"""``ballbot simulate``: run a scenario and write a synthetic log with ground truth."""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import typer

from ..errors import ConfigError
from ..io import FORMATS, write_log
from ..sim import SCENARIOS, simulate
from .options import parse_pairs, parse_push, robot_option

_BY_SUFFIX = {".csv": "csv", ".parquet": "parquet", ".mcap": "mcap", ".bag": "ros1"}


@contextmanager
def progress_bar(label: str) -> Iterator[Callable[[int, int], None] | None]:
    """A rich progress bar on stderr when it is a terminal; silent otherwise."""
    if not sys.stderr.isatty():
        yield None
        return
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    with Progress(TextColumn(label), BarColumn(), TextColumn("{task.percentage:>3.0f}%"),
                  TimeRemainingColumn(), console=Console(stderr=True), transient=True) as bar:
        task = bar.add_task(label, total=1)

        def update(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total)

        yield update


def infer_format(out: Path, fmt: str | None) -> str:
    if fmt is not None:
        if fmt not in FORMATS:
            raise ConfigError(f"option --format: expected one of {', '.join(FORMATS)}, "
                              f"found {fmt!r}")
        return fmt
    if out.suffix in _BY_SUFFIX:
        return _BY_SUFFIX[out.suffix]
    raise ConfigError(f"option --out {out}: cannot tell the format from the name; give --format "
                      f"({', '.join(FORMATS)})")


def register(app: typer.Typer) -> None:
    @app.command("simulate",
                 epilog="Examples:\n\n  ballbot simulate balancing --robot simbot --out bal.csv"
                        "\n\n  ballbot simulate station-keeping --robot simbot --out sk.mcap "
                        "--push t=5,duration=2,force=10,direction_deg=90 --seed 3\n\n"
                        "  ballbot simulate cpi-series --robot simbot --out s1.parquet "
                        "--set facing_sensor=1 --set ref_distance=0.3\n\n"
                        "  ballbot simulate identification --robot simbot --out id --format "
                        "ros2-sqlite3 --param-scale m_b=1.25 --duration 60")
    def simulate_(
        scenario: str = typer.Argument(..., help=f"One of: {', '.join(SCENARIOS)}."),
        robot: str = robot_option("simbot"),
        out: Path = typer.Option(..., "--out", help="Output file (rosbag2: folder)."),
        fmt: str | None = typer.Option(None, "--format",
                                       help=f"One of {', '.join(FORMATS)} (default: from the "
                                            "suffix of --out)."),
        seed: int = typer.Option(0, "--seed", help="Seed of every random draw."),
        duration: float | None = typer.Option(None, "--duration", help="Seconds."),
        controller: str | None = typer.Option(None, "--controller",
                                              help="pid, lqr or lqr_reduced (default: the "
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
    ) -> None:
        """Simulate SCENARIO in closed loop and write the synthetic log with ground truth."""
        fmt_ = infer_format(out, fmt)
        options = parse_pairs(set_, "--set")
        if push:
            options["pushes"] = [parse_push(p) for p in push]
        with progress_bar(f"simulating {scenario}") as bar:
            df = simulate(scenario, robot, seed=seed, duration=duration,
                          controller=controller,  # type: ignore[arg-type]
                          noise=noise, params=parse_pairs(param, "--param"),
                          param_scale=parse_pairs(param_scale, "--param-scale"),
                          progress=bar, **options)
        path = write_log(df, out, fmt_)
        fall = df.attrs["truth"].get("fall")
        typer.echo(f"wrote {path} ({fmt_}): {len(df)} ticks, {df['t'].iloc[-1]:.2f} s, "
                   f"robot {df.attrs['robot']}, seed {seed}")
        if fall:
            typer.echo(f"the robot fell at t = {fall['time']:.3f} s (plane {fall['plane']}); "
                       "the log ends there", err=True)

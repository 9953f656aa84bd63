"""The ``ballbot`` command line. Commands are thin: parse, call one library function,
write results. The project's own errors become exit code 2 here, in one place."""

from __future__ import annotations

from typing import Any

import typer
from typer.core import TyperGroup

from ..errors import BallbotError


class _Group(TyperGroup):
    """Maps :class:`BallbotError` to a one-paragraph message on stderr and exit code 2."""

    def invoke(self, ctx: Any) -> Any:
        try:
            return super().invoke(ctx)
        except BallbotError as err:
            typer.echo(f"error: {err}", err=True)
            raise typer.Exit(code=2) from err


def _version(value: bool) -> None:
    if value:
        from .. import __version__

        typer.echo(f"ballbot-analysis {__version__}")
        raise typer.Exit()


app = typer.Typer(cls=_Group, no_args_is_help=True, add_completion=False,
                  help="Ballbot logs to calibrations, trajectories, parameters and reports.\n\n"
                       "Examples:\n\n  ballbot demo\n\n  ballbot profile show simbot\n\n"
                       "  ballbot simulate station-keeping --robot simbot --out sk.mcap "
                       "--format mcap --seed 1")


@app.callback()
def _root(version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                       help="Print the version and exit.")) -> None:
    """Ballbot analysis."""


def _register() -> None:
    from . import calibrate_cmd, demo_cmd, ingest_cmd, profile_cmd, report_cmd, simulate_cmd

    app.add_typer(profile_cmd.app, name="profile")
    simulate_cmd.register(app)
    ingest_cmd.register(app)
    calibrate_cmd.register(app)
    report_cmd.register(app)
    demo_cmd.register(app)


_register()


def main() -> None:  # console-script entry point
    app()

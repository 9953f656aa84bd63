"""The ``ballbot`` application: the error boundary, the root options and the commands'
registration (one module per command, ``NAME_cmd.py``, each with a ``register``)."""

from __future__ import annotations

import warnings
from typing import Any

import typer
from typer.core import TyperGroup

from ..errors import BallbotError, BallbotWarning, FitError


def _echo_warning(message: Any, category: type[Warning], *_args: Any, **_kw: Any) -> None:
    if issubclass(category, BallbotWarning):
        typer.echo(f"warning: {message}", err=True)


class _Group(TyperGroup):
    """The one boundary between the project's errors and the user.

    :class:`BallbotError` becomes a one-paragraph message on stderr and exit code 2; so
    does an operating-system error on a named file (permission, disk full, name too long)
    and a request for more memory than the machine has. The project's own warnings are
    printed once each; numpy, pandas and matplotlib warnings are not shown (what the user
    should know of them is reported by the project in its results)."""

    def invoke(self, ctx: Any) -> Any:
        import numpy as np

        try:
            with warnings.catch_warnings(), np.errstate(all="ignore"):
                warnings.simplefilter("ignore")
                warnings.simplefilter("once", BallbotWarning)
                warnings.showwarning = _echo_warning
                return super().invoke(ctx)
        except FitError as err:
            typer.echo(f"error: the fit failed: {err or type(err).__doc__}", err=True)
            raise typer.Exit(code=1) from err
        except BallbotError as err:
            typer.echo(f"error: {err}", err=True)
            raise typer.Exit(code=2) from err
        except OSError as err:
            from ..io.provenance.atomic import disk_full

            if err.filename is None and not disk_full(err):
                raise
            name = (f"{err.filename}" + (f" -> {err.filename2}" if err.filename2 else "")
                    if err.filename is not None else "writing the output")
            typer.echo(f"error: {name}: {err.strerror or err}"
                       + ("; free some space and rerun" if disk_full(err) else ""), err=True)
            raise typer.Exit(code=2) from err
        except MemoryError as err:
            typer.echo("error: the machine ran out of memory for this run; use a shorter or "
                       "smaller configuration (see docs/errors.md, 'resource limits')",
                       err=True)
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
    from . import (
        calibrate_cmd,
        demo_cmd,
        export_cmd,
        identify_cmd,
        ingest_cmd,
        inspect_cmd,
        profile_cmd,
        reconstruct_cmd,
        report_cmd,
        run_cmd,
        sample_data_cmd,
        simulate_cmd,
        tune_cmd,
        validate_cmd,
    )

    for module in (profile_cmd, simulate_cmd, export_cmd, inspect_cmd, ingest_cmd,
                   calibrate_cmd, reconstruct_cmd, identify_cmd, report_cmd, run_cmd, demo_cmd,
                   sample_data_cmd, validate_cmd, tune_cmd):
        module.register(app)


_register()


def main() -> None:  # console-script entry point
    app()

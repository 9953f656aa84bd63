"""The ``ballbot`` application: the error boundary, the root options and the commands
(one module per command, ``NAME_cmd.py``, each with a ``register``, listed in
:data:`COMMANDS` and imported only when its command is used)."""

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
        try:  # (numpy's floating-point warnings are warnings too: the filter hides them)
            with warnings.catch_warnings():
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
                       "smaller configuration (fewer logs, batch members or bootstrap "
                       "replicates, a shorter duration), or set BALLBOT_MEMORY_BUDGET (bytes, "
                       "or e.g. '4 GiB') so that the run is refused before it starts",
                       err=True)
            raise typer.Exit(code=2) from err


#: every command, in the order of ``ballbot --help``: name -> (its module, the first
#: paragraph of its help). A command's module (and the libraries it needs) is imported
#: only when the command is run or its own help is asked for, so ``ballbot --help`` and
#: ``--version`` start at once; tests/test_cli.py checks this table against the commands.
COMMANDS: dict[str, tuple[str, str]] = {
    "simulate": ("simulate_cmd", "Simulate SCENARIO in closed loop and write the synthetic "
                 "log with ground truth."),
    "export": ("export_cmd", "Export one topic, one row per message, fields flattened "
               "(dotted names)."),
    "inspect": ("inspect_cmd", "Topics or columns, types, counts, rates, time range, gaps "
                "and clock offsets."),
    "ingest": ("ingest_cmd", "Ingest logs into canonical Parquet files plus manifest.json."),
    "reconstruct": ("reconstruct_cmd", "Global position of the ball from odometry and "
                    "orientation."),
    "identify": ("identify_cmd", "Identify the planar model's constants from logs, with "
                 "intervals and a verdict."),
    "report": ("report_cmd", "Balancing / station-keeping / trajectory report, log beside "
               "simulation."),
    "compare": ("compare_cmd", "Compare reports: a table of their metrics, box plots by "
                "robot and date, and their lean, torque and path overlaid."),
    "run": ("run_cmd", "Run a pipeline over many logs, re-running only what changed."),
    "demo": ("demo_cmd", "Run the main job on the shipped sample data and compare it with "
             "the truth."),
    "sample-data": ("sample_data_cmd", "Regenerate the sample data (byte-identical for the "
                    "same package versions)."),
    "validate-model": ("validate_cmd", "Linear and nonlinear planar models against a 3-D "
                       "rigid-body model in MuJoCo."),
    "tune": ("tune_cmd", "Tune a controller's gains by Bayesian optimisation (a Gaussian "
             "process with a Matérn kernel, expected improvement, bounds that widen when the "
             "optimum sits on one)."),
    "profile": ("profile_cmd", "Robot profiles: list, show (with derived quantities) and "
                "check."),
    "calibrate": ("calibrate_cmd", "Mouse-sensor calibration."),
}


def load_command(name: str) -> Any:
    """The click command ``name``, its module imported now (see :data:`COMMANDS`)."""
    import importlib

    module = importlib.import_module(f".{COMMANDS[name][0]}", __package__)
    holder = typer.Typer()
    module.register(holder)
    return tidy_help(typer.main.get_group(holder).commands[name])


def reflow(text: str | None) -> str | None:
    """A docstring's paragraphs as single lines (the help renderer keeps its line
    breaks, so a paragraph wrapped at 88 columns broke again at 80 into orphan words);
    indented lines (examples) and list items keep theirs."""
    if not text:
        return text
    out = []
    for para in text.split("\n\n"):
        lines = para.split("\n")
        keep = any(ln.startswith((" ", "\t", "- ", "* ")) for ln in lines[1:])
        out.append(para if keep else " ".join(ln.strip() for ln in lines))
    return "\n\n".join(out)


def _choices(annotation: Any) -> list[str]:
    """The values of an Enum annotation (or of the Enum in ``Enum | None``)."""
    import enum
    import typing

    for a in (annotation, *typing.get_args(annotation)):
        if isinstance(a, type) and issubclass(a, enum.Enum):
            return [str(e.value) for e in a]
    return []


def tidy_help(cmd: Any) -> Any:
    """``cmd`` (and its subcommands) with reflowed help and, for an option or argument
    of fixed choices, a short metavar (its name) and the choices in its help: a metavar
    like ``<balancing|station-keeping|...>`` is broken inside a word at 80 columns."""
    cmd.help = reflow(cmd.help)
    for p in cmd.params:
        choices = _choices(getattr(getattr(p, "type_descriptor", None), "annotation", None))
        if choices and p.metavar is None:
            p.metavar = p.name.upper()
            p.show_choices = False
            p.help = f"{p.help or ''} One of: {', '.join(choices)}.".strip()
    for sub in getattr(cmd, "commands", {}).values():
        tidy_help(sub)
    return cmd


class _Lazy(_Group):
    """The root group: commands from :data:`COMMANDS`, each loaded when first needed. While
    the root's own help is drawn, a command not loaded yet is shown by its name and the
    help in the table (nothing is imported for it)."""

    _listing = False

    def list_commands(self, ctx: Any) -> list[str]:
        return [*COMMANDS, *(n for n in self.commands if n not in COMMANDS)]

    def get_command(self, ctx: Any, cmd_name: str) -> Any:
        cmd = self.commands.get(cmd_name)
        if cmd is None and cmd_name in COMMANDS:
            if self._listing:
                import click

                return click.Command(cmd_name, help=COMMANDS[cmd_name][1])
            cmd = self.commands[cmd_name] = load_command(cmd_name)
        return cmd

    def format_help(self, ctx: Any, formatter: Any) -> None:
        self._listing = True
        try:
            super().format_help(ctx, formatter)
        finally:
            self._listing = False


def _version(value: bool) -> None:
    if value:
        from .. import __version__

        typer.echo(f"ballbot-analysis {__version__}")
        raise typer.Exit()


app = typer.Typer(cls=_Lazy, no_args_is_help=True, add_completion=False,
                  help="Ballbot logs to calibrations, trajectories, parameters and reports.\n\n"
                       "Examples:\n\n  ballbot demo\n\n  ballbot profile show simbot\n\n"
                       "  ballbot simulate station-keeping --robot simbot --out sk.mcap "
                       "--format mcap --seed 1")


@app.callback()
def _root(version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                       help="Print the version and exit.")) -> None:
    """Ballbot analysis."""


def main() -> None:  # console-script entry point
    app()

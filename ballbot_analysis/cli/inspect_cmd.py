"""``ballbot inspect``: what a log holds, before any analysis."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from ..io.ingest.inspect import format_inspection, inspect_log
from .options import recover_option


def inspect(log: Path = typer.Argument(...),
            robot: str | None = typer.Option(None, "--robot",
                                             help="Also show which canonical columns "
                                                  "this profile can fill."),
            as_json: bool = typer.Option(False, "--json"),
            recover: bool = recover_option()) -> None:
    """Topics or columns, types, counts, rates, time range, gaps and clock offsets."""
    info = inspect_log(log, robot, recover=recover)
    typer.echo(json.dumps(info, indent=2, default=str) if as_json
               else format_inspection(info))


def register(root: typer.Typer) -> None:
    root.command(epilog="Examples:\n\n  ballbot inspect run.bag\n\n"
                    "  ballbot inspect run.mcap --robot simbot --json")(inspect)

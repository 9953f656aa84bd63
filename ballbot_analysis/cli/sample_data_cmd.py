"""``ballbot sample-data``: regenerate the shipped sample data."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from ..sample_data import make_sample_data
from .options import overwrite_option


def sample_data(out: Path = typer.Option(Path("sample_data"), "--out", help="Folder."),
                overwrite: bool = overwrite_option()) -> None:
    """Regenerate the sample data (byte-identical for the same package versions)."""
    index = make_sample_data(out, overwrite=overwrite)
    typer.echo(json.dumps([{k: e[k] for k in ("file", "format", "scenario", "ticks")}
                           for e in index], indent=1))


def register(root: typer.Typer) -> None:
    root.command("sample-data", epilog="Example:\n\n  ballbot sample-data --out sample_data"
                 )(sample_data)

"""``ballbot compare``: reports side by side."""

from __future__ import annotations

from pathlib import Path

import typer

from .options import overwrite_option


def compare(runs: list[Path] = typer.Argument(..., help="Report folders (ballbot report "
                                              "--out), their metrics.json, or folders of "
                                              "reports such as a pipeline's output."),
            out: Path = typer.Option(..., "--out", help="Folder for compare.html, "
                                     "compare.csv and manifest.json."),
            overwrite: bool = overwrite_option()) -> None:
    """Compare reports: a table of their metrics, box plots by robot and date, and their
    lean, torque and path overlaid.

    The table is also written as compare.csv; box plots by kind are added when the
    reports are of several kinds; every figure is interactive (zoom, pan, hover)."""
    from ..report.compare import load_runs, write_comparison

    found = load_runs(list(runs))
    files = write_comparison(found, out, overwrite=overwrite)
    typer.echo(f"compared {len(found)} reports: wrote {', '.join(files)} in {out}")


def register(root: typer.Typer) -> None:
    root.command(epilog="Examples:\n\n  ballbot compare reports/sk_01 reports/sk_02 --out "
                        "reports/compare\n\n  ballbot compare nightly/ --out nightly-compare"
                 )(compare)

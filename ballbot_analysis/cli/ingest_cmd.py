"""``ballbot ingest``: logs into canonical Parquet (or CSV) tables."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer

from .. import __version__, profiles
from ..io import read_log, write_json, write_parquet
from ..io.provenance.atomic import staged_outputs
from ..io.provenance.manifest import manifest
from .options import input_paths, overwrite_option, recover_option, robot_option


def ingest(logs: list[Path] = typer.Argument(..., help="One or more logs."),
           robot: str = robot_option(),
           out: Path = typer.Option(..., "--out", help="Output folder."),
           recover: bool = recover_option(),
           overwrite: bool = overwrite_option()) -> None:
    """Ingest logs into canonical Parquet files plus manifest.json."""
    prof = profiles.load(robot)
    names = [p.name.removesuffix(".mcap").removesuffix(".bag").split(".")[0] or "log"
             for p in logs]
    if len(set(names)) != len(names):
        names = [f"{i:03d}_{n}" for i, n in enumerate(names)]
    with staged_outputs("ingest", folder=out, inputs=input_paths(prof, logs),
                        overwrite=overwrite) as stage:
        tmp = stage.dir
        entries = []
        for path, name in zip(logs, names, strict=True):
            df = read_log(path, prof, recover=recover)
            target = f"{name}.parquet"
            write_parquet(df, tmp / target)
            entries.append({"input": str(path), "sha256": df.attrs["sha256"],
                            "output": target, "ticks": len(df),
                            "duration_s": float(df["t"].iloc[-1]),
                            "gaps": df.attrs.get("gaps", []),
                            "warnings": df.attrs.get("warnings", []),
                            "skipped": df.attrs.get("skipped", []),
                            "lost": df.attrs.get("lost"),
                            "checksums": df.attrs.get("checksums") or _checksums(df)})
            typer.echo(f"{path} -> {out / target}: {len(df)} ticks")
        write_json(tmp / "manifest.json", manifest(
            "ingest", entries, prof, {"recover": recover},
            outputs=[e["output"] for e in entries] + ["manifest.json"],
            package_version=__version__,
            robot_profile=prof.model_dump(mode="json", by_alias=True), recover=recover))


def register(root: typer.Typer) -> None:
    root.command(epilog="Examples:\n\n  ballbot ingest run1.bag run2.mcap --robot simbot "
                    "--out ingested/\n\n  ballbot ingest log.txt --robot my_robot.toml "
                    "--out ingested/")(ingest)


def _checksums(df: Any) -> str:
    """What a table log's data was checksummed with (a container's is in its attrs)."""
    if df.attrs.get("format") == "parquet":
        return "page checksums, where the writer stored them (the project's own do)"
    return "none: a text log carries no checksums"

"""``ballbot export``, ``ballbot ingest`` and ``ballbot inspect``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import typer

from .. import __version__, profiles
from ..errors import ConfigError
from ..io import read_log, read_topic, write_csv, write_json, write_parquet
from ..io.ingest.inspect import format_inspection, inspect_log
from ..io.provenance.atomic import staged_outputs
from ..io.provenance.manifest import manifest
from ..io.writers.canonical import sidecar_path
from .options import input_paths, overwrite_option, recover_option, robot_option


def register(app: typer.Typer) -> None:
    @app.command(epilog="Examples:\n\n  ballbot export run.bag --topic /imu/data --out imu.parquet"
                        "\n\n  ballbot export rosbag2_dir --topic /odom --out odom.csv")
    def export(log: Path = typer.Argument(..., help="Bag, rosbag2 folder, .mcap or .db3."),
               topic: str = typer.Option(..., "--topic", help="Topic to export."),
               out: Path = typer.Option(..., "--out", help="FILE.parquet or FILE.csv."),
               recover: bool = recover_option(),
               overwrite: bool = overwrite_option()) -> None:
        """Export one topic, one row per message, fields flattened (dotted names)."""
        if out.suffix not in (".parquet", ".csv"):
            raise ConfigError(f"option --out {out}: expected a .parquet or .csv file")
        files = [out] if out.suffix == ".parquet" else [out, sidecar_path(out)]
        with staged_outputs("export", files, inputs=[log], overwrite=overwrite) as stage:
            df = read_topic(log, topic, recover=recover)
            if out.suffix == ".csv":  # variable-size arrays become JSON lists in a CSV cell
                for col in df.columns:
                    if df[col].dtype == object and len(df) and not isinstance(df[col].iloc[0],
                                                                              str):
                        df[col] = df[col].map(lambda v: json.dumps(np.asarray(v).tolist()))
            (write_parquet if out.suffix == ".parquet" else write_csv)(df, stage.path(out))
        typer.echo(f"wrote {out}: {len(df)} messages of {topic} ({df.attrs['msgtype']}, "
                   f"{df.attrs['decoder']} decode)")
        for w in df.attrs.get("warnings", []):
            typer.echo(f"warning: {w}", err=True)

    @app.command(epilog="Examples:\n\n  ballbot inspect run.bag\n\n"
                        "  ballbot inspect run.mcap --robot simbot --json")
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

    @app.command(epilog="Examples:\n\n  ballbot ingest run1.bag run2.mcap --robot simbot "
                        "--out ingested/\n\n  ballbot ingest log.txt --robot my_robot.toml "
                        "--out ingested/")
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
                                "lost": df.attrs.get("lost")})
                typer.echo(f"{path} -> {out / target}: {len(df)} ticks")
            write_json(tmp / "manifest.json", manifest(
                "ingest", entries, prof, {"recover": recover},
                outputs=[e["output"] for e in entries] + ["manifest.json"],
                package_version=__version__,
                robot_profile=prof.model_dump(mode="json", by_alias=True), recover=recover))

"""``ballbot export``: one topic of a container as a table."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import typer

from ..errors import ConfigError
from ..io import read_topic, write_csv, write_parquet
from ..io.provenance.atomic import staged_outputs
from ..io.writers.canonical import sidecar_path
from .options import overwrite_option, recover_option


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


def register(root: typer.Typer) -> None:
    root.command(epilog="Examples:\n\n  ballbot export run.bag --topic /imu/data --out imu.parquet"
                    "\n\n  ballbot export rosbag2_dir --topic /odom --out odom.csv")(export)

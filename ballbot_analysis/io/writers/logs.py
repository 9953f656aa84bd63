"""One entry point for writing a canonical log in any supported format."""

from __future__ import annotations

import os
from pathlib import Path

import pandas as pd

from ...errors import ConfigError
from .canonical import write_csv, write_parquet
from .ros import write_ros

#: the formats :func:`write_log` writes
FORMATS = ("csv", "parquet", "mcap", "ros1", "ros2-sqlite3", "ros2-mcap")
_SUFFIX = {"csv": ".csv", "parquet": ".parquet", "mcap": ".mcap", "ros1": ".bag",
           "ros2-sqlite3": "", "ros2-mcap": ""}


def default_suffix(fmt: str) -> str:
    """The file suffix a log format is written with (``mcap`` -> ``.mcap``; folders have none)."""
    return _SUFFIX[fmt]


def write_log(df: pd.DataFrame, path: str | os.PathLike[str], fmt: str) -> Path:
    """Write ``df`` as ``fmt`` (one of :data:`FORMATS`); rosbag2 formats make a folder."""
    if fmt == "csv":
        return write_csv(df, path)
    if fmt == "parquet":
        return write_parquet(df, path)
    if fmt in ("mcap", "ros1", "ros2-sqlite3", "ros2-mcap"):
        return write_ros(df, path, fmt)  # type: ignore[arg-type]
    raise ConfigError(f"format '{fmt}': expected one of {', '.join(FORMATS)}")

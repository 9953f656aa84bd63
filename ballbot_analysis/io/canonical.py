"""Canonical logs on disk: Parquet (attrs in the file's metadata) and CSV (attrs in a
``<name>.meta.json`` sidecar). Both are written atomically and reproducibly."""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from .atomic import atomic_path

ATTRS_KEY = b"ballbot.attrs"


def attrs_json(attrs: Mapping[Any, Any]) -> str:
    """Canonical JSON of a frame's attrs (sorted keys, so the bytes are reproducible)."""
    return json.dumps(attrs, sort_keys=True, default=_jsonable, allow_nan=True)


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON-serialisable: {type(value).__name__}")


def sidecar_path(path: str | os.PathLike[str]) -> Path:
    return Path(f"{os.fspath(path)}.meta.json")


def write_parquet(df: pd.DataFrame, path: str | os.PathLike[str]) -> Path:
    table = pa.Table.from_pandas(df, preserve_index=False)
    meta = dict(table.schema.metadata or {})
    meta[ATTRS_KEY] = attrs_json(df.attrs).encode()
    table = table.replace_schema_metadata(meta)
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp, compression="zstd")
    return Path(path)


def write_csv(df: pd.DataFrame, path: str | os.PathLike[str]) -> Path:
    """CSV with shortest round-trip floats (exact); attrs in a sidecar."""
    with atomic_path(path) as tmp:
        df.to_csv(tmp, index=False, lineterminator="\n")  # repr floats: exact round trip
    write_json(sidecar_path(path), df.attrs)
    return Path(path)


def write_json(path: str | os.PathLike[str], data: Any) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(data, sort_keys=True, indent=2, default=_jsonable) + "\n",
                       encoding="utf-8")
    return Path(path)


def read_parquet(path: str | os.PathLike[str]) -> pd.DataFrame:
    table = pq.read_table(path)
    df = table.to_pandas()
    raw = (table.schema.metadata or {}).get(ATTRS_KEY)
    df.attrs = json.loads(raw) if raw else {}
    return df


def read_csv(path: str | os.PathLike[str]) -> pd.DataFrame:
    df = pd.read_csv(path)
    for c in df.columns:
        if c.startswith("mouse") and df[c].dtype.kind in "iu":
            df[c] = df[c].astype(np.int64)
    side = sidecar_path(path)
    df.attrs = json.loads(side.read_text(encoding="utf-8")) if side.exists() else {}
    return df

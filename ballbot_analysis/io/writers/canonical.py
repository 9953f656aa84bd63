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

from ..provenance.atomic import atomic_path

ATTRS_KEY = b"ballbot.attrs"


def attrs_json(attrs: Mapping[Any, Any]) -> str:
    """Canonical JSON of a frame's attrs (sorted keys, so the bytes are reproducible;
    NaN and infinity become null, so it is valid JSON)."""
    return json.dumps(finite_json(attrs), sort_keys=True, allow_nan=False)


def finite_json(value: Any) -> Any:
    """``value`` as plain JSON data: numpy scalars and arrays as numbers and lists, paths
    as strings, and NaN / infinity as ``None`` (JSON has no NaN: a bare ``NaN`` would make
    the file unreadable by strict parsers)."""
    if isinstance(value, dict):
        return {str(k) if not isinstance(k, str) else k: finite_json(v)
                for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [finite_json(v) for v in value]
    if isinstance(value, np.ndarray):
        return finite_json(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float):
        return value if np.isfinite(value) else None
    if isinstance(value, Path):
        return str(value)
    if value is None or isinstance(value, str | int | bool):
        return value
    raise TypeError(f"not JSON-serialisable: {type(value).__name__}")


def read_json(path: str | os.PathLike[str], what: str, max_bytes: int = 1 << 28
              ) -> dict[str, Any]:
    """A JSON file that must hold an object; a :class:`FormatError` naming the file and
    saying what was found otherwise (not UTF-8, not JSON, a list...)."""
    from ...errors import FormatError
    from ..provenance.inputs import read_bytes

    p = Path(path)
    raw = read_bytes(p, max_bytes)
    try:
        data = json.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as err:
        raise FormatError(f"{p}: not a {what}: not UTF-8 text (byte {raw[err.start]:#04x} at "
                          f"position {err.start})") from err
    except ValueError as err:
        raise FormatError(f"{p}: not a {what}: not valid JSON ({err})") from err
    if not isinstance(data, dict):
        raise FormatError(f"{p}: not a {what}: expected a JSON object, found a "
                          f"{type(data).__name__}")
    return data


def sidecar_path(path: str | os.PathLike[str]) -> Path:
    return Path(f"{os.fspath(path)}.meta.json")


def write_parquet(df: pd.DataFrame, path: str | os.PathLike[str]) -> Path:
    """Write a canonical table as Parquet (zstd, page checksums, attrs in the metadata),
    atomically."""
    table = pa.Table.from_pandas(df, preserve_index=False)
    meta = dict(table.schema.metadata or {})
    meta[ATTRS_KEY] = attrs_json(df.attrs).encode()
    table = table.replace_schema_metadata(meta)
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp, compression="zstd", write_page_checksum=True)
    return Path(path)


def write_csv(df: pd.DataFrame, path: str | os.PathLike[str]) -> Path:
    """CSV with shortest round-trip floats (exact); attrs in a sidecar."""
    with atomic_path(path) as tmp:
        df.to_csv(tmp, index=False, lineterminator="\n")  # repr floats: exact round trip
    write_json(sidecar_path(path), df.attrs)
    return Path(path)


def json_bytes(data: Any) -> bytes:
    """The bytes :func:`write_json` writes for ``data`` (sorted keys, no NaN)."""
    return (json.dumps(finite_json(data), sort_keys=True, indent=2, allow_nan=False)
            + "\n").encode("utf-8")


def write_json(path: str | os.PathLike[str], data: Any) -> Path:
    """Write ``data`` as JSON (sorted keys, indented, no NaN), atomically."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(json_bytes(data))
    return Path(path)


def read_parquet(path: str | os.PathLike[str]) -> pd.DataFrame:
    """A canonical Parquet table (page checksums verified), attrs from the file's metadata."""
    table = pq.read_table(path, page_checksum_verification=True)
    df = table.to_pandas()
    raw = (table.schema.metadata or {}).get(ATTRS_KEY)
    df.attrs = json.loads(raw) if raw else {}
    return df


def read_csv(path: str | os.PathLike[str]) -> pd.DataFrame:
    """A canonical CSV table, with its attrs from the ``.meta.json`` sidecar when there is one;
    mouse counts as int64."""
    df = pd.read_csv(path)
    for c in df.columns:
        if c.startswith("mouse") and df[c].dtype.kind in "iu":
            df[c] = df[c].astype(np.int64)
    side = sidecar_path(path)
    attrs: dict[Any, Any] = read_json(side, "sidecar of frame attrs") if side.exists() else {}
    df.attrs = attrs
    return df

"""Provenance of every output: the command, its inputs' hashes, the robot profile, the
options and the versions of the package and of what it is built on (schema
``ballbot.manifest/1``). Nothing in it depends on the time or the machine's paths
beyond the paths the user passed, so the same run gives the same bytes."""

from __future__ import annotations

import platform
from collections.abc import Mapping, Sequence
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

import pandas as pd

from ... import __version__
from .hashing import sha256_path

SCHEMA = "ballbot.manifest/1"
DEPENDENCIES = ("numpy", "scipy", "pandas", "pyarrow", "scikit-learn", "matplotlib",
                "rosbags", "mcap", "mcap-ros2-support", "mcap-ros1-support", "pydantic",
                "pint", "typer", "numba", "mujoco")


def versions() -> dict[str, str | None]:
    out: dict[str, str | None] = {"python": platform.python_version(),
                                  "ballbot-analysis": __version__}
    for name in DEPENDENCIES:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = None
    return out


def input_entry(path: str | Path, log: pd.DataFrame | None = None) -> dict[str, Any]:
    """A log's path and content hash (from its attrs when ingested, else hashed)."""
    sha = log.attrs.get("sha256") if log is not None else None
    if sha is None and Path(path).exists():
        sha = sha256_path(path)
    entry: dict[str, Any] = {"path": str(path), "sha256": sha}
    if log is not None and log.attrs.get("lost"):
        entry["lost"] = log.attrs["lost"]  # read with --recover: what was not read
    return entry


def manifest(command: str, inputs: Sequence[Mapping[str, Any]], profile: Any = None,
             options: Mapping[str, Any] | None = None,
             outputs: Sequence[str] | None = None, **extra: Any) -> dict[str, Any]:
    out: dict[str, Any] = {"schema": SCHEMA, "command": command, "versions": versions(),
                           "inputs": [dict(i) for i in inputs]}
    if profile is not None:
        from ...profiles import source_of

        src = source_of(profile)
        out["robot"] = profile.name
        out["robot_profile_sha256"] = sha256_path(src) if src and Path(src).exists() else None
    if options is not None:
        out["options"] = {k: (str(v) if isinstance(v, Path) else v) for k, v in options.items()}
    if outputs is not None:
        out["outputs"] = list(outputs)
    out.update(extra)
    return out

"""Batch pipelines: a TOML file names input groups (globs of logs, a robot each) and the
steps to run over them (ingest, calibrate, reconstruct, identify, report); ``run`` plans
them by content hash, runs what changed in this process, local processes or on a Dask
cluster, and writes an index, a summary and JUnit XML over every log."""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import attach

__all__ = [
    "SCHEMA",
    "LoadedPipeline",
    "Pipeline",
    "RunResult",
    "load",
    "run",
]

__getattr__, __dir__ = attach(__name__, {
    "LoadedPipeline": ".config",
    "Pipeline": ".config",
    "RunResult": ".runner",
    "SCHEMA": ".config",
    "load": ".config",
    "run": ".runner",
})

if TYPE_CHECKING:  # what the names are, for type checkers and editors
    from .config import SCHEMA, LoadedPipeline, Pipeline, load
    from .runner import RunResult, run

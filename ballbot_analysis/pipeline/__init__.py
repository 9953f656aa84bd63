"""Batch pipelines: a TOML file names input groups (globs of logs, a robot each) and the
steps to run over them (ingest, calibrate, reconstruct, identify, report); ``run`` plans
them by content hash, runs what changed in this process, local processes or on a Dask
cluster, and writes an index, a summary and JUnit XML over every log."""

from .config import SCHEMA, LoadedPipeline, Pipeline, load
from .run import RunResult, run

__all__ = ["SCHEMA", "LoadedPipeline", "Pipeline", "RunResult", "load", "run"]

"""Pipeline configuration (``ballbot.pipeline/1``): a TOML file naming input groups and
the steps to run over them, validated like a robot profile (unknown keys rejected, every
error names the file and the key).

Paths (globs of logs, robot profiles given as paths, the output root) are relative to
the configuration file's folder, so a pipeline and its data can move together.
"""

from __future__ import annotations

import glob
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, ValidationError, field_validator, model_validator

from ..errors import ConfigError
from ..profiles import format_validation_error, parse_toml, read_config_text
from ..profiles.schema import Length, Strict

#: the ``schema`` a pipeline file declares
SCHEMA = "ballbot.pipeline/1"
NAME = r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$"  # a group's or step's name: also a folder name


class InputGroup(Strict):
    """Logs of one robot: globs relative to the pipeline file."""

    robot: str = Field(min_length=1, description="shipped profile name or .toml path")
    logs: list[str] = Field(min_length=1, max_length=1000)
    exclude: list[str] = Field(default_factory=list, max_length=1000,
                               description="file-name patterns left out")


class _Step(Strict):
    inputs: list[str] = Field(min_length=1, max_length=1000, description="input groups")
    recover: bool = False


class IngestStep(_Step):
    stage: Literal["ingest"]


class CpiStep(_Step):
    stage: Literal["calibrate-cpi"]
    ref_distance: Length = Field(gt=0, description="reference travel l_ref")
    method: Literal["pinv", "l1"] = "pinv"
    cpi_ref: float | None = Field(default=None, gt=0)


class YawStep(_Step):
    stage: Literal["calibrate-yaw"]


class _UsesCalibration(_Step):
    calibration: list[str] = Field(default_factory=list, max_length=2,
                                   description="calibrate-cpi / calibrate-yaw steps")


class ReconstructStep(_UsesCalibration):
    stage: Literal["reconstruct"]


class IdentifyStep(_UsesCalibration):
    stage: Literal["identify"]
    per: Literal["log", "group"] = "log"
    friction: bool = False
    segment: float | None = Field(default=None, ge=0.05, le=60)
    bootstrap: int = Field(default=2000, ge=50, le=100_000)
    seed: int = Field(default=0, ge=0)
    sensor_bias: bool = True
    delay: bool = False
    method: Literal["auto", "kalman", "shooting"] = "auto"


class ReportStep(_UsesCalibration):
    stage: Literal["report"]
    kind: Literal["auto", "balancing", "station-keeping", "trajectory"] = "auto"
    params: str | None = Field(default=None, description="an identify step")
    simulate: bool = True
    check: list[str] = Field(default_factory=list, max_length=200)
    figures: list[str] | None = Field(
        default=None, max_length=20, description="the figures to draw (default all; [] "
        "none, the fastest)")
    png: bool = Field(default=False, description="also write each figure as a PNG (the "
                      "page's figures are interactive either way)")

    @field_validator("figures")
    @classmethod
    def _figures(cls, v: list[str] | None) -> list[str] | None:
        from ..report.figures import figure_selection

        try:
            figure_selection(v)
        except ConfigError as err:
            raise ValueError(str(err).removeprefix("figures: ")) from err
        return v


Step = Annotated[IngestStep | CpiStep | YawStep | ReconstructStep | IdentifyStep | ReportStep,
                 Field(discriminator="stage")]
STAGES = ("ingest", "calibrate-cpi", "calibrate-yaw", "reconstruct", "identify", "report")
GROUP_STAGES = ("calibrate-cpi", "calibrate-yaw")  # one result from all the step's logs


class Pipeline(Strict):
    schema_: Literal["ballbot.pipeline/1"] = Field(alias="schema")
    name: str = Field(pattern=NAME)
    description: str = ""
    output: str = Field(min_length=1, description="output root, relative to this file")
    inputs_root: str = Field(default=".", min_length=1,
                             description="where the globs start, relative to this file")
    inputs: dict[str, InputGroup] = Field(min_length=1, max_length=1000)
    steps: dict[str, Step] = Field(min_length=1, max_length=100)
    checks: dict[Literal["balancing", "station-keeping", "trajectory"], list[str]] = Field(
        default_factory=dict)

    @field_validator("inputs", "steps")
    @classmethod
    def _names(cls, v: dict[str, Any]) -> dict[str, Any]:
        import re

        for k in v:
            if not re.match(NAME, k):
                raise ValueError(f"name {k!r}: expected letters, digits, '_', '-' or '.' "
                                 "(it becomes a folder name)")
        return v

    @model_validator(mode="after")
    def _references(self) -> Pipeline:
        from ..report import parse_checks

        for name, step in self.steps.items():
            for g in step.inputs:
                if g not in self.inputs:
                    raise ValueError(f"steps.{name}: input group {g!r} is not in [inputs] "
                                     f"(have: {', '.join(sorted(self.inputs))})")
            if isinstance(step, _UsesCalibration):
                for c in step.calibration:
                    ref = self.steps.get(c)
                    if ref is None or ref.stage not in GROUP_STAGES:
                        raise ValueError(f"steps.{name}: calibration {c!r} is not a "
                                         "calibrate-cpi or calibrate-yaw step")
                if len({self.steps[c].stage for c in step.calibration}) < len(step.calibration):
                    raise ValueError(f"steps.{name}: two calibrations of the same kind")
            if isinstance(step, ReportStep):
                if step.params is not None:
                    ref = self.steps.get(step.params)
                    if ref is None or ref.stage != "identify":
                        raise ValueError(f"steps.{name}: params {step.params!r} is not an "
                                         "identify step")
                try:
                    parse_checks(step.check)
                except ConfigError as err:
                    raise ValueError(f"steps.{name}: {err}") from err
            if step.stage in (*GROUP_STAGES, "identify"):
                robots = {self.inputs[g].robot for g in step.inputs}
                if (step.stage in GROUP_STAGES or getattr(step, "per", "") == "group") \
                        and len(robots) > 1:
                    raise ValueError(f"steps.{name}: one result from logs of different "
                                     f"robots ({', '.join(sorted(robots))}); split the step")
        for kind, checks in self.checks.items():
            try:
                parse_checks(checks)
            except ConfigError as err:
                raise ValueError(f"checks.{kind}: {err}") from err
        return self


@dataclass(frozen=True)
class LoadedPipeline:
    """A validated pipeline with its file's folder (what relative paths start from)."""

    config: Pipeline
    path: Path
    text_sha256: str
    inputs_override: Path | None = None

    @property
    def base(self) -> Path:
        """The pipeline file's folder: relative paths in it start here."""
        return self.path.parent

    @property
    def inputs_root(self) -> Path:
        """Where the input globs start (``--inputs`` overrides the file's key), absolute:
        the tasks carry absolute paths, so a worker started in another folder (a Dask
        worker) reads the same files."""
        if self.inputs_override is not None:
            return Path(os.path.abspath(self.inputs_override))
        return Path(os.path.abspath(self.base / self.config.inputs_root))

    def output_root(self, override: str | os.PathLike[str] | None = None) -> Path:
        """The output root: ``override`` when given, else the file's ``output`` relative to the
        file."""
        return Path(override) if override is not None else self.base / self.config.output

    def robot(self, group: str) -> str:
        """A group's robot as ``profiles.load`` takes it: a shipped name, or a path
        resolved against the pipeline's folder."""
        r = self.config.inputs[group].robot
        if r.endswith(".toml") or "/" in r or os.sep in r:
            return os.path.abspath(self.base / r)
        return r

    def logs(self, group: str, outputs: Path | None = None) -> list[Path]:
        """The group's logs: every glob expanded (sorted, each file once), the exclusions,
        the logs' metadata sidecars (``LOG.meta.json``) and anything inside the output
        root ``outputs`` left out (a pipeline never reads its own results as logs). A
        glob that matches nothing is an error naming it."""
        import fnmatch

        g = self.config.inputs[group]
        out = os.path.realpath(outputs) if outputs is not None else None
        found: dict[str, Path] = {}
        for pattern in g.logs:
            hits = sorted(glob.glob(str(self.inputs_root / pattern), recursive=True))
            hits = [h for h in hits if not any(fnmatch.fnmatch(Path(h).name, x)
                                               for x in g.exclude)
                    and not (out and (os.path.realpath(h) + os.sep).startswith(out + os.sep))
                    and not _sidecar(h)]
            if not hits:
                root = os.path.realpath(self.inputs_root)
                if out and (root + os.sep).startswith(out + os.sep):
                    raise ConfigError(f"pipeline {self.path}: the output root {outputs} is "
                                      f"(or holds) the inputs' root {self.inputs_root}: a "
                                      "pipeline never reads its own outputs as logs, so "
                                      "nothing is left to read; choose an output root "
                                      "outside the archive (--out or key 'output')")
                raise ConfigError(f"pipeline {self.path}: key 'inputs.{group}.logs': the "
                                  f"pattern {pattern!r} matches no log (relative to "
                                  f"{self.inputs_root})")
            for h in hits:
                found.setdefault(os.path.normpath(h), Path(os.path.normpath(h)))
        return [found[k] for k in sorted(found)]


def _sidecar(path: str) -> bool:
    """``LOG.meta.json`` beside ``LOG`` is part of that log (its metadata), not a log."""
    return path.endswith(".meta.json") and os.path.exists(path.removesuffix(".meta.json"))


def load(path: str | os.PathLike[str],
         inputs_root: str | os.PathLike[str] | None = None) -> LoadedPipeline:
    """Read and validate a pipeline file; errors name the file and the key.
    ``inputs_root`` replaces the file's ``inputs_root`` (the same pipeline over another
    copy of the archive)."""
    import hashlib

    p = Path(path)
    text = read_config_text(p, "pipeline")
    data = parse_toml(text, "pipeline", p)
    try:
        cfg = Pipeline.model_validate(data)
    except ValidationError as err:
        raise ConfigError(format_validation_error(
            f"pipeline {p}", err, lambda parts, x: len(parts) == 2 and parts[0] == "steps"
            and x in STAGES)) from err
    root = None
    if inputs_root is not None:
        root = Path(inputs_root)
        if not root.is_dir():
            raise ConfigError(f"inputs {str(root)!r}: no such folder")
    return LoadedPipeline(cfg, p, hashlib.sha256(text.encode()).hexdigest(), root)

"""From a pipeline file to tasks with content-based cache keys.

A task's key is the sha256 of: its stage and resolved options, its robot profile's
content, its logs' contents, the keys of the tasks it reads from, and the versions of
the package and of what it is built on. A task whose folder holds a manifest with the
same key and every listed output is *cached*; otherwise the plan says why it runs.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import ConfigError
from ..io.provenance.hashing import sha256_path
from .config import GROUP_STAGES, STAGES, LoadedPipeline, ReportStep
from .tasks import PRODUCT, STATUS, Outcome, Task

ORDER = STAGES  # an order in which every step's upstream comes first


@dataclass
class Planned:
    task: Task
    run: bool
    reason: str                 # why it runs, or "cached"
    cached: Outcome | None = None


def _digest(obj: Any) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, separators=(",", ":"),
                                     default=str).encode()).hexdigest()


def _display(path: Path, base: Path) -> str:
    """A log's name as manifests and the summary show it: relative to the inputs' root
    (so the same archive gives the same bytes wherever it is checked out)."""
    try:
        return Path(os.path.relpath(path, base)).as_posix()
    except ValueError:  # another drive
        return path.as_posix()


def _entry(path: Path, root: Path, h: Any) -> dict[str, Any]:
    """A log's name and content hash (and its metadata sidecar's, which ingest reads)."""
    from ..io.writers.canonical import sidecar_path

    out = {"path": _display(path, root), "sha256": h(path)}
    side = sidecar_path(path)
    if side.is_file():
        out["sidecar_sha256"] = h(side)
    return out


def _unit_names(logs: list[tuple[str, Path]]) -> list[str]:
    """A folder name per log: its file name, prefixed by its group where two clash."""
    names = [p.name for _g, p in logs]
    if len(set(names)) < len(names):
        names = [f"{g}.{p.name}" for g, p in logs]
    if len(set(names)) < len(names):
        names = [f"{i:04d}.{n}" for i, n in enumerate(names)]
    return names


def _robot_identity(robot: str) -> dict[str, Any]:
    from .. import profiles

    prof = profiles.load(robot)  # a bad profile fails the plan, naming its file and key
    src = profiles.source_of(prof)
    return {"robot": prof.name, "profile_sha256": sha256_path(src)}


def build(pipe: LoadedPipeline, root: Path) -> list[Task]:
    """Every task of the pipeline, in an order where each task's upstream comes first."""
    from ..io.provenance.manifest import versions

    cfg = pipe.config
    vers = versions()
    hashes: dict[Path, str] = {}
    robots: dict[str, dict[str, Any]] = {}

    def h(p: Path) -> str:
        if p not in hashes:
            hashes[p] = sha256_path(p)
        return hashes[p]

    group_logs = {g: pipe.logs(g, root) for g in cfg.inputs}
    tasks: list[Task] = []
    by_step: dict[str, list[Task]] = {}
    steps = sorted(cfg.steps.items(), key=lambda kv: ORDER.index(kv[1].stage))
    for name, step in steps:
        robot_of = {g: pipe.robot(g) for g in step.inputs}
        for g, r in robot_of.items():
            if r not in robots:
                try:
                    robots[r] = _robot_identity(r)
                except ConfigError as err:
                    raise ConfigError(f"pipeline {pipe.path}: key 'inputs.{g}.robot': "
                                      f"{err}") from err
        opts = step.model_dump(mode="json", exclude={"inputs"})
        if isinstance(step, ReportStep):
            opts["kind_checks"] = {k: list(v) for k, v in sorted(cfg.checks.items())}
        first: dict[Path, str] = {}  # a log in two of the step's groups is read once
        for g in step.inputs:
            for p in group_logs[g]:
                first.setdefault(p, g)
        logs = [(g, p) for p, g in first.items()]
        cals = [by_step[c][0] for c in getattr(step, "calibration", [])]
        per_group = step.stage in GROUP_STAGES or getattr(step, "per", "log") == "group"
        units: list[tuple[str, list[tuple[str, Path]]]]
        if per_group:
            units = [(name, logs)]
        else:
            units = [(f"{name}/{u}", [gp]) for u, gp in zip(_unit_names(logs), logs,
                                                            strict=True)]
        made = []
        for unit, members in units:
            ups = list(cals)
            params = None
            if isinstance(step, ReportStep) and step.params is not None:
                params = _params_for(pipe, name, step.params, by_step[step.params],
                                     members[0][1])
                ups.append(params)
            robot = robot_of[members[0][0]]
            inputs = [_entry(p, pipe.inputs_root, h) for _g, p in members]
            cache = {"stage": step.stage, "options": opts, "robot": robots[robot],
                     "inputs": inputs, "upstream": {u.unit: u.key for u in ups},
                     "versions": vers}
            t = Task(step=name, stage=step.stage, unit=unit, robot=robot,
                     logs=tuple(str(p) for _g, p in members),
                     names=tuple(i["path"] for i in inputs), options=opts,
                     calibration=tuple(str(root / c.unit / PRODUCT[c.stage]) for c in cals),
                     params=str(root / params.unit / PRODUCT["identify"]) if params else None,
                     upstream=tuple(u.unit for u in ups), key=_digest(cache), cache=cache)
            made.append(t)
        by_step[name] = made
        tasks += made
    return tasks


def _params_for(pipe: LoadedPipeline, step: str, ref: str, identified: list[Task],
                log: Path) -> Task:
    """The identify task a report reads: the only one, or the one of the same log."""
    if len(identified) == 1:
        return identified[0]
    for t in identified:
        if Path(t.logs[0]) == log:
            return t
    raise ConfigError(f"pipeline {pipe.path}: key 'steps.{step}.params': the identify step "
                      f"{ref!r} has one result per log, and none is of {log.name}; identify "
                      "per = \"group\", or report on the logs it identifies")


def plan(tasks: list[Task], root: Path, force: bool = False) -> list[Planned]:
    """Which tasks run and why (in task order: an upstream re-run re-runs its readers)."""
    runs: set[str] = set()
    out = []
    for t in tasks:
        m = read_manifest(root / t.unit)  # read once: for the reason, and the cached result
        reason = "--force" if force else _stale(t, root, m)
        cached = None if reason else _outcome(m)
        if not reason and cached is None:
            reason = "its manifest's result is unreadable"
        if not reason:
            up = [u for u in t.upstream if u in runs]
            if up:
                reason = f"{up[0]} re-runs"
        if reason:
            runs.add(t.unit)
            out.append(Planned(t, True, reason))
        else:
            out.append(Planned(t, False, "cached", cached))
    return out


def read_manifest(folder: Path) -> dict[str, Any] | None:
    """A task's or the root's ``manifest.json`` as a table (None if it cannot be read)."""
    try:
        d = json.loads((folder / "manifest.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return d if isinstance(d, dict) else None


def _outcome(m: dict[str, Any] | None) -> Outcome | None:
    """The result a task's manifest recorded (None if it cannot be read back)."""
    try:
        out = Outcome.from_dict(m["result"])  # type: ignore[index]
    except (KeyError, TypeError, ValueError, AttributeError):
        return None
    return out if out.status in STATUS else None


def changed_output(folder: Path, m: dict[str, Any]) -> str:
    """Why a folder's outputs cannot be reused ("" when every one still has the hash its
    manifest ``m`` recorded): an output edited, damaged or replaced since it was written."""
    hashes = m.get("output_sha256")
    if not isinstance(hashes, dict):
        return "its manifest records no output hashes (written by an older version)"
    for name, want in sorted(hashes.items()):
        try:
            have = sha256_path(folder / str(name))
        except OSError:
            return f"output {name} cannot be read"
        if have != want:
            return f"output {name} was changed since it was written (its hash differs)"
    return ""


def _stale(t: Task, root: Path, m: dict[str, Any] | None) -> str:
    """Why ``t`` must run ("" when its outputs are current); ``m``: its folder's manifest."""
    if m is None:
        return "no previous output"
    if m.get("cache_key") == t.key and isinstance(m.get("result"), dict):
        missing = [o for o in m.get("outputs", []) if not (root / t.unit / o).exists()]
        if missing:
            return f"output {missing[0]} is missing"
        return changed_output(root / t.unit, m)
    c = m.get("cache")
    old: dict[str, Any] = c if isinstance(c, dict) else {}
    new = t.cache
    old_in = {i.get("path"): i for i in old.get("inputs", []) if isinstance(i, dict)}
    for i in new["inputs"]:
        if i["path"] not in old_in:
            return f"new input {i['path']}"
        if old_in[i["path"]] != i:
            return f"input {i['path']} changed"
    if len(old_in) != len(new["inputs"]):
        return "an input was removed"
    if old.get("robot") != new["robot"]:
        return "the robot profile changed"
    if old.get("options") != new["options"] or old.get("stage") != new["stage"]:
        return "the step's options changed"
    if old.get("versions") != new["versions"]:
        return "the package or a dependency version changed"
    if old.get("upstream") != new["upstream"]:
        return "an upstream result changed"
    return "the cache key changed"

"""Running a pipeline: plan, execute step by step, isolate failures, write the overview.

The output root holds one folder per task (``STEP/LOG`` or ``STEP``), each published
whole when its task succeeds, plus ``summary.json``, ``junit.xml``, ``index.html`` and
``manifest.json``, published together at the end, and ``pipeline.log``, written as the
run goes. A root that exists must be empty or a previous output of ``ballbot run``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from ..io.provenance.atomic import MANIFEST, Stage, staged_outputs
from ..io.provenance.hashing import sha256_path
from . import config as C
from . import index as X
from .execute import Executor, Progress, check_executor, executor
from .plan import Planned, build, changed_output, plan, read_manifest
from .tasks import Outcome

COMMAND = "pipeline"
# the overview files; the root manifest hashes those that are a function of the summary
# (the same inputs give the same bytes): JUnit also carries this run's wall times
OVERVIEW = ("summary.json", "index.html", "logs.csv")
TIMED = ("junit.xml",)
ROOT_FILES = (*OVERVIEW, *TIMED, MANIFEST)


@dataclass(frozen=True)
class RunResult:
    """What ``ballbot run`` reports: the summary (as written to ``summary.json``), the
    plan (which tasks ran and why) and where the outputs are. In a notebook it shows as
    its table of tasks (:meth:`to_frame`)."""

    summary: dict[str, Any]
    planned: tuple[Planned, ...]
    root: Path
    dry_run: bool = False

    def to_frame(self) -> Any:
        """One row per task: step, unit, robot, status, whether it ran in this run (and
        why, or ``cached``), the reason of a failure and the task's metrics that are
        numbers."""
        import pandas as pd

        why = {p.task.unit: (p.reason if p.run else "cached") for p in self.planned}
        rows = []
        for t in self.summary["tasks"]:
            nums = {k: v for k, v in t["metrics"].items()
                    if isinstance(v, int | float) and not isinstance(v, bool)}
            rows.append({"step": t["step"], "unit": t["unit"], "robot": t["robot"],
                         "status": t["status"], "ran": why.get(t["unit"], ""),
                         "reason": t["reason"], **nums})
        return pd.DataFrame(rows)

    def _repr_html_(self) -> str:
        import html

        c = self.summary["counts"]
        head = html.escape(f"RunResult: pipeline {self.summary['pipeline']}, "
                           f"{self.summary['status']} ({c['passed']} passed, "
                           f"{c['check-failed']} with a failed check, {c['failed']} failed, "
                           f"{c['skipped']} skipped); {self.root}")
        return f"<p><b>{head}</b></p>\n" + self.to_frame()._repr_html_()

    @property
    def exit_code(self) -> int:
        return int(self.summary["exit_code"])

    @property
    def ran(self) -> int:
        return sum(p.run for p in self.planned)


def _ours(root: Path) -> bool:
    """A root a previous run wrote, whatever state its manifest is in: its own run log
    is there (a damaged or missing root manifest is a reason to rewrite it, never a
    permanent failure)."""
    return (root / "pipeline.log").is_file()


def _claim(root: Path, inputs: list[Path], dry_run: bool) -> None:
    """Check the output root before any work: not an input, and either new, empty, or a
    previous output of this command (which is then updated in place)."""
    from ..errors import OutputError

    try:
        Stage(COMMAND, [], root, _ours(root), inputs).check()
    except OutputError as err:
        if "--overwrite" not in str(err):
            raise
        raise OutputError(f"output root {root}: is not empty and not a previous output of "
                          "'ballbot run' (no readable manifest.json or pipeline.log); "
                          "choose another --out, or empty it") from err
    if dry_run:
        return
    if read_manifest(root) is None:
        from ..io import write_json
        from ..io.provenance.manifest import manifest

        root.mkdir(parents=True, exist_ok=True)
        write_json(root / MANIFEST, manifest(COMMAND, [], outputs=[], status="running"))


def _remove_stale(root: Path, planned: list[Planned], outcomes: dict[str, Outcome]
                  ) -> list[dict[str, str]]:
    """Task folders that no longer stand for a result, removed: a task's previous folder
    when it failed this run or its input did (its inputs changed, so the old output is
    not of them), and folders of tasks the pipeline no longer has (a log gone or no longer
    matched). Only folders a pipeline task wrote (their manifest says so) are touched."""
    import shutil

    units = {p.task.unit for p in planned}
    removed = []
    for p in planned:
        o = outcomes.get(p.task.unit)
        d = root / p.task.unit
        # (a task skipped by --fail-fast keeps its folder: its inputs may be unchanged)
        if o is None:
            continue
        gone = o.status == "failed" or (o.status == "skipped"
                                        and o.reason.startswith("not run: its input"))
        if gone and d.is_dir():
            shutil.rmtree(d, ignore_errors=True)
            removed.append({"unit": p.task.unit, "why": f"its task {o.status} this run"})
    for m in sorted(root.glob("*/*/" + MANIFEST)) + sorted(root.glob("*/" + MANIFEST)):
        d = m.parent
        unit = d.relative_to(root).as_posix()
        if unit in units or any(u.startswith(unit + "/") for u in units):
            continue
        cmd = (read_manifest(d) or {}).get("command", "")
        if isinstance(cmd, str) and cmd.startswith("pipeline "):
            shutil.rmtree(d, ignore_errors=True)
            removed.append({"unit": unit, "why": "the pipeline no longer has this task (its "
                                                 "log is gone or no longer matched)"})
    return removed


def run(path: str | os.PathLike[str], out: str | os.PathLike[str] | None = None, *,
        inputs: str | os.PathLike[str] | None = None, workers: int | None = None,
        scheduler: str | None = None, fail_fast: bool = False,
        force: bool = False, dry_run: bool = False, stream: IO[str] | None = None,
        tty: bool | None = None) -> RunResult:
    """Run the pipeline file ``path``.

    ``inputs`` replaces the file's ``inputs_root``. ``workers``: 1 runs in this process,
    N in N local processes (default: one per core); ``scheduler``: the address of a Dask
    distributed scheduler instead. Tasks whose inputs, options, profile and versions are
    unchanged are not run again (``force`` re-runs them); ``dry_run`` only plans. A bad
    log fails its own tasks and those that read from them, not the others, unless
    ``fail_fast``.

    Example::

        res = run("pipelines/demo.toml", "reports/demo", workers=2)
        res.exit_code, res.summary["counts"]
    """
    pipe = C.load(path, inputs)
    # absolute, like the inputs: a worker in another folder writes where this process reads
    root = Path(os.path.abspath(pipe.output_root(out)))
    tasks = build(pipe, root)
    planned = plan(tasks, root, force=force)
    reads = sorted({Path(p) for t in tasks for p in t.logs} | {pipe.path})
    check_executor(workers, scheduler)  # before anything is written: a refusal leaves none
    if dry_run:
        _claim(root, reads, dry_run)
        return RunResult(_summary(pipe, planned, {}), tuple(planned), root, dry_run=True)
    outcomes: dict[str, Outcome] = {p.task.unit: p.cached for p in planned
                                    if p.cached is not None}
    todo = sum(p.run for p in planned)
    # the pool (or the cluster) first: a scheduler that cannot be reached is refused
    # before the root is claimed, so it leaves nothing behind
    ex = executor(workers, scheduler) if todo else None  # no pool for a cached run
    try:
        _claim(root, reads, dry_run)
    except BaseException:
        if ex is not None:
            ex.close()
        raise
    with open(root / "pipeline.log", "w", encoding="utf-8") as log:
        progress = Progress(stream, log, tty)
        progress.line(f"pipeline {pipe.config.name} ({pipe.path}): {len(planned)} tasks, "
                      f"{todo} to run" + (f" on {ex.name}" if ex else "") + f"; output {root}")
        if ex is not None:
            try:
                _execute(planned, outcomes, ex, progress, str(root), fail_fast)
            finally:
                ex.close()
        removed = _remove_stale(root, planned, outcomes)
        for r in removed:
            progress.line(f"removed {r['unit']}: {r['why']}")
        summary = _summary(pipe, planned, outcomes)
        if removed:
            summary["removed"] = removed
        res = RunResult(summary, tuple(planned), root)
        if todo or removed or not _current(root, res.summary):
            _write_overview(root, res.summary, planned, reads,
                            {u: o.seconds for u, o in outcomes.items()})
        c = res.summary["counts"]
        progress.line(f"done: {c['passed']} passed, {c['check-failed']} with a failed check, "
                      f"{c['failed']} failed, {c['skipped']} skipped; {root / 'index.html'}")
    return res


def _execute(planned: list[Planned], outcomes: dict[str, Outcome], ex: Executor,
             progress: Progress, root: str, fail_fast: bool) -> None:
    stopped = False
    steps = list(dict.fromkeys(p.task.step for p in planned))
    for step in steps:
        mine = [p for p in planned if p.task.step == step]
        todo = []
        for p in mine:
            if not p.run:
                continue
            bad = [u for u in p.task.upstream if outcomes.get(u) is None
                   or outcomes[u].status == "failed" or outcomes[u].status == "skipped"]
            if stopped:
                outcomes[p.task.unit] = Outcome("skipped", "not run: --fail-fast after a "
                                                "failure")
            elif bad:
                outcomes[p.task.unit] = Outcome("skipped", f"not run: its input {bad[0]} "
                                                "failed")
            else:
                todo.append(p)
        progress.start(step, mine[0].task.stage, len(todo), sum(not p.run for p in mine))
        for i, outcome in ex.map([p.task for p in todo], root):
            outcomes[todo[i].task.unit] = outcome
            progress.done(todo[i].task.unit, outcome)
            if outcome.status == "failed" and fail_fast and not stopped:
                stopped = True
                ex.cancel()
        for p in todo:
            outcomes.setdefault(p.task.unit, Outcome("skipped", "not run: --fail-fast after "
                                                     "a failure"))
        progress.finish()


def _summary(pipe: C.LoadedPipeline, planned: list[Planned],
             outcomes: dict[str, Outcome]) -> dict[str, Any]:
    rows = []
    for p in planned:
        t = p.task
        o = outcomes.get(t.unit) or Outcome("skipped", f"not run (dry run: {p.reason})")
        rows.append({"step": t.step, "stage": t.stage, "unit": t.unit,
                     "robot": t.cache["robot"]["robot"], "logs": list(t.names), **o.to_dict()})
    return X.summary(pipe.config.name, pipe.text_sha256, rows)


def _current(root: Path, s: dict[str, Any]) -> bool:
    """The overview files already show this summary (a fully cached re-run) and are as
    the root manifest's hashes say they were written: the index is a function of the
    summary, so they are not written again."""
    from ..io.writers.canonical import json_bytes

    try:
        same = (root / "summary.json").read_bytes() == json_bytes(s)
    except OSError:
        return False
    m = read_manifest(root)
    hashed = m.get("output_sha256") if m is not None else None
    return (same and m is not None and isinstance(hashed, dict) and set(OVERVIEW) <= set(hashed)
            and all((root / f).is_file() for f in TIMED) and not changed_output(root, m))


def _write_overview(root: Path, s: dict[str, Any], planned: list[Planned],
                    inputs: list[Path], seconds: dict[str, float]) -> None:
    from ..io import write_json
    from ..io.provenance.manifest import manifest

    logs = {i["path"]: i for p in planned for i in p.task.cache["inputs"]}
    with staged_outputs(COMMAND, folder=root, inputs=inputs) as stage:
        write_json(stage.dir / "summary.json", s)
        (stage.dir / "junit.xml").write_text(X.junit(s, seconds), encoding="utf-8")
        (stage.dir / "index.html").write_text(X.page(s, root), encoding="utf-8")
        (stage.dir / "logs.csv").write_text(X.logs_csv(s), encoding="utf-8")
        write_json(stage.dir / MANIFEST, manifest(
            COMMAND, [logs[k] for k in sorted(logs)], outputs=list(ROOT_FILES),
            output_sha256={f: sha256_path(stage.dir / f) for f in OVERVIEW},
            pipeline=s["pipeline"], pipeline_sha256=s["pipeline_sha256"],
            tasks=[{"unit": t["unit"], "status": t["status"],
                    "manifest_sha256": sha256_path(root / t["unit"] / MANIFEST)
                    if (root / t["unit"] / MANIFEST).is_file() else None}
                   for t in s["tasks"]]))

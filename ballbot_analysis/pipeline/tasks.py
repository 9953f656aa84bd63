"""One unit of a pipeline's work (a stage over one log, or over a group's logs) and the
function that runs it. A task is plain data, so it runs the same in this process, in a
local worker process or on a Dask worker: it reads its inputs by path and writes its
folder ``ROOT/STEP[/LOG]`` whole or not at all, with a manifest that records its cache
key and its result (so the output tree is the cache)."""

from __future__ import annotations

import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import BallbotError, FitError
from ..limits import is_finite_number

STATUS = ("passed", "check-failed", "failed", "skipped")  # a task's outcome, best first
KEY_METRICS = ("lean_x_rms_deg", "lean_y_rms_deg", "lean_max_deg", "patch_radius_m",
               "displacement_max_m", "pushes_detected", "yaw_drift_deg",
               "tracking_error_rms_m", "balanced_duration_s", "fall_time_s")
CONSTANTS = ("alpha", "beta", "gamma", "eps")


@dataclass(frozen=True)
class Task:
    """What one unit of work needs, by value and by path."""

    step: str
    stage: str
    unit: str                      # its folder, relative to the output root
    robot: str                     # profile name or path
    logs: tuple[str, ...]          # paths to read
    names: tuple[str, ...]         # the same logs as the summary names them
    options: dict[str, Any]
    calibration: tuple[str, ...] = ()   # upstream calibration JSON files
    params: str | None = None           # upstream params.json
    upstream: tuple[str, ...] = ()      # units this task reads
    key: str = ""
    cache: dict[str, Any] = field(default_factory=dict)


@dataclass
class Outcome:
    """A task's result as the summary, the index and JUnit show it."""

    status: str
    reason: str = ""
    checks: list[dict[str, Any]] = field(default_factory=list)
    metrics: dict[str, Any] = field(default_factory=dict)
    outputs: list[str] = field(default_factory=list)
    seconds: float = 0.0           # wall time (log file and console only)
    detail: str = ""               # a traceback for the log file when the code failed

    def to_dict(self) -> dict[str, Any]:
        return {"status": self.status, "reason": self.reason, "checks": self.checks,
                "metrics": self.metrics, "outputs": self.outputs}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Outcome:
        return cls(str(d["status"]), str(d.get("reason", "")), list(d.get("checks", [])),
                   dict(d.get("metrics", {})), list(d.get("outputs", [])))


def run_task(task: Task, root: str) -> Outcome:
    """Run ``task`` and publish its folder under ``root``; never raises for a bad input
    or a failed fit (the outcome says why), so one bad log never stops the others."""
    import warnings

    import matplotlib
    import numpy as np
    from threadpoolctl import threadpool_limits

    matplotlib.use("Agg")
    t0 = time.perf_counter()
    try:
        # one BLAS thread per task wherever it runs: the tasks are the parallelism (a Dask
        # worker started without OMP_NUM_THREADS=1 would otherwise oversubscribe)
        with warnings.catch_warnings(), np.errstate(all="ignore"), threadpool_limits(1):
            warnings.simplefilter("ignore")
            out = _STAGES[task.stage](task, Path(root))
    except (BallbotError, OSError, MemoryError) as err:
        kind = "fit failed: " if isinstance(err, FitError) else ""
        out = Outcome("failed", kind + _one_line(err))
    except Exception as err:  # a bug: say so, keep the traceback for the log file
        out = Outcome("failed", f"internal error ({type(err).__name__}: {err}); please report "
                      "it with the log file", detail=traceback.format_exc())
    out.seconds = time.perf_counter() - t0
    out.reason = named_as_shown(out.reason, task)
    return out


def named_as_shown(text: str, task: Task) -> str:
    """``text`` with the task's log paths (absolute, as the workers read them) replaced
    by the logs' names relative to the inputs' root, as the summary shows them."""
    for path, name in sorted(zip(task.logs, task.names, strict=True), key=lambda x: -len(x[0])):
        text = text.replace(path, name)
    return text


def _one_line(err: BaseException) -> str:
    if isinstance(err, OSError) and err.filename is not None:
        return f"{err.filename}: {err.strerror or err}"
    if isinstance(err, MemoryError):
        return "out of memory"
    return str(err) or type(err).__name__


# -- the stages -------------------------------------------------------------------------

def _publish(task: Task, root: Path, write: Callable[[Path], Outcome], profile: Any) -> Outcome:
    """Stage the task's folder, let ``write`` fill it, add the manifest, publish."""
    from .. import profiles
    from ..io import write_json
    from ..io.provenance.atomic import staged_outputs
    from ..io.provenance.manifest import manifest

    src = profiles.source_of(profile)
    reads = [*task.logs, *task.calibration, *([task.params] if task.params else []),
             *([] if src.startswith("<") else [src])]
    from ..io.provenance.hashing import sha256_path

    # the task folder lies in a root the run has claimed as its own: a previous folder of
    # this task is replaced even when its manifest is damaged (a reason to re-run, never
    # a failure); files the task does not write are left alone
    with staged_outputs(f"pipeline {task.stage}", folder=root / task.unit,
                        inputs=[Path(p) for p in reads], overwrite=True) as stage:
        out = write(stage.dir)
        names = sorted(e.name for e in stage.dir.iterdir())
        out.outputs = sorted([*names, "manifest.json"])
        write_json(stage.dir / "manifest.json", manifest(
            f"pipeline {task.stage}", task.cache.get("inputs", []), profile, task.options,
            outputs=out.outputs, step=task.step, cache=task.cache, cache_key=task.key,
            result=out.to_dict(),
            output_sha256={n: sha256_path(stage.dir / n) for n in names}))
    return out


def _read(task: Task, profile: Any) -> list[Any]:
    from ..io import read_log

    logs = []
    for path, name in zip(task.logs, task.names, strict=True):
        df = read_log(path, profile, recover=bool(task.options.get("recover")))
        # outputs name a log as the manifests do (relative to the inputs' root), so the
        # bytes do not depend on where the archive is or how its path was spelled
        df.attrs["source"] = name
        logs.append(df)
    return logs


def _load(task: Task) -> tuple[Any, list[Any] | None]:
    from .. import profiles
    from ..calibration import load_checked

    prof = profiles.load(task.robot)
    return prof, load_checked(list(task.calibration), prof)


def _ingest(task: Task, root: Path) -> Outcome:
    from ..io import write_parquet
    from ..summary import log_summary

    prof, _ = _load(task)
    (df,) = _read(task, prof)

    def write(d: Path) -> Outcome:
        write_parquet(df, d / "log.parquet")
        return Outcome("passed", metrics={**log_summary(df),
                                          "gaps": len(df.attrs.get("gaps", [])),
                                          "warnings": list(df.attrs.get("warnings", []))})
    return _publish(task, root, write, prof)


def _calibrate(task: Task, root: Path) -> Outcome:
    import numpy as np

    from ..calibration import Calibration, CpiCalibrator, YawCalibrator
    from ..io.writers.figures import write_png

    prof, _ = _load(task)
    logs = _read(task, prof)
    o = task.options
    res: Calibration
    if task.stage == "calibrate-cpi":
        res = CpiCalibrator(method=o["method"], cpi_ref=o.get("cpi_ref"),
                            ref_distance_m=o["ref_distance"], profile=prof).fit(logs).result_
    else:
        res = YawCalibrator(prof).fit(logs).result_
    metrics: dict[str, Any] = {"cpi_effective": [s.cpi_effective for s in res.sensors],
                               "scale": [s.scale for s in res.sensors]}
    truths = [df.attrs.get("truth", {}).get("cpi_true") for df in logs]
    if task.stage == "calibrate-cpi" and truths and all(t is not None for t in truths):
        true = np.asarray(truths[0], float)[0::2]  # the rolling axes: x0, x1, ...
        if len(true) == len(res.sensors):
            metrics["cpi_true"] = true.tolist()
            metrics["relative_error"] = [s.cpi_effective / t - 1
                                         for s, t in zip(res.sensors, true, strict=True)]

    def write(d: Path) -> Outcome:
        figures = []
        if task.stage == "calibrate-cpi":
            for fig, name in zip(res.plot(), ("paths", "strokes", "sensors"), strict=False):
                figures.append(write_png(fig, d / f"cal_{name}.png", dpi=80).name)
        res.with_manifest(None, figures=figures).save(d / "cal.json")
        return Outcome("passed", metrics=metrics)
    return _publish(task, root, write, prof)


def _reconstruct(task: Task, root: Path) -> Outcome:
    from dataclasses import replace

    import numpy as np

    from ..io.writers.figures import write_png
    from ..reconstruct import reconstruct

    prof, cal = _load(task)
    (df,) = _read(task, prof)
    traj = replace(reconstruct(df, prof, calibration=cal), source=task.names[0])
    metrics: dict[str, Any] = {k: getattr(traj, k) for k in (
        "path_length_m", "patch_radius_m", "small_angle_diff_max_m")}
    if {"true_x", "true_y"} <= set(df.columns):
        metrics["max_error_m"] = float(np.nanmax(np.hypot(traj.path["x"] - df["true_x"],
                                                          traj.path["y"] - df["true_y"])))

    def write(d: Path) -> Outcome:
        traj.save(d / "trajectory.parquet")
        write_png(traj.plot(df), d / "trajectory.png", dpi=80)
        return Outcome("passed", metrics=metrics)
    return _publish(task, root, write, prof)


def _identify(task: Task, root: Path) -> Outcome:

    from ..identify import PlanarIdentifier
    from ..identify.result import logs_truth
    from ..io.provenance.manifest import input_entry
    from ..io.writers.figures import write_png

    prof, cal = _load(task)
    dfs = _read(task, prof)
    o = task.options
    res = PlanarIdentifier(profile=prof, friction=o["friction"], segment_s=o["segment"],
                           bootstrap=o["bootstrap"], seed=o["seed"],
                           sensor_bias=o["sensor_bias"], delay=o.get("delay", False),
                           method=o.get("method", "auto")).fit(dfs, calibration=cal).result_
    res = res.with_manifest(None, inputs=[{**input_entry(n, df), "path": n}
                                          for n, df in zip(task.names, dfs, strict=True)])
    ts = res.physical.torque_scale
    metrics: dict[str, Any] = {"constants": {n: res.combined[n].to_dict() for n in CONSTANTS},
                               "units": res.units,
                               "warnings": list(res.warnings)}
    if ts is not None:
        metrics["torque_scale"] = ts.to_dict()
    truth = logs_truth(dfs)
    if truth is not None and set(CONSTANTS) <= set(truth):
        cmp = res.against_truth(truth)
        metrics["relative_error"] = [cmp[n]["relative_error"] for n in CONSTANTS]
        metrics["error_over_std"] = [cmp[n]["z"] for n in CONSTANTS]
    verdict = {"check": "identification verdict", "value": "trustworthy" if res.trustworthy
               else "; ".join(res.verdict.reasons), "passed": bool(res.trustworthy)}

    def write(folder: Path) -> Outcome:
        res.save(folder / "params.json")
        write_png(res.plot(), folder / "params.png", dpi=90)
        return Outcome("passed" if res.trustworthy else "check-failed",
                       "" if res.trustworthy else "the fit failed its verdict",
                       checks=[verdict], metrics=metrics)
    return _publish(task, root, write, prof)


def _report(task: Task, root: Path) -> Outcome:
    from ..report import build_report, detect_kind, write_report_files
    from ..report.metrics import file_date

    prof, cal = _load(task)
    (df,) = _read(task, prof)
    par = None
    if task.params is not None:
        from ..identify import IdentificationResult

        par = IdentificationResult.load(task.params)
    o = task.options
    kind = detect_kind(df, prof, par, cal) if o["kind"] == "auto" else o["kind"]
    checks = [*o["check"], *o["kind_checks"].get(kind, [])]
    rep = build_report(df, prof, kind, cal, par, checks, simulate=o["simulate"],
                       source=task.names[0], figures=o.get("figures"))
    values = {k: v for g in rep.metrics.values() for k, v in g.items()
              if k in KEY_METRICS and is_finite_number(v)}
    metrics: dict[str, Any] = {"kind": kind, **values}
    off = rep.metrics.get("balancing", {}).get("time_offset_s")
    if file_date(off) is not None:  # the log's clock is a date
        metrics["start_unix_s"] = float(off)
    fid = (rep.simulation_setup or {}).get("fidelity") or {}
    if fid.get("verdict"):
        metrics["fidelity"] = fid["verdict"]

    def write(d: Path) -> Outcome:
        write_report_files(rep, d, None, png=bool(o.get("png")))
        return Outcome("passed" if rep.passed else "check-failed",
                       "" if rep.passed else "a check failed",
                       checks=[c.to_dict() for c in rep.checks],
                       metrics=metrics)
    return _publish(task, root, write, prof)


_STAGES: dict[str, Callable[[Task, Path], Outcome]] = {
    "ingest": _ingest, "calibrate-cpi": _calibrate, "calibrate-yaw": _calibrate,
    "reconstruct": _reconstruct, "identify": _identify, "report": _report}

# what each stage writes that a later step reads
PRODUCT = {"calibrate-cpi": "cal.json", "calibrate-yaw": "cal.json", "identify": "params.json"}

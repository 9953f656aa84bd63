"""Reports side by side: ``ballbot compare`` and the index's comparison section.

A run is a report folder (``metrics.json``, and ``figures.json`` when it drew figures);
a pipeline's output tree stands for every report in it. :func:`load_runs` reads them;
:func:`comparison_figures` makes the figures that compare them: box plots of each key
metric grouped by robot, kind or date, and overlays of the runs' lean, torque and path
(each run's own log, as its report drew it); :func:`metrics_table` the table of their
metrics (``compare.csv``); :func:`write_comparison` the page, the CSV and a manifest,
together.
"""

from __future__ import annotations

import csv
import html
import io
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..limits import is_finite_number
from . import plotspec as P
from .build import FIGURES_FILE, _rows_table
from .metrics import file_date

#: the metrics compared by default (each that some run has), with their units
METRICS = {"lean_x_rms_deg": "°", "lean_y_rms_deg": "°", "lean_max_deg": "°",
           "tilt_max_deg": "°", "settled_duration_s": "s", "patch_radius_m": "m",
           "displacement_max_m": "m", "yaw_drift_deg": "°", "torque_x_max_nm": "N m",
           "torque_y_max_nm": "N m", "pushes_detected": "", "falls": ""}
#: at most this many runs are overlaid (the first ones, in order)
OVERLAY_MAX = 24
#: points per run in an overlay
OVERLAY_POINTS = 800


@dataclass(frozen=True)
class Run:
    """One report: its name (as the comparison shows it), robot, kind, metrics by name,
    start date (UNIX seconds, when its log's clock is one) and figures (as data)."""

    name: str
    robot: str
    kind: str
    metrics: dict[str, Any]
    start_unix_s: float | None = None
    figures: dict[str, Any] = field(default_factory=dict, repr=False)
    path: Path | None = None


def _report_dirs(path: Path) -> list[Path]:
    if (path / "metrics.json").is_file():
        return [path]
    if path.is_file() and path.name == "metrics.json":
        return [path.parent]
    if path.is_dir():
        found = sorted(p.parent for p in path.rglob("metrics.json"))
        if found:
            return found
    raise InputError(f"{path}: expected a report folder (with metrics.json), its "
                     "metrics.json, or a folder of reports (a pipeline's output); found "
                     + ("no report in it" if path.is_dir() else "no such folder"
                        if not path.exists() else "another file"))


def load_runs(paths: list[str | Path]) -> list[Run]:
    """The reports in ``paths`` (report folders, their metrics.json or trees of them),
    named by their folder relative to the common parent of all of them."""
    from .result import Report

    dirs = [d for p in paths for d in _report_dirs(Path(p))]
    if not dirs:
        raise InputError("compare: expected at least one report, found none")
    root = Path(os.path.commonpath([d.resolve() for d in dirs]))
    runs = []
    for d in dirs:
        rep = Report.load(d / "metrics.json")
        values = rep.values()
        figures: dict[str, Any] = {}
        fig_file = d / FIGURES_FILE
        if fig_file.is_file():
            try:
                figures = json.loads(fig_file.read_text(encoding="utf-8"))["figures"]
            except (ValueError, KeyError, TypeError) as err:
                raise InputError(f"{fig_file}: expected the report's figures "
                                 f"(ballbot.figures/1), found unreadable JSON ({err})"
                                 ) from None
        rel = d.resolve().relative_to(root).as_posix() if d.resolve() != root else d.name
        robot = str((rep.manifest or {}).get("robot") or "")
        offset = values.get("time_offset_s")
        runs.append(Run(rel, robot or "?", rep.kind, values,
                        offset if file_date(offset) is not None else None, figures,
                        d / "metrics.json"))
    return runs


def metrics_table(runs: list[Run]) -> tuple[list[str], list[list[Any]]]:
    """Header and rows: a run per row, its robot, kind, date and every compared metric
    some run has (empty where it has none)."""
    names = [m for m in METRICS if any(is_finite_number(r.metrics.get(m)) for r in runs)]
    head = ["run", "robot", "kind", "date", *names]
    rows = [[r.name, r.robot, r.kind, file_date(r.start_unix_s) or "",
             *(r.metrics.get(m) if is_finite_number(r.metrics.get(m)) else None
               for m in names)]
            for r in runs]
    return head, rows


def table_csv(head: list[str], rows: list[list[Any]]) -> str:
    """A table as CSV: numbers in full (floats as their shortest exact repr), an empty
    cell for None, a task's status for a task."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(head)
    for r in rows:
        w.writerow(["" if v is None else v["status"] if isinstance(v, dict) else
                    repr(v) if isinstance(v, float) else v for v in r])
    return buf.getvalue()


def metrics_csv(runs: list[Run]) -> str:
    """:func:`metrics_table` as CSV (numbers in full)."""
    return table_csv(*metrics_table(runs))


def _group(run: Run, by: str) -> str:
    if by == "date":
        return (file_date(run.start_unix_s) or "no date")[:10]
    return run.robot if by == "robot" else run.kind


def box_figures(runs: list[Run], by: str = "robot") -> list[dict[str, Any]]:
    """A box plot per compared metric, its runs grouped ``by`` robot, kind or date."""
    groups = sorted({_group(r, by) for r in runs})
    out = []
    for m, unit in METRICS.items():
        stats = [P.box_stats([r.metrics.get(m) for r in runs if _group(r, by) == g])
                 for g in groups]
        if not any(stats):
            continue
        label = f"{m} [{unit}]" if unit else m
        out.append(P.figure(f"box_{by}_{m}", [P.panel(
            [P.series(None, groups, [0.0] * len(groups), "box", stats=stats)],
            categories=[f"{g} ({(b or {}).get('n', 0)})" for g, b in
                        zip(groups, stats, strict=True)],
            ylabel=label, title=f"{m} across runs, by {by}", height=260)], width=720))
    return out


def overlay_figures(runs: list[Run]) -> list[dict[str, Any]]:
    """The runs' lean (per plane), torque and path overlaid, from each run's own report
    figures (the log's series; at most :data:`OVERLAY_MAX` runs, thinned)."""
    chosen = [r for r in runs if r.figures][:OVERLAY_MAX]
    out = []
    for fig_name, title, unit in (("lean", "lean", "°"), ("torque", "torque", "")):
        panels = []
        for k in (0, 1):
            lines = []
            for r in chosen:
                fig = r.figures.get(fig_name)
                if not fig or len(fig["panels"]) <= (k if fig_name == "lean" else 0):
                    continue
                panel = fig["panels"][k if fig_name == "lean" else 0]
                pick = ("log",) if fig_name == "lean" else ("tau_x", "tau_y")
                sers = [s for s in panel["series"] if s.get("label") in pick]
                if fig_name == "torque":
                    sers = sers[k:k + 1]
                for s in sers:
                    x, y = P.thin(P.as_array(s["x"]), P.as_array(s["y"]), OVERLAY_POINTS)
                    lines.append(P.series(r.name, x, y))
            if lines:
                ylab = (f"lean_{'xy'[k]} [°]" if fig_name == "lean" else
                        f"tau_{'xy'[k]}" + (f" [{unit}]" if unit else ""))
                panels.append(P.panel(lines, ylabel=ylab, height=220,
                                      title=f"{title} of {len(lines)} runs" if k == 0 else ""))
        if panels:
            panels[-1]["xlabel"] = "t [s] (each log's own)"
            out.append(P.figure(f"overlay_{fig_name}", panels, link_x=True))
    paths = []
    for r in chosen:
        fig = r.figures.get("position")
        if fig:
            s = fig["panels"][0]["series"][0]
            paths.append(P.series(r.name, P.as_array(s["x"]), P.as_array(s["y"]), "points",
                                  size=1.2))
    if paths:
        out.append(P.figure("overlay_path", [P.panel(
            paths, xlabel="x [m]", ylabel="y [m]", equal=True, height=520,
            title=f"path of {len(paths)} runs")], width=620))
    return out


def comparison_figures(runs: list[Run]) -> list[dict[str, Any]]:
    """Box plots by robot (and by date when the runs span several dates, by kind when
    they have several) and the overlays."""
    figs = box_figures(runs, "robot")
    if len({_group(r, "date") for r in runs}) > 1:
        figs += box_figures(runs, "date")
    if len({r.kind for r in runs}) > 1:
        figs += box_figures(runs, "kind")
    return figs + overlay_figures(runs)


def comparison_html(runs: list[Run], figures: list[dict[str, Any]], table: bool = True
                    ) -> str:
    """The comparison's HTML body: the table of metrics (with ``table``) and the figures,
    a metric at a time for the box plots (a menu chooses it)."""
    head, rows = metrics_table(runs)
    rows_html = _rows_table([dict(zip(head, r, strict=True)) for r in rows])
    boxes = [f for f in figures if f["name"].startswith("box_")]
    others = [f for f in figures if not f["name"].startswith("box_")]
    menu = ""
    if boxes:
        opts = "".join(f"<option value='{html.escape(f['name'])}'>"
                       f"{html.escape(f['panels'][0]['title'])}</option>" for f in boxes)
        menu = ("<p>Metric: <select id='bbbox' onchange=\"document.querySelectorAll("
                "'.bbbox').forEach(function(e){e.style.display=e.dataset.name==this.value"
                "?'':'none'},this)\">" + opts + "</select></p>"
                + "".join(f"<div class='bbbox' data-name='{html.escape(f['name'])}'"
                          + ("" if i == 0 else " style='display:none'") + ">"
                          + P.html_figure(f) + "</div>" for i, f in enumerate(boxes)))
    intro = (f"<p>{len(runs)} runs; the same table as CSV: "
             f"<a href='compare.csv'>compare.csv</a>.</p>{rows_html}" if table else "")
    return (intro + menu
            + "".join(P.html_figure(f) for f in others))


def write_comparison(runs: list[Run], out: str | Path, overwrite: bool = False
                     ) -> list[str]:
    """``compare.html``, ``compare.csv`` and ``manifest.json`` in the folder ``out``,
    together."""
    from ..io import write_json
    from ..io.provenance.atomic import staged_outputs
    from ..io.provenance.manifest import input_entry, manifest

    figs = comparison_figures(runs)
    page = ("<!doctype html><html><head><meta charset='utf-8'><title>ballbot compare"
            "</title><style>body{font-family:sans-serif;max-width:1100px;margin:auto}"
            "td,th{padding:2px 8px;border-bottom:1px solid #ddd}.wide{overflow-x:auto}"
            "figcaption{color:#444;font-size:90%}</style>" + P.page_assets()
            + "</head><body><h1>comparison of reports</h1>"
            + comparison_html(runs, figs) + "</body></html>")
    inputs = [r.path for r in runs if r.path is not None]
    with staged_outputs("compare", folder=out, overwrite=overwrite, inputs=inputs) as stage:
        (stage.dir / "compare.html").write_text(page, encoding="utf-8")
        (stage.dir / "compare.csv").write_text(metrics_csv(runs), encoding="utf-8")
        files = ["compare.html", "compare.csv", "manifest.json"]
        write_json(stage.dir / "manifest.json", {
            **manifest("compare", [input_entry(p) for p in inputs], None,
                       {"runs": [r.name for r in runs]}),
            "outputs": files})
    return files

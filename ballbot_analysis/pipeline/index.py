"""The output root's overview of a pipeline run: ``summary.json``
(``ballbot.pipeline-summary/1``), ``junit.xml`` (one test case per task and per check)
and ``index.html`` (sortable tables, identified constants, trend plots, links to every
report; self-contained, viewable offline). Nothing in them depends on the time, the
machine or how the tasks were run, so the same inputs give the same bytes."""

from __future__ import annotations

import dataclasses
import html
import math
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

from .. import __version__
from ..report.compare import comparison_figures, comparison_html, load_runs, table_csv
from ..report.metrics import file_date
from .tasks import CONSTANTS, KEY_METRICS, STATUS

SCHEMA = "ballbot.pipeline-summary/1"
EXIT = {"passed": 0, "check-failed": 1, "failed": 2}


def summary(name: str, config_sha256: str, tasks: list[dict[str, Any]]) -> dict[str, Any]:
    """``tasks``: one entry per task, in plan order (step, stage, unit, robot, logs and
    the outcome's status, reason, checks, metrics and outputs)."""
    counts = {s: sum(t["status"] == s for t in tasks) for s in STATUS}
    status = ("failed" if counts["failed"] or counts["skipped"] else
              "check-failed" if counts["check-failed"] else "passed")
    return {"schema": SCHEMA, "pipeline": name, "pipeline_sha256": config_sha256,
            "package_version": __version__, "status": status, "exit_code": EXIT[status],
            "counts": {"tasks": len(tasks), **counts}, "tasks": tasks,
            "failures": [{k: t[k] for k in ("step", "unit", "logs", "status", "reason")}
                         for t in tasks if t["status"] in ("failed", "skipped")]}


# -- JUnit ------------------------------------------------------------------------------

def junit_classname(pipeline: str, unit: str) -> str:
    """``pipeline.step.file``: JUnit viewers split a class name at its last dot, so the
    dots inside a unit's parts (a file's extension) become underscores
    (``lab.ingest.sk_01_mcap``, not a class ``mcap`` in ``lab.ingest.sk_01``)."""
    return ".".join([pipeline.replace(".", "_"),
                     *(part.replace(".", "_") for part in unit.split("/"))])


def junit(s: dict[str, Any], seconds: dict[str, float] | None = None) -> str:
    """JUnit XML: a suite per step; per task a ``run`` case (an error when the stage
    failed, skipped when an upstream failed) and a case per check (a failure when it
    failed). ``seconds``: each task's wall time in this run, by unit (a cached task
    took none), the ``time`` of its ``run`` case and, summed, of its suite and of all;
    the checks are judged within the task, so their cases take 0 s."""
    seconds = seconds or {}
    suites: dict[str, list[str]] = {}
    stats: dict[str, list[int]] = {}
    times: dict[str, float] = {}
    for t in s["tasks"]:
        cases = suites.setdefault(t["step"], [])
        st = stats.setdefault(t["step"], [0, 0, 0, 0])  # tests, failures, errors, skipped
        cls = quoteattr(junit_classname(s["pipeline"], t["unit"]))
        sec = float(seconds.get(t["unit"], 0.0))
        times[t["step"]] = times.get(t["step"], 0.0) + sec
        run = f'classname={cls} name="run" time="{sec:.3f}"'
        body = ""
        if t["status"] == "failed":
            body = f"<error message={quoteattr(t['reason'])}/>"
            st[2] += 1
        elif t["status"] == "skipped":
            body = f"<skipped message={quoteattr(t['reason'])}/>"
            st[3] += 1
        cases.append(f"    <testcase {run}>{body}</testcase>" if body
                     else f"    <testcase {run}/>")
        st[0] += 1
        for c in t["checks"]:
            st[0] += 1
            check = f'classname={cls} name={quoteattr(c["check"])} time="0.000"'
            if c["passed"]:
                cases.append(f"    <testcase {check}/>")
            else:
                st[1] += 1
                msg = quoteattr("value " + _fmt(c["value"]))
                cases.append(f"    <testcase {check}><failure message={msg}/></testcase>")
    tot = [sum(v[i] for v in stats.values()) for i in range(4)]
    out = ['<?xml version="1.0" encoding="utf-8"?>',
           f"<testsuites name={quoteattr('ballbot ' + s['pipeline'])} tests=\"{tot[0]}\" "
           f'failures="{tot[1]}" errors="{tot[2]}" skipped="{tot[3]}" '
           f'time="{sum(times.values()):.3f}">']
    for step, cases in suites.items():
        n = stats[step]
        out.append(f"  <testsuite name={quoteattr(step)} tests=\"{n[0]}\" failures=\"{n[1]}\" "
                   f'errors="{n[2]}" skipped="{n[3]}" time="{times[step]:.3f}">')
        out += cases
        out.append("  </testsuite>")
    out.append("</testsuites>")
    return "\n".join(out) + "\n"


# -- HTML -------------------------------------------------------------------------------

def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}" if math.isfinite(v) else str(v)
    return str(v)


def _cell(v: Any) -> str:
    if v is None:
        return "<td></td>"
    if isinstance(v, int | float) and not isinstance(v, bool):
        return f"<td data-v='{v!r}'>{html.escape(_fmt(v))}</td>"
    return f"<td>{html.escape(str(v))}</td>"


_SORT = """<script>
document.querySelectorAll('table.sortable th').forEach(function (th, i) {
  th.addEventListener('click', function () {
    var body = th.closest('table').tBodies[0], up = th.dataset.up !== '1';
    var rows = Array.from(body.rows);
    function key(r) { var c = r.cells[i]; if (c.dataset.v !== undefined) {
      return parseFloat(c.dataset.v); }
      var s = c.textContent.toLowerCase(); return s === '' ? null : s; }
    // an empty cell (a metric the log does not have) sorts last either way
    rows.sort(function (a, b) { var x = key(a), y = key(b);
      if (x === null || y === null) { return (x === null) - (y === null); }
      return (x < y ? -1 : x > y ? 1 : 0) * (up ? 1 : -1); });
    rows.forEach(function (r) { body.appendChild(r); });
    th.parentNode.querySelectorAll('th').forEach(function (h) { delete h.dataset.up; });
    th.dataset.up = up ? '1' : '0';
  });
});
// index.html#sort=COLUMN (or #sort=-COLUMN, descending) opens the log table sorted
var m = location.hash.match(/^#sort=(-?)(.+)$/);
if (m) {
  document.querySelectorAll('table.sortable').forEach(function (t) {
    t.querySelectorAll('th').forEach(function (th) {
      if (th.textContent === decodeURIComponent(m[2])) {
        th.click(); if (m[1]) { th.click(); }
      }
    });
  });
}
</script>"""


def _table(head: list[str], rows: list[list[str]], sortable: bool = True) -> str:
    """A table in a box that scrolls sideways when it is wider than the page."""
    cls = " class='sortable'" if sortable else ""
    return (f"<div class='wide'><table{cls}><thead><tr>"
            + "".join(f"<th>{html.escape(h)}</th>" for h in head)
            + "</tr></thead><tbody>" + "".join("<tr>" + "".join(r) + "</tr>" for r in rows)
            + "</tbody></table></div>")


def log_table(s: dict[str, Any]) -> tuple[list[str], list[list[Any]]]:
    """The log table's header and rows as values (what the index shows and
    ``logs.csv`` holds): per log its robot, each per-log step's status, the report's
    kind, key metrics, fidelity and the log's start date (UTC, when its clock is one)."""
    steps = list(dict.fromkeys(t["step"] for t in s["tasks"]))
    rows = logs_view(s)
    per_log_steps = [st for st in steps if any(st in r["tasks"] for r in rows)]
    head = ["log", "robot", *per_log_steps, "kind", *KEY_METRICS, "fidelity", "date"]
    values = []
    for r in rows:
        rep = next((t for t in r["tasks"].values() if t["stage"] == "report"), None)
        m = rep["metrics"] if rep else {}
        values.append([r["log"], r["robot"],
                       *(r["tasks"][st] if st in r["tasks"] else None for st in per_log_steps),
                       m.get("kind"), *(m.get(k) for k in KEY_METRICS), m.get("fidelity"),
                       file_date(m.get("start_unix_s"))])
    return head, values


def logs_csv(s: dict[str, Any]) -> str:
    """The log table as CSV (a step's column holds its status; numbers in full)."""
    return table_csv(*log_table(s))


def _status(t: dict[str, Any], link: str | None = None) -> str:
    text = html.escape(t["status"])
    if link:
        text = f"<a href='{html.escape(link)}'>{text}</a>"
    title = f" title={quoteattr(t['reason'])}" if t["reason"] else ""
    return f"<td class='{t['status']}'{title}>{text}</td>"


def logs_view(s: dict[str, Any]) -> list[dict[str, Any]]:
    """One row per log: its group's robot and every per-log task on it."""
    rows: dict[str, dict[str, Any]] = {}
    for t in s["tasks"]:
        if len(t["logs"]) != 1:
            continue
        r = rows.setdefault(t["logs"][0], {"log": t["logs"][0], "robot": t["robot"],
                                           "tasks": {}})
        r["tasks"][t["step"]] = t
    return list(rows.values())


def _num(v: Any, fmt: str) -> str:
    return format(v, fmt) if isinstance(v, int | float) and math.isfinite(v) else "-"


def constant_cell(e: dict[str, Any] | None, error: float | None = None,
                  z: float | None = None, unit: str = "") -> str:
    """An identified constant's table cell: value ± std [95 % interval] and its unit,
    and, when the logs carry the truth, the error and its z-score (red beyond 3 std).
    Missing or non-finite parts show as -, never as an error."""
    e = e or {}
    v = e.get("value")
    ci = e.get("ci95") or [None, None]
    text = (f"{_num(v, '.5g')} ± {_num(e.get('std'), '.2g')} "
            f"[{_num(ci[0], '.5g')}, {_num(ci[1], '.5g')}]"
            + (f" {html.escape(unit)}" if unit else ""))
    if isinstance(error, int | float) and math.isfinite(error):
        far = isinstance(z, int | float) and math.isfinite(z) and abs(z) > 3
        text += (f"<br><span class='{'fail' if far else 'truth'}'>truth: "
                 f"{100 * error:+.2f} % ({_num(z, '+.1f')} std)</span>")
    key = v if isinstance(v, int | float) and math.isfinite(v) else ""
    return f"<td data-v='{key!r}'>{text}</td>"


def _report_link(t: dict[str, Any]) -> str | None:
    return f"{t['unit']}/report.html" if "report.html" in t["outputs"] else None


def page(s: dict[str, Any], root: Path | None = None) -> str:
    """The self-contained index page (its figures interactive); ``root``, the output
    tree, gives the comparison of its reports."""
    from ..report import plotspec as P

    head, values = log_table(s)
    body = [[_status(v, _report_link(v)) if isinstance(v, dict) else _cell(v) for v in r]
            for r in values]
    ident = [t for t in s["tasks"] if t["stage"] == "identify" and t["metrics"].get("constants")]
    ident_rows = []
    for t in ident:
        c = t["metrics"]["constants"]
        err = t["metrics"].get("relative_error") or [None] * len(CONSTANTS)
        z = t["metrics"].get("error_over_std") or [None] * len(CONSTANTS)
        units = t["metrics"].get("units") or {}
        ident_rows.append([_cell(t["unit"]), _cell(", ".join(t["logs"])), _status(t),
                           *(constant_cell(c.get(n), err[j], z[j], units.get(n, ""))
                             for j, n in enumerate(CONSTANTS))])
    cals = [t for t in s["tasks"] if t["stage"].startswith("calibrate")]
    cal_rows = [[_cell(t["unit"]), _status(t), _cell(", ".join(
        f"{v:.1f}" for v in t["metrics"].get("cpi_effective", [])))] for t in cals]
    fails = "".join(f"<li><b>{html.escape(f['unit'])}</b> ({html.escape(f['status'])}): "
                    f"{html.escape(f['reason'])}</li>" for f in s["failures"])
    checks_failed = [(t, c) for t in s["tasks"] for c in t["checks"] if not c["passed"]]
    cf = "".join(f"<li><b>{html.escape(t['unit'])}</b>: {html.escape(c['check'])} "
                 f"(value {html.escape(_fmt(c['value']))})</li>" for t, c in checks_failed)
    c = s["counts"]
    trends = trend_figures(s)
    compared, _ = comparison(s, root)
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'>",
        f"<title>ballbot pipeline {html.escape(s['pipeline'])}</title>",
        "<style>body{font-family:sans-serif;margin:1em 2em}table{border-collapse:collapse;"
        "font-size:90%}td,th{padding:2px 8px;border-bottom:1px solid #ddd;text-align:left}"
        "th{cursor:pointer;background:#f4f6f8}.failed,.skipped{color:#b00}"
        ".check-failed{color:#b60}.passed{color:#070}.fail{color:#b00}.truth{color:#555}"
        "img{max-width:100%}.wide{overflow-x:auto;max-width:100%}"
        "th[data-up='1']::after{content:' \\25B2'}th[data-up='0']::after{content:' \\25BC'}"
        "</style>" + (P.page_assets() if trends or compared else "") + "</head><body>",
        f"<h1>pipeline {html.escape(s['pipeline'])}: "
        f"<span class='{s['status']}'>{html.escape(s['status'])}</span></h1>",
        f"<p>{c['tasks']} tasks: {c['passed']} passed, {c['check-failed']} with a failed "
        f"check, {c['failed']} failed, {c['skipped']} skipped — ballbot-analysis "
        f"{html.escape(s['package_version'])}. Click a column to sort (or open "
        "index.html#sort=COLUMN, #sort=-COLUMN for descending); a status links to "
        "its report.</p>",
        f"<h2>failures</h2><ul>{fails}</ul>" if fails else "",
        f"<h2>failed checks</h2><ul>{cf}</ul>" if cf else "",
        "<h2>logs</h2><p>The same table as CSV: <a href='logs.csv'>logs.csv</a>.</p>",
        _table(head, body),
        ("<h2>identified constants</h2><p>value ± standard deviation [95 % interval]; where "
         "the logs carry the truth, the error and its z-score</p>"
         + _table(["task", "logs", "status", *CONSTANTS], ident_rows)) if ident_rows else "",
        ("<h2>calibrations</h2>" + _table(["task", "status", "effective CPI per sensor"],
                                          cal_rows)) if cal_rows else "",
        *(f"<h2>{TREND_TITLES[f['name']]}</h2>" + P.html_figure(f) for f in trends),
        ("<h2>comparison of the reports</h2><p>Wheel: zoom; drag: pan; double click: "
         "reset; hover: values (a point names its log).</p>" + compared) if compared else "",
        _SORT, "</body></html>"]
    return "".join(parts)


#: the index's headings of its trend figures
TREND_TITLES = {"trend_lean": "lean RMS per log",
                "trend_constants": "identified constants per identification"}


def trend_figures(s: dict[str, Any]) -> list[dict[str, Any]]:
    """Lean RMS per log and identified constants (with their 95 % intervals) per
    identification, by date when every log has one, else in the order of the table; a
    colour per robot; as figure descriptions (:mod:`ballbot_analysis.report.plotspec`)."""
    from ..report import plotspec as P

    out = []
    reps = [t for t in s["tasks"] if t["stage"] == "report" and t["status"] != "failed"
            and "lean_x_rms_deg" in t["metrics"]]
    if reps:
        x, xlabel = _axis(reps)
        pts = []
        for robot in sorted({t["robot"] for t in reps}):
            sel = [i for i, t in enumerate(reps) if t["robot"] == robot]
            for k in ("lean_x_rms_deg", "lean_y_rms_deg"):
                pts.append(P.series(f"{robot}: {k.split('_')[1]} plane", [x[i] for i in sel],
                                    [reps[i]["metrics"].get(k, math.nan) for i in sel],
                                    "points", size=3.0,
                                    names=[reps[i]["logs"][0] for i in sel]))
        out.append(P.figure("trend_lean", [P.panel(
            pts, xlabel=xlabel or "log (in the table's order)",
            ylabel="settled lean RMS [°]", title="lean RMS per log", xdate=bool(xlabel)
            or None, height=300)]))
    ident = [t for t in s["tasks"] if t["stage"] == "identify"
             and t["metrics"].get("constants")]
    if ident:
        x, xlabel = _axis(ident)
        panels = []
        for n in CONSTANTS:
            sers = []
            for robot in sorted({t["robot"] for t in ident}):
                sel = [i for i, t in enumerate(ident) if t["robot"] == robot]
                entries = [ident[i]["metrics"]["constants"].get(n) for i in sel]
                xs, v, lo, hi = interval_points([x[i] for i in sel], entries)
                names = interval_points([ident[i]["unit"] for i in sel], entries)[0]
                sers.append(P.series(robot, xs, v, "points", size=3.0, lo=lo, hi=hi,
                                     names=names))
            panels.append(P.panel(sers, title=f"{n} (95 % interval)", height=200,
                                  xdate=bool(xlabel) or None))
        panels[-1]["xlabel"] = xlabel or "identification (in the table's order)"
        out.append(P.figure("trend_constants", panels, link_x=True))
    return out


def comparison(s: dict[str, Any], root: Path | None) -> tuple[str, list[dict[str, Any]]]:
    """The index's comparison of its reports (box plots of each metric by robot and
    date, the logs' lean, torque and path overlaid), read from the report folders under
    ``root``: its HTML and its figures."""
    if root is None:
        return "", []
    tasks = [t for t in s["tasks"] if t["stage"] == "report" and t["status"] != "failed"
             and (root / t["unit"] / "metrics.json").is_file()]
    if len(tasks) < 2:
        return "", []
    runs = [dataclasses.replace(r, name=t["logs"][0], robot=t["robot"], path=None)
            for t, r in zip(tasks, load_runs([root / t["unit"] for t in tasks]), strict=True)]
    figs = comparison_figures(runs)
    return comparison_html(runs, figs, table=False), figs


def interval_points(xs: list[Any], entries: list[Any]
                    ) -> tuple[list[Any], list[float], list[float], list[float]]:
    """The finite (x, value, interval low, high) of identified constants' entries
    (``{"value", "ci95"}``; a missing or non-finite interval is the value alone)."""
    out: tuple[list[Any], list[float], list[float], list[float]] = ([], [], [], [])
    for x, e in zip(xs, entries, strict=True):
        v = (e or {}).get("value")
        if not isinstance(v, int | float) or not math.isfinite(v):
            continue
        ci = (e or {}).get("ci95") or [v, v]
        lo, hi = (float(c) if isinstance(c, int | float) and math.isfinite(c) else float(v)
                  for c in ci[:2])
        for lst, val in zip(out, (x, float(v), min(lo, hi), max(lo, hi)), strict=True):
            lst.append(val)
    return out


def _axis(tasks: list[dict[str, Any]]) -> tuple[list[Any], str]:
    """x positions: the logs' start dates when every log has its own, else 0, 1, ..."""
    dates = [t["metrics"].get("start_unix_s") for t in tasks]
    if all(isinstance(d, int | float) for d in dates) and len(set(dates)) == len(dates):
        return [float(d) for d in dates], "log start (UTC)"
    return [float(i) for i in range(len(tasks))], ""

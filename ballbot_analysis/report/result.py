"""The report's result (``ballbot.metrics/1``): the metrics of a log and of its
re-simulation, how the re-simulation was set up, and the ``--check`` outcomes.

The metrics are named values in groups (``balancing``, ``station_keeping``,
``trajectory``; the names ``--check`` uses); :meth:`Report.to_frame` gives them as a
table, log beside simulation.

>>> rep = Report("balancing", {"balancing": {"lean_max_deg": 0.2}},
...              {"balancing": {"lean_max_deg": 0.25}},
...              (CheckOutcome("lean_max_deg<=0.5", 0.2, True),), source="run.bag")
>>> rep.passed, float(rep.to_frame().loc[0, "simulation"])
(True, 0.25)
>>> Report.from_dict(rep.to_dict()) == rep
True
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .. import __version__
from ..results.base import Result

#: the ``schema`` of a report's metrics file
SCHEMA = "ballbot.metrics/1"
MANIFEST = "manifest.json"


@dataclass(frozen=True)
class CheckOutcome:
    """One ``--check NAME<=LIMIT``: the metric's value and whether it passed;
    ``not_evaluated`` says why it could not be (no balancing found in the log): such a
    check never passes."""

    check: str
    value: Any
    passed: bool
    not_evaluated: str | None = None

    def __post_init__(self) -> None:
        if self.not_evaluated is not None and self.passed:
            raise ValueError(f"check {self.check!r}: a check that was not evaluated cannot "
                             "pass")

    @property
    def status(self) -> str:
        """PASS, FAIL or NOT EVALUATED."""
        return "NOT EVALUATED" if self.not_evaluated else "PASS" if self.passed else "FAIL"

    def to_dict(self) -> dict[str, Any]:
        """``{"check", "value", "passed"}``, and ``not_evaluated`` (why) when it was not."""
        return {"check": self.check, "value": self.value, "passed": self.passed,
                **({"not_evaluated": self.not_evaluated} if self.not_evaluated else {})}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> CheckOutcome:
        """From the JSON entry."""
        why = d.get("not_evaluated")
        return cls(str(d["check"]), d.get("value"), bool(d["passed"]),
                   None if why is None else str(why))


def _scalar(v: Any) -> bool:
    return isinstance(v, int | float | bool) or v is None


@dataclass(frozen=True)
class Report(Result):
    """A balancing, station-keeping or trajectory report of one log.

    ``metrics`` and ``simulated`` (None without a re-simulation) map each group to its
    named values; ``simulation_setup`` says how the re-simulation was set up (plant,
    controller, initial state, pushes replayed, fidelity); ``figures`` are the report's
    figures by name, as descriptions (:mod:`~ballbot_analysis.report.plotspec`: the page
    draws them interactive, :meth:`figure` as matplotlib figures; not part of the JSON);
    ``manifest`` the provenance the command line writes beside it as ``manifest.json``.
    :meth:`save` writes the ``metrics.json`` (and that manifest) the command line writes;
    :func:`~ballbot_analysis.report.write_report` the whole report folder.
    """

    kind: str
    metrics: dict[str, Any]
    simulated: dict[str, Any] | None
    checks: tuple[CheckOutcome, ...] = ()
    simulation_setup: dict[str, Any] | None = None
    source: str = ""
    package_version: str = __version__
    figures: dict[str, Any] = field(default_factory=dict, compare=False, repr=False)
    manifest: dict[str, Any] | None = field(default=None, compare=False)

    schema = SCHEMA

    @property
    def passed(self) -> bool:
        """Every check passed (True without checks)."""
        return all(c.passed for c in self.checks)

    def to_dict(self) -> dict[str, Any]:
        """The report as ``ballbot.metrics/1`` JSON data (the manifest is a file of its
        own beside it)."""
        return {"schema": SCHEMA, "source": self.source, "kind": self.kind,
                "package_version": self.package_version, "metrics": self.metrics,
                "simulation": self.simulated, "simulation_setup": self.simulation_setup,
                "checks": [c.to_dict() for c in self.checks], "passed": self.passed}

    @classmethod
    def _from_dict(cls, d: dict[str, Any]) -> Report:
        metrics = d["metrics"]
        if not isinstance(metrics, dict) or not all(isinstance(g, dict)
                                                    for g in metrics.values()):
            raise TypeError("metrics")
        return cls(str(d["kind"]), metrics, d.get("simulation"),
                   tuple(CheckOutcome.from_dict(c) for c in d.get("checks", [])),
                   d.get("simulation_setup"), str(d.get("source", "")),
                   str(d.get("package_version", "")))

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write ``metrics.json`` (to ``path``) and, when the report carries a manifest,
        ``manifest.json`` beside it, together: the bytes the command line writes."""
        from ..io.provenance.atomic import staged_outputs
        from ..io.writers.canonical import write_json

        target = Path(path)
        beside = target.with_name(MANIFEST)
        files = [target, *([beside] if self.manifest is not None else [])]
        with staged_outputs("report", files, overwrite=True) as stage:
            write_json(stage.path(target), self.to_dict())
            if self.manifest is not None:
                man = self.manifest if "outputs" in self.manifest else {
                    **self.manifest, "outputs": [target.name, MANIFEST]}
                write_json(stage.path(beside), man)
        return target

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Report:
        """Read ``metrics.json`` (``path`` itself, or in the report folder ``path``) and,
        when there is one beside it, its ``manifest.json``; an error names the file and
        the key."""
        from ..errors import InputError
        from ..io.writers.canonical import read_json

        if Path(path).is_dir():
            inside = Path(path) / "metrics.json"
            if not inside.is_file():
                raise InputError(f"{path}: a folder without metrics.json; expected a "
                                 "report folder (ballbot report --out) or its metrics.json")
            path = inside
        rep = super().load(path)
        beside = Path(path).with_name(MANIFEST)
        if beside.is_file():
            rep = rep.with_manifest(read_json(beside, "manifest file"))
        return rep

    def _repr_html_(self) -> str:
        """How a notebook shows it: the headline, the checks and the figures
        (interactive, as in ``report.html``)."""
        import html

        from .build import headline
        from .plotspec import html_figure, page_assets

        checks = "".join(f"<li>{html.escape(c.check)}: {c.status}</li>" for c in self.checks)
        figs = "".join(html_figure(f, n) for n, f in self.figures.items())
        return (f"<p><b>{html.escape(self.kind)} report of {html.escape(self.source or 'a log')}"
                "</b></p>" + "".join(f"<p>{html.escape(x)}</p>" for x in headline(self))
                + (f"<ul>{checks}</ul>" if checks else "")
                + (page_assets() + figs if figs else super()._repr_html_()))

    def figure(self, name: str) -> Any:
        """The report's figure ``name`` (one of ``figures``) as a matplotlib figure."""
        from .plotspec import to_matplotlib

        if name not in self.figures:
            raise KeyError(f"figure: expected one of {', '.join(self.figures) or '(none)'}, "
                           f"found {name!r}")
        return to_matplotlib(self.figures[name])

    def values(self, simulated: bool = False) -> dict[str, Any]:
        """The scalar metrics by name, of the log or of the re-simulation."""
        groups = (self.simulated or {}) if simulated else self.metrics
        return {k: v for g in groups.values() for k, v in g.items() if _scalar(v)}

    def to_frame(self) -> pd.DataFrame:
        """One row per scalar metric: group, name, the log's value and the
        re-simulation's (None without one)."""
        rows = []
        for group, vals in self.metrics.items():
            sim = (self.simulated or {}).get(group) or {}
            rows += [{"group": group, "metric": k, "log": v, "simulation": sim.get(k)}
                     for k, v in vals.items() if _scalar(v)]
        return pd.DataFrame(rows, columns=["group", "metric", "log", "simulation"])

    def plot(self, ax: Any = None) -> Any:
        """The re-simulation's metrics over the log's (1: the simulation stands in for
        the log), one bar per metric both have; the checks' outcome in the title."""
        from matplotlib.figure import Figure

        fig = ax.figure if ax is not None else Figure(figsize=(7, 4), layout="constrained")
        ax = ax if ax is not None else fig.subplots()
        frame = self.to_frame()
        num = frame[[isinstance(a, int | float) and not isinstance(a, bool)
                     and isinstance(b, int | float) and not isinstance(b, bool)
                     and a != 0 and np.isfinite(a) and np.isfinite(b)
                     for a, b in zip(frame["log"], frame["simulation"], strict=True)]]
        if len(num):
            ratio = num["simulation"].astype(float) / num["log"].astype(float)
            ax.barh(num["metric"], ratio, color="tab:blue")
            ax.axvline(1.0, color="0.4", lw=0.8)
            ax.axvspan(1 / 1.5, 1.5, color="tab:green", alpha=0.12)
            ax.set(xlabel="simulation / log")
        else:
            ax.text(0.5, 0.5, "no re-simulation to compare", ha="center", va="center",
                    transform=ax.transAxes)
        verdict = "no checks" if not self.checks else (
            "checks passed" if self.passed else "checks FAILED")
        ax.set_title(f"{self.kind} report of {self.source or 'a log'}: {verdict}", fontsize=9)
        return fig

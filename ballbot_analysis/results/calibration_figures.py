"""Figures of a CPI calibration: paths with main axes, projections with turning points,
per-sensor results with their uncertainty."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # for the annotation only: calibration.py imports this module
    from .calibration import Calibration


def calibration_figures(cal: Calibration) -> list[Any]:
    from matplotlib.figure import Figure

    figs = []
    with_data = [s for s in getattr(cal, "series", []) if s.t.size]
    if with_data:
        n = len(with_data)
        fig = Figure(figsize=(4.2 * n, 4), layout="constrained")
        for ax, s in zip(np.atleast_1d(fig.subplots(1, n)), with_data, strict=True):
            sc = ax.scatter(s.xy[:, 0], s.xy[:, 1], c=s.t, s=2, cmap="viridis")
            c = s.xy.mean(0)
            half = 0.6 * (np.ptp(s.projection) or 1.0)
            ax.plot(*np.stack([c - half * s.axis, c + half * s.axis]).T, "r-", lw=1,
                    label=f"main axis ({s.explained_variance:.2%})")
            ax.set(title=f"facing sensor {s.facing_sensor}: {s.direction_deg:.1f}° (body)",
                   xlabel="x [m]", ylabel="y [m]")
            ax.set_aspect("equal", adjustable="datalim")
            ax.legend(fontsize=7)
            fig.colorbar(sc, ax=ax, label="t [s]")
        figs.append(fig)
        fig = Figure(figsize=(10, 2.6 * n), layout="constrained")
        for ax, s in zip(np.atleast_1d(fig.subplots(n, 1)), with_data, strict=True):
            ax.plot(s.t, s.projection, lw=0.8)
            ax.plot(s.t[s.turning], s.projection[s.turning], "o", color="tab:red", ms=4)
            for a, b, length in zip(s.turning[:-1], s.turning[1:], s.strokes, strict=True):
                ax.annotate(f"{length * 1000:.1f} mm", ((s.t[a] + s.t[b]) / 2, 0),
                            ha="center", fontsize=7)
            ax.set(ylabel="along axis [m]", title=f"{s.source}: strokes {s.mean_m * 1000:.2f}"
                   f" ± {s.std_m * 1000:.2f} mm")
        fig.axes[-1].set_xlabel("t [s]")
        figs.append(fig)
    fig = Figure(figsize=(6, 3.5), layout="constrained")
    ax = fig.subplots()
    idx = np.arange(len(cal.sensors))
    vals = [s.cpi_effective for s in cal.sensors]
    err = [3 * (s.cpi_effective_std or 0.0) for s in cal.sensors]
    ax.errorbar(idx, vals, yerr=err, fmt="o", capsize=4, label="cpi_effective ± 3σ")
    ax.axhline(cal.cpi_ref, color="0.5", lw=0.8, ls="--", label=f"CPI_ref {cal.cpi_ref:g}")
    ax.set(xticks=idx, xticklabels=[f"sensor {s.sensor} {s.axis}" for s in cal.sensors],
           ylabel="counts per inch", title=f"{cal.schema} ({cal.method})")
    ax.legend(fontsize=8)
    figs.append(fig)
    return figs

"""Figures of canonical logs. Headless (Agg) by default; every function returns the figure."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def _figure(**kw: Any) -> Figure:
    from matplotlib.figure import Figure

    return Figure(**kw)


def overview(df: pd.DataFrame, title: str | None = None) -> Figure:
    """Lean, torque and the ball's path (truth when the log has it) of one log."""
    fig = _figure(figsize=(11, 3.4), layout="constrained")
    ax_lean, ax_tau, ax_path = fig.subplots(1, 3)
    t = df["t"].to_numpy()
    for col, label in (("lean_x", "lean x"), ("lean_y", "lean y")):
        if col in df:
            ax_lean.plot(t, np.rad2deg(df[col]), lw=0.8, label=label)
    ax_lean.set(xlabel="t [s]", ylabel="lean [°]", title="lean (IMU)")
    ax_lean.legend(loc="upper right", fontsize=8)
    for col in ("tau_x", "tau_y", "tau_z"):
        if col in df:
            ax_tau.plot(t, df[col], lw=0.8, label=col)
    ax_tau.set(xlabel="t [s]", ylabel="torque [N m]", title="commanded torque")
    ax_tau.legend(loc="upper right", fontsize=8)
    if {"true_x", "true_y"} <= set(df.columns):
        sc = ax_path.scatter(df["true_x"], df["true_y"], c=t, s=2, cmap="viridis")
        fig.colorbar(sc, ax=ax_path, label="t [s]")
        ax_path.set(xlabel="x [m]", ylabel="y [m]", title="ball path (truth)")
        ax_path.set_aspect("equal", adjustable="datalim")
    else:
        ax_path.text(0.5, 0.5, "no position in this log", ha="center", va="center",
                     transform=ax_path.transAxes)
        ax_path.set_axis_off()
    if title:
        fig.suptitle(title)
    return fig

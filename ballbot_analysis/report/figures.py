"""Figures of a report: log beside simulation."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from ..profiles import Profile


def report_figures(log: pd.DataFrame, sim_log: pd.DataFrame | None, profile: Profile,
                   calibration: Any = None) -> dict[str, Any]:
    from matplotlib.figure import Figure

    from . import metrics as M

    figs: dict[str, Any] = {}
    fig = Figure(figsize=(10, 5), layout="constrained")
    axes = fig.subplots(2, 1, sharex=True)
    for ax, col in zip(axes, ("lean_x", "lean_y"), strict=True):
        if col in log:
            ax.plot(log["t"], np.rad2deg(log[col]), lw=0.7, label="log")
        if sim_log is not None and col in sim_log:
            ax.plot(sim_log["t"] + float(log["t"].iloc[0]), np.rad2deg(sim_log[col]), lw=0.7,
                    label="simulation")
        ax.set(ylabel=f"{col} [°]")
        ax.legend(fontsize=8, loc="upper right")
    axes[-1].set_xlabel("t [s]")
    figs["lean"] = fig
    if {"tau_x", "tau_y"} <= set(log.columns):
        fig = Figure(figsize=(10, 3), layout="constrained")
        ax = fig.subplots()
        ax.plot(log["t"], log["tau_x"], lw=0.6, label="tau_x")
        ax.plot(log["t"], log["tau_y"], lw=0.6, label="tau_y")
        lim = profile.controller.torque_max
        ax.axhline(lim, color="0.5", ls="--", lw=0.6)
        ax.axhline(-lim, color="0.5", ls="--", lw=0.6)
        ax.set(xlabel="t [s]", ylabel="torque [N m]")
        ax.legend(fontsize=8)
        figs["torque"] = fig
    pos, _ = M.position(log, profile, calibration)
    if pos is not None:
        fig = Figure(figsize=(6, 5.5), layout="constrained")
        ax = fig.subplots()
        sc = ax.scatter(pos["x"], pos["y"], c=pos["t"], s=2, cmap="viridis", label="log")
        fig.colorbar(sc, ax=ax, label="t [s]")
        if sim_log is not None and {"true_x", "true_y"} <= set(sim_log.columns):
            ax.plot(sim_log["true_x"], sim_log["true_y"], "r-", lw=0.7, label="simulation")
        ax.set(xlabel="x [m]", ylabel="y [m]", title="position")
        ax.set_aspect("equal", adjustable="datalim")
        ax.legend(fontsize=8)
        figs["position"] = fig
    return figs

"""A first look at a canonical log: the numbers an analyst checks before anything else."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from .frames import tilt


def log_summary(df: pd.DataFrame) -> dict[str, Any]:
    """Duration, max lean and tilt, max torque, displacement (truth when present)."""
    out: dict[str, Any] = {"ticks": len(df),
                           "duration_s": float(df["t"].iloc[-1] - df["t"].iloc[0])}
    if {"lean_x", "lean_y"} <= set(df.columns):
        lx, ly = df["lean_x"].to_numpy(), df["lean_y"].to_numpy()
        out["lean_max_deg"] = float(np.rad2deg(max(np.abs(lx).max(), np.abs(ly).max())))
        out["tilt_max_deg"] = float(np.rad2deg(tilt(lx, ly).max()))
    if {"tau_x", "tau_y"} <= set(df.columns):
        out["torque_max_nm"] = float(np.abs(df[["tau_x", "tau_y"]].to_numpy()).max())
    if {"true_x", "true_y"} <= set(df.columns):
        r = np.hypot(df["true_x"].to_numpy(), df["true_y"].to_numpy())
        out["displacement_max_m"] = float(r.max())
        out["final_offset_m"] = float(r[-1])
    fall = df.attrs.get("truth", {}).get("fall")
    out["fall_time_s"] = None if not fall else float(fall["time"])
    return out

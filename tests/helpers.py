"""Test helpers that build logs in the formats of other people's robots."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ballbot_analysis import profiles, sim
from ballbot_analysis.motor import drive_from_profile


def omniwheel_text_log(path: Path, seed: int = 0, duration: float = 2.0) -> pd.DataFrame:
    """Simulate the ball rider and write its log the way the example robot's firmware
    does (ms, degrees, roll sign flipped, normalised commands, abort flag)."""
    prof = profiles.load("ball_rider")
    df = sim.simulate("balancing", prof, seed=seed, duration=duration)
    drive = drive_from_profile(prof)
    wheel_t = drive.wheel_torques(df[["tau_x", "tau_y", "tau_z"]].to_numpy())
    u = wheel_t / prof.drive.wheel_torque_max
    abort = np.zeros(len(df), int)
    abort[-5:] = 1
    table = pd.DataFrame({"time_ms": np.round(df["t"] * 1000, 3),
                          "pitch_deg": np.rad2deg(df["lean_x"]),
                          "roll_deg": -np.rad2deg(df["lean_y"]),
                          "enc0": df["wheel0"], "enc1": df["wheel1"], "enc2": df["wheel2"],
                          "cmd0": u[:, 0], "cmd1": u[:, 1], "cmd2": u[:, 2], "abort": abort})
    with open(path, "w", encoding="utf-8") as fh:
        fh.write("# ballbot firmware 2.3 log\n")
        fh.write(" ".join(table.columns) + "\n")
        for row in table.itertuples(index=False):
            fh.write(" ".join(repr(float(v)) if isinstance(v, float) else str(v)
                              for v in row) + "\n")
    return df.assign(u0=u[:, 0], u1=u[:, 1], u2=u[:, 2])

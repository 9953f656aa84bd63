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


def robot_session(seed: int = 0) -> tuple[pd.DataFrame, dict]:
    """A session as a real robot logs it: idle on the floor with the motors off, placed
    on its ball and launched from a 10° lean, balancing, a fall (motors cut when the tilt
    passes 25°: the abort flag), lying on the floor, re-engaged from 8°, balancing, a
    second fall. Built from simulator runs; returns the log (with ``enabled``) and the
    truth of its structure, known from the construction."""
    prof = profiles.load("simbot")
    rng = np.random.default_rng(seed)
    cols = ["lean_x", "lean_y", "yaw", "rate_x", "rate_y", "rate_z", "tau_x", "tau_y",
            "tau_z", *[f"mouse{i}_{a}" for i in range(3) for a in "xy"]]
    dt = 1.0 / prof.controller.rate
    parts: list[pd.DataFrame] = []
    truth: dict = {"episodes": [], "steady": []}

    def lying(seconds: float, tilt_deg: float) -> pd.DataFrame:
        n = round(seconds / dt)
        d = pd.DataFrame({c: np.zeros(n) for c in cols})
        d["lean_x"] = np.deg2rad(tilt_deg) + np.deg2rad(0.05) * rng.standard_normal(n)
        for c in cols:
            if c.startswith("mouse"):
                d[c] = d[c].astype(np.int64)
        d["enabled"] = 0.0
        return d

    def add(d: pd.DataFrame) -> float:
        t0 = sum(len(p) for p in parts) * dt
        parts.append(d.reset_index(drop=True))
        return t0

    add(lying(2.0, 12.0))
    for k, lean in enumerate((10.0, 8.0)):
        bal = sim.simulate("balancing", prof, seed=seed + k, duration=10.0 - 4 * k,
                           initial_lean_deg=lean)[cols].assign(enabled=1.0)
        start = add(bal)
        fall = sim.simulate("fall", prof, seed=seed + 10 + k, duration=3.0)
        tilt = np.rad2deg(np.hypot(fall["lean_x"], fall["lean_y"]))
        fall = fall[cols].assign(enabled=np.where(tilt > 25.0, 0.0, 1.0))
        f0 = add(fall)
        truth["episodes"].append({"start_s": start, "fall_s": f0 + float(
            np.argmax(tilt >= 25.0)) * dt, "motors_off_s": f0})
        truth["steady"].append((start + 4.0, f0))  # well after the launch, before the fall
        add(lying(1.5, 85.0))
    log = pd.concat(parts, ignore_index=True)
    log.insert(0, "t", np.arange(len(log)) * dt)
    log.attrs = {"source": "robot_session", "robot": "simbot"}
    return log, truth

"""Balancing, station-keeping and trajectory metrics of a canonical log (issue 5).

Everything that cannot be computed from the log is listed in ``missing`` with the
reason, never invented: a log without torque gets no torque metrics, a log without
odometry no patch radius.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd
from scipy.signal import welch

from ..frames import tilt
from ..profiles import Profile


def _deg(x: np.ndarray) -> np.ndarray:
    return np.rad2deg(x)


def position(log: pd.DataFrame, profile: Profile, calibration: Any = None
             ) -> tuple[pd.DataFrame | None, str | None]:
    from ..errors import BallbotError
    from ..reconstruct import trajectory

    try:
        return trajectory(log, profile, calibration), None
    except BallbotError as err:
        return None, str(err)


def detect_pushes(log: pd.DataFrame, threshold_n: float = 1.0,
                  min_duration_s: float = 0.05) -> list[dict[str, Any]]:
    """Pushes from the force sensor: spans where |F| exceeds ``threshold_n``."""
    if not {"force_x", "force_y"} <= set(log.columns):
        return []
    f = np.hypot(log["force_x"].to_numpy(float), log["force_y"].to_numpy(float))
    t = log["t"].to_numpy(float)
    on = np.nan_to_num(f) > threshold_n
    edges = np.diff(np.r_[0, on.astype(int), 0])
    starts, ends = np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0]
    out: list[dict[str, Any]] = []
    for a, b in zip(starts, ends, strict=True):
        if t[b - 1] - t[a] + (t[1] - t[0]) < min_duration_s:
            continue
        k = a + int(np.argmax(f[a:b]))
        out.append({"t": float(t[a]), "duration_s": float(t[b - 1] - t[a] + (t[1] - t[0])),
                    "peak_force_n": float(f[k]),
                    "direction_deg": float(np.rad2deg(np.arctan2(log["force_y"].iloc[k],
                                                                 log["force_x"].iloc[k])))})
    return out


def balancing(log: pd.DataFrame, profile: Profile, pos: pd.DataFrame | None,
              fall_deg: float = 30.0) -> dict[str, Any]:
    m: dict[str, Any] = {}
    missing: dict[str, str] = {}
    t = log["t"].to_numpy(float)
    if {"lean_x", "lean_y"} <= set(log.columns):
        lx, ly = log["lean_x"].to_numpy(float), log["lean_y"].to_numpy(float)
        m["lean_max_deg"] = float(_deg(max(np.nanmax(np.abs(lx)), np.nanmax(np.abs(ly)))))
        m["lean_x_max_deg"], m["lean_y_max_deg"] = (float(_deg(np.nanmax(np.abs(v))))
                                                    for v in (lx, ly))
        m["lean_x_rms_deg"], m["lean_y_rms_deg"] = (float(_deg(np.sqrt(np.nanmean(v**2))))
                                                    for v in (lx, ly))
        tl = tilt(lx, ly)
        m["tilt_max_deg"] = float(_deg(np.nanmax(tl)))
        fallen = np.nonzero(_deg(tl) >= fall_deg)[0]
        m["fall_time_s"] = float(t[fallen[0]]) if fallen.size else None
        m["lean_at_fall_deg"] = float(_deg(tl[fallen[0]])) if fallen.size else None
        m["balanced_duration_s"] = float((t[fallen[0]] if fallen.size else t[-1]) - t[0])
        fs = 1.0 / float(np.median(np.diff(t)))
        if t.size > 64:
            f, p = welch(lx - np.nanmean(lx), fs=fs, nperseg=min(1024, t.size))
            m["lean_x_peak_frequency_hz"] = float(f[1:][np.argmax(p[1:])])
    else:
        missing["lean"] = "no lean_x / lean_y in the log"
    if {"tau_x", "tau_y"} <= set(log.columns):
        lim = profile.controller.torque_max
        for ax in ("x", "y"):
            v = np.abs(log[f"tau_{ax}"].to_numpy(float))
            m[f"torque_{ax}_max_nm"] = float(np.nanmax(v))
            m[f"torque_{ax}_saturated_s"] = float(np.sum(v >= 0.99 * lim) * np.median(np.diff(t)))
    else:
        missing["torque"] = "the log has no commanded torque (tau_x, tau_y)"
    if "yaw" in log.columns:
        m["yaw_drift_deg"] = float(_deg(log["yaw"].iloc[-1] - log["yaw"].iloc[0]))
    if pos is not None:
        from ..reconstruct import patch_radius

        m["patch_radius_m"] = patch_radius(pos)
        m["displacement_max_m"] = float(np.max(np.hypot(pos["x"], pos["y"])))
    m["missing"] = missing
    return m


def station_keeping(log: pd.DataFrame, pos: pd.DataFrame | None, tolerance_m: float = 0.05,
                    window_s: float = 15.0) -> dict[str, Any]:
    pushes = detect_pushes(log)
    out: dict[str, Any] = {"pushes_detected": len(pushes), "pushes": pushes,
                           "push_source": "force sensor", "missing": {}}
    if not pushes:
        out["missing"]["pushes"] = ("no force sensor signal above 1 N in the log (detection "
                                    "from the position / lean signature is not built yet)")
    if pos is None:
        out["missing"]["position"] = "no position: the log has no usable odometry"
        return out
    t = pos["t"].to_numpy()
    x, y = pos["x"].to_numpy(), pos["y"].to_numpy()
    for i, p in enumerate(pushes):
        a = int(np.searchsorted(t, p["t"]))
        end_t = pushes[i + 1]["t"] if i + 1 < len(pushes) else t[-1]
        b = int(np.searchsorted(t, min(end_t, p["t"] + window_s)))
        d = np.hypot(x[a:b] - x[a], y[a:b] - y[a])
        p["displacement_max_m"] = float(d.max())
        k_peak = int(np.argmax(d))
        back = np.nonzero(d[k_peak:] <= tolerance_m)[0]
        p["return_time_s"] = float(t[a + k_peak + back[0]] - p["t"]) if back.size else None
        p["return_offset_m"] = float(d[-1])
    out["return_x_m"] = float(x[-1] - x[0])
    out["return_y_m"] = float(y[-1] - y[0])
    out["displacement_max_m"] = float(max([p["displacement_max_m"] for p in pushes],
                                          default=np.max(np.hypot(x - x[0], y - y[0]))))
    return out


def trajectory_metrics(log: pd.DataFrame, pos: pd.DataFrame | None,
                       tolerance_m: float = 0.05) -> dict[str, Any]:
    out: dict[str, Any] = {"missing": {}}
    if not {"x_ref", "y_ref"} <= set(log.columns):
        out["missing"]["reference"] = "no x_ref / y_ref in the log"
        return out
    if pos is None:
        out["missing"]["position"] = "no position: the log has no usable odometry"
        return out
    e = np.hypot(pos["x"].to_numpy() - log["x_ref"].to_numpy(),
                 pos["y"].to_numpy() - log["y_ref"].to_numpy())
    out["tracking_error_max_m"] = float(np.nanmax(e))
    out["tracking_error_rms_m"] = float(np.sqrt(np.nanmean(e**2)))
    goal = log[["x_ref", "y_ref"]].iloc[-1].to_numpy(float)
    t = log["t"].to_numpy()
    ref_moving = np.nonzero(np.hypot(*(log[["x_ref", "y_ref"]].to_numpy() - goal).T) > 1e-9)[0]
    t_plan_end = float(t[ref_moving[-1] + 1]) if ref_moving.size else float(t[0])
    dist = np.hypot(pos["x"].to_numpy() - goal[0], pos["y"].to_numpy() - goal[1])
    arrived = np.nonzero((dist <= tolerance_m) & (t >= t_plan_end - 5))[0]
    out["arrival_time_s"] = float(t[arrived[0]]) if arrived.size else None
    out["lateness_s"] = (float(t[arrived[0]] - t_plan_end) if arrived.size else None)
    moving = t <= t_plan_end
    if "lean_x" in log.columns and moving.any():
        out["lean_during_move_max_deg"] = float(np.rad2deg(np.nanmax(np.abs(
            log.loc[moving, ["lean_x", "lean_y"]].to_numpy()))))
    return out

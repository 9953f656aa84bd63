"""Balancing, station-keeping and trajectory metrics of a canonical log.

Everything that cannot be computed from the log is listed in ``missing`` with the
reason, never invented: a log without torque gets no torque metrics, a log without
odometry no patch radius.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from ..frames import tilt
from ..gains import gain_stretches
from ..identify.momentum import estimate_force
from ..identify.result import IdentificationResult
from ..profiles import Profile
from ..signals import welch_psd

#: file clocks after this (2000-01-01 UTC) are UNIX times: they are shown as dates
UNIX_2000 = 946_684_800.0


def file_date(unix: Any, seconds: bool = False) -> str | None:
    """A file clock that is a UNIX time (after 2000) as a UTC date, else None."""
    if not isinstance(unix, int | float) or isinstance(unix, bool) \
            or not np.isfinite(unix) or unix < UNIX_2000:
        return None
    import datetime

    return datetime.datetime.fromtimestamp(float(unix), datetime.UTC).strftime(
        "%Y-%m-%d %H:%M:%S UTC" if seconds else "%Y-%m-%d %H:%M")


def _deg(x: np.ndarray) -> np.ndarray:
    return np.rad2deg(x)


def lean_psd(lean: np.ndarray, fs: float) -> tuple[np.ndarray, np.ndarray]:
    """Welch spectrum (frequency Hz, PSD per Hz) of a lean signal about its mean, over
    its finite samples (gaps dropped)."""
    v = np.asarray(lean, float)
    v = v[np.isfinite(v)]
    if v.size < 8 or not (np.isfinite(fs) and fs > 0):  # too short for a spectrum
        return np.zeros(0), np.zeros(0)
    return welch_psd(v - v.mean(), fs, min(1024, v.size))


def position(log: pd.DataFrame, profile: Profile, calibration: Any = None
             ) -> tuple[pd.DataFrame | None, str | None]:
    from ..errors import BallbotError
    from ..reconstruct import trajectory

    try:
        return trajectory(log, profile, calibration), None
    except BallbotError as err:
        return None, str(err)


def _spans(on: np.ndarray) -> list[tuple[int, int]]:
    edges = np.diff(np.r_[0, on.astype(int), 0])
    return list(zip(np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0], strict=True))


def pushes_from_force(t: np.ndarray, fx: np.ndarray, fy: np.ndarray, threshold_n: float,
                      min_duration_s: float = 0.05, half_max: bool = False
                      ) -> list[dict[str, Any]]:
    """Spans where ``|F|`` exceeds ``threshold_n``; with ``half_max`` (a smoothed, noisy
    estimate) each span is then re-cut where ``|F|`` exceeds half its peak, so that the
    start and duration are those of the push, not of the smoothing."""
    f = np.nan_to_num(np.hypot(fx, fy))
    dt = float(np.median(np.diff(t)))
    out: list[dict[str, Any]] = []
    for a, b in _spans(f > threshold_n):
        if half_max:
            level = 0.5 * np.percentile(f[a:b], 90)
            while a > 0 and f[a - 1] > level:
                a -= 1
            while b < f.size and f[b] > level:
                b += 1
            lo, hi = max(_spans(f[a:b] > level), key=lambda s: s[1] - s[0])
            a, b = a + int(lo), a + int(hi)
        if t[b - 1] - t[a] + dt < min_duration_s:
            continue
        if out and t[a] <= out[-1]["t"] + out[-1]["duration_s"]:
            continue  # the same push, re-cut
        k = a + int(np.argmax(f[a:b]))
        peak = float(np.percentile(f[a:b], 90)) if half_max else float(f[k])
        mx, my = (float(np.mean(v[a:b])) for v in (fx, fy))
        out.append({"t": float(t[a]), "duration_s": float(t[b - 1] - t[a] + dt),
                    "peak_force_n": peak,
                    "mean_force_n": float(np.hypot(mx, my)),
                    "direction_deg": float(np.rad2deg(np.arctan2(my, mx))) % 360.0})
    return out


def detect_pushes(log: pd.DataFrame, threshold_n: float = 1.0,
                  min_duration_s: float = 0.05) -> list[dict[str, Any]]:
    """Pushes from the force sensor: spans where ``|F|`` exceeds ``threshold_n``."""
    if not {"force_x", "force_y"} <= set(log.columns):
        return []
    return pushes_from_force(log["t"].to_numpy(float), log["force_x"].to_numpy(float),
                             log["force_y"].to_numpy(float), threshold_n, min_duration_s)


def find_pushes(log: pd.DataFrame, profile: Profile, params: IdentificationResult | None = None,
                calibration: Any = None, eps: list[Any] | None = None
                ) -> tuple[list[dict[str, Any]], str, str | None]:
    """Pushes, how they were found and, if they were not, why: the force sensor when
    it is logged, else the ball's momentum balance (torque, lean, gyro and odometry),
    else the body's (lean, gyro and odometry: the position / lean signature of a push
    read through the model). Excursions of the position alone are not used: the
    station-keeping return oscillates, and every swing would count as a push."""
    from ..errors import BallbotError

    if {"force_x", "force_y"} <= set(log.columns) and np.any(np.isfinite(log["force_x"])):
        return detect_pushes(log), "force sensor", None
    from ..episodes import episodes, settled_mask

    why = []
    # a launch and a fall's onset are no pushes: only the settled parts are searched
    eps = episodes(log, profile) if eps is None else eps
    settled = settled_mask(log, eps)
    if not settled.any():
        return [], "none", "no settled balancing to find pushes in"
    equations = ["ball", "body"]
    scale_known = log.attrs.get("torque_unit", "N*m") != "command" or (
        params is not None and params.physical.torque_scale is not None)
    if not scale_known:  # a command of unknown scale is no torque in N·m
        equations = ["body"]
        why.append("ball momentum balance: the torque is a command of unknown scale")
    for equation in equations:
        try:
            est = estimate_force(log, profile, params, calibration, equation=equation)
        except BallbotError as err:
            why.append(f"{equation} momentum balance: {err}")
            continue
        if len(est) == len(settled):
            est.loc[~settled, ["force_x", "force_y"]] = np.nan
        fx, fy = est["force_x"].to_numpy(), est["force_y"].to_numpy()
        noise = max(1.4826 * float(np.nanmedian(np.abs(v - np.nanmedian(v)))) for v in (fx, fy))
        pushes = pushes_from_force(est["t"].to_numpy(), fx, fy, max(1.5, 5 * noise), 0.2,
                                   half_max=True)
        return pushes, f"{equation} momentum balance", None
    return [], "none", "; ".join(why)


def torque_limit(log: pd.DataFrame, profile: Profile) -> float:
    """The torque's limit in the log's unit: the profile's ``controller.torque_max``
    (N·m), or for a torque logged as a command ``source.command_limit`` (1 when the
    profile does not state it)."""
    if str(log.attrs.get("torque_unit", "N*m")) == "command":
        return float(profile.source.command_limit or 1.0)
    return float(profile.controller.torque_max)


def balancing(log: pd.DataFrame, profile: Profile, pos: pd.DataFrame | None,
              fall_deg: float | None = None, eps: list[Any] | None = None) -> dict[str, Any]:
    """Balancing metrics over the settled parts of the log's episodes (see
    :mod:`.episodes`): the idle start, the launch transient and the falls are left out;
    the episodes themselves, with why each ended, are listed (``eps``: the log's
    :func:`~ballbot_analysis.episodes.episodes`, when the caller has them)."""
    from ..episodes import (
        EpisodeRules,
        brief_engagements,
        episode_mask,
        episodes,
        no_balancing_reason,
        settled_mask,
        settled_stretches,
    )

    m: dict[str, Any] = {}
    missing: dict[str, str] = {}
    rules = EpisodeRules.from_profile(profile, log)
    if eps is None:
        eps = episodes(log, rules=rules, fall_deg=fall_deg)
    m["balancing_found"] = bool(eps)
    if not eps:
        mask = np.zeros(len(log), bool)
        missing["episodes"] = "no balancing found: " + no_balancing_reason(log, profile, rules)
    else:
        mask = settled_mask(log, eps)
        if mask.sum() < 8:  # engaged, but the lean never settled: nobody balanced
            m["balancing_found"] = False
            missing["episodes"] = (
                f"no balancing found: {len(eps)} engagement(s), and in none did the tilt "
                "settle (stay within its band for a second): a robot that never caught its "
                "lean, or one moved by hand while its controller ran")
    m["episodes"] = [e.to_dict() for e in eps]
    m["episodes_count"] = len(eps)
    m["brief_engagements"] = len(brief_engagements(log, profile, rules))
    m["falls"] = sum(e.end_reason == "fall" for e in eps)
    m["aborts"] = sum(e.end_reason == "abort" for e in eps)
    m["settled_duration_s"] = float(sum(e.settled_s for e in eps))
    m["engaged_from"] = eps[0].engaged_from if eps else "none"
    t_all = log["t"].to_numpy(float)
    t = t_all[mask]
    # each tick stands for its own interval (jittery loops): durations sum those
    tick_s = np.r_[np.diff(t_all), np.median(np.diff(t_all))] if t_all.size > 1 \
        else np.zeros(t_all.size)
    some = bool(mask.any())
    if {"lean_x", "lean_y"} <= set(log.columns):
        # what the whole file gives, launch and falls included, for comparison
        def whole(v: np.ndarray, k: str) -> float | None:
            v = v[np.isfinite(v)]
            if not v.size:
                return None
            return float(_deg(np.abs(v).max() if k == "max" else np.sqrt(np.mean(v**2))))
        m["whole_log"] = {f"{c}_{k}_deg": whole(log[c].to_numpy(float), k)
                          for c in ("lean_x", "lean_y") for k in ("max", "rms")}
        lx = log["lean_x"].to_numpy(float)[mask]
        ly = log["lean_y"].to_numpy(float)[mask]
        for k in ("lean_max_deg", "lean_x_max_deg", "lean_y_max_deg", "lean_x_rms_deg",
                  "lean_y_rms_deg", "tilt_max_deg"):
            m[k] = None
        if some:
            m["lean_max_deg"] = float(_deg(max(np.nanmax(np.abs(lx)), np.nanmax(np.abs(ly)))))
            m["lean_x_max_deg"], m["lean_y_max_deg"] = (float(_deg(np.nanmax(np.abs(v))))
                                                        for v in (lx, ly))
            m["lean_x_rms_deg"], m["lean_y_rms_deg"] = (
                float(_deg(np.sqrt(np.nanmean(v**2)))) for v in (lx, ly))
            m["tilt_max_deg"] = float(_deg(np.nanmax(tilt(lx, ly))))
        tl_all = tilt(log["lean_x"].to_numpy(float), log["lean_y"].to_numpy(float))
        first_fall = next((e for e in eps if e.end_reason == "fall"), None)
        m["fall_time_s"] = first_fall.end_s if first_fall else None
        m["lean_at_fall_deg"] = float(_deg(tl_all[np.searchsorted(t_all, first_fall.end_s)])) \
            if first_fall else None
        m["balanced_duration_s"] = float(sum(e.end_s - e.start_s for e in eps))
        if np.isfinite(lx).sum() > 64:
            f, p = lean_psd(lx, 1.0 / float(np.median(np.diff(t))))
            if f.size > 1:
                m["lean_x_peak_frequency_hz"] = float(f[1:][np.argmax(p[1:])])
    else:
        missing["lean"] = "no lean_x / lean_y in the log"
    if {"tau_x", "tau_y"} <= set(log.columns):
        unit = str(log.attrs.get("torque_unit", "N*m"))  # "command": normalised
        m["torque_unit"] = unit
        suffix = "command" if unit == "command" else "nm"
        lim = torque_limit(log, profile)
        m["torque_limit"] = lim
        engaged_mask = episode_mask(log, eps)
        for ax in ("x", "y"):
            v = np.abs(log[f"tau_{ax}"].to_numpy(float))
            m[f"torque_{ax}_max_{suffix}"] = float(np.nanmax(v[mask])) if some else None
            # at the limit: over the settled parts, and over the whole episodes (launches
            # and the falls' onsets are where a controller saturates)
            at = v >= 0.99 * lim
            m[f"torque_{ax}_saturated_s"] = float(np.sum(tick_s[at & mask])) if some else None
            m[f"torque_{ax}_saturated_episodes_s"] = float(np.sum(tick_s[at & engaged_mask]))
    else:
        missing["torque"] = "the log has no commanded torque (tau_x, tau_y)"
    if not some:
        m["missing"] = missing
        return m
    # per settled stretch: between episodes the robot lies, is carried and re-placed,
    # so drift, patch and displacement are each stretch's own (totals: worst / sum)
    stretches = [st for st in settled_stretches(log, eps) if st.sum() >= 2] or [mask]
    rows: list[dict[str, float]] = [{} for _ in stretches]
    if "yaw" in log.columns:
        yaw = log["yaw"].to_numpy(float)
        for r, st in zip(rows, stretches, strict=True):
            r["yaw_drift_deg"] = float(_deg(yaw[st][-1] - yaw[st][0]))
        m["yaw_drift_deg"] = float(sum(r["yaw_drift_deg"] for r in rows))
    if pos is not None:
        from ..results.trajectory import patch_radius

        for r, st in zip(rows, stretches, strict=True):
            part = pos[st] if len(pos) == len(st) else pos
            r["patch_radius_m"] = patch_radius(part)
            r["displacement_max_m"] = float(np.max(np.hypot(part["x"] - part["x"].iloc[0],
                                                            part["y"] - part["y"].iloc[0])))
        m["patch_radius_m"] = max(r["patch_radius_m"] for r in rows)
        m["displacement_max_m"] = max(r["displacement_max_m"] for r in rows)
    if {"lean_x", "lean_y"} <= set(log.columns):
        for r, st in zip(rows, stretches, strict=True):
            for c in ("lean_x", "lean_y"):
                r[f"{c}_rms_deg"] = float(_deg(np.sqrt(np.nanmean(
                    log[c].to_numpy(float)[st] ** 2))))
    stretches_g = gain_stretches(log)
    if stretches_g:
        # a firmware that changes its gains runs a controller per stretch of constant
        # gains: each stretch's settled lean, so the gains can be compared
        m["gains_from"] = "log"
        m["gain_changes"] = len(stretches_g) - 1
        for g in stretches_g:
            part = mask & (t_all >= g["start_s"]) & (t_all <= g["end_s"])
            g["settled_s"] = float(np.sum(tick_s[part]))
            for c in ("lean_x", "lean_y"):
                if c in log.columns:
                    g[f"{c}_rms_deg"] = (float(_deg(np.sqrt(np.nanmean(
                        log[c].to_numpy(float)[part] ** 2)))) if part.sum() >= 2 else None)
        m["gain_stretches"] = stretches_g
    settled_eps = [e for e in m["episodes"] if e["settled_from_s"] is not None
                   and e["settled_to_s"] is not None]
    if len(settled_eps) == len(rows):
        for e, r in zip(settled_eps, rows, strict=True):
            e.update({f"settled_{k}": v for k, v in r.items()})
    m["missing"] = missing
    return m


def station_keeping(log: pd.DataFrame, pos: pd.DataFrame | None, profile: Profile,
                    params: IdentificationResult | None = None, calibration: Any = None,
                    tolerance_m: float = 0.05, window_s: float = 15.0,
                    eps: list[Any] | None = None) -> dict[str, Any]:
    pushes, source, why = find_pushes(log, profile, params, calibration, eps)
    out: dict[str, Any] = {"pushes_detected": len(pushes), "pushes": pushes,
                           "push_source": source, "missing": {}}
    if why:
        out["missing"]["pushes"] = f"no way to detect pushes: {why}"
    elif source == "body momentum balance":
        out["missing"]["push_force"] = ("no torque in the log: push forces from the body's "
                                        "momentum balance, assuming the push acts at the "
                                        "centre of mass height")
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

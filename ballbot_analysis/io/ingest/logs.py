"""Canonical ingest: any supported log + a robot profile -> the canonical log.

This is the only place that knows about topics, text columns, units and clocks. Rules:
state signals are aligned onto the control tick (nearest / interpolated / previous, per
column); count increments are *summed* into ticks, so every axis keeps its total;
gaps are reported in ``attrs["gaps"]`` and left as NaN, never filled.
"""

from __future__ import annotations

import difflib
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, TypeGuard

import numpy as np
import pandas as pd

from ... import __version__
from ... import profiles as _profiles
from ...errors import RECOVER_HINT, ConfigError, FormatError, InputError
from ...frames import euler_from_quat, euler_from_rotation
from ...profiles import Profile
from ...profiles.schema import SourceMap
from ...profiles.units import to_si
from ...schema import ORDER as CANONICAL_ORDER
from ...schema import check_table, check_times, unit_of
from ..containers.formats import BINARY_SUFFIX, magic_of, open_container, unknown_format
from ..containers.read import read_container_topic
from ..provenance.hashing import BackgroundHash
from ..provenance.inputs import check_input
from .text_layout import join_files, read_table

INGEST_VERSION = "1"


# --------------------------------------------------------------------------- helpers
def median_step(t: np.ndarray, least: int = 1) -> float | None:
    """The median of a stream's steps that move forward (repeated stamps are not its
    step), or None with fewer than ``least`` of them."""
    d = np.diff(t)
    pos = d[d > 0]
    return float(np.median(pos)) if pos.size >= max(least, 1) else None


def find_gaps(t: np.ndarray, factor: float = 1.5) -> list[dict[str, float]]:
    """Intervals longer than ``factor`` × the median tick: dropped samples."""
    if t.size < 3:
        return []
    med = median_step(t)
    if med is None:
        return []
    d = np.diff(t)
    idx = np.nonzero(d > factor * med)[0]
    return [{"t": float(t[i]), "duration_s": float(d[i]), "missing_ticks":
             int(np.rint(d[i] / med)) - 1} for i in idx]


def _unit_factor(m: SourceMap, key: str, command_scale: float | None = None) -> float:
    target = unit_of(m.column)
    if m.unit == "command":  # to N·m when the scale is known; else left in command units
        return command_scale if command_scale is not None else 1.0
    if m.unit is None or target in (None, "count", "category", "1"):
        return 1.0
    try:
        return to_si(f"1 {m.unit}", target)
    except ValueError as err:  # pragma: no cover - validated with the profile
        raise ConfigError(f"{key}: {err}") from err


def _flag_not(v: np.ndarray) -> np.ndarray:
    """1 where a flag is 0 and 0 where it is set (NaN stays NaN): abort -> enabled."""
    f = np.asarray(v, float)
    return np.where(np.isnan(f), np.nan, (f == 0).astype(float))


def _field(df: pd.DataFrame, m: SourceMap, where: str, key: str) -> np.ndarray:
    if m.transform == "not":
        return _flag_not(_field(df, m.model_copy(update={"transform": "none"}), where, key))
    if m.transform != "none":
        cols = [f"{m.field}.{c}" for c in "xyzw"]
        missing = [c for c in cols if c not in df.columns]
        if missing:
            raise ConfigError(f"{key}: field '{m.field}' of {where} is not a quaternion "
                              f"(no {', '.join(missing)})")
        q = df[cols].to_numpy(float)
        norm = np.linalg.norm(q, axis=1)
        if np.any(~np.isfinite(norm)) or np.any(norm < 1e-6):
            i = int(np.argmax(~np.isfinite(norm) | (norm < 1e-6)))
            raise InputError(f"{where}: field '{m.field}': invalid quaternion at row {i} "
                             f"({q[i].tolist()})")
        yaw, lx, ly = euler_from_quat(q)
        return {"quat_lean_x": lx, "quat_lean_y": ly, "quat_yaw": yaw}[m.transform]
    if m.field not in df.columns:
        near = difflib.get_close_matches(m.field, [c for c in df.columns], n=4, cutoff=0.4)
        hint = f"; close: {', '.join(near)}" if near else ""
        raise ConfigError(f"{key}: {where} has no field '{m.field}'{hint}")
    v = df[m.field].to_numpy()
    if v.dtype == object:
        raise ConfigError(f"{key}: field '{m.field}' of {where} is not numeric")
    return v


def _check_finite(v: np.ndarray, where: str, m: SourceMap) -> None:
    if v.dtype.kind == "f":
        bad = ~np.isfinite(v)
        if bad.any():
            raise InputError(f"{where}: field '{m.field}' (-> {m.column}): {int(bad.sum())} "
                             f"NaN/inf values, first at row {int(np.argmax(bad))}; expected "
                             "finite numbers")


COUNT_LIMIT = 1e9  # counts per message; a mouse at 10 m/s and 10^4 CPI gives ~4e3 per ms


def as_counts(v: np.ndarray, where: str) -> np.ndarray:
    """Count increments as int64 (float with NaN where a gap is); fractions, values beyond
    :data:`COUNT_LIMIT` and inf are errors naming ``where``."""
    v = np.asarray(v)
    if v.dtype.kind in "iub":
        if v.size and np.abs(v.astype(float)).max() > COUNT_LIMIT:
            i = int(np.argmax(np.abs(v.astype(float)) > COUNT_LIMIT))
            raise InputError(f"{where}: count increment {v[i]} at row {i} is out of range "
                             f"(expected at most {COUNT_LIMIT:.0e} in magnitude)")
        return v.astype(np.int64)
    f = v.astype(float)
    if np.isinf(f).any():
        i = int(np.argmax(np.isinf(f)))
        raise InputError(f"{where}: count increment {f[i]} at row {i}; expected finite "
                         "integers")
    ok = ~np.isnan(f)
    if np.any(f[ok] != np.round(f[ok])):
        i = int(np.nonzero(ok & (f != np.round(f)))[0][0])
        raise InputError(f"{where}: expected integer count increments, found {float(f[i])!r} at "
                         f"row {i}")
    if np.any(np.abs(f[ok]) > COUNT_LIMIT):
        i = int(np.nonzero(ok & (np.abs(f) > COUNT_LIMIT))[0][0])
        raise InputError(f"{where}: count increment {f[i]:.6g} at row {i} is out of range "
                         f"(expected at most {COUNT_LIMIT:.0e} in magnitude)")
    return f if not ok.all() else f.astype(np.int64)


def missing_in(t_src: np.ndarray, t_tick: np.ndarray, factor: float = 1.5) -> np.ndarray:
    """Ticks that fall inside a gap of the source's own stream (an interval longer than
    ``factor`` × its median step): their messages are missing, so their counts are
    unknown (NaN), not zero. The ticks that receive the samples on either side of a gap
    keep them, so no count is lost."""
    n = t_tick.size
    bad = np.zeros(n, bool)
    med = median_step(t_src, least=2)
    if med is None:
        return bad
    d = np.diff(t_src)
    for i in np.nonzero(d > factor * med)[0]:
        k0 = int(np.searchsorted(t_tick, t_src[i], side="left")) + 1  # after the last sample
        k1 = min(int(np.searchsorted(t_tick, t_src[i + 1], side="left")), n - 1)  # the next
        bad[k0:k1] = True
    return bad


#: a tick later than a stream's last sample by more than this share of the stream's own
#: step is past its end: the sample that would have covered it does not exist (a cut or
#: recovered file, a topic that stopped), so its value is unknown, not 0 or held
END_STEPS = 0.75


def past_end(t_src: np.ndarray, t_tick: np.ndarray) -> np.ndarray:
    """The ticks past the end of the stream sampled at ``t_src`` (see :data:`END_STEPS`)."""
    med = median_step(t_src)
    if med is None:
        return np.zeros(t_tick.size, bool)
    return t_tick > t_src[-1] + END_STEPS * med


def align(values: np.ndarray, t_src: np.ndarray, t_tick: np.ndarray, how: str,
          max_age: float) -> tuple[np.ndarray, int]:
    """Put ``values`` sampled at ``t_src`` onto ``t_tick``; returns values and #gap ticks.

    ``sum`` adds every sample into the tick that ends its interval ``(t_k-1, t_k]``
    (earlier samples into the first tick, later into the last), so totals are exact.
    Ticks inside a gap of the stream or past its end are NaN (:func:`missing_in`,
    :func:`past_end`), whatever ``how``.
    """
    n = t_tick.size
    end = past_end(t_src, t_tick)
    if how == "sum":
        k = np.clip(np.searchsorted(t_tick, t_src, side="left"), 0, n - 1)
        out = np.zeros(n, dtype=np.int64 if values.dtype.kind in "iub" else float)
        np.add.at(out, k, values.astype(out.dtype))
        got = np.bincount(k, minlength=n) > 0   # (a tick holding samples keeps them)
        gap = missing_in(t_src, t_tick) | (end & ~got)
        if gap.any():
            out = out.astype(float)
            out[gap] = np.nan
        return out, int(gap.sum())
    vals = values.astype(float)
    if how == "interp":
        out = np.interp(t_tick, t_src, vals, left=np.nan, right=np.nan)
        return out, int(np.isnan(out).sum())
    if how == "previous":
        k = np.searchsorted(t_src, t_tick, side="right") - 1
        out = np.where(k >= 0, vals[np.clip(k, 0, None)], np.nan)
        age = np.where(k >= 0, t_tick - t_src[np.clip(k, 0, None)], np.inf)
    else:  # nearest
        j = np.clip(np.searchsorted(t_src, t_tick), 1, max(t_src.size - 1, 1))
        if t_src.size == 1:
            j = np.zeros(n, int)
            best = j
        else:
            left, right = t_src[j - 1], t_src[j]
            best = np.where(np.abs(t_tick - left) <= np.abs(right - t_tick), j - 1, j)
        out = vals[best]
        age = np.abs(t_tick - t_src[best])
    stale = (age > max_age) | end
    out = np.where(stale, np.nan, out)
    return out, int(stale.sum())


def apply_mounting(cols: dict[str, np.ndarray], profile: Profile) -> dict[str, np.ndarray]:
    """Mapped IMU signals into the body frame, for an IMU mounted at an angle
    (``[imu] mounting``, R_BI): orientation ``R_WB = R_WI R_BI^T``, rates
    ``w_B = R_BI w_I``. Without a mounting the columns are returned as they are."""
    R = profile.imu.mounting_matrix()
    if R is None:
        return cols
    from scipy.spatial.transform import Rotation

    from ...frames import rotation

    out = dict(cols)
    if {"lean_x", "lean_y"} <= set(cols):
        yaw = cols.get("yaw", np.zeros_like(cols["lean_x"]))
        ok = np.isfinite(yaw) & np.isfinite(cols["lean_x"]) & np.isfinite(cols["lean_y"])
        body = rotation(np.where(ok, yaw, 0), np.where(ok, cols["lean_x"], 0),
                        np.where(ok, cols["lean_y"], 0)) * Rotation.from_matrix(R).inv()
        yb, lxb, lyb = euler_from_rotation(body)
        out["lean_x"] = np.where(ok, lxb, np.nan)
        out["lean_y"] = np.where(ok, lyb, np.nan)
        if "yaw" in cols:
            out["yaw"] = np.where(ok, yb, np.nan)
    if {"rate_x", "rate_y", "rate_z"} <= set(cols):
        w = np.column_stack([cols["rate_x"], cols["rate_y"], cols["rate_z"]]) @ R.T
        out["rate_x"], out["rate_y"], out["rate_z"] = w[:, 0], w[:, 1], w[:, 2]
    elif any(c in cols for c in ("rate_x", "rate_y", "rate_z")):
        raise ConfigError(f"robot profile {_profiles.source_of(profile)}: key 'imu.mounting':"
                          " rotating the gyro into the body frame needs all three of rate_x, "
                          "rate_y and rate_z mapped")
    return out


def _finish(cols: dict[str, np.ndarray], t_ns_or_s: np.ndarray, seconds: bool) -> pd.DataFrame:
    t = t_ns_or_s.astype(float) if seconds else (t_ns_or_s - t_ns_or_s[0]) / 1e9
    if seconds:
        t = t - t[0]
    df = pd.DataFrame({"t": t, **cols})
    order = [c for c in CANONICAL_ORDER if c in df.columns]
    rest = [c for c in df.columns if c not in order]
    mouse = sorted(c for c in rest if c.startswith("mouse"))
    wheels = sorted(c for c in rest if c.startswith("wheel"))
    others = [c for c in rest if c not in mouse and c not in wheels and not c.startswith("true_")]
    truth = [c for c in rest if c.startswith("true_")]
    df = df[order + mouse + wheels + others + truth]
    if "yaw" in df.columns:
        df["yaw"] = np.unwrap(df["yaw"].to_numpy())
    return df


# --------------------------------------------------------------------------- ROS
def _read_ros(path: Path, profile: Profile, recover: bool) -> tuple[pd.DataFrame, dict[str, Any]]:
    with open_container(path, recover) as src:
        return _read_ros_from(src, path, profile, recover)


def _read_ros_from(src: Any, path: Path, profile: Profile, recover: bool
                   ) -> tuple[pd.DataFrame, dict[str, Any]]:
    s = profile.source
    where_prof = f"robot profile {_profiles.source_of(profile)}"
    if not s.map or not s.tick:
        raise ConfigError(f"{where_prof}: key 'source.map': the profile maps no topics, so "
                          f"{path} (a {src.kind} log) cannot be ingested")
    needed = {m.topic for m in s.map if m.topic} | {s.tick}
    missing_required = sorted({m.topic for m in s.map if m.topic and m.topic not in src.topics
                               and not m.is_optional})
    if s.tick not in src.topics or missing_required:
        gone = sorted(({s.tick} if s.tick not in src.topics else set()) | set(missing_required))
        raise InputError(f"{path}: missing topic(s) {', '.join(gone)} that {where_prof} maps "
                         f"(the file has: {', '.join(sorted(src.topics)) or 'none'})")
    frames: dict[str, pd.DataFrame] = {}
    times: dict[tuple[str, str], np.ndarray] = {}
    info: dict[str, Any] = {"topics": {}, "warnings": list(src.warnings), "gaps": [],
                            "skipped": []}
    for topic in sorted(t for t in needed if t in src.topics):
        df = read_container_topic(src, topic, s.definitions)
        frames[topic] = df
        info["topics"][topic] = {"msgtype": df.attrs["msgtype"], "messages": len(df),
                                 "decoder": df.attrs["decoder"]}
        info["warnings"] += [w for w in df.attrs["warnings"] if w not in info["warnings"]]
    required = {s.tick} | {m.topic for m in s.map if m.topic and not m.is_optional}
    for topic in sorted(required & set(frames)):
        skipped = [c["what"] for c in (src.lost or {}).get("damaged_chunks", [])
                   if c.get("messages", {}).get(topic)]
        if len(frames[topic]) == 0 and skipped:
            more = f" and {len(skipped) - 3} more" if len(skipped) > 3 else ""
            raise InputError(f"{path}: topic '{topic}': every message of it lay in the "
                             f"damaged parts that --recover skipped ({', '.join(skipped[:3])}"
                             f"{more}); nothing of it is left to ingest")

    def clock_of(topic: str, clock: str) -> np.ndarray:
        key = (topic, clock)
        if key not in times:
            df = frames[topic]
            if clock == "header":
                if "stamp_ns" not in df.columns:
                    raise ConfigError(f"{where_prof}: key 'source.clock': topic '{topic}' has "
                                      "no header stamp; use clock = \"log\"")
                t = df["stamp_ns"].to_numpy(np.int64)
            else:
                t = df["log_time_ns"].to_numpy(np.int64)
            times[key] = t
        return times[key]

    t_tick = clock_of(s.tick, s.clock)
    check_times(t_tick.astype(float), f"{path}: topic '{s.tick}' ({s.clock} stamps)")
    t_tick_s = (t_tick - t_tick[0]) / 1e9
    info["gaps"] = [{**g, "topic": s.tick} for g in find_gaps(t_tick_s)]
    cols: dict[str, np.ndarray] = {}
    for i, m in enumerate(s.map):
        key = f"{where_prof}: key 'source.map[{i}]' ({m.column})"
        if m.topic not in frames:
            info["skipped"].append({"column": m.column, "reason": f"no topic {m.topic}"})
            continue
        where = f"{path}: topic '{m.topic}'"
        v = _field(frames[m.topic], m, where, key)
        _check_finite(np.asarray(v), where, m)
        v = np.asarray(v)
        factor = _unit_factor(m, key, s.command_scale) * m.scale * m.sign
        if factor != 1.0:
            v = v * factor
        how = m.default_align
        if unit_of(m.column) == "count":
            v = as_counts(v, f"{where}: field '{m.field}' (-> {m.column})")
        t_src = clock_of(m.topic, m.clock or s.clock)
        if m.topic == s.tick and (m.clock or s.clock) == s.clock:
            cols[m.column] = v
            continue
        if how != "sum":
            check_times(t_src.astype(float), f"{where} ({m.clock or s.clock} stamps)")
        out, n_gap = align(v, (t_src - t_tick[0]) / 1e9, t_tick_s, how, s.max_age)
        if n_gap:
            info["gaps"].append({"column": m.column, "topic": m.topic, "ticks_without_sample":
                                 n_gap, **({"max_age_s": s.max_age} if how != "sum" else
                                           {"why": "messages missing from the topic"})})
        cols[m.column] = out
    df = _finish(apply_mounting(cols, profile), t_tick, seconds=False)
    info["time_offset_s"] = float(t_tick[0]) / 1e9  # t = 0 is this file time (s)
    info["clock"] = s.clock
    info["tick_topic"] = s.tick
    info["checksums"] = src.checksums()
    if src.lost:
        info["lost"] = src.lost
    return df, info


# --------------------------------------------------------------------------- text
def _check_text_file(path: Path, recover: bool) -> dict[str, Any] | None:
    """A text log must be text, and must end with a line break: a file cut inside its
    last line is refused (``recover`` drops that line and says so)."""
    size = path.stat().st_size
    if size == 0:
        raise FormatError(f"{path}: the file is empty")
    with open(path, "rb") as fh:
        head = fh.read(1 << 16)
        fh.seek(max(0, size - 1))
        last = fh.read(1)
    if b"\x00" in head:
        raise FormatError(f"{path}: not a text log (binary data: NUL bytes in its first "
                          f"{len(head)} bytes) nor a ROS bag, MCAP, rosbag2 or Parquet file")
    if last in (b"\n", b"\r"):
        return None
    if not recover:
        raise FormatError(f"{path}: the last line has no line break, so the file may have been "
                          f"cut in the middle of a row; {RECOVER_HINT} to drop that line")
    return {"reason": "the last line had no line break (file cut?); it was dropped",
            "file_bytes": size, "rows_dropped": 1}


def _read_text_table(path: Path, profile: Profile, recover: bool = False
                     ) -> tuple[pd.DataFrame, dict[str, Any] | None, list[dict[str, Any]]]:
    """The text file's table (joined with the run's other files the profile names), what
    ``recover`` dropped, and the other files read."""
    lost = _check_text_file(path, recover)
    s = profile.source
    where = f"robot profile {_profiles.source_of(profile)}"
    if s.format == "text":
        table = read_table(path, s.delimiter, s.comment, s.header_mode, s.columns,
                           s.extra_values, where, drop_last=lost is not None)
        table, others = join_files(path, table, s, where)
        return table, lost, others
    # a canonical table: tell the delimiter from the header line (the first line that is
    # neither blank nor a '#' comment, which read_table skips too)
    head = ""
    with open(path, encoding="utf-8", errors="replace") as fh:
        for line in fh:
            if line.strip() and not line.lstrip().startswith("#"):
                head = line
                break
    delim = "," if "," in head else "tab" if "\t" in head else "whitespace"
    return (read_table(path, delim, "#", "first-line", None, "error", where,
                       drop_last=lost is not None), lost, [])


def _read_text(path: Path, profile: Profile, recover: bool = False
               ) -> tuple[pd.DataFrame, dict[str, Any]]:
    s = profile.source
    table, lost, others = _read_text_table(path, profile, recover)
    where_prof = f"robot profile {_profiles.source_of(profile)}"
    info: dict[str, Any] = {"warnings": [], "gaps": [], "skipped": [], "clock": "text"}
    if others:
        info["joined_files"] = others
    if lost is not None:
        info["lost"] = lost
        info["warnings"].append(f"{path}: {lost['reason']}")
    if s.format != "text" or not s.map:
        table = _canonical_table(table, path, info)
        info["gaps"] += find_gaps(table["t"].to_numpy(float))
        return table, info
    if s.time_column not in table.columns:
        raise InputError(f"{path}: no time column '{s.time_column}' (key 'source.time_column'"
                         f" of {where_prof}); columns: {', '.join(map(str, table.columns))}")
    try:
        factor = to_si(f"1 {s.time_unit}", "s")
    except ValueError as err:
        raise ConfigError(f"{where_prof}: key 'source.time_unit': {err}") from err
    t = numeric_column(table, s.time_column, path) * factor
    check_times(t, f"{path}: column '{s.time_column}'")
    info["gaps"] = find_gaps(t - t[0])
    cols: dict[str, np.ndarray] = {}
    for i, m in enumerate(s.map):
        key = f"{where_prof}: key 'source.map[{i}]' ({m.column})"
        if m.field not in table.columns:
            if m.is_optional:
                info["skipped"].append({"column": m.column, "reason": f"no column {m.field}"})
                continue
            near = difflib.get_close_matches(m.field, list(map(str, table.columns)), n=4,
                                             cutoff=0.4)
            raise InputError(f"{path}: no column '{m.field}' that {key} maps"
                             + (f"; close: {', '.join(near)}" if near else ""))
        raw = numeric_column(table, m.field, path)
        if m.transform == "not":
            raw = _flag_not(raw)
        _check_finite(raw, f"{path}: column", m)
        if unit_of(m.column) == "count":
            raw = as_counts(raw, f"{path}: column '{m.field}' (-> {m.column})")
            cols[m.column] = raw * (m.scale * m.sign) if (m.scale, m.sign) != (1.0, 1) else raw
            if cols[m.column].dtype.kind == "f":
                cols[m.column] = as_counts(cols[m.column], f"{key}: scale × counts")
            continue
        cols[m.column] = raw * (_unit_factor(m, key, s.command_scale) * m.scale * m.sign)
    info["time_offset_s"] = float(t[0])  # t = 0 is this file time (s)
    return _finish(apply_mounting(cols, profile), t, seconds=True), info


def numeric_column(table: pd.DataFrame, name: str, path: Path) -> np.ndarray:
    """A text column as float (``True`` / ``False`` as 1 / 0); a cell that is not a number
    is an error naming its row."""
    col = table[name]
    if col.dtype == object:  # a flag logged by Python as True / False
        low = col.astype(str).str.strip().str.lower()
        flags = low.isin(("true", "false"))
        if flags.any():
            col = col.where(~flags, (low == "true").astype(float))
    raw = pd.to_numeric(col, errors="coerce").to_numpy(float)
    bad = np.isnan(raw) & col.notna().to_numpy()
    if bad.any():
        i = int(np.argmax(bad))
        raise InputError(f"{path}: column '{name}': non-numeric value {str(col.iloc[i])!r} at "
                         f"row {i}; expected a number")
    return raw


STEP_MIN_S = 1e-6  # a canonical log stepping faster than 1 MHz has its time in another unit


def _each_column_once(names: list[Any], path: Path) -> None:
    twice = sorted({str(c) for i, c in enumerate(names) if c in names[:i]})
    if twice:
        raise InputError(f"{path}: column(s) {', '.join(twice[:6])} appear more than once; "
                         "expected each column once (a damaged or hand-merged file?)")


def read_parquet_log(p: Path) -> pd.DataFrame:
    """A Parquet log read whole (its page checksums verified), each column named once;
    pyarrow's errors as the file's."""
    import pyarrow.parquet as pq

    from ..writers.canonical import read_parquet

    try:
        names = pq.read_schema(p).names
    except Exception as err:  # pyarrow raises ArrowInvalid, OSError...
        raise FormatError(f"{p}: not a readable Parquet file ({err})") from err
    _each_column_once(names, p)  # in these words, not pyarrow's
    try:
        return read_parquet(p)
    except Exception as err:
        raise FormatError(f"{p}: not a readable Parquet file ({err})") from err


def _canonical_table(table: pd.DataFrame, path: Path,
                     info: dict[str, Any] | None = None) -> pd.DataFrame:
    """A table whose columns already carry canonical names: validate and pass through.

    NaN (an empty cell) is a gap, counted in ``info["gaps"]``; inf and text are errors."""
    _each_column_once(list(table.columns), path)
    if "t" not in table.columns:
        raise InputError(f"{path}: no column 't' (a canonical log needs it; otherwise the "
                         "robot profile's 'source.map' must map the columns)")
    unknown = [c for c in table.columns if unit_of(str(c)) is None and c != "t"]
    if unknown:
        raise InputError(f"{path}: columns {', '.join(map(str, unknown[:6]))} are not "
                         "canonical; map them in the robot profile (key 'source.map')")
    table = table.copy()
    for c in table.columns:
        if c != "mode":
            table[c] = numeric_column(table, str(c), path)
    gaps = check_table(table, str(path))
    t = table["t"].to_numpy(float)
    if t.size and t[0] != 0 and info is not None:
        # canonical time starts at 0; the file's own start is kept as the offset
        info["time_offset_s"] = float(info.get("time_offset_s") or 0.0) + float(t[0])
        table["t"] = t - t[0]
    step = median_step(t)
    if step is not None and info is not None and step < STEP_MIN_S:
        info["warnings"].append(
            f"{path}: column 't': its median step is {step:.3g} s, "
            f"faster than any robot's loop ({1 / STEP_MIN_S:.0e} Hz): is the time in "
            "another unit than seconds (ns, us)? (canonical time is in s)")
    for c in table.columns:
        if unit_of(str(c)) == "count":
            table[c] = as_counts(table[c].to_numpy(float), f"{path}: column '{c}'")
        n_nan = gaps.get(str(c), 0)
        if n_nan and info is not None and not str(c).startswith("true_"):
            info["gaps"].append({"column": str(c), "ticks_without_sample": n_nan,
                                 "first_row": int(np.argmax(np.isnan(
                                     table[c].to_numpy(float))))})
    return table


# --------------------------------------------------------------------------- entry point
def detect(path: Path) -> str:
    """``ros``, ``parquet`` or ``text``, by content; a file named .bag/.mcap/.db3/.parquet
    that does not start like one is a :class:`FormatError`, not a text log."""
    if path.is_dir():
        return "ros"
    magic = magic_of(path)
    if magic.startswith(b"PAR1"):
        return "parquet"
    if magic.startswith((b"\x89MCAP", b"#ROSBAG", b"SQLite format 3")):
        return "ros"
    if path.suffix.lower() in BINARY_SUFFIX:
        raise unknown_format(path, magic, "a log")
    return "text"


def read_sidecar(path: Path) -> dict[str, Any]:
    """A ``.meta.json`` sidecar (the frame's attrs): a JSON object, or a FormatError."""
    from ..writers.canonical import read_json

    return read_json(path, "sidecar of frame attrs (.meta.json)")


def read_log(path: str | os.PathLike[str], profile: Profile | str, *,
             recover: bool = False) -> pd.DataFrame:
    """Ingest one log into the canonical table, whatever its format.

    ``attrs`` carry the source file, its sha256, the profile, the clock, the ingest
    version, gaps, skipped optional columns, warnings and (with ``recover``) what was lost.
    """
    p = Path(path)
    check_input(p)
    prof = _profiles.load(profile)
    with BackgroundHash(p) as digest:  # the file's hash, on another core while it is read
        return _read_log(p, prof, recover, digest)


def _read_log(p: Path, prof: Profile, recover: bool, digest: BackgroundHash) -> pd.DataFrame:
    kind = detect(p)
    if kind == "parquet":
        df = read_parquet_log(p)
        base_attrs = dict(df.attrs)
        info: dict[str, Any] = {"warnings": [], "gaps": [], "skipped": [],
                                "clock": base_attrs.get("clock", "file")}
        for key in ("truth", "torque_unit", "torque_command_scale", "derived",
                    "time_offset_s"):
            if key in base_attrs:  # what an earlier ingest established travels on
                info[key] = base_attrs[key]
        df = _canonical_table(df, p, info)  # (adds a start other than 0 to the offset)
        info["gaps"] += find_gaps(df["t"].to_numpy(float))
    elif kind == "ros":
        df, info = _read_ros(p, prof, recover)
    else:
        df, info = _read_text(p, prof, recover)
        sidecar = Path(f"{p}.meta.json")
        if prof.source.format != "text" and sidecar.exists():
            info["truth"] = read_sidecar(sidecar).get("truth")
    df.attrs = {"source": str(p), "sha256": digest.result(), "robot": prof.name,
                "robot_version": prof.version, "format": kind, "ingest_version": INGEST_VERSION,
                "package_version": __version__, **{k: v for k, v in info.items()
                                                   if v is not None}}
    command = [m.column for m in prof.source.map if m.unit == "command"]
    if kind != "parquet" and torques_from_wheel_commands(df, prof):
        command = ["tau_x"]
    if command and kind != "parquet" and (kind == "ros" or prof.source.format == "text"):
        df.attrs["torque_unit"] = "N*m" if prof.source.command_scale is not None else "command"
        df.attrs["torque_command_scale"] = prof.source.command_scale
    plausible(df, p, prof)
    df = with_derived_rates(df)
    _warn(df.attrs)
    return df


def torques_from_wheel_commands(df: pd.DataFrame, profile: Profile) -> bool:
    """A log of an omniwheel robot that holds the wheel commands ``u{i}`` but no body
    torque gets ``tau_x, tau_y, tau_z`` from them through the drive's geometry, in the
    same (command) units: ``tau = Gᵀ u``, row i of G the moment ``c_i × d_i`` of wheel
    i's drive direction at its contact. In place; True when it did."""
    from ...motor.stators import drive_from_profile

    if "tau_x" in df.columns or "tau_y" in df.columns or profile.drive.type != "omniwheel":
        return False
    n = len(profile.drive.azimuths)
    cols = [f"u{i}" for i in range(n)]
    if not set(cols) <= set(df.columns):
        return False
    geometry = drive_from_profile(profile).geometry  # type: ignore[union-attr]
    tau = df[cols].to_numpy(float) @ geometry
    scale = profile.source.command_scale
    for j, c in enumerate(("tau_x", "tau_y", "tau_z")):
        df[c] = tau[:, j] * (scale if scale is not None else 1.0)
    df.attrs["torque_from"] = f"wheel commands (u0..u{n - 1}) through the drive geometry"
    return True


def with_derived_rates(df: pd.DataFrame) -> pd.DataFrame:
    """A log without gyro columns gets them from the angles (a smoothing differentiator,
    :func:`ballbot_analysis.signals.rates_from_angles`), marked in ``attrs["derived"]``
    and said in ``attrs["warnings"]``; a log with a gyro is returned as it is."""
    from ...signals import rates_from_angles

    if not {"t", "lean_x", "lean_y"} <= set(df.columns) or len(df) < 5:
        return df
    missing = [c for c in ("rate_x", "rate_y", "rate_z") if c not in df.columns]
    if "yaw" not in df.columns and "rate_z" in missing:
        missing.remove("rate_z")
    if not missing or (missing == ["rate_z"]):
        return df
    cols, how = rates_from_angles(df)
    out = df.copy()
    for c in missing:
        out[c] = cols[c]
    order = [c for c in CANONICAL_ORDER if c in out.columns]
    out = out[order + [c for c in out.columns if c not in order]]
    out.attrs = {**df.attrs, "derived": {c: how for c in missing},
                 "warnings": [*df.attrs.get("warnings", []),
                              f"{df.attrs.get('source', 'the log')}: no gyro columns; "
                              f"{', '.join(missing)} derived from the angles (local quadratic "
                              f"fit over {how['window_s']:g} s; noise ≈ "
                              f"{how['noise_gain_per_s_median']:.3g}/s × the lean noise)"]}
    return out


LEAN_MAX_RAD = np.pi          # a lean beyond ±180° is not an angle in radians
RATE_WARN_RAD_S = 35.0        # 2000 °/s, the full scale of common gyros


RATE_TOLERANCE = 0.05  # the log's tick rate may differ this much from the profile's


def measured_rate(t: np.ndarray) -> float:
    """The loop's rate from its time stamps: one over the median step (jitter and gaps
    do not move it)."""
    step = median_step(t[np.isfinite(t)])
    return 1.0 / step if step is not None else float("nan")


def rate_differs(rate: object, want: float) -> TypeGuard[float]:
    """Whether a measured loop rate (Hz; NaN or missing: unknown) is off the profile's
    ``want`` by more than :data:`RATE_TOLERANCE`."""
    return isinstance(rate, float) and bool(np.isfinite(rate)) and \
        abs(rate - want) > RATE_TOLERANCE * want


def plausible(df: pd.DataFrame, where: Path, profile: Profile | None = None) -> None:
    """Physically impossible values are errors (they mean a wrong unit or mapping), merely
    unlikely ones warnings in ``attrs["warnings"]``."""
    for c in ("lean_x", "lean_y"):
        if c in df.columns:
            v = df[c].to_numpy(float)
            bad = np.abs(v) > LEAN_MAX_RAD
            if bad.any():
                i = int(np.argmax(bad))
                raise InputError(f"{where}: column '{c}': {v[i]:.6g} rad at row {i} is beyond "
                                 f"±π; a lean is an angle in radians — is the source in degrees? "
                                 "(set unit = \"deg\" in the profile's source.map)")
    for c in ("rate_x", "rate_y", "rate_z"):
        if c in df.columns:
            v = np.abs(df[c].to_numpy(float))
            if np.nanmax(v, initial=0.0) > RATE_WARN_RAD_S:
                df.attrs.setdefault("warnings", []).append(
                    f"{where}: column '{c}' reaches {np.nanmax(v):.4g} rad/s "
                    f"({np.rad2deg(np.nanmax(v)):.4g} °/s), beyond a gyro's usual full scale; "
                    "is the source in deg/s? (unit = \"deg/s\" in the profile's source.map)")
    if profile is not None and len(df) > 10 and df.attrs.get("format") != "parquet":
        rate = measured_rate(df["t"].to_numpy(float))
        df.attrs["measured_rate_hz"] = rate
        want = profile.controller.rate
        if rate_differs(rate, want):
            df.attrs.setdefault("warnings", []).append(
                f"{where}: the log ticks at {rate:.4g} Hz (median step), the profile's "
                f"controller.rate is {want:g} Hz ({100 * (rate / want - 1):+.0f} %); the "
                "re-simulation runs at the log's rate — set controller.rate if the "
                "firmware's loop is slower than it asks for")
    if profile is not None and df.attrs.get("torque_unit", "N*m") == "N*m":
        lim = profile.controller.torque_max
        for c in ("tau_x", "tau_y", "tau_z"):
            if c in df.columns:
                peak = float(np.nanmax(np.abs(df[c].to_numpy(float)), initial=0.0))
                if peak > 100 * lim:
                    df.attrs.setdefault("warnings", []).append(
                        f"{where}: column '{c}' reaches {peak:.4g} N·m, over 100 times the "
                        f"profile's torque limit ({lim:g} N·m); is the source in N·m? "
                        "(unit or scale in the profile's source.map)")


def _warn(attrs: Mapping[Any, Any]) -> None:
    """What the user should know of an ingested log, as the project's warnings (the CLI
    prints each once on stderr; a notebook shows them): losses under ``recover``, then
    the reader's other warnings."""
    import warnings

    from ...errors import BallbotWarning, RecoveryWarning

    lost = attrs.get("lost")
    if lost:
        chunks = lost.get("damaged_chunks", [])
        n = sum(sum(c.get("messages", {}).values()) for c in chunks)
        what = (f"{len(chunks)} damaged chunk(s) skipped ({n} messages)" if chunks else
                lost.get("reason") or "part of the file is damaged")
        warnings.warn(f"{attrs['source']}: read with --recover, data lost: {what}; the loss "
                      "is recorded in the outputs ('lost')", RecoveryWarning, stacklevel=3)
    for w in attrs.get("warnings", []):
        warnings.warn(str(w), BallbotWarning, stacklevel=3)


def read_logs(paths: Sequence[str | os.PathLike[str]], profile: Profile | str,
              recover: bool = False) -> list[pd.DataFrame]:
    """Ingest several logs of one robot: :func:`read_log` on each."""
    prof = _profiles.load(profile)
    return [read_log(p, prof, recover=recover) for p in paths]

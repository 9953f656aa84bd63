"""Canonical ingest: any supported log + a robot profile -> the canonical log (LOGS.md).

This is the only place that knows about topics, text columns, units and clocks. Rules:
state signals are aligned onto the control tick (nearest / interpolated / previous, per
column); count increments are *summed* into ticks, so every axis keeps its total;
gaps are reported in ``attrs["gaps"]`` and left as NaN, never filled.
"""

from __future__ import annotations

import difflib
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .. import __version__
from .. import profiles as _profiles
from ..errors import ConfigError, FormatError, InputError
from ..frames import euler_from_rotation
from ..profiles import Profile
from ..profiles.schema import SourceMap, canonical_unit
from ..profiles.units import to_si
from .hashing import sha256_path
from .read import read_source_topic
from .sources import open_source

INGEST_VERSION = "1"
CANONICAL_ORDER = ("t", "lean_x", "lean_y", "yaw", "rate_x", "rate_y", "rate_z")


# --------------------------------------------------------------------------- helpers
def check_times(t: np.ndarray, where: str) -> None:
    """Strictly increasing, finite time stamps, or an error that says where they are not."""
    if t.size == 0:
        raise InputError(f"{where}: no samples")
    bad = ~np.isfinite(t)
    if bad.any():
        raise InputError(f"{where}: {int(bad.sum())} time stamps are NaN/inf "
                         f"(first at row {int(np.argmax(bad))})")
    d = np.diff(t)
    if np.any(d == 0):
        i = int(np.argmax(d == 0))
        raise InputError(f"{where}: duplicate time stamp at rows {i} and {i + 1} "
                         f"(t = {t[i]!r}); expected strictly increasing stamps")
    if np.any(d < 0):
        i = int(np.argmax(d < 0))
        raise InputError(f"{where}: time goes backwards at row {i + 1} ({t[i]!r} -> "
                         f"{t[i + 1]!r}); expected strictly increasing stamps (a clock jump?)")


def find_gaps(t: np.ndarray, factor: float = 1.5) -> list[dict[str, float]]:
    """Intervals longer than ``factor`` × the median tick: dropped samples."""
    if t.size < 3:
        return []
    d = np.diff(t)
    med = float(np.median(d))
    idx = np.nonzero(d > factor * med)[0]
    return [{"t": float(t[i]), "duration_s": float(d[i]), "missing_ticks":
             int(np.rint(d[i] / med)) - 1} for i in idx]


def _unit_factor(m: SourceMap, key: str) -> float:
    target = canonical_unit(m.column)
    if m.unit is None or target in (None, "count", "category", "1"):
        return 1.0
    try:
        return to_si(f"1 {m.unit}", target)
    except ValueError as err:  # pragma: no cover - validated with the profile
        raise ConfigError(f"{key}: {err}") from err


def _field(df: pd.DataFrame, m: SourceMap, where: str, key: str) -> np.ndarray:
    if m.transform != "none":
        cols = [f"{m.field}.{c}" for c in "xyzw"]
        missing = [c for c in cols if c not in df.columns]
        if missing:
            raise ConfigError(f"{key}: field '{m.field}' of {where} is not a quaternion "
                              f"(no {', '.join(missing)})")
        from scipy.spatial.transform import Rotation

        q = df[cols].to_numpy(float)
        norm = np.linalg.norm(q, axis=1)
        if np.any(~np.isfinite(norm)) or np.any(norm < 1e-6):
            i = int(np.argmax(~np.isfinite(norm) | (norm < 1e-6)))
            raise InputError(f"{where}: field '{m.field}': invalid quaternion at row {i} "
                             f"({q[i].tolist()})")
        yaw, lx, ly = euler_from_rotation(Rotation.from_quat(q))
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


def align(values: np.ndarray, t_src: np.ndarray, t_tick: np.ndarray, how: str,
          max_age: float) -> tuple[np.ndarray, int]:
    """Put ``values`` sampled at ``t_src`` onto ``t_tick``; returns values and #gap ticks.

    ``sum`` adds every sample into the tick that ends its interval ``(t_k-1, t_k]``
    (earlier samples into the first tick, later into the last), so totals are exact.
    """
    n = t_tick.size
    if how == "sum":
        k = np.clip(np.searchsorted(t_tick, t_src, side="left"), 0, n - 1)
        out = np.zeros(n, dtype=np.int64 if values.dtype.kind in "iub" else float)
        np.add.at(out, k, values.astype(out.dtype))
        return out, 0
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
    stale = age > max_age
    out = np.where(stale, np.nan, out)
    return out, int(stale.sum())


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
    src = open_source(path, recover)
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
        df = read_source_topic(src, topic, s.definitions)
        frames[topic] = df
        info["topics"][topic] = {"msgtype": df.attrs["msgtype"], "messages": len(df),
                                 "decoder": df.attrs["decoder"]}
        info["warnings"] += [w for w in df.attrs["warnings"] if w not in info["warnings"]]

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
        factor = _unit_factor(m, key) * m.scale * m.sign
        if factor != 1.0:
            v = v * factor
        how = m.default_align
        if canonical_unit(m.column) == "count":
            if v.dtype.kind == "f" and np.any(v != np.round(v)):
                raise InputError(f"{where}: field '{m.field}' (-> {m.column}): expected "
                                 "integer count increments, found fractions")
            v = v.astype(np.int64)
        t_src = clock_of(m.topic, m.clock or s.clock)
        if m.topic == s.tick and (m.clock or s.clock) == s.clock:
            cols[m.column] = v
            continue
        if how != "sum":
            check_times(t_src.astype(float), f"{where} ({m.clock or s.clock} stamps)")
        out, n_gap = align(v, (t_src - t_tick[0]) / 1e9, t_tick_s, how, s.max_age)
        if n_gap:
            info["gaps"].append({"column": m.column, "topic": m.topic, "ticks_without_sample":
                                 n_gap, "max_age_s": s.max_age})
        cols[m.column] = out
    df = _finish(cols, t_tick, seconds=False)
    info["clock"] = s.clock
    info["tick_topic"] = s.tick
    if src.lost:
        info["lost"] = src.lost
    return df, info


# --------------------------------------------------------------------------- text
def _read_text_table(path: Path, profile: Profile) -> pd.DataFrame:
    s = profile.source
    if s.format == "text":
        delim, comment = s.delimiter, s.comment
    else:  # a canonical table: tell the delimiter from the header line
        with open(path, encoding="utf-8", errors="replace") as fh:
            head = fh.readline()
        delim = "," if "," in head else "tab" if "\t" in head else "whitespace"
        comment = "#"
    sep = {"whitespace": r"\s+", ",": ",", ";": ";", "tab": "\t"}[delim]
    try:
        table = pd.read_csv(path, sep=sep, comment=comment,
                            engine="python" if sep == r"\s+" else "c")
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError,
            ValueError) as err:
        raise FormatError(f"{path}: not a readable text log ({err})") from err
    if table.empty:
        raise InputError(f"{path}: the text log has a header but no rows")
    return table


def _read_text(path: Path, profile: Profile) -> tuple[pd.DataFrame, dict[str, Any]]:
    s = profile.source
    table = _read_text_table(path, profile)
    where_prof = f"robot profile {_profiles.source_of(profile)}"
    info: dict[str, Any] = {"warnings": [], "gaps": [], "skipped": [], "clock": "text"}
    if s.format != "text" or not s.map:
        table = _canonical_table(table, path)
        info["gaps"] = find_gaps(table["t"].to_numpy(float))
        return table, info
    if s.time_column not in table.columns:
        raise InputError(f"{path}: no time column '{s.time_column}' (key 'source.time_column'"
                         f" of {where_prof}); columns: {', '.join(map(str, table.columns))}")
    try:
        t = table[s.time_column].to_numpy(float) * to_si(f"1 {s.time_unit}", "s")
    except ValueError as err:
        raise ConfigError(f"{where_prof}: key 'source.time_unit': {err}") from err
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
        raw = pd.to_numeric(table[m.field], errors="coerce").to_numpy(float)
        bad = np.isnan(raw) & table[m.field].notna().to_numpy()
        if bad.any():
            raise InputError(f"{path}: column '{m.field}': non-numeric value "
                             f"{table[m.field].iloc[int(np.argmax(bad))]!r} at row "
                             f"{int(np.argmax(bad))}")
        _check_finite(raw, f"{path}: column", m)
        v = raw * (_unit_factor(m, key) * m.scale * m.sign)
        if canonical_unit(m.column) == "count":
            v = v.astype(np.int64)
        cols[m.column] = v
    return _finish(cols, t, seconds=True), info


def _canonical_table(table: pd.DataFrame, path: Path) -> pd.DataFrame:
    """A table whose columns already carry canonical names: validate and pass through."""
    if "t" not in table.columns:
        raise InputError(f"{path}: no column 't' (a canonical log needs it; otherwise the "
                         "robot profile's 'source.map' must map the columns)")
    unknown = [c for c in table.columns if canonical_unit(str(c)) is None and c != "t"]
    if unknown:
        raise InputError(f"{path}: columns {', '.join(map(str, unknown[:6]))} are not "
                         "canonical; map them in the robot profile (key 'source.map')")
    check_times(table["t"].to_numpy(float), f"{path}: column 't'")
    for c in table.columns:
        if c == "mode":
            continue
        v = pd.to_numeric(table[c], errors="coerce").to_numpy(float)
        bad = ~np.isfinite(v)
        if bad.any():
            raise InputError(f"{path}: column '{c}': {int(bad.sum())} NaN/inf or non-numeric "
                             f"values, first at row {int(np.argmax(bad))}")
        if str(c).startswith("mouse"):
            if np.any(v != np.round(v)):
                raise InputError(f"{path}: column '{c}': expected integer count increments")
            table[c] = v.astype(np.int64)
    return table


# --------------------------------------------------------------------------- entry point
def detect(path: Path) -> str:
    if path.is_dir():
        return "ros"
    with open(path, "rb") as fh:
        magic = fh.read(16)
    if magic.startswith(b"PAR1"):
        return "parquet"
    if magic.startswith((b"\x89MCAP", b"#ROSBAG", b"SQLite format 3")):
        return "ros"
    return "text"


def read_log(path: str | os.PathLike[str], profile: Profile | str, *,
             recover: bool = False) -> pd.DataFrame:
    """Ingest one log into the canonical table (LOGS.md), whatever its format.

    ``attrs`` carry the source file, its sha256, the profile, the clock, the ingest
    version, gaps, skipped optional columns, warnings and (with ``recover``) what was lost.
    """
    p = Path(path)
    if not p.exists():
        raise InputError(f"{p}: no such file or folder")
    prof = _profiles.load(profile)
    kind = detect(p)
    if kind == "parquet":
        from .canonical import read_parquet

        try:
            df = read_parquet(p)
        except Exception as err:
            raise FormatError(f"{p}: not a readable Parquet file ({err})") from err
        base_attrs = dict(df.attrs)
        df = _canonical_table(df, p)
        info: dict[str, Any] = {"warnings": [], "gaps": find_gaps(df["t"].to_numpy(float)),
                                "skipped": [], "clock": base_attrs.get("clock", "file")}
        if "truth" in base_attrs:
            info["truth"] = base_attrs["truth"]
    elif kind == "ros":
        df, info = _read_ros(p, prof, recover)
    else:
        df, info = _read_text(p, prof)
        sidecar = Path(f"{p}.meta.json")
        if prof.source.format != "text" and sidecar.exists():
            import json

            info["truth"] = json.loads(sidecar.read_text(encoding="utf-8")).get("truth")
    df.attrs = {"source": str(p), "sha256": sha256_path(p), "robot": prof.name,
                "robot_version": prof.version, "format": kind, "ingest_version": INGEST_VERSION,
                "package_version": __version__, **{k: v for k, v in info.items()
                                                   if v is not None}}
    return df


def read_logs(paths: Sequence[str | os.PathLike[str]], profile: Profile | str,
              recover: bool = False) -> list[pd.DataFrame]:
    prof = _profiles.load(profile)
    return [read_log(p, prof, recover=recover) for p in paths]

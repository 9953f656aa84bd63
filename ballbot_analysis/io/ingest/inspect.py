"""What is in a log: topics or columns, rates, time ranges, gaps, clocks, and which
canonical columns a robot profile can fill from it."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from ... import profiles as _profiles
from ...errors import BallbotError, FormatError
from ...profiles import Profile
from ..containers.formats import open_container
from ..containers.read import read_container_topic
from ..provenance.inputs import check_input
from .logs import _canonical_table, _read_text_table, detect, find_gaps, read_parquet_log


def _times(t_ns: np.ndarray) -> dict[str, Any]:
    if t_ns.size == 0:
        return {"start_ns": None, "end_ns": None, "duration_s": 0.0, "rate_hz": None}
    t = (t_ns - t_ns[0]) / 1e9
    d = np.diff(t)
    return {"start_ns": int(t_ns[0]), "end_ns": int(t_ns[-1]), "duration_s": float(t[-1]),
            "rate_hz": float(1.0 / np.median(d)) if d.size and np.median(d) > 0 else None,
            "gaps": find_gaps(t)[:20], "non_monotonic": int(np.sum(d <= 0))}


def inspect_log(path: str | os.PathLike[str], profile: Profile | str | None = None,
                recover: bool = False) -> dict[str, Any]:
    p = Path(path)
    check_input(p)
    prof = _profiles.load(profile) if profile is not None else None
    out: dict[str, Any] = {"path": str(p), "format": detect(p)}
    if out["format"] == "ros":
        with open_container(p, recover) as src:
            topics = _ros_topics(src, prof, out)
        fields = {t["topic"]: set(t.get("fields", [])) for t in topics}
    elif out["format"] == "text":
        table, lost, _ = _read_text_table(p, prof or _profiles.load("simbot"), recover)
        if lost is not None:
            out["lost"] = lost
        if prof is None or prof.source.format != "text":
            # a canonical text log: every cell and the time checked as ingest checks them,
            # with its messages (a profile's own text layout is checked by the frame check)
            _canonical_table(table, p, {"warnings": [], "gaps": [], "skipped": []})
        out["rows"] = len(table)
        out["columns"] = [str(c) for c in table.columns]
        fields = {None: set(out["columns"])}
    else:
        table = read_parquet_log(p)  # the whole file, as ingest reads it
        _canonical_table(table, p, {"warnings": [], "gaps": [], "skipped": []})
        out["rows"] = len(table)
        out["columns"] = [str(c) for c in table.columns]
        fields = {None: set(out["columns"])}
    if prof is not None:
        fill = []
        for m in prof.source.map:
            have = fields.get(m.topic if out["format"] == "ros" else None)
            if have is None:
                status = "missing topic"
            elif m.transform.startswith("quat"):
                status = "ok" if {f"{m.field}.{c}" for c in "xyzw"} <= have else "missing field"
            else:
                status = "ok" if m.field in have else "missing field"
            fill.append({"column": m.column, "from": f"{m.topic or ''} {m.field}".strip(),
                         "status": status, "optional": m.is_optional})
        out["profile"] = prof.name
        out["canonical"] = fill
        out["frames"] = _frames(p, prof, recover)
    return out


def _frames(p: Path, prof: Profile, recover: bool) -> dict[str, Any]:
    """The frame consistency check on the ingested log (or why it cannot run)."""
    from ...consistency import frame_consistency
    from .logs import read_log

    try:
        log = read_log(p, prof, recover=recover)
    except BallbotError as err:
        return {"missing": f"the log does not ingest with this profile: {err}"}
    out = frame_consistency(log, prof)
    if isinstance(log.attrs.get("measured_rate_hz"), float):
        out["measured_rate_hz"] = log.attrs["measured_rate_hz"]
        out["profile_rate_hz"] = float(prof.controller.rate)
    return out


def format_inspection(info: dict[str, Any]) -> str:
    what = info.get("container") or info["format"]
    if info.get("compression"):
        what += f", {info['compression']}"
    lines = [f"{info['path']}  ({what})"]
    for t in info.get("topics", []):
        lt = t.get("log_time", {})
        rate = f"{lt['rate_hz']:.1f} Hz" if lt.get("rate_hz") else "-"
        n = t.get("count_read", "?")
        lines.append(f"  {t['topic']:<36} {t['type']:<36} {n!s:>8} msgs  {rate:>10}  "
                     f"{lt.get('duration_s', 0):8.2f} s")
        if t.get("problem"):
            lines.append(f"      ! {t['problem']}")
        if t.get("count_reported") not in (None, t.get("count_read")):
            lines.append(f"      ! index reports {t['count_reported']} messages")
        if "stamp_to_log_offset_s" in t:
            o = t["stamp_to_log_offset_s"]
            lines.append(f"      log time - header stamp: median {o['median'] * 1e3:.3f} ms "
                         f"(min {o['min'] * 1e3:.3f}, max {o['max'] * 1e3:.3f})")
        for g in lt.get("gaps", [])[:3]:
            lines.append(f"      gap at {g['t']:.3f} s: {g['duration_s'] * 1e3:.1f} ms "
                         f"(~{g['missing_ticks']} missing)")
    if "columns" in info:
        lines.append(f"  {info['rows']} rows; columns: {', '.join(info['columns'])}")
    for w in info.get("warnings", []):
        lines.append(f"  warning: {w}")
    if info.get("canonical"):
        lines.append(f"  canonical columns from profile '{info['profile']}':")
        for c in info["canonical"]:
            mark = "ok " if c["status"] == "ok" else ("-- " if c["optional"] else "!! ")
            lines.append(f"    {mark}{c['column']:<14} <- {c['from']}"
                         + ("" if c["status"] == "ok" else f"  ({c['status']})"))
    fr = info.get("frames")
    if fr is not None and fr.get("measured_rate_hz"):
        rate, want = fr["measured_rate_hz"], fr["profile_rate_hz"]
        lines.append(f"  loop rate: {rate:.4g} Hz (median step); the profile's controller.rate "
                     f"{want:g} Hz ({100 * (rate / want - 1):+.0f} %)")
    if fr is not None:
        lines.append("  frame consistency (lean against torque and odometry):")
        if fr.get("missing"):
            lines.append(f"    cannot check: {fr['missing']}")
        for name, c in fr.get("checks", {}).items():
            if name == "yaw":
                lines.append(f"    {name:<18} {c['result']:<12} " + (
                    f"odometry/yaw turn slope {c['slope']:+.2f} (agreement "
                    f"{c['agreement']:.2f})" if c["slope"] is not None else "")
                    + (f"  {c['why']}" if c.get("why") else ""))
                continue
            lines.append(f"    {name:<18} {c['result']:<12} rotation {c['rotation_deg']:+6.0f}° "
                         f"(agreement {c['rotation_agreement']:.2f}), reflection "
                         f"{c['reflection_deg']:+5.0f}° ({c['reflection_agreement']:.2f})")
        for w in fr.get("warnings", []):
            lines.append(f"    warning: {w}")
    return "\n".join(lines)


def _ros_topics(src: Any, prof: Any, out: dict[str, Any]) -> list[dict[str, Any]]:
    """Every topic of an open container as ``inspect`` lists it (``out`` gets the
    container's kind, compression, warnings and losses)."""
    out["container"] = src.kind
    if src.compression:
        out["compression"] = src.compression
    topics = []
    for name, info in sorted(src.topics.items()):
        row: dict[str, Any] = {"topic": name, "type": info.msgtype,
                               "count_reported": info.count}
        if info.problem:
            row["problem"] = info.problem
            topics.append(row)
            continue
        try:
            df = read_container_topic(src, name, prof.source.definitions if prof else None)
        except FormatError:
            raise  # a damaged file: refused (with a pointer to --recover), not listed
        except BallbotError as err:
            row["problem"] = str(err)
            topics.append(row)
            continue
        row["count_read"] = len(df)
        row["fields"] = [c for c in df.columns if c not in ("log_time_ns",)]
        row["log_time"] = _times(df["log_time_ns"].to_numpy(np.int64))
        if "stamp_ns" in df.columns:
            off = (df["log_time_ns"] - df["stamp_ns"]).to_numpy(float) / 1e9
            row["stamp_to_log_offset_s"] = {"median": float(np.median(off)),
                                            "min": float(off.min()), "max": float(off.max())}
            row["header_time"] = _times(df["stamp_ns"].to_numpy(np.int64))
        topics.append(row)
    out["topics"] = topics
    out["warnings"] = src.warnings
    if src.lost:
        out["lost"] = src.lost
    return topics

"""Read one topic of any supported container into a flat DataFrame.

>>> import tempfile, pathlib
>>> from ballbot_analysis import sim
>>> from ballbot_analysis.io import read_topic, write_log
>>> path = pathlib.Path(tempfile.mkdtemp()) / "run.bag"
>>> _ = write_log(sim.simulate("balancing", "simbot", seed=1, duration=0.5), path, "ros1")
>>> imu = read_topic(path, "/imu/data")
>>> len(imu), imu.attrs["decoder"]
(101, 'bulk')
>>> list(imu.columns[:3])
['log_time_ns', 'header.seq', 'header.stamp.sec']
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd

from ...errors import RECOVER_HINT, FormatError, InputError
from .bag1 import why
from .formats import Container, TopicInfo, open_container
from .layout import column_names, decode_bulk, decode_slow, leaves


def typestore_for(src: Container, info: TopicInfo,
                  definitions: Mapping[str, str] | None = None) -> tuple[Any, str]:
    """A rosbags typestore that knows the topic's type, and the type's name in it.

    Definitions come from the file, then from ``definitions`` (a profile's); the name can
    differ from the container's (rosbags files service types as ``pkg/srv/msg/Name``).
    """
    from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

    ros1 = info.serialization == "ros1"
    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    texts: list[tuple[str, str, str]] = []
    if info.msgdef:
        texts.append((info.msgtype, info.msgdef, info.msgdef_encoding))
    for name, text in (definitions or {}).items():
        texts.append((name, text, "ros2msg"))
    resolved = info.msgtype
    for name, text, enc in texts:
        try:
            types = get_types_from_idl(text) if enc == "ros2idl" else get_types_from_msg(
                text, name)
        except Exception as err:
            raise FormatError(f"{src.path}: message definition of {name} does not parse "
                              f"({why(err)})") from err
        if name == info.msgtype and types and info.msgtype not in types:
            resolved = next(iter(types))
        new = {k: v for k, v in types.items() if k not in store.types or k == resolved}
        try:
            try:
                store.register(new)
            except Exception:
                store.register({k: v for k, v in new.items() if k not in store.types})
        except Exception as err:  # e.g. two fields that map to one name
            raise FormatError(f"{src.path}: message definition of {name} is not a valid "
                              f"type ({why(err)})") from err
    if resolved not in store.types:
        carried = "the file's definition does not define it" if info.msgdef else \
            "the file carries no definition"
        raise InputError(f"{src.path}: topic '{info.name}': unknown message type "
                         f"'{info.msgtype}' and {carried}; add one to the robot profile "
                         "(key 'source.definitions')")
    return store, resolved


#: counts above this are not trusted for preallocation (a damaged index may promise any
#: number; the rows read are compared with the count afterwards)
PREALLOCATE = 1 << 26


class _Columns:
    """Accumulates decoded columns chunk by chunk into arrays preallocated for the count the
    container reports (so peak memory stays near one output plus one chunk)."""

    def __init__(self, names: list[str], expected: int | None) -> None:
        self.names = names
        self.expected = expected
        self.pos = 0
        self.out: dict[str, np.ndarray] | None = None
        self.parts: list[dict[str, np.ndarray]] = []

    def add(self, times: np.ndarray, cols: dict[str, Any]) -> None:
        n = times.size
        block = {"log_time_ns": times, **cols}
        if self.out is None and not self.parts and self.expected and n <= self.expected \
                <= PREALLOCATE:
            try:
                self.out = {k: np.empty(self.expected, dtype=np.asarray(v).dtype)
                            for k, v in block.items()}
            except MemoryError:  # a count no machine holds: grow by parts instead
                self.out, self.expected = None, None
        if self.out is not None:
            fits = self.pos + n <= self.expected  # type: ignore[operator]
            same = all(self.out[k].dtype == np.asarray(v).dtype for k, v in block.items())
            if fits and same:
                for k, v in block.items():
                    self.out[k][self.pos:self.pos + n] = v
                self.pos += n
                return
            self.parts.append({k: a[:self.pos] for k, a in self.out.items()})
            self.out = None
        self.parts.append({k: np.asarray(v) for k, v in block.items()})

    def result(self) -> dict[str, np.ndarray]:
        keys = ["log_time_ns", *self.names]
        if self.out is not None and not self.parts:
            return {k: self.out[k][:self.pos] for k in keys}
        if self.out is not None:
            self.parts.append({k: a[:self.pos] for k, a in self.out.items()})
        if not self.parts:
            return {k: np.zeros(0, np.int64 if k == "log_time_ns" else float) for k in keys}
        return {k: np.concatenate([p[k] for p in self.parts]) for k in keys}


def read_container_topic(src: Container, topic: str, definitions: Mapping[str, str] | None = None,
                      bulk: bool = True) -> pd.DataFrame:
    """Decode every message of ``topic``: bulk numpy decode where the layout is fixed,
    rosbags' per-message deserialisation otherwise."""
    info = src.topic(topic)
    if info.problem:
        raise InputError(f"{src.path}: topic '{topic}' ({info.msgtype or 'no type'}): "
                         f"{info.problem}")
    store, msgtype = typestore_for(src, info, definitions)
    try:
        lv = leaves(store, msgtype)
    except KeyError as err:  # a field of a type nothing defines (a damaged definition)
        raise FormatError(f"{src.path}: topic '{topic}': message type {info.msgtype} has a "
                          f"field of type {err}, which no definition in the file or the "
                          "profile defines") from err
    acc = _Columns(column_names(lv), info.count)
    used_bulk = True
    for seg in src.segments(topic):
        if seg.starts.size == 0:
            continue
        cols = decode_bulk(lv, info.serialization, seg.buf, seg.starts, seg.lengths) \
            if bulk else None
        if cols is None:
            used_bulk = False
            view = memoryview(seg.buf)
            payloads = [bytes(view[s:s + n]) for s, n in zip(seg.starts.tolist(),
                                                             seg.lengths.tolist(), strict=True)]
            try:
                cols = decode_slow(store, msgtype, info.serialization, payloads, lv)
            except Exception as err:  # rosbags' SerdeError, from a struct error
                raise FormatError(f"{src.path}: topic '{topic}': a {info.msgtype} message "
                                  f"does not deserialise ({why(err.__cause__ or err)}); the "
                                  "file is damaged or the message is of another type") from err
        acc.add(seg.log_time, cols)
    data = acc.result()
    df = pd.DataFrame(data, copy=False)
    if df["log_time_ns"].size > 1 and np.any(np.diff(df["log_time_ns"].to_numpy()) < 0):
        df = df.iloc[np.argsort(df["log_time_ns"].to_numpy(), kind="stable")].reset_index(
            drop=True)  # chunks out of time order (unsorted bags)
    if "header.stamp.sec" in df.columns and "header.stamp.nanosec" in df.columns:
        df["stamp_ns"] = (df["header.stamp.sec"].astype(np.int64) * 1_000_000_000
                          + df["header.stamp.nanosec"].astype(np.int64))
    df.attrs.update({"source": str(src.path), "topic": topic, "msgtype": info.msgtype,
                     "container": src.kind, "count_reported": info.count,
                     "decoder": "bulk" if used_bulk and len(df) else "per-message",
                     "warnings": list(src.warnings)})
    if info.count is not None and len(df) != info.count and src.lost is None:
        promised = (f"{src.path}: topic '{topic}': the file's index promises {info.count} "
                    f"messages, {len(df)} were read")
        if not src.recover:
            raise FormatError(f"{promised}; the index or the data is damaged; {RECOVER_HINT} "
                              "to get what is there (what is lost is reported)")
        src.lost = {"reason": "the index and the data disagree",
                    "messages_promised": {topic: info.count}, "messages_read": {topic: len(df)}}
        df.attrs["warnings"].append(promised)
    if src.lost is not None:
        df.attrs["lost"] = src.lost
    return df


def read_topic(path: str | os.PathLike[str], topic: str, *, recover: bool = False,
               definitions: Mapping[str, str] | None = None, bulk: bool = True) -> pd.DataFrame:
    """One row per message of ``topic``: ``log_time_ns``, flattened fields, ``stamp_ns``.

    Fields are dotted paths (``pose.pose.position.x``), fixed-size arrays one column per
    element (``orientation_covariance[8]``), variable-size arrays one column of numpy
    arrays. ``recover=True`` reads what is intact of a damaged file (``attrs["lost"]``
    says how much was not); ``definitions`` adds .msg texts for types the file lacks.
    """
    with open_container(path, recover) as src:
        return read_container_topic(src, topic, definitions, bulk)

"""Write canonical logs as ROS data: bare MCAP (cdr), ROS 1 bags, rosbag2 folders.

Topics (one message each per control tick)::

    topic                  type                              content
    /imu/data              sensor_msgs/msg/Imu               orientation (yaw, lean), gyro
    /ballbot/mouse         ballbot_msgs/msg/MouseCounts      count increments dx[i], dy[i]
    /ballbot/wheels        ballbot_msgs/msg/WheelAngles      encoder angles (omniwheel robots)
    /ballbot/torque_cmd    geometry_msgs/msg/Vector3Stamped  commanded torque (N m, body)
    /ballbot/push          geometry_msgs/msg/WrenchStamped   measured push force (N, world)
    /ballbot/lean_ref      geometry_msgs/msg/Vector3Stamped  x = lean_x_ref, y = lean_y_ref
    /ballbot/position_ref  geometry_msgs/msg/Vector3Stamped  x = x_ref, y = y_ref
    /ballbot/truth         ballbot_msgs/msg/Truth            ground truth (synthetic logs)

Header stamps are ``T0 + t``; log time is the stamp plus a fixed transport latency.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pandas as pd

from ...errors import InputError
from ...frames import rotation
from ..provenance.atomic import atomic_path
from .canonical import attrs_json, sidecar_path, write_json
from .messages import MOUSE_TYPE, TRUTH_FIELDS, TRUTH_TYPE, WHEELS_TYPE, typestore

T0_NS = 1_700_000_000_000_000_000
LATENCY_NS = 500_000
FRAME_ID = "base_link"
GRAVITY = 9.81

CHUNK_BYTES = 64 * 1024  # small chunks: a damaged file loses little, readers stream in steps

RosFormat = Literal["mcap", "ros1", "ros2-sqlite3", "ros2-mcap"]


#: the optional signals' topics: (topic, message type, the columns it carries)
OPTIONAL_TOPICS = (
    ("/ballbot/torque_cmd", "geometry_msgs/msg/Vector3Stamped", ("tau_x", "tau_y", "tau_z")),
    ("/ballbot/push", "geometry_msgs/msg/WrenchStamped", ("force_x", "force_y")),
    ("/ballbot/lean_ref", "geometry_msgs/msg/Vector3Stamped", ("lean_x_ref", "lean_y_ref")),
    ("/ballbot/position_ref", "geometry_msgs/msg/Vector3Stamped", ("x_ref", "y_ref")),
)


def _count(df: pd.DataFrame, prefix: str, suffix: str = "") -> int:
    n = 0
    while f"{prefix}{n}{suffix}" in df.columns:
        n += 1
    return n


def topic_messages(df: pd.DataFrame, ros: Literal[1, 2]) -> tuple[Any, list[tuple[str, str]],
                                                                  Iterator[tuple[int, int, str,
                                                                                 Any]]]:
    """The typestore, the (topic, type) list, and (stamp_ns, log_ns, topic, msg) in time order."""
    n_mouse = _count(df, "mouse", "_x")
    n_wheels = _count(df, "wheel")
    store = typestore(ros, n_mouse, n_wheels)
    T = store.types
    topics = [("/imu/data", "sensor_msgs/msg/Imu")]
    if n_mouse:
        topics.append(("/ballbot/mouse", MOUSE_TYPE))
    if n_wheels:
        topics.append(("/ballbot/wheels", WHEELS_TYPE))
    # optional signals: a topic only when the log has its columns
    has = {topic: set(need) <= set(df.columns) for topic, _, need in OPTIONAL_TOPICS}
    topics += [(topic, msgtype) for topic, msgtype, _ in OPTIONAL_TOPICS if has[topic]]
    has_truth = "true_x" in df.columns
    if has_truth:
        topics.append(("/ballbot/truth", TRUTH_TYPE))

    stamps = T0_NS + np.round(df["t"].to_numpy() * 1e9).astype(np.int64)
    quats = rotation(df["yaw"].to_numpy(), df["lean_x"].to_numpy(), df["lean_y"].to_numpy())
    q = quats.as_quat()  # x, y, z, w
    g_body = quats.inv().apply(np.array([0.0, 0.0, GRAVITY]))
    Header = T["std_msgs/msg/Header"]
    Time = T["builtin_interfaces/msg/Time"]
    Vec = T["geometry_msgs/msg/Vector3"]
    Quat = T["geometry_msgs/msg/Quaternion"]
    cov = np.zeros(9)

    def header(i: int, stamp: int) -> Any:
        t = Time(sec=int(stamp // 1_000_000_000), nanosec=int(stamp % 1_000_000_000))
        if ros == 1:
            return Header(seq=np.uint32(i), stamp=t, frame_id=FRAME_ID)
        return Header(stamp=t, frame_id=FRAME_ID)

    cols = {c: df[c].to_numpy() for c in df.columns if c != "mode"}

    def finite(*names: str) -> np.ndarray:
        """Rows where none of ``names`` is NaN: a NaN is a sample the log does not have,
        so its message is left out (a gap when read back), never written as NaN or as a
        cast integer (an inf is written as it is, for the reader to refuse)."""
        ok = np.ones(len(df), bool)
        for n in names:
            ok &= ~np.isnan(np.asarray(cols[n], float))
        return ok

    mice = [f"mouse{i}_{a}" for i in range(n_mouse) for a in "xy"]
    none = np.zeros(len(df), bool)  # a topic the log has no columns for
    ok: dict[str, np.ndarray] = {
        "/imu/data": finite("rate_x", "rate_y", "rate_z") & np.isfinite(q).all(axis=1),
        "/ballbot/mouse": finite(*mice),
        "/ballbot/wheels": finite(*(f"wheel{i}" for i in range(n_wheels))),
        **{topic: finite(*need) if has[topic] else none for topic, _, need in OPTIONAL_TOPICS},
        "/ballbot/truth": finite(*(f"true_{f}" for f in TRUTH_FIELDS)) if has_truth
        else none}

    def counts(axis: str) -> np.ndarray:
        v = np.stack([cols[f"mouse{i}_{axis}"] for i in range(n_mouse)], 1).astype(float)
        if np.isinf(v).any():
            row, k = np.argwhere(np.isinf(v))[0]
            raise InputError(f"column 'mouse{k}_{axis}': {v[row, k]} at row {row}; expected "
                             "whole counts (NaN for a missing sample)")
        return np.where(np.isnan(v), 0.0, v).astype(np.int32)  # the 0s are never written

    mouse_x = counts("x") if n_mouse else None
    mouse_y = counts("y") if n_mouse else None
    wheels = np.stack([cols[f"wheel{i}"] for i in range(n_wheels)], 1) if n_wheels else None

    def vec(x: float, y: float, z: float) -> Any:
        return Vec(x=float(x), y=float(y), z=float(z))

    def gen() -> Iterator[tuple[int, int, str, Any]]:
        for i, stamp in enumerate(stamps):
            h = header(i, int(stamp))
            log = int(stamp) + LATENCY_NS
            if ok["/imu/data"][i]:
                yield stamp, log, "/imu/data", T["sensor_msgs/msg/Imu"](
                    header=h, orientation=Quat(x=q[i, 0], y=q[i, 1], z=q[i, 2], w=q[i, 3]),
                    orientation_covariance=cov,
                    angular_velocity=vec(cols["rate_x"][i], cols["rate_y"][i],
                                         cols["rate_z"][i]),
                    angular_velocity_covariance=cov,
                    linear_acceleration=vec(*g_body[i]), linear_acceleration_covariance=cov)
            if mouse_x is not None and mouse_y is not None and ok["/ballbot/mouse"][i]:
                yield stamp, log, "/ballbot/mouse", T[MOUSE_TYPE](
                    header=h, dx=mouse_x[i], dy=mouse_y[i])
            if wheels is not None and ok["/ballbot/wheels"][i]:
                yield stamp, log, "/ballbot/wheels", T[WHEELS_TYPE](header=h, angle=wheels[i])
            v3s = T["geometry_msgs/msg/Vector3Stamped"]
            if ok["/ballbot/torque_cmd"][i]:
                yield stamp, log, "/ballbot/torque_cmd", v3s(
                    header=h, vector=vec(cols["tau_x"][i], cols["tau_y"][i], cols["tau_z"][i]))
            if ok["/ballbot/push"][i]:
                yield stamp, log, "/ballbot/push", T["geometry_msgs/msg/WrenchStamped"](
                    header=h, wrench=T["geometry_msgs/msg/Wrench"](
                        force=vec(cols["force_x"][i], cols["force_y"][i], 0.0),
                        torque=vec(0.0, 0.0, 0.0)))
            if ok["/ballbot/lean_ref"][i]:
                yield stamp, log, "/ballbot/lean_ref", v3s(
                    header=h, vector=vec(cols["lean_x_ref"][i], cols["lean_y_ref"][i], 0.0))
            if ok["/ballbot/position_ref"][i]:
                yield stamp, log, "/ballbot/position_ref", v3s(
                    header=h, vector=vec(cols["x_ref"][i], cols["y_ref"][i], 0.0))
            if has_truth and ok["/ballbot/truth"][i]:
                yield stamp, log, "/ballbot/truth", T[TRUTH_TYPE](
                    header=h, **{f: float(cols[f"true_{f}"][i]) for f in TRUTH_FIELDS})

    return store, topics, gen()


def write_mcap(df: pd.DataFrame, path: str | os.PathLike[str]) -> Path:
    """A bare MCAP file, ros2msg schemas and cdr messages (zstd chunks)."""
    from mcap.writer import Writer

    store, topics, msgs = topic_messages(df, 2)
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        w = Writer(fh, chunk_size=CHUNK_BYTES)
        w.start(profile="ros2", library="ballbot-analysis")
        chan = {}
        for topic, msgtype in topics:
            text, _ = store.generate_msgdef(msgtype, ros_version=2)
            sid = w.register_schema(msgtype, "ros2msg", text.encode())
            chan[topic] = (w.register_channel(topic, "cdr", sid), msgtype)
        seq: dict[str, int] = {}
        for stamp, log, topic, msg in msgs:
            cid, msgtype = chan[topic]
            seq[topic] = seq.get(topic, 0) + 1
            w.add_message(cid, log_time=log, data=bytes(store.serialize_cdr(msg, msgtype)),
                          publish_time=int(stamp), sequence=seq[topic])
        w.add_metadata("ballbot", {"attrs": attrs_json(df.attrs)})
        w.finish()
    return Path(path)


def write_ros1(df: pd.DataFrame, path: str | os.PathLike[str]) -> Path:
    """A ROS 1 bag (v2.0), lz4-compressed chunks."""
    from rosbags.rosbag1 import Writer

    store, topics, msgs = topic_messages(df, 1)
    with atomic_path(path) as tmp:
        w = Writer(tmp)
        w.set_compression(Writer.CompressionFormat.LZ4)
        with w:
            conns = {t: w.add_connection(t, m, typestore=store) for t, m in topics}
            for _stamp, log, topic, msg in msgs:
                c = conns[topic]
                w.write(c, log, bytes(store.serialize_ros1(msg, c.msgtype)))
    return Path(path)


def write_rosbag2(df: pd.DataFrame, path: str | os.PathLike[str],
                  storage: Literal["sqlite3", "mcap"] = "sqlite3") -> Path:
    """A rosbag2 folder (metadata.yaml + one storage file), sqlite3 or mcap storage."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    store, topics, msgs = topic_messages(df, 2)
    plugin = StoragePlugin.SQLITE3 if storage == "sqlite3" else StoragePlugin.MCAP
    with atomic_path(path) as tmp:
        with Writer(tmp, version=Writer.VERSION_LATEST, storage_plugin=plugin) as w:
            conns = {t: w.add_connection(t, m, typestore=store) for t, m in topics}
            for _stamp, log, topic, msg in msgs:
                c = conns[topic]
                w.write(c, log, bytes(store.serialize_cdr(msg, c.msgtype)))
        if storage == "mcap":
            for f in tmp.glob("*.mcap"):
                with_chunk_crcs(f)
    return Path(path)


def with_chunk_crcs(path: Path) -> None:
    """Rewrite a rosbag2 MCAP storage file, record for record, with every CRC its
    format has: rosbags writes its chunks' CRC as 0 ("not computed"), so a flipped bit
    in them would read as data. The schemas, channels (with their QoS metadata),
    messages in file order, metadata records and header profile are kept."""
    from mcap.reader import make_reader
    from mcap.writer import CompressionType, Writer

    tmp = path.with_name(path.name + ".crc")
    with open(path, "rb") as src, open(tmp, "wb") as dst:
        r = make_reader(src)
        head = r.get_header()
        w = Writer(dst, chunk_size=CHUNK_BYTES, compression=CompressionType.NONE,
                   enable_crcs=True, enable_data_crcs=True)
        w.start(profile=head.profile, library=f"{head.library} + ballbot-analysis")
        schemas: dict[int, int] = {}
        chans: dict[int, int] = {}
        for schema, channel, message in r.iter_messages(log_time_order=False):
            if schema is not None and schema.id not in schemas:
                schemas[schema.id] = w.register_schema(schema.name, schema.encoding,
                                                       schema.data)
            if channel.id not in chans:
                chans[channel.id] = w.register_channel(
                    channel.topic, channel.message_encoding,
                    schemas.get(channel.schema_id, 0), dict(channel.metadata))
            w.add_message(chans[channel.id], log_time=message.log_time,
                          data=message.data, publish_time=message.publish_time,
                          sequence=message.sequence)
        for meta in r.iter_metadata():
            w.add_metadata(meta.name, dict(meta.metadata))
        w.finish()
    os.replace(tmp, path)


def write_ros(df: pd.DataFrame, path: str | os.PathLike[str], fmt: RosFormat) -> Path:
    """Write ``df`` in ROS format ``fmt``, with the frame's attrs (truth) in a sidecar."""
    if fmt == "mcap":
        out = write_mcap(df, path)
    elif fmt == "ros1":
        out = write_ros1(df, path)
    elif fmt == "ros2-sqlite3":
        out = write_rosbag2(df, path, "sqlite3")
    elif fmt == "ros2-mcap":
        out = write_rosbag2(df, path, "mcap")
    else:
        raise ValueError(f"format: expected mcap, ros1, ros2-sqlite3 or ros2-mcap, found {fmt!r}")
    write_json(sidecar_path(path), df.attrs)
    return out

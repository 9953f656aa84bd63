"""Build ROS files with independent writers (rosbags, mcap, mcap_ros2) for reader tests."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from rosbags.typesys import Stores, get_typestore

T0 = 1_000_000_000


def imu_values(n: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).normal(size=(n, 10))


def make_imu(store: Any, i: int, v: np.ndarray, ros1: bool) -> Any:
    T = store.types
    t = T0 + i * 5_000_000
    hkw = {"seq": i} if ros1 else {}
    V, Q = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Quaternion"]
    return T["sensor_msgs/msg/Imu"](
        header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](
            sec=t // 10**9, nanosec=t % 10**9), frame_id="imu_link", **hkw),
        orientation=Q(x=v[0], y=v[1], z=v[2], w=v[3]), orientation_covariance=np.arange(9.0),
        angular_velocity=V(x=v[4], y=v[5], z=v[6]), angular_velocity_covariance=np.zeros(9),
        linear_acceleration=V(x=v[7], y=v[8], z=v[9]), linear_acceleration_covariance=np.ones(9))


def make_joints(store: Any, i: int, ros1: bool) -> Any:
    """A message with variable-size arrays and strings (the per-message path)."""
    T = store.types
    t = T0 + i * 5_000_000
    hkw = {"seq": i} if ros1 else {}
    k = 1 + i % 3
    return T["sensor_msgs/msg/JointState"](
        header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](
            sec=t // 10**9, nanosec=t % 10**9), frame_id="base" * (1 + i % 2), **hkw),
        name=[f"j{j}" for j in range(k)], position=np.arange(k, dtype=float) * i,
        velocity=np.zeros(k), effort=np.ones(k))


def write_ros1(path: Path, n: int = 300, compression: str | None = None,
               shuffle_chunks: bool = False, chunk_threshold: int | None = None,
               image_bytes: int = 0) -> Path:
    """A ROS 1 bag written by rosbags: /imu and /joints per tick and, with
    ``image_bytes``, a /camera image of that size every fourth tick (a bag mostly of
    images, as a robot with a camera records)."""
    from rosbags.rosbag1 import Writer

    store = get_typestore(Stores.ROS1_NOETIC)
    vals = imu_values(n)
    w = Writer(path)
    if compression:
        w.set_compression(getattr(Writer.CompressionFormat, compression.upper()))
    w.chunk_threshold = chunk_threshold or (4096 if shuffle_chunks else w.chunk_threshold)
    order = list(range(n))
    if shuffle_chunks:  # chunks out of time order: write the second half first
        order = order[n // 2:] + order[:n // 2]
    with w:
        imu = w.add_connection("/imu", "sensor_msgs/msg/Imu", typestore=store)
        js = w.add_connection("/joints", "sensor_msgs/msg/JointState", typestore=store)
        cam = w.add_connection("/camera", "sensor_msgs/msg/Image", typestore=store) \
            if image_bytes else None
        T = store.types
        for i in order:
            if cam is not None and i % 4 == 0:
                img = T["sensor_msgs/msg/Image"](
                    header=T["std_msgs/msg/Header"](seq=i, stamp=T[
                        "builtin_interfaces/msg/Time"](sec=0, nanosec=i), frame_id="cam"),
                    height=1, width=image_bytes, encoding="mono8", is_bigendian=0,
                    step=image_bytes, data=np.full(image_bytes, i % 251, np.uint8))
                w.write(cam, T0 + i * 5_000_000 + 2, bytes(store.serialize_ros1(
                    img, cam.msgtype)))
            t = T0 + i * 5_000_000
            w.write(imu, t, bytes(store.serialize_ros1(make_imu(store, i, vals[i], True),
                                                       imu.msgtype)))
            w.write(js, t + 1, bytes(store.serialize_ros1(make_joints(store, i, True),
                                                          js.msgtype)))
    return path


def write_rosbag2(path: Path, n: int = 300, storage: str = "sqlite3", start: int = 0,
                  compression: str | None = None, image_bytes: int = 0) -> Path:
    """A rosbag2 bag written by rosbags; ``compression``: ``file`` or ``message`` (zstd, as
    ``ros2 bag record --compression-mode ... --compression-format zstd`` writes); with
    ``image_bytes``, a /camera image of that size every fourth tick."""
    from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer

    store = get_typestore(Stores.ROS2_HUMBLE)
    vals = imu_values(start + n)
    plugin = StoragePlugin.SQLITE3 if storage == "sqlite3" else StoragePlugin.MCAP
    w = Writer(path, version=9, storage_plugin=plugin)
    if compression is not None:
        w.set_compression(getattr(CompressionMode, compression.upper()),
                          CompressionFormat.ZSTD)
    with w:
        imu = w.add_connection("/imu", "sensor_msgs/msg/Imu", typestore=store)
        js = w.add_connection("/joints", "sensor_msgs/msg/JointState", typestore=store)
        empty = w.add_connection("/empty", "std_msgs/msg/Empty", typestore=store)
        cam = w.add_connection("/camera", "sensor_msgs/msg/Image", typestore=store) \
            if image_bytes else None
        T = store.types
        for i in range(start, start + n):
            if cam is not None and i % 4 == 0:
                img = T["sensor_msgs/msg/Image"](
                    header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](
                        sec=0, nanosec=i), frame_id="cam"),
                    height=1, width=image_bytes, encoding="mono8", is_bigendian=0,
                    step=image_bytes, data=np.full(image_bytes, i % 251, np.uint8))
                w.write(cam, T0 + i * 5_000_000 + 3, bytes(store.serialize_cdr(
                    img, cam.msgtype)))
            t = T0 + i * 5_000_000
            w.write(imu, t, bytes(store.serialize_cdr(make_imu(store, i, vals[i], False),
                                                      imu.msgtype)))
            w.write(js, t + 1, bytes(store.serialize_cdr(make_joints(store, i, False),
                                                         js.msgtype)))
            w.write(empty, t + 2, bytes(store.serialize_cdr(store.types["std_msgs/msg/Empty"](),
                                                            empty.msgtype)))
    return path


def write_mcap_ros2(path: Path, n: int = 300, extra_channels: bool = False) -> Path:
    """Bare MCAP written by mcap_ros2's own writer (dict messages, its own serializer)."""
    from mcap_ros2.writer import Writer

    store = get_typestore(Stores.ROS2_HUMBLE)
    vals = imu_values(n)
    with open(path, "wb") as fh:
        w = Writer(fh, chunk_size=8192)
        text, _ = store.generate_msgdef("sensor_msgs/msg/Imu", ros_version=2)
        schema = w.register_msgdef("sensor_msgs/msg/Imu", text)
        for i in range(n):
            t = T0 + i * 5_000_000
            v = vals[i]
            msg = {"header": {"stamp": {"sec": t // 10**9, "nanosec": t % 10**9},
                              "frame_id": "imu_link"},
                   "orientation": {"x": v[0], "y": v[1], "z": v[2], "w": v[3]},
                   "orientation_covariance": list(np.arange(9.0)),
                   "angular_velocity": {"x": v[4], "y": v[5], "z": v[6]},
                   "angular_velocity_covariance": [0.0] * 9,
                   "linear_acceleration": {"x": v[7], "y": v[8], "z": v[9]},
                   "linear_acceleration_covariance": [1.0] * 9}
            w.write_message("/imu", schema, msg, log_time=t, publish_time=t)
        if extra_channels:
            raw = w._writer  # the underlying mcap writer: a channel with no schema
            cid = raw.register_channel("/noschema", "cdr", 0)
            raw.add_message(cid, log_time=T0, data=b"\x00\x01\x00\x00", publish_time=T0)
            sid = raw.register_schema("example_interfaces/srv/AddTwoInts_Event", "ros2msg",
                                      b"int64 a\nint64 b\n")
            eid = raw.register_channel("/add_two_ints/_service_event", "cdr", sid)
            payload = b"\x00\x01\x00\x00" + (1).to_bytes(8, "little") + (2).to_bytes(8, "little")
            raw.add_message(eid, log_time=T0, data=payload, publish_time=T0)
        w.finish()
    return path


def write_mcap_ros1(path: Path, n: int = 300) -> Path:
    """Bare MCAP with ros1msg schemas (rosbags serialises, mcap writes)."""
    from mcap.writer import Writer

    store = get_typestore(Stores.ROS1_NOETIC)
    vals = imu_values(n)
    with open(path, "wb") as fh:
        w = Writer(fh, chunk_size=8192)
        w.start(profile="ros1", library="test")
        text, _ = store.generate_msgdef("sensor_msgs/msg/Imu", ros_version=1)
        sid = w.register_schema("sensor_msgs/Imu", "ros1msg", text.encode())
        cid = w.register_channel("/imu", "ros1", sid)
        for i in range(n):
            t = T0 + i * 5_000_000
            data = bytes(store.serialize_ros1(make_imu(store, i, vals[i], True),
                                              "sensor_msgs/msg/Imu"))
            w.add_message(cid, log_time=t, data=data, publish_time=t, sequence=i)
        w.finish()
    return path


def rewrite_mcap(src: Path, dst: Path, keep: Any = None, log_time: Any = None) -> Path:
    """Copy an MCAP file message by message, dropping some or changing their log time."""
    from mcap.reader import make_reader
    from mcap.writer import Writer

    with open(src, "rb") as fh, open(dst, "wb") as out:
        r = make_reader(fh)
        summary = r.get_summary()
        w = Writer(out)
        w.start("ros2", "test")
        ids = {sid: w.register_schema(sc.name, sc.encoding, sc.data)
               for sid, sc in summary.schemas.items()}
        chans = {cid: w.register_channel(ch.topic, ch.message_encoding, ids[ch.schema_id])
                 for cid, ch in summary.channels.items()}
        for i, (_s, ch, m) in enumerate(r.iter_messages(log_time_order=False)):
            if keep is not None and not keep(ch.topic, m):
                continue
            t = m.log_time if log_time is None else log_time(i, m)
            w.add_message(chans[ch.id], t, m.data, m.publish_time)
        w.finish()
    return dst

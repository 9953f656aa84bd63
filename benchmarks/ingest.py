"""Bulk topic decode vs a rosbags per-message ``deserialize`` loop, on 300k Imu messages.

For each container (ROS 1 bag, rosbag2 sqlite3, rosbag2 mcap / bare MCAP) the script
writes N sensor_msgs/Imu messages with rosbags' own writers, then times

- project: ``ballbot_analysis.io.read_topic(path, "/imu")`` (columns out);
- baseline: rosbags ``AnyReader`` + ``deserialize`` per message, fields appended to
  lists (the obvious loop; it still has to flatten to columns to be comparable),

and prints both, the ratio, and the project's peak traced memory against the size of
the DataFrame it returns.

    python benchmarks/ingest.py [--messages 300000]
"""

from __future__ import annotations

import argparse
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

from ballbot_analysis.io import read_topic


def write_bags(root: Path, n: int) -> dict[str, Path]:
    from rosbags.rosbag1 import Writer as W1
    from rosbags.rosbag2 import StoragePlugin
    from rosbags.rosbag2 import Writer as W2
    from rosbags.typesys import Stores, get_typestore

    out = {}
    rng = np.random.default_rng(0)
    vals = rng.normal(size=(n, 10))
    for kind in ("ros1", "ros2-sqlite3", "ros2-mcap"):
        store = get_typestore(Stores.ROS1_NOETIC if kind == "ros1" else Stores.ROS2_HUMBLE)
        T = store.types
        Imu, Header, Time = T["sensor_msgs/msg/Imu"], T["std_msgs/msg/Header"], \
            T["builtin_interfaces/msg/Time"]
        Q, V = T["geometry_msgs/msg/Quaternion"], T["geometry_msgs/msg/Vector3"]
        cov = np.zeros(9)
        path = root / kind
        if kind == "ros1":
            path = root / "imu.bag"
            w = W1(path)
        else:
            w = W2(path, version=9, storage_plugin=StoragePlugin.SQLITE3 if kind ==
                   "ros2-sqlite3" else StoragePlugin.MCAP)
        with w:
            conn = w.add_connection("/imu", "sensor_msgs/msg/Imu", typestore=store)
            ser = store.serialize_ros1 if kind == "ros1" else store.serialize_cdr
            for i in range(n):
                t = 1_000_000_000 + i * 5_000_000
                hkw = {"seq": i} if kind == "ros1" else {}
                msg = Imu(header=Header(stamp=Time(sec=t // 10**9, nanosec=t % 10**9),
                                        frame_id="imu_link", **hkw),
                          orientation=Q(x=vals[i, 0], y=vals[i, 1], z=vals[i, 2], w=vals[i, 3]),
                          orientation_covariance=cov,
                          angular_velocity=V(x=vals[i, 4], y=vals[i, 5], z=vals[i, 6]),
                          angular_velocity_covariance=cov,
                          linear_acceleration=V(x=vals[i, 7], y=vals[i, 8], z=vals[i, 9]),
                          linear_acceleration_covariance=cov)
                w.write(conn, t, bytes(ser(msg, conn.msgtype)))
        out[kind] = path
    return out


def baseline(path: Path) -> int:
    from rosbags.highlevel import AnyReader

    cols: dict[str, list[float]] = {k: [] for k in ("qx", "qy", "qz", "qw", "wx", "wy", "wz",
                                                    "ax", "ay", "az", "stamp")}
    with AnyReader([path]) as r:
        for conn, _t, raw in r.messages(connections=[c for c in r.connections
                                                     if c.topic == "/imu"]):
            m = r.deserialize(raw, conn.msgtype)
            cols["qx"].append(m.orientation.x)
            cols["qy"].append(m.orientation.y)
            cols["qz"].append(m.orientation.z)
            cols["qw"].append(m.orientation.w)
            cols["wx"].append(m.angular_velocity.x)
            cols["wy"].append(m.angular_velocity.y)
            cols["wz"].append(m.angular_velocity.z)
            cols["ax"].append(m.linear_acceleration.x)
            cols["ay"].append(m.linear_acceleration.y)
            cols["az"].append(m.linear_acceleration.z)
            cols["stamp"].append(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec)
    return len(cols["qx"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--messages", type=int, default=300_000)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        paths = write_bags(Path(tmp), args.messages)
        print(f"wrote {args.messages} Imu messages per container in "
              f"{time.perf_counter() - t0:.1f} s")
        for kind, path in paths.items():
            t0 = time.perf_counter()
            n_base = baseline(path)
            t_base = time.perf_counter() - t0
            t0 = time.perf_counter()
            df = read_topic(path, "/imu")
            t_first = time.perf_counter() - t0
            del df
            t0 = time.perf_counter()  # again: numba imported and its kernels loaded
            df = read_topic(path, "/imu")
            t_ours = time.perf_counter() - t0
            del df
            tracemalloc.start()  # a second, traced run for the peak memory (slower)
            df = read_topic(path, "/imu")
            _, peak = tracemalloc.get_traced_memory()
            tracemalloc.stop()
            size = df.memory_usage(deep=True).sum()
            assert len(df) == n_base == args.messages
            print(f"{kind:13s} read_topic {t_ours:6.2f} s ({len(df) / t_ours / 1e6:.2f} M msg/s, "
                  f"{df.attrs['decoder']}; first call {t_first:.2f} s)  rosbags loop "
                  f"{t_base:6.2f} s  ratio {t_base / t_ours:5.1f}x (first call "
                  f"{t_base / t_first:.1f}x)  peak {peak / 2**20:.0f} MiB = "
                  f"{peak / size:.2f} x output ({size / 2**20:.0f} MiB)")


if __name__ == "__main__":
    main()

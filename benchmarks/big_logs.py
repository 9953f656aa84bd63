"""A big bag: time and peak memory of ``read_topic`` against the file's size.

A real robot's bag is mostly camera images; the analysis wants the IMU. The script
writes (with rosbags' own writers, in a temporary folder, never in the repository) a
bag of about ``--gb`` GB: ``/camera`` images of 1 MB at 15 Hz and ``/imu``
(sensor_msgs/Imu) at 200 Hz, interleaved in time as a recorder writes them. Then, each
in a fresh process (peak resident memory, reset after the imports through Linux's
``/proc/self/clear_refs``, minus the resident memory then):

- project: ``read_topic(bag, "/imu")``;
- baseline: rosbags ``AnyReader`` + ``deserialize`` per ``/imu`` message, fields
  appended to lists (the obvious loop).

The second job (``ingest``) writes a robot's bag of the same size: a simulated simbot
log through the project's ROS writers (IMU, mouse counts, torque, push, references and
truth, 7 topics at 200 Hz) with the same camera images interleaved, and times
``read_log(bag, "simbot")`` — the whole ingest onto the canonical table, hashing the
file included — against the rosbags loop over the profile's topics, every mapped field
appended to lists (no alignment: less work than ours).

It prints both times, the ratio, and the project's peak memory against the size of the
table it returns and against the file: bounded by the output plus a chunk, not by the
file, is the goal. Formats: ROS 1 bag and rosbag2 MCAP (``--formats``).

    python benchmarks/big_logs.py [--gb 2.0] [--formats ros1,ros2-mcap]
        [--jobs read_topic,ingest]
"""

from __future__ import annotations

import argparse
import json
import shutil
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

IMU_HZ, CAMERA_HZ, IMAGE_BYTES = 200, 15, 1_000_000
T0 = 1_700_000_000_000_000_000


def write_bag(path: Path, kind: str, gb: float) -> tuple[int, int]:
    """The bag; returns (IMU messages, images). Messages are serialised once and their
    stamps patched, so writing is quick."""
    from rosbags.typesys import Stores, get_typestore

    ros1 = kind == "ros1"
    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    T = store.types
    Header, Time = T["std_msgs/msg/Header"], T["builtin_interfaces/msg/Time"]
    Q, V = T["geometry_msgs/msg/Quaternion"], T["geometry_msgs/msg/Vector3"]
    hdr = {"seq": 0} if ros1 else {}
    imu = T["sensor_msgs/msg/Imu"](
        header=Header(stamp=Time(sec=0, nanosec=0), frame_id="imu", **hdr),
        orientation=Q(x=0.0, y=0.0, z=0.0, w=1.0), orientation_covariance=np.zeros(9),
        angular_velocity=V(x=0.1, y=0.2, z=0.3), angular_velocity_covariance=np.zeros(9),
        linear_acceleration=V(x=0.0, y=0.0, z=9.81),
        linear_acceleration_covariance=np.zeros(9))
    img = T["sensor_msgs/msg/Image"](
        header=Header(stamp=Time(sec=0, nanosec=0), frame_id="cam", **hdr), height=500,
        width=2000, encoding="mono8", is_bigendian=0, step=2000,
        data=np.zeros(IMAGE_BYTES, np.uint8))
    ser = store.serialize_ros1 if ros1 else store.serialize_cdr
    imu_raw = bytearray(ser(imu, imu.__msgtype__))
    img_raw = bytes(ser(img, img.__msgtype__))
    at = 4  # the stamp's place: after seq (ROS 1) or after the CDR header (ROS 2)
    seconds = gb * 1e9 / (CAMERA_HZ * len(img_raw) + IMU_HZ * len(imu_raw))
    n_imu, n_img = int(seconds * IMU_HZ), int(seconds * CAMERA_HZ)
    if ros1:
        from rosbags.rosbag1 import Writer as W1

        w = W1(path)
        w.chunk_threshold = 4 * 1024 * 1024
    else:
        from rosbags.rosbag2 import StoragePlugin
        from rosbags.rosbag2 import Writer as W2

        w = W2(path, version=9, storage_plugin=StoragePlugin.MCAP)
    with w:
        kw = {"typestore": store}
        c_imu = w.add_connection("/imu", imu.__msgtype__, **kw)
        c_img = w.add_connection("/camera", img.__msgtype__, **kw)
        step_img = IMU_HZ / CAMERA_HZ
        next_img = 0.0
        for i in range(n_imu):
            t = T0 + i * (10**9 // IMU_HZ)
            struct.pack_into("<II", imu_raw, at, t // 10**9, t % 10**9)
            w.write(c_imu, t, bytes(imu_raw))
            if i >= next_img:
                w.write(c_img, t + 1, img_raw)
                next_img += step_img
    return n_imu, n_img


def write_robot_bag(path: Path, kind: str, gb: float, image_bytes: int = IMAGE_BYTES
                    ) -> tuple[int, int]:
    """A robot's bag for ``ingest``: a simulated simbot station-keeping log written as the
    project's writers do (IMU, mouse counts, torque, push, references, truth: 7 topics at
    200 Hz, 1.4k messages a second) with 1-MB camera images at 15 Hz interleaved, about
    ``gb`` GB (with images of ``image_bytes``: the duration of ``gb`` GB of 1-MB
    images); returns (control ticks, images)."""
    from rosbags.typesys import Stores, get_typestore

    from ballbot_analysis import sim
    from ballbot_analysis.io.writers.ros import topic_messages

    ros1 = kind == "ros1"
    seconds = gb * 1e9 / (CAMERA_HZ * (IMAGE_BYTES + 100) + 200 * 900)
    log = sim.simulate("station-keeping", "simbot", seed=1, duration=seconds)
    store, topics, msgs = topic_messages(log, 1 if ros1 else 2)
    T = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE).types
    Header, Time = T["std_msgs/msg/Header"], T["builtin_interfaces/msg/Time"]
    img = T["sensor_msgs/msg/Image"](
        header=Header(stamp=Time(sec=0, nanosec=0), frame_id="cam",
                      **({"seq": 0} if ros1 else {})), height=500, width=2000,
        encoding="mono8", is_bigendian=0, step=2000, data=np.zeros(image_bytes, np.uint8))
    ser = store.serialize_ros1 if ros1 else store.serialize_cdr
    img_raw = bytes(ser(img, img.__msgtype__))
    if ros1:
        from rosbags.rosbag1 import Writer as W1

        w = W1(path)
        w.chunk_threshold = 4 * 1024 * 1024
    else:
        from rosbags.rosbag2 import StoragePlugin
        from rosbags.rosbag2 import Writer as W2

        w = W2(path, version=9, storage_plugin=StoragePlugin.MCAP)
    n_img = 0
    with w:
        conns = {t: w.add_connection(t, m, typestore=store) for t, m in topics}
        c_img = w.add_connection("/camera", img.__msgtype__, typestore=store)
        next_img = None
        for _stamp, log_ns, topic, msg in msgs:
            c = conns[topic]
            w.write(c, log_ns, bytes(ser(msg, c.msgtype)))
            if next_img is None or log_ns >= next_img:
                w.write(c_img, log_ns + 1, img_raw)
                n_img += 1
                next_img = log_ns + 10**9 // CAMERA_HZ
    return len(log), n_img


CHILD = r"""
import json, resource, sys, time
which, path = sys.argv[1], sys.argv[2]
import numpy as np
from ballbot_analysis.io import read_topic
from rosbags.highlevel import AnyReader
from pathlib import Path
def status(key):
    with open("/proc/self/status") as fh:
        return next(int(l.split()[1]) * 1024 for l in fh if l.startswith(key + ":"))
try:  # reset the peak to the current resident set (Linux), else the imports' peak hides it
    with open("/proc/self/clear_refs", "w") as fh:
        fh.write("5")
    base, peak_of = status("VmRSS"), lambda: status("VmHWM")
except OSError:
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    peak_of = lambda: resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
t0 = time.perf_counter()
if which == "project":
    df = read_topic(path, "/imu")
    n, out = len(df), int(df.memory_usage(deep=True).sum())
elif which == "ingest":
    from ballbot_analysis.io import read_log
    df = read_log(path, "simbot")
    n, out = len(df), int(df.memory_usage(deep=True).sum())
elif which == "ingest-baseline":
    # the obvious loop: every message of the profile's topics deserialised, each mapped
    # field appended to a list (no alignment onto the control ticks: less work than ours)
    from ballbot_analysis.profiles import load
    import re
    fields = {}
    for m in load("simbot").source.map:
        fields.setdefault(m.topic, []).append(m.field)
    def get(msg, path):
        for part in path.split("."):
            name, _, idx = part.partition("[")
            msg = getattr(msg, name)
            if idx:
                msg = msg[int(idx[:-1])]
        return msg
    cols = {(t, f): [] for t, fs in fields.items() for f in fs}
    with AnyReader([Path(path)]) as r:
        for conn, _t, raw in r.messages(connections=[c for c in r.connections
                                                     if c.topic in fields]):
            m = r.deserialize(raw, conn.msgtype)
            for f in fields[conn.topic]:
                cols[(conn.topic, f)].append(get(m, f))
    n, out = len(cols[("/imu/data", "angular_velocity.x")]), 0
else:
    cols = {k: [] for k in ("qx", "qy", "qz", "qw", "wx", "wy", "wz", "ax", "ay", "az",
                            "stamp")}
    with AnyReader([Path(path)]) as r:
        for conn, _t, raw in r.messages(connections=[c for c in r.connections
                                                     if c.topic == "/imu"]):
            m = r.deserialize(raw, conn.msgtype)
            cols["qx"].append(m.orientation.x); cols["qy"].append(m.orientation.y)
            cols["qz"].append(m.orientation.z); cols["qw"].append(m.orientation.w)
            cols["wx"].append(m.angular_velocity.x); cols["wy"].append(m.angular_velocity.y)
            cols["wz"].append(m.angular_velocity.z)
            cols["ax"].append(m.linear_acceleration.x)
            cols["ay"].append(m.linear_acceleration.y)
            cols["az"].append(m.linear_acceleration.z)
            cols["stamp"].append(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec)
    n, out = len(cols["qx"]), 0
seconds = time.perf_counter() - t0
peak = peak_of()
print(json.dumps({"n": n, "seconds": seconds, "peak": peak - base, "output": out}))
"""


def measure(which: str, path: Path) -> dict[str, float]:
    res = subprocess.run([sys.executable, "-c", CHILD, which, str(path)], check=True,
                         capture_output=True, text=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def size_of(path: Path) -> int:
    return path.stat().st_size if path.is_file() else sum(
        p.stat().st_size for p in path.rglob("*") if p.is_file())


def report(kind: str, what: str, ours: dict[str, float], base: dict[str, float],
           size: int) -> None:
    print(f"  {what:<16}{ours['seconds']:6.2f} s, peak memory "
          f"{ours['peak'] / 2**20:.0f} MiB = {ours['peak'] / ours['output']:.2f} x "
          f"the output ({ours['output'] / 2**20:.0f} MiB), {ours['peak'] / size:.3f} x the file")
    print(f"  {'rosbags loop':<16}{base['seconds']:6.2f} s, peak memory "
          f"{base['peak'] / 2**20:.0f} MiB; ratio {base['seconds'] / ours['seconds']:.1f}x")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--gb", type=float, default=2.0)
    ap.add_argument("--formats", default="ros1,ros2-mcap")
    ap.add_argument("--jobs", default="read_topic,ingest",
                    help="read_topic (an IMU beside images), ingest (a robot's log beside "
                         "images, read_log with its profile)")
    args = ap.parse_args()
    jobs = args.jobs.split(",")
    with tempfile.TemporaryDirectory() as tmp:
        for kind in args.formats.split(","):
            for job in jobs:
                path = Path(tmp) / ("big.bag" if kind == "ros1" else "big_ros2")
                t0 = time.perf_counter()
                if job == "read_topic":
                    n, n_img = write_bag(path, kind, args.gb)
                    what = "Imu messages"
                else:
                    n, n_img = write_robot_bag(path, kind, args.gb)
                    what = "control ticks of 7 topics"
                size = size_of(path)
                print(f"{kind}, {job}: wrote {size / 1e9:.2f} GB ({n_img} images, {n} "
                      f"{what}) in {time.perf_counter() - t0:.0f} s")
                if job == "read_topic":
                    ours, base = measure("project", path), measure("baseline", path)
                    label = "read_topic /imu"
                else:
                    ours, base = measure("ingest", path), measure("ingest-baseline", path)
                    label = "read_log simbot"
                assert ours["n"] == base["n"] == n, (ours, base, n)
                report(kind, label, ours, base, size)
                if job == "ingest":  # the same log with 10-kB images: what the file adds
                    small = Path(tmp) / ("small.bag" if kind == "ros1" else "small_ros2")
                    write_robot_bag(small, kind, args.gb, image_bytes=10_000)
                    few = measure("ingest", small)
                    assert few["output"] == ours["output"]
                    grow = ours["peak"] - few["peak"]
                    print(f"  the same log with 10-kB images ({size_of(small) / 1e6:.0f} MB) "
                          f"peaks at {few['peak'] / 2**20:.0f} MiB: the "
                          f"{(size - size_of(small)) / 1e9:.2f} GB more of file add "
                          f"{grow / 2**20:.1f} MiB ({grow / size:.4f} x the file)")
                    shutil.rmtree(small) if small.is_dir() else small.unlink()
                shutil.rmtree(path) if path.is_dir() else path.unlink()


if __name__ == "__main__":
    main()

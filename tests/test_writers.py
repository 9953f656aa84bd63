"""Every writer round-trips through a reader the project does not own."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.spatial.transform import Rotation

from ballbot_analysis import sim
from ballbot_analysis.io import read_csv, read_parquet, write_log
from ballbot_analysis.io.provenance.atomic import atomic_path
from ballbot_analysis.io.writers.ros import T0_NS


@pytest.fixture(scope="module")
def log(simbot):
    push = [{"t": 0.1, "duration": 0.2, "force": 8.0, "direction_deg": 45.0}]
    return sim.simulate("station-keeping", simbot, seed=9, duration=0.5, pushes=push,
                        yaw_rate_deg_s=20.0)


def _lean_yaw(q):
    """(yaw, lean_x, lean_y) from quaternions (x, y, z, w), straight from scipy."""
    zyx = Rotation.from_quat(q).as_euler("ZYX")
    return zyx[:, 0], zyx[:, 1], -zyx[:, 2]


def _check(log, rows):
    """rows: dict topic -> list of (stamp_ns, decoded message as nested attributes)."""
    n = len(log)
    for topic, msgs in rows.items():
        assert len(msgs) == n, topic
    imu = rows["/imu/data"]
    stamps = np.array([m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec for m in imu])
    np.testing.assert_array_equal(stamps, T0_NS + np.round(log["t"].to_numpy() * 1e9))
    q = np.array([[m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w]
                  for m in imu])
    yaw, lx, ly = _lean_yaw(q)
    np.testing.assert_allclose(lx, log["lean_x"], atol=1e-12)
    np.testing.assert_allclose(ly, log["lean_y"], atol=1e-12)
    np.testing.assert_allclose(yaw, log["yaw"], atol=1e-12)
    gyro = np.array([[m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z]
                     for m in imu])
    np.testing.assert_array_equal(gyro, log[["rate_x", "rate_y", "rate_z"]].to_numpy())
    dx = np.array([list(m.dx) for m in rows["/ballbot/mouse"]])
    dy = np.array([list(m.dy) for m in rows["/ballbot/mouse"]])
    np.testing.assert_array_equal(dx, log[[f"mouse{i}_x" for i in range(3)]].to_numpy())
    np.testing.assert_array_equal(dy, log[[f"mouse{i}_y" for i in range(3)]].to_numpy())
    tau = np.array([[m.vector.x, m.vector.y, m.vector.z] for m in rows["/ballbot/torque_cmd"]])
    np.testing.assert_array_equal(tau, log[["tau_x", "tau_y", "tau_z"]].to_numpy())
    f = np.array([[m.wrench.force.x, m.wrench.force.y] for m in rows["/ballbot/push"]])
    np.testing.assert_array_equal(f, log[["force_x", "force_y"]].to_numpy())
    assert np.abs(f).max() > 0
    truth = np.array([[m.x, m.y, m.lean_x] for m in rows["/ballbot/truth"]])
    np.testing.assert_array_equal(truth, log[["true_x", "true_y", "true_lean_x"]].to_numpy())


def _read_mcap(path: Path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    rows: dict[str, list] = {}
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        for _schema, channel, _message, decoded in reader.iter_decoded_messages():
            rows.setdefault(channel.topic, []).append(decoded)
    return rows


def _read_rosbags(path: Path):
    from rosbags.highlevel import AnyReader

    rows: dict[str, list] = {}
    with AnyReader([path]) as reader:
        for conn, _t, raw in reader.messages():
            rows.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype))
    return rows


def test_mcap_round_trip_with_mcap_ros2(log, tmp_path):
    path = write_log(log, tmp_path / "a.mcap", "mcap")
    _check(log, _read_mcap(path))


def test_ros1_round_trip_with_rosbags(log, tmp_path):
    path = write_log(log, tmp_path / "a.bag", "ros1")
    rows = _read_rosbags(path)
    _check(log, rows)
    assert [m.header.seq for m in rows["/imu/data"]][:3] == [0, 1, 2]


@pytest.mark.parametrize("fmt", ["ros2-sqlite3", "ros2-mcap"])
def test_rosbag2_round_trip_with_rosbags(log, tmp_path, fmt):
    path = write_log(log, tmp_path / "bag", fmt)
    assert (path / "metadata.yaml").exists()
    _check(log, _read_rosbags(path))
    if fmt == "ros2-mcap":  # the storage file is plain MCAP that mcap's own reader decodes
        _check(log, _read_mcap(next(path.glob("*.mcap"))))


def test_custom_message_definition_is_stored_in_the_file(log, tmp_path):
    from mcap.reader import make_reader

    path = write_log(log, tmp_path / "a.mcap", "mcap")
    with open(path, "rb") as fh:
        summary = make_reader(fh).get_summary()
    schemas = {s.name: s.data.decode() for s in summary.schemas.values()}
    assert "int32[3] dx" in schemas["ballbot_msgs/msg/MouseCounts"]


@pytest.mark.parametrize("fmt,name,reader", [("csv", "a.csv", read_csv),
                                             ("parquet", "a.parquet", read_parquet)])
def test_canonical_round_trip_is_exact(log, tmp_path, fmt, name, reader):
    path = write_log(log, tmp_path / name, fmt)
    back = reader(path)
    expected = log.copy()
    if fmt == "csv":
        expected["mode"] = expected["mode"].astype(str)
        back["mode"] = back["mode"].astype(str)
    pd.testing.assert_frame_equal(back, expected, check_exact=True, check_categorical=False)
    assert back.attrs["truth"]["pushes"] == log.attrs["truth"]["pushes"]
    # pyarrow / pandas read it too, without this package
    if fmt == "parquet":
        import pyarrow.parquet as pq

        assert pq.read_table(path).num_rows == len(log)


def test_writes_are_reproducible(log, tmp_path):
    for fmt, name in (("parquet", "a.parquet"), ("mcap", "a.mcap"), ("ros1", "a.bag")):
        a = write_log(log, tmp_path / "1" / name, fmt).read_bytes()
        b = write_log(log, tmp_path / "2" / name, fmt).read_bytes()
        assert a == b, fmt


def test_failed_write_leaves_nothing(tmp_path):
    target = tmp_path / "out.parquet"
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_bytes(b"half")
        raise RuntimeError("disk on fire")
    assert list(tmp_path.iterdir()) == []
    target.write_bytes(b"old")
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_bytes(b"new, incomplete")
        raise RuntimeError("again")
    assert target.read_bytes() == b"old" and sorted(tmp_path.iterdir()) == [target]


@pytest.mark.parametrize("fmt", ["mcap", "ros1", "ros2-sqlite3"])
def test_optional_signals_absent_from_the_log_get_no_topic(log, tmp_path, fmt, simbot):
    """A log without the push sensor or references writes no such topics; ingest
    leaves those optional columns out and keeps the rest."""
    from ballbot_analysis.io import read_log

    lean = log.drop(columns=["force_x", "force_y", "x_ref", "y_ref", "lean_x_ref",
                             "lean_y_ref"])
    path = write_log(lean, tmp_path / ("a.bag" if fmt == "ros1" else "a.mcap" if
                                       fmt == "mcap" else "bag"), fmt)
    rows = _read_rosbags(path) if fmt != "mcap" else _read_mcap(path)
    assert set(rows).isdisjoint({"/ballbot/push", "/ballbot/lean_ref",
                                 "/ballbot/position_ref"})
    back = read_log(path, simbot)
    assert "force_x" not in back.columns and "x_ref" not in back.columns
    np.testing.assert_array_equal(back["tau_y"], log["tau_y"])


def test_failed_run_folder_leaves_nothing(tmp_path):
    from ballbot_analysis.io.provenance.atomic import staged_outputs

    (tmp_path / "keep").mkdir()
    (tmp_path / "keep" / "old.txt").write_text("x")
    with pytest.raises(RuntimeError), staged_outputs("t", folder=tmp_path / "keep",
                                                     overwrite=True) as st:
        (st.dir / "half.json").write_text("{")
        raise RuntimeError("disk full")
    assert sorted(p.name for p in (tmp_path / "keep").iterdir()) == ["old.txt"]
    with pytest.raises(RuntimeError), staged_outputs("t", folder=tmp_path / "a" / "new") as st:
        (st.dir / "half.json").write_text("{")
        raise RuntimeError("disk full")
    assert not (tmp_path / "a").exists()  # not even the folders it created
    with staged_outputs("t", folder=tmp_path / "new") as st:
        (st.dir / "a.json").write_text("{}")
    assert [p.name for p in (tmp_path / "new").iterdir()] == ["a.json"]


def test_publish_failing_half_way_puts_everything_back(tmp_path, monkeypatch):
    """Three files replace three old ones; the rename of the second fails: the first new
    one is withdrawn and the old ones are all back, byte for byte."""
    import os

    from ballbot_analysis.errors import OutputError
    from ballbot_analysis.io.provenance import atomic

    targets = [tmp_path / f"{n}.json" for n in "abc"]
    for t in targets:
        t.write_text(f"old {t.name}")
    real = os.replace
    calls = {"n": 0}

    def flaky(src, dst):
        if str(dst).endswith("b.json") and ".replaced" not in str(src):  # the new one
            calls["n"] += 1
            raise OSError(28, "No space left on device", str(dst))
        return real(src, dst)

    with pytest.raises(OutputError, match="nothing was changed"):
        with atomic.staged_outputs("t", targets, overwrite=True) as st:
            for t in targets:
                st.path(t).write_text(f"new {t.name}")
            monkeypatch.setattr(atomic.os, "replace", flaky)
    assert calls["n"] == 1
    assert [t.read_text() for t in targets] == ["old a.json", "old b.json", "old c.json"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json", "b.json", "c.json"]


def test_rosbag2_mcap_chunks_carry_crcs_and_a_flipped_bit_is_caught(log, tmp_path):
    """rosbags writes a rosbag2 MCAP's chunk CRCs as 0 ("not computed"); the project's
    files carry them (read here with the mcap library's own record reader), so a bit
    flipped in any chunk's messages is refused, never read as data."""
    import shutil
    import struct

    from mcap.reader import make_reader

    from ballbot_analysis.errors import FormatError
    from ballbot_analysis.io import read_log

    bag = write_log(log, tmp_path / "r2", "ros2-mcap")
    (storage,) = bag.glob("*.mcap")
    data = storage.read_bytes()
    with open(storage, "rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary.chunk_indexes
    for ci in summary.chunk_indexes:
        # a chunk record: opcode, length, start, end, uncompressed size, its CRC
        op, _, _, _, _, crc = struct.unpack_from("<BQQQQI", data, ci.chunk_start_offset)
        assert op == 0x06 and crc != 0
    ci = summary.chunk_indexes[len(summary.chunk_indexes) // 2]
    flipped = tmp_path / "flipped"
    shutil.copytree(bag, flipped)
    d = bytearray(data)
    d[ci.chunk_start_offset + ci.chunk_length // 2] ^= 0x08
    (flipped / storage.name).write_bytes(bytes(d))
    with pytest.raises(FormatError, match=r"CRC|damaged"):
        read_log(flipped, "simbot")


@pytest.mark.parametrize("fmt,name", [("mcap", "g.mcap"), ("ros1", "g.bag"),
                                      ("ros2-sqlite3", "g_sqlite"), ("ros2-mcap", "g_mcap")])
def test_a_log_with_gaps_reads_back_with_the_same_gaps(tmp_path, fmt, name):
    """NaN in a canonical log is a sample the log does not have: its message is left out,
    so the project reads back its own ROS output of a log with gaps (a NaN count had been
    cast to -2147483648, a NaN lean written as a NaN quaternion)."""
    from ballbot_analysis.io import read_log

    log = sim.simulate("station-keeping", "simbot", seed=3, duration=2.0)
    log = log.astype({c: float for c in log.columns if c.startswith("mouse")})
    log.loc[100:104, "mouse1_y"] = np.nan
    log.loc[200:202, "lean_x"] = np.nan
    back = read_log(write_log(log, tmp_path / name, fmt), "simbot")
    t = np.round(log["t"].to_numpy() - log["t"].iloc[0], 6)
    t_back = np.round(back["t"].to_numpy(), 6)
    assert sorted(set(t) - set(t_back)) == list(t[200:203])  # no IMU message: no tick
    b = back.set_index(t_back)
    for c in ("mouse0_x", "mouse1_y", "mouse2_x"):   # one message carries every sensor
        assert b.loc[t[100:105], c].isna().all()
    keep = np.setdiff1d(np.arange(len(log)), np.r_[100:105, 200:203])
    for c in ("mouse1_y", "lean_y", "rate_x"):
        np.testing.assert_allclose(b.loc[t[keep], c].to_numpy(), log[c].to_numpy()[keep],
                                   atol=1e-9)


@pytest.mark.parametrize("fmt,name", [("mcap", "b.mcap"), ("ros1", "b.bag"),
                                      ("ros2-sqlite3", "b_db3"), ("ros2-mcap", "b_mcap")])
def test_each_robots_simulated_ros_log_reads_back_with_its_own_profile(tmp_path, fmt, name):
    """simbot (mouse counts) and ball_rider (wheel encoder angles): what the simulator
    writes, the shipped profile reads, to the canonical columns it came from."""
    from ballbot_analysis import profiles
    from ballbot_analysis.io import read_log

    for robot, odometry in (("simbot", "mouse0_x"), ("ball_rider", "wheel0")):
        prof = profiles.load(robot)
        log = sim.simulate("station-keeping", prof, seed=2, duration=0.5)
        back = read_log(write_log(log, tmp_path / f"{robot}_{name}", fmt), prof)
        assert len(back) == len(log), robot
        for col in ("lean_x", "lean_y", "yaw", "tau_x", odometry, "true_x"):
            np.testing.assert_allclose(back[col].to_numpy(), log[col].to_numpy(),
                                       atol=1e-9, err_msg=f"{robot} {col}")

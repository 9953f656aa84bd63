"""The topic reader against files written by others and against rosbags' own decoding."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from rosfiles import imu_values, write_mcap_ros1, write_mcap_ros2, write_ros1, write_rosbag2
from ruamel.yaml import YAML

from ballbot_analysis.errors import FormatError, InputError
from ballbot_analysis.io import read_topic
from ballbot_analysis.io.containers.layout import _get, column_names, leaves

DATA = Path(__file__).parent / "data"
BAG = DATA / "robot_localization" / "test2.bag"


def _rosbags_rows(path: Path, topic: str):
    from rosbags.highlevel import AnyReader

    with AnyReader([path]) as r:
        conns = [c for c in r.connections if c.topic == topic]
        msgs = [(t, r.deserialize(raw, c.msgtype)) for c, t, raw in r.messages(connections=conns)]
        return msgs, r.typestore if hasattr(r, "typestore") else None, conns[0].msgtype


def _compare_with_rosbags(df, msgs, store, msgtype):
    """Every column equals what rosbags deserialises, message by message."""
    lv = leaves(store, msgtype)
    assert list(df.columns[1:len(column_names(lv)) + 1]) == column_names(lv)
    np.testing.assert_array_equal(df["log_time_ns"], [t for t, _ in msgs])
    for leaf in lv:
        vals = [_get(m, leaf.path) for _, m in msgs]
        if leaf.kind == "array":
            arr = np.array(vals)
            for i in range(leaf.count):
                np.testing.assert_array_equal(df[f"{leaf.name}[{i}]"], arr[:, i])
        elif leaf.kind == "sequence":
            for got, want in zip(df[leaf.name], vals, strict=True):
                np.testing.assert_array_equal(np.asarray(got), np.asarray(want))
        else:
            assert list(df[leaf.name]) == vals, leaf.name


@pytest.mark.parametrize("topic", ["/imu/data", "/jackal_velocity_controller/odom"])
def test_third_party_bag_equals_rosbags(topic):
    df = read_topic(BAG, topic)
    assert df.attrs["decoder"] == "bulk"
    msgs, store, msgtype = _rosbags_rows(BAG, topic)
    _compare_with_rosbags(df, msgs, store, msgtype)
    assert len(df) in (3060, 3061)
    stamp = df["header.stamp.sec"].astype(np.int64) * 10**9 + df["header.stamp.nanosec"]
    np.testing.assert_array_equal(df["stamp_ns"], stamp)


def _bag_variants(tmp: Path):
    yield "ros1-none", write_ros1(tmp / "a.bag")
    yield "ros1-lz4", write_ros1(tmp / "b.bag", compression="lz4")
    yield "ros1-bz2", write_ros1(tmp / "c.bag", compression="bz2")
    yield "ros1-unsorted", write_ros1(tmp / "d.bag", shuffle_chunks=True)
    yield "ros2-sqlite3", write_rosbag2(tmp / "e")
    yield "ros2-mcap", write_rosbag2(tmp / "f", storage="mcap")
    for storage in ("sqlite3", "mcap"):
        for mode in ("file", "message"):  # what ros2 bag record --compression-mode writes
            yield (f"ros2-{storage}-zstd-{mode}",
                   write_rosbag2(tmp / f"z{storage}{mode}", storage=storage, compression=mode))


@pytest.mark.parametrize("variant", ["ros1-none", "ros1-lz4", "ros1-bz2", "ros1-unsorted",
                                     "ros2-sqlite3", "ros2-mcap", "ros2-sqlite3-zstd-file",
                                     "ros2-sqlite3-zstd-message", "ros2-mcap-zstd-file",
                                     "ros2-mcap-zstd-message"])
def test_containers_equal_rosbags_and_the_values_written(tmp_path, variant):
    path = dict(_bag_variants_one(tmp_path, variant))[variant]
    vals = imu_values(300)
    for topic in ("/imu", "/joints"):
        df = read_topic(path, topic)
        msgs, store, msgtype = _rosbags_rows(path, topic)
        _compare_with_rosbags(df, msgs, store, msgtype)
        assert df.attrs["decoder"] == ("bulk" if topic == "/imu" else "per-message")
    df = read_topic(path, "/imu")
    assert np.all(np.diff(df["log_time_ns"]) > 0)  # time order, even from unsorted chunks
    np.testing.assert_array_equal(df["orientation.x"], vals[:, 0])
    np.testing.assert_array_equal(df["linear_acceleration.z"], vals[:, 9])
    np.testing.assert_array_equal(df["orientation_covariance[8]"], 8.0)
    assert set(df["header.frame_id"]) == {"imu_link"}


def _bag_variants_one(tmp, variant):
    for name, path in _bag_variants(tmp):
        if name == variant:
            yield name, path
            return


def test_bare_db3_and_split_rosbag2(tmp_path):
    a = write_rosbag2(tmp_path / "a", n=100)
    b = write_rosbag2(tmp_path / "b", n=150, start=100)
    df = read_topic(next(a.glob("*.db3")), "/imu")
    assert len(df) == 100
    split = tmp_path / "split"
    split.mkdir()
    shutil.copy(next(a.glob("*.db3")), split / "split_0.db3")
    shutil.copy(next(b.glob("*.db3")), split / "split_1.db3")
    yaml = YAML()
    meta = yaml.load((a / "metadata.yaml").read_text())
    info = meta["rosbag2_bagfile_information"]
    info["relative_file_paths"] = ["split_0.db3", "split_1.db3"]
    for t in info["topics_with_message_count"]:
        t["message_count"] = 250
    info["message_count"] = 250 * len(info["topics_with_message_count"])
    with open(split / "metadata.yaml", "w") as fh:
        yaml.dump(meta, fh)
    df = read_topic(split, "/imu")
    np.testing.assert_array_equal(df["orientation.x"], imu_values(250)[:, 0])
    assert df.attrs["warnings"] == []


def test_mcap_written_by_mcap_ros2_decodes_like_mcap_ros2(tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    path = write_mcap_ros2(tmp_path / "a.mcap")
    df = read_topic(path, "/imu")
    assert df.attrs["decoder"] == "bulk"
    with open(path, "rb") as fh:
        dec = [m for _, _, _, m in make_reader(fh, decoder_factories=[DecoderFactory()])
               .iter_decoded_messages(topics=["/imu"])]
    np.testing.assert_array_equal(df["orientation.w"], [m.orientation.w for m in dec])
    np.testing.assert_array_equal(df["header.stamp.nanosec"], [m.header.stamp.nanosec
                                                               for m in dec])
    assert list(df["header.frame_id"]) == [m.header.frame_id for m in dec]


def test_mcap_with_ros1msg_encoding(tmp_path):
    from mcap.reader import make_reader
    from mcap_ros1.decoder import DecoderFactory

    path = write_mcap_ros1(tmp_path / "a.mcap")
    df = read_topic(path, "/imu")
    assert df.attrs["msgtype"] == "sensor_msgs/msg/Imu" and df.attrs["decoder"] == "bulk"
    with open(path, "rb") as fh:
        dec = [m for _, _, _, m in make_reader(fh, decoder_factories=[DecoderFactory()])
               .iter_decoded_messages()]
    np.testing.assert_array_equal(df["angular_velocity.y"], [m.angular_velocity.y for m in dec])
    np.testing.assert_array_equal(df["header.seq"], [m.header.seq for m in dec])


def test_qos_mismatch_trap(tmp_path):
    """rosbags' folder reader yields nothing when metadata.yaml's QoS disagrees with the
    storage; this reader reads the storage and says what disagreed."""
    from rosbags.highlevel import AnyReader

    path = write_rosbag2(tmp_path / "q", n=50)
    yaml = YAML()
    meta = yaml.load((path / "metadata.yaml").read_text())
    qos = ("- history: 1\n  depth: 10\n  reliability: 1\n  durability: 2\n"
           "  deadline:\n    sec: 0\n    nsec: 0\n  lifespan:\n    sec: 0\n    nsec: 0\n"
           "  liveliness: 1\n  liveliness_lease_duration:\n    sec: 0\n    nsec: 0\n"
           "  avoid_ros_namespace_conventions: false\n")
    for t in meta["rosbag2_bagfile_information"]["topics_with_message_count"]:
        if t["topic_metadata"]["name"] == "/imu":
            t["topic_metadata"]["offered_qos_profiles"] = qos
    with open(path / "metadata.yaml", "w") as fh:
        yaml.dump(meta, fh)
    with AnyReader([path]) as r:
        n_rosbags = sum(1 for c, _, _ in r.messages() if c.topic == "/imu")
    df = read_topic(path, "/imu")
    assert len(df) == 50
    assert n_rosbags < 50  # the trap is real (if rosbags fixes it, this documents that)


def test_metadata_count_disagreement_is_said(tmp_path):
    path = write_rosbag2(tmp_path / "c", n=40)
    meta = (path / "metadata.yaml").read_text().replace("message_count: 40", "message_count: 45")
    (path / "metadata.yaml").write_text(meta)
    df = read_topic(path, "/imu")
    assert len(df) == 40
    assert any("reports 45 messages, the storage holds 40" in w for w in df.attrs["warnings"])


def test_unreadable_channels_do_not_stop_the_others(tmp_path):
    path = write_mcap_ros2(tmp_path / "x.mcap", n=20, extra_channels=True)
    assert len(read_topic(path, "/imu")) == 20
    with pytest.raises(InputError, match=r"'/noschema'.*no schema"):
        read_topic(path, "/noschema")
    ev = read_topic(path, "/add_two_ints/_service_event")  # definition carried in the file
    assert list(ev["a"]) == [1] and list(ev["b"]) == [2]
    bag = write_rosbag2(tmp_path / "e", n=5)
    empty = read_topic(bag, "/empty")  # std_msgs/Empty: no fields of its own
    assert len(empty) == 5
    _compare_with_rosbags(empty, *_rosbags_rows(bag, "/empty"))


def test_unknown_type_without_definition(tmp_path):
    import sqlite3

    path = write_rosbag2(tmp_path / "u", n=5)
    db = next(path.glob("*.db3"))
    con = sqlite3.connect(db)
    con.execute("UPDATE topics SET type='acme_msgs/msg/Secret' WHERE name='/imu'")
    con.execute("DELETE FROM message_definitions WHERE topic_type='sensor_msgs/msg/Imu'")
    con.commit()
    con.close()
    with pytest.raises(InputError, match=r"'/imu'.*unknown message type 'acme_msgs/msg/Secret'"):
        read_topic(db, "/imu")
    defs = {"acme_msgs/msg/Secret": "float64 x\n"}
    with pytest.raises(FormatError, match="does not deserialise"):
        read_topic(db, "/imu", definitions=defs)  # a wrong definition is caught too


def test_truncated_mcap_error_then_recover(tmp_path):
    path = write_mcap_ros2(tmp_path / "t.mcap", n=400)
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(FormatError, match=r"cut\.mcap.*truncated.*--recover"):
        read_topic(cut, "/imu")
    df = read_topic(cut, "/imu", recover=True)
    assert 0 < len(df) < 400
    np.testing.assert_array_equal(df["orientation.x"], imu_values(400)[: len(df), 0])
    assert df.attrs["lost"]["file_bytes"] == len(data) // 2


def test_damaged_bag_index_error_then_recover(tmp_path):
    path = write_ros1(tmp_path / "b.bag", n=400, compression="lz4", chunk_threshold=8192)
    data = path.read_bytes()
    cut = tmp_path / "cut.bag"
    cut.write_bytes(data[: int(len(data) * 0.7)])
    with pytest.raises(FormatError, match=r"cut\.bag.*index is damaged.*--recover"):
        read_topic(cut, "/imu")
    df = read_topic(cut, "/imu", recover=True)
    assert 0 < len(df) < 400
    np.testing.assert_array_equal(df["orientation.x"], imu_values(400)[: len(df), 0])
    assert df.attrs["lost"]["messages_read"]["/imu"] == len(df)


def test_bad_files_and_topics(tmp_path):
    junk = tmp_path / "junk.bag"
    junk.write_bytes(b"this is not a bag at all" * 10)
    with pytest.raises(FormatError, match=r"junk\.bag: not a ROS 1 bag: the file starts with"):
        read_topic(junk, "/imu")
    with pytest.raises(InputError, match="no such file"):
        read_topic(tmp_path / "missing.mcap", "/imu")
    with pytest.raises(InputError, match=r"no topic '/nope' \(topics: /imu/data"):
        read_topic(BAG, "/nope")
    folder = tmp_path / "notabag"
    folder.mkdir()
    with pytest.raises(FormatError, match=r"no metadata\.yaml"):
        read_topic(folder, "/imu")


def test_sequences_of_messages_become_plain_data(tmp_path):
    """A variable-size array of messages (PointCloud.points) reads per message and its
    cells hold dicts, which Parquet stores."""
    import pyarrow.parquet as pq
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    from ballbot_analysis.io import write_parquet

    store = get_typestore(Stores.ROS2_HUMBLE)
    T = store.types
    path = tmp_path / "pc"
    with Writer(path, version=9) as w:
        c = w.add_connection("/cloud", "sensor_msgs/msg/PointCloud", typestore=store)
        for i in range(4):
            pts = [T["geometry_msgs/msg/Point32"](x=float(j), y=float(i), z=0.5)
                   for j in range(i + 1)]
            msg = T["sensor_msgs/msg/PointCloud"](
                header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](
                    sec=1, nanosec=i), frame_id="map"), points=pts, channels=[])
            w.write(c, 1_000_000_000 + i, bytes(store.serialize_cdr(msg, c.msgtype)))
    df = read_topic(path, "/cloud")
    assert df.attrs["decoder"] == "per-message"
    assert df["points"].iloc[3][2] == {"x": 2.0, "y": 3.0, "z": 0.5}
    write_parquet(df, tmp_path / "pc.parquet")
    back = pq.read_table(tmp_path / "pc.parquet").to_pandas()
    assert len(back["points"].iloc[3]) == 4


@pytest.mark.parametrize("mode", ["file", "message"])
def test_a_damaged_compressed_rosbag2_names_its_file_and_the_bag_is_untouched(tmp_path, mode):
    """zstd rosbag2, file mode: a truncated or overwritten compressed file is a clear error
    naming it; message mode: a damaged message is an error naming its topic, and --recover
    reads the rest and says what was lost. The bag is never modified."""
    from ballbot_analysis.errors import FormatError
    from ballbot_analysis.io.ingest.inspect import inspect_log
    from ballbot_analysis.io.provenance.hashing import sha256_path

    bag = write_rosbag2(tmp_path / "z", n=60, compression=mode)
    assert inspect_log(bag)["compression"] == f"zstd per {mode}"
    (storage,) = [p for p in bag.iterdir() if p.name != "metadata.yaml"]
    assert storage.name.endswith(".db3.zstd" if mode == "file" else ".db3")
    if mode == "file":
        data = storage.read_bytes()
        storage.write_bytes(data[: len(data) // 2])
        before = sha256_path(bag)
        with pytest.raises(FormatError, match=rf"{storage.name}.*(zstd|truncated|damaged)"):
            read_topic(bag, "/imu")
        assert sha256_path(bag) == before
        assert not list(bag.glob("*.db3"))  # nothing decompressed into the bag
        return
    import sqlite3

    with sqlite3.connect(storage) as db:  # one payload overwritten with garbage
        db.execute("UPDATE messages SET data = ? WHERE id = (SELECT min(id) FROM messages "
                   "WHERE topic_id = (SELECT id FROM topics WHERE name = '/imu'))",
                   (b"\x28\xb5\x2f\xfd" + b"\x00" * 20,))
    before = sha256_path(bag)
    with pytest.raises(FormatError, match=r"zstd-compressed message of topic '/imu'"):
        read_topic(bag, "/imu")
    df = read_topic(bag, "/imu", recover=True)
    assert len(df) == 59 and df.attrs["lost"]["damaged_chunks"]
    assert sha256_path(bag) == before


@pytest.mark.parametrize("kind", ["ros1", "ros2-mcap"])
def test_an_image_heavy_bag_reads_only_the_wanted_records(tmp_path, monkeypatch, kind):
    """A bag mostly of camera images: reading /imu reads only the /imu records of each
    uncompressed chunk without a CRC (a small share of the file), with the same values
    as rosbags; a record whose length runs into the next record is refused, naming the
    file."""
    from ballbot_analysis.errors import FormatError
    from ballbot_analysis.io.containers import bag1, formats

    if kind == "ros1":
        path = write_ros1(tmp_path / "cam.bag", n=300, image_bytes=50_000)
        owner, name = bag1, "_sparse"
    else:
        path = write_rosbag2(tmp_path / "cam", n=300, storage="mcap", image_bytes=50_000)
        owner, name = formats.McapContainer, "_sparse"
    storage = path if path.is_file() else next(path.glob("*.mcap"))
    read = {"bytes": 0}
    real = getattr(owner, name)

    def counting(*args, **kw):
        out = real(*args, **kw)
        if out is not None:
            read["bytes"] += len(out[0])
        return out

    monkeypatch.setattr(owner, name, counting if kind == "ros1" else staticmethod(counting))
    df = read_topic(path, "/imu")
    msgs, store, msgtype = _rosbags_rows(path, "/imu")
    _compare_with_rosbags(df, msgs, store, msgtype)
    assert len(df) == 300 and 0 < read["bytes"] < 0.1 * storage.stat().st_size
    np.testing.assert_array_equal(df["orientation.x"], imu_values(300)[:, 0])
    cam = read_topic(path, "/camera")  # the big topic itself: chunks read whole
    assert len(cam) == 75
    # an Imu record claiming a longer payload than its span
    data = bytearray(storage.read_bytes())
    imu_at = data.find(b"imu_link")  # the first Imu payload's frame id
    assert imu_at > 0
    if kind == "ros1":  # the data length sits before the payload (seq, stamp, frame id)
        at = imu_at - 4 - 8 - 4 - 4
        size = 4
    else:  # the record length after the opcode (channel, sequence, two times, CDR head)
        at = imu_at - 4 - 8 - 4 - 8 - 8 - 4 - 2 - 8
        size = 8
        assert data[at - 1] == 0x05  # a message record
    n = int.from_bytes(data[at:at + size], "little")
    assert 200 < n < 1000  # an Imu message
    data[at:at + size] = (n + 40_000).to_bytes(size, "little")
    storage.write_bytes(bytes(data))
    with pytest.raises(FormatError, match=rf"{storage.name}.*(next record|past)"):
        read_topic(path, "/imu")


def test_sqlite3_rows_read_from_the_pages_equal_sqlite3s(tmp_path, monkeypatch):
    """The reader of a db3 file's own pages gives the rows sqlite3 gives, in the same
    order, for fixed and variable messages; a payload on overflow pages (a large image)
    or a write-ahead log beside the file send the read through sqlite3, with the same
    result; and it does not import numba."""
    import subprocess
    import sys

    from ballbot_analysis.io.containers import formats

    bag = write_rosbag2(tmp_path / "db", n=400, image_bytes=8_000)
    db3 = next(bag.glob("*.db3"))
    used = []
    real = formats.Db3Container._rows_from_pages

    def spy(self, topic):
        out = real(self, topic)
        used.append((topic, out is not None))
        return out

    monkeypatch.setattr(formats.Db3Container, "_rows_from_pages", spy)
    pages = {t: read_topic(bag, t) for t in ("/imu", "/joints", "/camera")}
    assert used == [("/imu", True), ("/joints", True), ("/camera", False)]  # overflow
    with monkeypatch.context() as m:  # every row through sqlite3
        m.setattr(formats.Db3Container, "_scan_pages", lambda self: None)
        used.clear()
        slow = {t: read_topic(bag, t) for t in ("/imu", "/joints", "/camera")}
    assert [u for _, u in used] == [False, False, False]
    for t in pages:
        assert pages[t].drop(columns=["data"], errors="ignore").equals(
            slow[t].drop(columns=["data"], errors="ignore")), t
    assert len(pages["/imu"]) == 400 and pages["/imu"].attrs["decoder"] == "bulk"
    np.testing.assert_array_equal(pages["/imu"]["orientation.x"], imu_values(400)[:, 0])
    code = ("import sys; from ballbot_analysis.io import read_topic; "
            f"read_topic({str(bag)!r}, '/imu'); print('numba' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "False"  # importing it would cost more than it saves
    used.clear()
    wal = db3.with_name(db3.name + "-wal")
    wal.write_bytes(b"\0" * 32)  # a log with content: sqlite3 must apply it
    assert read_topic(bag, "/imu").equals(pages["/imu"]) and used == [("/imu", False)]


def test_a_second_topic_of_an_open_bag_reuses_the_chunk_indexes(tmp_path, monkeypatch):
    """Reading /imu then /joints from one open ROS 1 bag (an image-heavy one, so both
    are read span by span, neighbouring records in one read) reads each chunk's index
    records once, and both topics equal rosbags' values; past the cache's bound the
    indexes are read again, with the same values."""
    from ballbot_analysis.io.containers import bag1, formats
    from ballbot_analysis.io.containers.read import read_container_topic

    path = write_ros1(tmp_path / "cam.bag", n=400, image_bytes=50_000)
    calls = {"n": 0}
    real = bag1.chunk_index

    def counting(*args, **kw):
        calls["n"] += 1
        return real(*args, **kw)

    monkeypatch.setattr(bag1, "chunk_index", counting)
    for limit, per_chunk in ((bag1.INDEX_CACHE_ENTRIES, 1), (0, 2)):
        monkeypatch.setattr(bag1, "INDEX_CACHE_ENTRIES", limit)
        calls["n"] = 0
        src = formats.open_container(path)
        n_chunks = len(src._idx.chunks)
        assert n_chunks > 3
        for topic in ("/imu", "/joints"):
            df = read_container_topic(src, topic)
            _compare_with_rosbags(df, *_rosbags_rows(path, topic))
        assert calls["n"] == per_chunk * n_chunks


def test_containers_close_what_they_hold(tmp_path):
    """A container is a context manager: leaving it closes a rosbag2 sqlite3 file's
    database and removes the scratch folder of a zstd-compressed bag; closing twice is
    harmless, and the readers leave nothing open behind them."""
    import sqlite3
    import tempfile

    from ballbot_analysis.io.containers.formats import open_container
    from ballbot_analysis.io.containers.read import read_container_topic

    plain = write_rosbag2(tmp_path / "plain")
    with open_container(plain) as bag:
        assert len(read_container_topic(bag, "/imu")) == 300
        (db,) = [p._db for p in bag._parts]
    with pytest.raises(sqlite3.ProgrammingError):
        db.execute("SELECT 1")
    bag.close()
    packed = write_rosbag2(tmp_path / "packed", compression="file")
    with open_container(packed) as bag:
        assert len(read_container_topic(bag, "/imu")) == 300
        scratch = Path(bag._scratch.name)
        assert any(scratch.iterdir())
    assert not scratch.exists()
    before = set(Path(tempfile.gettempdir()).glob("ballbot-rosbag2-*"))
    assert len(read_topic(packed, "/imu")) == 300
    assert set(Path(tempfile.gettempdir()).glob("ballbot-rosbag2-*")) == before

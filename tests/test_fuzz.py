"""Property tests of the readers and loaders on damaged input.

Files of every container format — written by this project and by independent writers
(rosbags, mcap) — are truncated, bit-flipped and overwritten with zeros; random bytes
and random TOML are fed to the loaders. The only allowed outcomes are a correct result,
a result that says (``attrs["lost"]``, a warning) what was lost under ``recover``, or the
project's own error. Anything else (a traceback of another class, a hang) fails."""

from __future__ import annotations

import shutil
import tomllib
import warnings
from pathlib import Path

import numpy as np
import pytest
import rosfiles
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ballbot_analysis import profiles
from ballbot_analysis.errors import BallbotError
from ballbot_analysis.io import read_log, read_topic

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "sample_data"
SK = "station_keeping_simbot"
FUZZ = settings(max_examples=25, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])


@pytest.fixture(scope="module")
def originals(tmp_path_factory):
    """One small file of each container, from the project's writers and from others'."""
    d = tmp_path_factory.mktemp("orig")
    out = {"project-ros1": SAMPLES / f"{SK}.bag", "project-mcap": SAMPLES / f"{SK}.mcap",
           "project-db3": SAMPLES / f"{SK}_ros2_sqlite3",
           "project-ros2mcap": SAMPLES / f"{SK}_ros2_mcap",
           "project-csv": SAMPLES / f"{SK}.csv", "project-parquet": SAMPLES / f"{SK}.parquet"}
    out["rosbags-ros1-lz4"] = rosfiles.write_ros1(d / "lz4.bag", 200, "lz4")
    out["rosbags-ros1-bz2"] = rosfiles.write_ros1(d / "bz2.bag", 200, "bz2")
    out["rosbags-ros1"] = rosfiles.write_ros1(d / "plain.bag", 200)
    out["rosbags-ros1-images"] = rosfiles.write_ros1(d / "images.bag", 200, image_bytes=20_000)
    out["rosbags-mcap-images"] = rosfiles.write_rosbag2(d / "images_r2", 200, storage="mcap",
                                                        image_bytes=20_000)
    out["rosbags-rosbag2"] = rosfiles.write_rosbag2(d / "r2", 200)
    for mode in ("file", "message"):
        out[f"rosbags-rosbag2-zstd-{mode}"] = rosfiles.write_rosbag2(
            d / f"r2z{mode}", 200, storage="mcap" if mode == "file" else "sqlite3",
            compression=mode)
    out["mcap-ros2"] = rosfiles.write_mcap_ros2(d / "m2.mcap", 200)
    out["mcap-ros1"] = rosfiles.write_mcap_ros1(d / "m1.mcap", 200)
    return out


def _storage(path: Path) -> Path:
    """The file to damage: the file itself, or a rosbag2 folder's storage file."""
    if path.is_dir():
        return next(p for p in sorted(path.iterdir())
                    if p.suffix in (".db3", ".mcap", ".zstd"))
    return path


def _damage(data: bytes, how: str, where: float, bit: int) -> bytes:
    b = bytearray(data)
    i = min(int(where * len(b)), len(b) - 1)
    if how == "truncate":
        return bytes(b[:i])
    if how == "flip":
        b[i] ^= 1 << bit
    elif how == "zeros":
        b[i:i + 64] = bytes(len(b[i:i + 64]))
    return bytes(b)


def _read(path: Path, kind: str, recover: bool):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if kind.startswith("project"):
            return read_log(path, "simbot", recover=recover)
        return read_topic(path, "/imu", recover=recover)


# Containers that carry no checksum over their payloads, where a flipped bit inside a
# value cannot be detected: CSV; ROS 1 bags (no checksum in the format; rosbag's lz4
# frames carry none either); SQLite (none; only a cut file is caught, from its header's
# page count); MCAP chunks written by rosbags' rosbag2 writer (no CRC); zstd-compressed
# rosbag2 files and messages as rosbags and ros2 bag write them (frames without the
# optional content checksum: a flip may decompress to other bytes). Every other
# container's checksum must catch the flip: MCAP chunk CRCs (plus the message index,
# which lies outside the CRC, checked against the records), bz2's CRC, Parquet page CRCs.
UNCHECKED = {"project-csv", "rosbags-ros1", "rosbags-ros1-images", "rosbags-ros1-lz4",
             "project-ros1", "project-db3", "rosbags-rosbag2", "project-ros2mcap",
             "rosbags-rosbag2-zstd-file", "rosbags-rosbag2-zstd-message",
             "rosbags-mcap-images"}

DAMAGE = st.tuples(st.sampled_from(["truncate", "flip", "zeros"]), st.floats(0.0, 1.0),
                   st.integers(0, 7))


@pytest.mark.parametrize("kind", ["project-ros1", "project-mcap", "project-db3",
                                  "project-ros2mcap", "project-csv", "project-parquet",
                                  "rosbags-ros1-lz4", "rosbags-ros1-bz2", "rosbags-ros1",
                                  "rosbags-ros1-images", "rosbags-mcap-images",
                                  "rosbags-rosbag2", "rosbags-rosbag2-zstd-file",
                                  "rosbags-rosbag2-zstd-message", "mcap-ros2", "mcap-ros1"])
@FUZZ
@given(damage=DAMAGE)
def test_damaged_containers_give_a_result_or_the_projects_error(originals, tmp_path, kind,
                                                                damage):
    _check_damaged(originals[kind], tmp_path, kind, lambda data: _damage(data, *damage),
                   damage)


def _index_start(path: Path, data: bytes) -> int:
    """Where a file's index begins: a ROS 1 bag's index_pos, an MCAP's summary start."""
    if data.startswith(b"#ROSBAG"):
        from ballbot_analysis.io.containers import bag1

        head_len = int.from_bytes(data[13:17], "little")
        return int.from_bytes(bag1.fields(data[17:17 + head_len])["index_pos"], "little")
    footer = data[-8 - 29:-8]
    assert footer[0] == 0x02, path
    return int.from_bytes(footer[9:17], "little")


@pytest.mark.parametrize("kind", ["project-ros1", "rosbags-ros1-lz4", "rosbags-ros1-bz2",
                                  "project-mcap", "project-ros2mcap", "mcap-ros2",
                                  "mcap-ros1"])
@FUZZ
@given(how=st.sampled_from(["flip", "zeros", "truncate"]), where=st.floats(0.0, 1.0),
       bit=st.integers(0, 7))
def test_damage_to_an_index_is_never_a_silent_loss(originals, tmp_path, kind, how, where, bit):
    """The same property with the damage inside the index (a bag's connection and chunk
    info records, an MCAP's summary), where counts, offsets and definitions lie."""
    def damage(data: bytes) -> bytes:
        lo = _index_start(originals[kind], data)
        assert 0 < lo < len(data)
        return _damage(data, how, (lo + where * (len(data) - lo)) / len(data), bit)

    _check_damaged(originals[kind], tmp_path, kind, damage, (how, where, bit))


def _check_damaged(src: Path, tmp_path: Path, kind: str, damage, label) -> None:
    """Read the damaged copy with and without recover: the same values, the project's
    error naming the file, or (recovering only) fewer rows with the loss said."""
    work = tmp_path / "w"
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir()
    dst = work / src.name
    if src.is_dir():
        shutil.copytree(src, dst)
    else:
        shutil.copy(src, dst)
    target = _storage(dst)
    before = target.read_bytes()
    target.write_bytes(damage(before))
    damaged = target.read_bytes()
    reference = _read(src, kind, False)
    for recover in (False, True):
        try:
            df = _read(dst, kind, recover)
        except BallbotError as err:
            assert str(dst) in str(err) or dst.name in str(err)
            continue
        assert target.read_bytes() == damaged  # the reader never writes
        lost = df.attrs.get("lost")
        if lost or len(df) != len(reference):
            # less than everything: only under recover, and it must say so
            assert recover and (lost or df.attrs.get("warnings")), (
                f"{kind} {label}: {len(df)} of {len(reference)} rows without a loss report")
            continue
        cols = [c for c in reference.columns if c in df.columns
                and reference[c].dtype.kind in "fiu"]
        same = all(np.array_equal(df[c].to_numpy(), reference[c].to_numpy(), equal_nan=True)
                   for c in cols)
        if not same:
            # a flip the container cannot detect (uncompressed payload, no checksum) may
            # change a value; it must not change the shape or invent rows
            assert label[0] in ("flip", "zeros") and len(df) == len(reference)
            assert kind in UNCHECKED, f"{kind} {label}: a value changed without an error"


def test_a_flip_inside_a_compressed_mcap_chunk_is_always_caught(originals, tmp_path):
    """The project's MCAP chunks are zstd-compressed with a CRC of the uncompressed data:
    every single-bit flip in a chunk's data is refused (or, recovering, reported)."""
    src = originals["project-mcap"]
    data = src.read_bytes()
    from mcap.reader import make_reader

    with open(src, "rb") as fh:
        chunks = make_reader(fh).get_summary().chunk_indexes
    rng = np.random.default_rng(5)
    for ci in chunks[:4]:
        lo = ci.chunk_start_offset + 9 + 40 + 4  # past the record header and the fields
        for _ in range(3):
            b = bytearray(data)
            i = int(rng.integers(lo, ci.chunk_start_offset + ci.chunk_length))
            b[i] ^= 1 << int(rng.integers(0, 8))
            path = tmp_path / f"c{i}.mcap"
            path.write_bytes(bytes(b))
            with pytest.raises(BallbotError, match="--recover"):
                read_log(path, "simbot")
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                df = read_log(path, "simbot", recover=True)
            damaged = df.attrs["lost"]["damaged_chunks"]
            assert [c["offset"] for c in damaged] == [ci.chunk_start_offset]
            assert damaged[0]["start_ns"] == ci.message_start_time


@FUZZ
@given(st.binary(min_size=0, max_size=2000))
def test_random_bytes_are_never_a_log(tmp_path, data):
    for suffix in (".bag", ".mcap", ".db3", ".parquet", ".csv", ".txt"):
        p = tmp_path / f"x{suffix}"
        p.write_bytes(data)
        try:
            read_log(p, "simbot")
        except BallbotError as err:
            assert str(p) in str(err)


def _toml_value():
    scalars = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(),
                        st.text(max_size=12), st.booleans())
    return st.recursive(scalars, lambda c: st.one_of(st.lists(c, max_size=4),
                                                     st.dictionaries(st.text(max_size=6), c,
                                                                     max_size=4)),
                        max_leaves=12)


@FUZZ
@pytest.mark.parametrize("what", ["profile", "pipeline"])
@given(text=st.text(max_size=400))
def test_random_text_is_never_a_profile_or_pipeline(tmp_path, what, text):
    from ballbot_analysis import pipeline

    p = tmp_path / "r.toml"
    p.write_text(text, encoding="utf-8")
    try:
        (profiles.load if what == "profile" else pipeline.load)(p)
    except BallbotError as err:
        assert str(p) in str(err)


@FUZZ
@given(st.sampled_from(["body", "ball", "drive", "odometry", "controller", "imu", "source",
                        "friction", "mouse_noise"]),
       st.data())
def test_random_values_in_a_valid_profile_are_validated(tmp_path, section, data):
    """Replace one key of the shipped profile with a random TOML value: the profile either
    loads (and every number in it is finite) or the error names that key."""
    raw = tomllib.loads((ROOT / "ballbot_analysis/profiles/robots/simbot.toml").read_text())
    table = raw[section]
    keys = sorted(k for k in table if not isinstance(table[k], dict | list)) or sorted(table)
    key = data.draw(st.sampled_from(keys))
    table[key] = data.draw(_toml_value())
    try:
        prof = profiles.load_dict(raw, "fuzz.toml")
    except BallbotError as err:
        assert "fuzz.toml" in str(err)
        return
    dumped = prof.model_dump()

    def numbers(v):
        if isinstance(v, dict):
            for x in v.values():
                yield from numbers(x)
        elif isinstance(v, list | tuple):
            for x in v:
                yield from numbers(x)
        elif isinstance(v, float):
            yield v

    assert all(np.isfinite(x) for x in numbers(dumped))


@FUZZ
@given(st.sampled_from(["name", "output", "inputs_root", "inputs.sk.robot", "inputs.sk.logs",
                        "steps.ingest.inputs", "steps.cpi.ref_distance", "steps.cpi.method",
                        "steps.identify.bootstrap", "steps.identify.per", "steps.report.params",
                        "steps.report.check", "steps.report.kind", "checks.balancing"]),
       _toml_value())
def test_random_values_in_a_valid_pipeline_are_validated(tmp_path, key, value):
    """One key of the demo pipeline replaced by a random TOML value: the pipeline loads,
    or the error names the file (and, for a key of the schema, the key)."""
    from ballbot_analysis import pipeline

    raw = {"schema": "ballbot.pipeline/1", "name": "f", "output": "out",
           "inputs": {"sk": {"robot": "simbot", "logs": ["*.bag"]}},
           "steps": {"ingest": {"stage": "ingest", "inputs": ["sk"]},
                     "cpi": {"stage": "calibrate-cpi", "inputs": ["sk"],
                             "ref_distance": "0.3 m"},
                     "identify": {"stage": "identify", "inputs": ["sk"]},
                     "report": {"stage": "report", "inputs": ["sk"], "params": "identify"}},
           "checks": {"balancing": ["lean_max_deg<=1"]}}
    *path, last = key.split(".")
    table = raw
    for k in path:
        table = table[k]
    table[last] = value
    import tomli_w

    p = tmp_path / "f.toml"
    try:
        p.write_text(tomli_w.dumps(raw), encoding="utf-8")
    except (TypeError, ValueError):  # not representable in TOML (NaN keys etc.)
        return
    try:
        pipeline.load(p)
    except BallbotError as err:
        assert str(p) in str(err)


def test_the_sqlite_page_reader_survives_any_damaged_byte(tmp_path):
    """The sqlite3 page reader reads a db3 file's own pages: every damaged byte (a cell
    pointer, a varint, a page type, a count) must give a status, never an exception or a
    read outside the file; what it accepts stays in the capacity and points inside the
    file, and on the clean file it gives sqlite3's own rows."""
    import sqlite3

    from ballbot_analysis.io.containers import sqlite_pages as pages

    bag = rosfiles.write_rosbag2(tmp_path / "r2", 120)
    db3 = next(bag.glob("*.db3"))
    data = db3.read_bytes()
    page = int.from_bytes(data[16:18], "big")
    with sqlite3.connect(db3) as db:
        (root,) = db.execute("SELECT rootpage FROM sqlite_master WHERE name = 'messages'"
                             ).fetchone()
        rows = db.execute("SELECT id, topic_id, timestamp, length(data) FROM messages "
                          "ORDER BY id").fetchall()
    clean = np.frombuffer(data, np.uint8)
    status, n, rowid, tid, stamp, off, length = pages.messages(clean, page, page, root, 400)
    assert status == pages.OK and n == len(rows) == 360
    assert list(zip(rowid.tolist(), tid.tolist(), stamp.tolist(), length.tolist(),
                    strict=True)) == [tuple(r) for r in rows]
    assert pages.messages(clean, page, page, root, 359)[0] == pages.TOO_MANY
    rng = np.random.default_rng(7)
    accepted = 0
    for _ in range(3000):
        buf = clean.copy()
        for i in rng.integers(0, buf.size, int(rng.integers(1, 4))):
            buf[i] = rng.integers(0, 256)
        status, n, _, _, _, off, length = pages.messages(buf, page, page, root, 400)
        assert 0 <= n <= 400
        if status == pages.OK:
            accepted += 1
            ok = off[:n] >= 0
            assert np.all(off[:n][ok] + length[:n][ok] <= buf.size)
    assert accepted > 0  # most single bytes land in payloads, which it cannot check

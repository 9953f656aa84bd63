"""A ROS 1 bag (v2.0) index reader for chunk-level bulk access, and a recovering scan.

rosbags reads bags message by message; this module reads the bag's own index (the
connection and chunk-info records at ``index_pos`` and the index-data records after
each chunk) with numpy, so a topic's payloads are located chunk by chunk without a
Python object per message. :func:`scan` walks the records from the start instead,
for a bag whose index is damaged or missing (``--recover``).
"""

from __future__ import annotations

import bz2
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

import numpy as np

from ...errors import RECOVER_HINT, FormatError

MAGIC = b"#ROSBAG V2.0\n"
OP_MSG, OP_BAGHEADER, OP_INDEX, OP_CHUNK, OP_CHUNKINFO, OP_CONN = 2, 3, 4, 5, 6, 7
_U32 = struct.Struct("<I")
_INDEX = np.dtype([("sec", "<u4"), ("nsec", "<u4"), ("offset", "<u4")])
#: the fewest bytes a message takes in a bag between its chunk's start and the next
#: chunk's: its 12-byte entry in the index-data record after the chunk (never compressed;
#: the record itself may compress to almost nothing)
MESSAGE_BYTES_MIN = 12


def _field_spans(header: bytes) -> Iterator[tuple[str, int, int, bytes]]:
    """Each ``len name=value`` field of a record header: (name, where it starts, where
    it ends, value); ValueError for a field that is not one."""
    pos, n = 0, len(header)
    while pos + 4 <= n:
        size = _U32.unpack_from(header, pos)[0]
        name, sep, value = header[pos + 4:pos + 4 + size].partition(b"=")
        if not sep or pos + 4 + size > n:
            raise ValueError("bad header field")
        yield name.decode("ascii", "replace"), pos, pos + 4 + size, value
        pos += 4 + size


def fields(header: bytes) -> dict[str, bytes]:
    return {name: value for name, _, _, value in _field_spans(header)}


def why(err: BaseException) -> str:
    """An exception's own words, or what its kind means when it has none (a bare
    ``EOFError`` is the file ending inside a record); a ``struct`` error's words ("unpack
    requires a buffer of 8 bytes") are said as what they mean for a file."""
    if isinstance(err, struct.error):
        return "a record is cut short: a field needs more bytes than are left"
    if str(err):
        return str(err)
    words: dict[type, str] = {EOFError: "the file ends inside a record",
                              KeyError: "a header field is missing",
                              struct.error: "a field is shorter than its type"}
    if type(err).__name__ == "EndOfFile":  # the mcap library's own bare EOF
        return words[EOFError]
    return words.get(type(err), type(err).__name__)


def _left(fh: BinaryIO) -> int:
    """Bytes from the position to the file's end (the position kept)."""
    at = fh.tell()
    end = fh.seek(0, 2)
    fh.seek(at)
    return end - at


def _record(fh: BinaryIO) -> tuple[dict[str, bytes], bytes, int]:
    start = fh.tell()
    h, dl = _record_header(fh)
    if dl > _left(fh):  # a damaged length: never read (or allocate) past the file
        raise EOFError(f"the record at byte {start} claims {dl} bytes of data, more than "
                       "the file holds after it")
    data = fh.read(dl)
    if len(data) < dl:
        raise EOFError
    return h, data, fh.tell() - start


def _record_header(fh: BinaryIO) -> tuple[dict[str, bytes], int]:
    """A record's header fields and its data length; ``fh`` left at the data."""
    start = fh.tell()
    raw = fh.read(4)
    if len(raw) < 4:
        raise EOFError
    hl = _U32.unpack(raw)[0]
    if hl > _left(fh):
        raise EOFError(f"the record at byte {start} claims a {hl}-byte header, more than "
                       "the file holds after it")
    header = fh.read(hl)
    raw = fh.read(4)
    if len(header) < hl or len(raw) < 4:
        raise EOFError
    return fields(header), _U32.unpack(raw)[0]


def decompress(kind: bytes, data: bytes) -> bytes:
    """A chunk's payload; ValueError when the compressed data is damaged."""
    if kind == b"none":
        return data
    try:
        if kind == b"bz2":
            return bz2.decompress(data)
        if kind == b"lz4":
            import lz4.frame

            return bytes(lz4.frame.decompress(data))
    except Exception as err:  # lz4 raises RuntimeError, bz2 OSError/EOFError
        raise ValueError(f"{kind.decode('ascii', 'replace')} data does not decompress "
                         f"({why(err)})") from err
    raise ValueError(f"unknown chunk compression {kind!r}")


@dataclass
class Connection:
    id: int
    topic: str
    msgtype: str
    msgdef: str
    count: int = 0


@dataclass
class BagIndex:
    path: Path
    connections: dict[int, Connection] = field(default_factory=dict)
    chunks: list[tuple[int, dict[int, int]]] = field(default_factory=list)  # pos, conn->count
    chunk_times: dict[int, tuple[int, int]] = field(default_factory=dict)  # pos -> ns range


def _connection(h: dict[str, bytes], data: bytes) -> Connection:
    d = fields(data)
    msgtype = d.get("type", b"").decode()
    if "/msg/" not in msgtype and "/" in msgtype:
        pkg, name = msgtype.split("/", 1)
        msgtype = f"{pkg}/msg/{name}"
    return Connection(_U32.unpack(h["conn"])[0], d.get("topic", h.get("topic", b"")).decode(),
                      msgtype, d.get("message_definition", b"").decode("utf-8", "replace"))


def _time_ns(raw: bytes | None) -> int:
    if raw is None or len(raw) != 8:
        return 0
    sec, nsec = struct.unpack("<II", raw)
    return sec * 1_000_000_000 + nsec


def read_index(path: Path) -> BagIndex:
    """Connections and chunk positions from the bag's index; FormatError if damaged."""
    idx = BagIndex(path)
    size = path.stat().st_size
    with open(path, "rb") as fh:
        if fh.read(len(MAGIC)) != MAGIC:
            raise FormatError(f"{path}: not a ROS 1 bag v2.0 (bad magic)")
        try:
            h, _, _ = _record(fh)
            if h.get("op") != bytes([OP_BAGHEADER]):
                raise ValueError("first record is not the bag header")
            index_pos = struct.unpack("<Q", h["index_pos"])[0]
            n_conn = _U32.unpack(h["conn_count"])[0]
            n_chunk = _U32.unpack(h["chunk_count"])[0]
            if index_pos == 0 or index_pos >= size:
                raise ValueError(f"index position {index_pos} is outside the file "
                                 f"({size} bytes): the bag was not closed or is truncated")
            fh.seek(index_pos)
            for _ in range(n_conn):
                h, data, _ = _record(fh)
                if h.get("op") != bytes([OP_CONN]):
                    raise ValueError("expected a connection record in the index")
                c = _connection(h, data)
                idx.connections[c.id] = c
            for k in range(n_chunk):
                h, data, _ = _record(fh)
                if h.get("op") != bytes([OP_CHUNKINFO]):
                    raise ValueError(f"expected chunk-info record {k + 1} of {n_chunk} in "
                                     "the index, found another record")
                pos = struct.unpack("<Q", h["chunk_pos"])[0]
                if not len(MAGIC) <= pos < index_pos:
                    raise ValueError(f"chunk-info record {k + 1} puts its chunk at byte "
                                     f"{pos}, outside the data (bytes {len(MAGIC)} to "
                                     f"{index_pos})")
                if len(data) % 8:
                    raise ValueError("a chunk-info record has a partial entry")
                counts = np.frombuffer(data, "<u4").reshape(-1, 2)
                unknown = sorted(set(counts[:, 0].tolist()) - set(idx.connections))
                if unknown:
                    raise ValueError(f"chunk-info record {k + 1} counts messages of "
                                     f"connection {unknown[0]}, which the index does not "
                                     f"list (it lists {sorted(idx.connections)})")
                idx.chunk_times[pos] = (_time_ns(h.get("start_time")),
                                        _time_ns(h.get("end_time")))
                idx.chunks.append((pos, {int(a): int(b) for a, b in counts}))
                for a, b in counts:
                    idx.connections[int(a)].count += int(b)
            # each message has a 12-byte entry after its chunk: a count beyond what the
            # chunk's span holds is a damaged index (it would otherwise size the reading's
            # arrays)
            starts = [*sorted(p for p, _ in idx.chunks), index_pos]
            span = {p: starts[i + 1] - p for i, p in enumerate(starts[:-1])}
            for k, (pos, counts_k) in enumerate(idx.chunks):
                n_msg = sum(counts_k.values())
                if n_msg * MESSAGE_BYTES_MIN > span[pos]:
                    raise ValueError(f"chunk-info record {k + 1} promises {n_msg} messages "
                                     f"in the chunk at byte {pos}, which spans "
                                     f"{span[pos]} bytes (at most "
                                     f"{span[pos] // MESSAGE_BYTES_MIN} messages)")
            if _left(fh) and fh.read(4):  # more records than the header counts
                raise ValueError(f"the file goes on after the {n_conn} connection and "
                                 f"{n_chunk} chunk-info records the header counts")
        except (EOFError, ValueError, KeyError, struct.error) as err:
            raise FormatError(f"{path}: the bag's index is damaged ({why(err)}); "
                              f"{RECOVER_HINT} to get the intact chunks") from err
    return idx


@dataclass
class ChunkMessages:
    data: bytes
    conn: np.ndarray      # connection id per message
    time_ns: np.ndarray
    offset: np.ndarray    # start of the message record in data
    end: np.ndarray | None = None  # where each record's span ends in data (sparse reads)


#: what a damaged chunk record raises while it is parsed
DAMAGE = (EOFError, ValueError, KeyError, OSError, struct.error)
#: an uncompressed chunk is read whole only when the wanted records are at least this
#: share of it; below, only their spans are read (a bag of camera images and an IMU)
SPARSE_BELOW = 0.5
#: at most this many index entries (12 bytes each) are kept per open bag, so a second
#: topic's read does not read the chunks' index records again; beyond, they are re-read
INDEX_CACHE_ENTRIES = 4_000_000
#: wanted records closer than this (bytes) are read in one call, the unwanted records
#: between them with them: reading 16 KiB more costs less than one more call
SPAN_GAP = 16 * 1024


@dataclass(frozen=True)
class ChunkIndex:
    """A chunk's header and the index-data records after it (read once per chunk)."""

    header: dict[str, bytes]
    data_pos: int     # where the chunk's data starts in the file
    size: int         # the chunk's data size in the file
    parts: tuple[tuple[int, np.ndarray], ...]  # (connection id, its index entries)


def chunk_index(fh: BinaryIO, pos: int) -> ChunkIndex:
    """The chunk record at ``pos``: its header and index-data records (ValueError,
    EOFError, KeyError, struct.error for a damaged one)."""
    fh.seek(pos)
    h, dl = _record_header(fh)
    if h.get("op") != bytes([OP_CHUNK]):
        raise ValueError(f"no chunk record at byte {pos}")
    data_pos = fh.tell()
    if data_pos + dl > fh.seek(0, 2):  # the chunk's data runs past the file's end
        raise EOFError
    fh.seek(data_pos + dl)
    parts = []
    while True:
        at = fh.tell()
        try:
            ih, idata, _ = _record(fh)
        except EOFError:
            break
        if ih.get("op") != bytes([OP_INDEX]):
            fh.seek(at)
            break
        c = _U32.unpack(ih["conn"])[0]
        if len(idata) % _INDEX.itemsize:
            raise ValueError("an index-data record has a partial entry")
        parts.append((c, np.frombuffer(idata, _INDEX)))
    return ChunkIndex(h, data_pos, dl, tuple(parts))


def read_chunk(fh: BinaryIO, pos: int, conns: set[int], path: Path,
               index: ChunkIndex | None = None) -> ChunkMessages:
    """The chunk at ``pos`` and the index-data records that follow it (or its ``index``,
    read before): decompressed whole, or, uncompressed with the wanted records a small
    share of it, only the wanted records' spans (each from its offset to the next
    record's)."""
    try:
        ci = chunk_index(fh, pos) if index is None else index
        h, data_pos, dl, parts = ci.header, ci.data_pos, ci.size, list(ci.parts)
        keep = [(c, e) for c, e in parts if c in conns]
        if not keep:
            return ChunkMessages(b"", np.zeros(0, int), np.zeros(0, np.int64),
                                 np.zeros(0, np.int64))
        conn = np.concatenate([np.full(e.size, c) for c, e in keep])
        time_ns = np.concatenate([e["sec"].astype(np.int64) * 1_000_000_000 + e["nsec"]
                                  for _, e in keep])
        offset = np.concatenate([e["offset"].astype(np.int64) for _, e in keep])
        kind = h.get("compression", b"none")
        if kind == b"none":
            sparse = _sparse(fh, data_pos, dl, offset, parts, path, pos)
            if sparse is not None:
                return ChunkMessages(sparse[0], conn, time_ns, sparse[1], sparse[2])
        fh.seek(data_pos)
        raw = fh.read(dl)
        if len(raw) < dl:
            raise EOFError
        data = decompress(kind, raw)
    except DAMAGE as err:
        raise FormatError(f"{path}: chunk at byte {pos} is damaged ({why(err)})") from err
    return ChunkMessages(data, conn, time_ns, offset)


def _sparse(fh: BinaryIO, data_pos: int, size: int, offset: np.ndarray,
            parts: list[tuple[int, np.ndarray]], path: Path, pos: int
            ) -> tuple[bytes, np.ndarray, np.ndarray] | None:
    """The wanted records' spans of an uncompressed chunk, packed: (data, their offsets
    in it, where each span ends); None when reading the chunk whole is as cheap."""
    every = [e["offset"].astype(np.int64) for _, e in parts]
    out = read_spans(fh, data_pos, size, offset, every)
    if out is None:
        return None
    wanted, data, new_off, new_end = out
    at = np.searchsorted(wanted, offset)
    return data, new_off[at], new_end[at]


def read_spans(fh: BinaryIO, base: int, size: int, wanted: np.ndarray,
               every: list[np.ndarray]) -> tuple[np.ndarray, bytes, np.ndarray,
                                                   np.ndarray] | None:
    """The records at offsets ``wanted`` of a ``size``-byte block at ``base`` in the
    file, each from its offset to the next of ``every`` record's offsets (or the block's
    end), those less than :data:`SPAN_GAP` apart in one read (with what lies between),
    packed. Returns (the wanted offsets, sorted and
    unique; the packed bytes; each one's offset in them; where its span ends in them),
    or None when the spans are not under :data:`SPARSE_BELOW` of the block (read it
    whole). ValueError for an offset past the block."""
    allo = np.unique(np.concatenate([*every, np.array([size], np.int64)]))
    if allo[-1] > size or (allo.size > 1 and allo[-2] >= size) or allo[0] < 0:
        raise ValueError(f"an index entry points outside the chunk ({size} bytes)")
    w = np.unique(wanted)
    nxt = allo[np.searchsorted(allo, w, side="right")]
    if int((nxt - w).sum()) >= SPARSE_BELOW * size:
        return None
    pieces, new_off, new_end = [], np.empty_like(w), np.empty_like(w)
    a_l, n_l = w.tolist(), nxt.tolist()
    pos = i = 0
    while i < len(a_l):  # wanted records less than SPAN_GAP apart are read in one go
        j, b = i, n_l[i]
        while j + 1 < len(a_l) and a_l[j + 1] <= b + SPAN_GAP:
            j += 1
            b = max(b, n_l[j])
        a = a_l[i]
        fh.seek(base + a)
        buf = fh.read(b - a)
        if len(buf) < b - a:
            raise ValueError("the file ends inside the chunk")
        pieces.append(buf)
        for k in range(i, j + 1):
            new_off[k], new_end[k] = pos + a_l[k] - a, pos + n_l[k] - a
        pos += b - a
        i = j + 1
    return w, b"".join(pieces), new_off, new_end


def _same_layout(head: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For message-record headers of 38 bytes (one per row of ``head``): whether each has
    the first row's layout (the op, conn and time fields at the same places, op = 2), and
    then its conn and time (ns) fields."""
    n = head.shape[0]
    none = np.zeros(n, bool), np.full(n, -1, np.int64), np.full(n, -1, np.int64)
    first = head[0].tobytes()
    try:
        spans = list(_field_spans(first))
    except ValueError:
        return none
    at = {name: start for name, start, _, _ in spans}
    if not spans or spans[-1][2] != 38 or set(at) != {"op", "conn", "time"} or \
            first[at["op"] + 7] != OP_MSG:
        return none
    names = np.concatenate([np.arange(k, k + 4 + len(name) + 1) for name, k in at.items()])
    same = np.all(head[:, names] == head[0, names], axis=1) & (head[:, at["op"] + 7] == OP_MSG)
    c, t = at["conn"] + 9, at["time"] + 9
    conn = head[:, c:c + 4].copy().view("<u4").ravel().astype(np.int64)
    secs = head[:, t:t + 8].copy().view("<u4").astype(np.int64)
    return same, conn, secs[:, 0] * 1_000_000_000 + secs[:, 1]


def payloads(chunk: ChunkMessages, path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(start, length) of each message's data in ``chunk.data``, checking the records.

    Vectorised for the common record layout (a 38-byte header with op, conn and time
    fields in any order); any other record is walked one by one.
    """
    data = chunk.data
    u8 = np.frombuffer(data, np.uint8)
    off = chunk.offset
    n = off.size
    starts = np.empty(n, np.int64)
    lengths = np.empty(n, np.int64)
    ok = np.zeros(n, bool)
    rec_conn = np.full(n, -1, np.int64)   # each record's own conn and time fields
    rec_time = np.full(n, -1, np.int64)
    if n and int(off.max()) + 4 + 38 + 4 <= u8.size:
        hl = u8[off[:, None] + np.arange(4)].copy().view("<u4").ravel()
        std = hl == 38
        if std.any():
            o = off[std]
            head = u8[o[:, None] + 4 + np.arange(38)]
            # the writer's field order, from the first record: every record with the same
            # names at the same places is read at once, any other one by one (below)
            has_op, conn, stamp = _same_layout(head)
            dpos = o + 4 + 38
            dl = u8[dpos[:, None] + np.arange(4)].copy().view("<u4").ravel().astype(np.int64)
            idx = np.nonzero(std)[0][has_op]
            starts[idx] = (dpos + 4)[has_op]
            lengths[idx] = dl[has_op]
            rec_conn[idx], rec_time[idx] = conn[has_op], stamp[has_op]
            ok[idx] = True
    for i in np.nonzero(~ok)[0].tolist():
        o = int(off[i])
        try:
            while True:
                hl_i = _U32.unpack_from(data, o)[0]
                dpos_i = o + 4 + hl_i
                dl_i = _U32.unpack_from(data, dpos_i)[0]
                if data.find(b"op=\x02", o + 4, dpos_i) >= 0:
                    own = fields(data[o + 4:dpos_i])
                    if len(own.get("conn", b"")) == 4:
                        rec_conn[i] = _U32.unpack(own["conn"])[0]
                    if len(own.get("time", b"")) == 8:
                        sec, nsec = struct.unpack("<II", own["time"])
                        rec_time[i] = sec * 1_000_000_000 + nsec
                    break
                if data.find(b"op=\x07", o + 4, dpos_i) < 0:
                    raise FormatError(f"{path}: a chunk's index points at byte {o}, which "
                                      "holds no message record")
                o = dpos_i + 4 + dl_i  # a connection record precedes the message
        except (struct.error, ValueError) as err:
            raise FormatError(f"{path}: a chunk's index points past the chunk's end "
                              f"(byte {o} of {len(data)})") from err
        starts[i], lengths[i] = dpos_i + 4, dl_i
    # the index-data records lie outside the chunk (and its bz2 CRC): they must agree
    # with the messages' own records, else a message would get another time or topic
    bad = np.nonzero((rec_conn != chunk.conn) | (rec_time != chunk.time_ns))[0]
    if bad.size:
        i = int(bad[0])
        raise FormatError(f"{path}: a chunk's index disagrees with its message record at "
                          f"byte {int(off[i])} (index: connection {int(chunk.conn[i])}, "
                          f"time {int(chunk.time_ns[i])} ns; record: connection "
                          f"{int(rec_conn[i])}, time {int(rec_time[i])} ns)")
    if n and int((starts + lengths).max()) > len(data):
        raise FormatError(f"{path}: a message in a chunk runs past the chunk's end")
    if n and chunk.end is not None and bool(np.any(starts + lengths > chunk.end)):
        raise FormatError(f"{path}: a message in a chunk runs into the next record")
    return starts, lengths


def scan(path: Path) -> tuple[dict[int, Connection], list[ChunkMessages], dict[str, int]]:
    """Walk the records from the start, reading every intact chunk (recovery)."""
    conns: dict[int, Connection] = {}
    out: list[ChunkMessages] = []
    size = path.stat().st_size
    read_to = 0
    with open(path, "rb") as fh:
        if fh.read(len(MAGIC)) != MAGIC:
            raise FormatError(f"{path}: not a ROS 1 bag v2.0 (bad magic)")
        read_to = fh.tell()
        while True:
            try:
                h, data, _ = _record(fh)
                op = h.get("op", b"\x00")[0]
                if op == OP_CONN:
                    c = _connection(h, data)
                    conns.setdefault(c.id, c)
                elif op == OP_CHUNK:
                    raw = decompress(h.get("compression", b"none"), data)
                    cm = _walk_chunk(raw, conns)
                    out.append(cm)
            except (EOFError, ValueError, KeyError, struct.error, OSError, RuntimeError):
                break
            read_to = fh.tell()
    counts: dict[int, int] = {}
    for cm in out:
        for c in cm.conn.tolist():
            counts[c] = counts.get(c, 0) + 1
    for cid, n in counts.items():
        if cid in conns:
            conns[cid].count = n
    return conns, out, {"file_bytes": size, "bytes_read_before_damage": read_to}


def _walk_chunk(data: bytes, conns: dict[int, Connection]) -> ChunkMessages:
    """The message records of a decompressed chunk; ValueError if a record is damaged."""
    try:
        return _walk_records(data, conns)
    except (struct.error, KeyError, IndexError) as err:
        raise ValueError(f"a record inside a chunk is damaged ({why(err)})") from err


def _walk_records(data: bytes, conns: dict[int, Connection]) -> ChunkMessages:
    pos, n = 0, len(data)
    cs, ts, offs = [], [], []
    while pos + 4 <= n:
        hl = _U32.unpack_from(data, pos)[0]
        h = fields(data[pos + 4:pos + 4 + hl])
        dpos = pos + 4 + hl
        dl = _U32.unpack_from(data, dpos)[0]
        if dpos + 4 + dl > n:
            raise ValueError(f"a record at byte {pos} runs past the chunk's end")
        op = h.get("op", b"\x00")[0]
        if op == OP_CONN:
            c = _connection(h, data[dpos + 4:dpos + 4 + dl])
            conns.setdefault(c.id, c)
        elif op == OP_MSG:
            sec, nsec = struct.unpack("<II", h["time"])
            cs.append(_U32.unpack(h["conn"])[0])
            ts.append(sec * 1_000_000_000 + nsec)
            offs.append(pos)
        pos = dpos + 4 + dl
    return ChunkMessages(data, np.asarray(cs, int), np.asarray(ts, np.int64),
                         np.asarray(offs, np.int64))

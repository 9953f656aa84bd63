"""Log containers: ROS 1 bags, rosbag2 folders (sqlite3 / mcap, split), bare .mcap, bare .db3.

A :class:`Container` lists its topics with the message counts the container reports and
yields a topic's raw payloads as *segments*: one byte buffer with the start and
length of every payload and its log time, so that decoders can view them in bulk.
Containers are read with rosbags (bags), mcap (MCAP) and sqlite3 (db3); rosbag2
folders are read from their storage files directly, with metadata.yaml only as the
index it claims to be (rosbags' folder reader drops topics whose QoS in
metadata.yaml disagrees with the storage file; this reader does not).
"""

from __future__ import annotations

import contextlib
import os
import sqlite3
import struct
import tempfile
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import RECOVER_HINT, FormatError, InputError
from ..provenance.inputs import check_input, read_bytes
from . import bag1, sqlite_pages
from .bag1 import read_spans, why
from .layout import Serialization


@dataclass
class TopicInfo:
    name: str
    msgtype: str
    count: int | None               # what the container's index reports
    serialization: Serialization
    msgdef: str | None = None       # message definition carried by the file
    msgdef_encoding: str = "ros2msg"  # "ros1msg", "ros2msg" or "ros2idl"
    problem: str | None = None      # why the topic cannot be decoded, if it cannot


@dataclass
class Segment:
    buf: bytes | memoryview  # the payloads lie in it (a memory map of the file)
    starts: np.ndarray
    lengths: np.ndarray
    log_time: np.ndarray


@dataclass
class Container:
    path: Path
    kind: str
    topics: dict[str, TopicInfo] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    lost: dict[str, Any] | None = None  # what --recover could not read
    recover: bool = False
    compression: str | None = None  # of the whole bag, e.g. "zstd per file" (rosbag2)
    #: what the parts read so far were checked against: "crc" kinds seen, or "none"
    integrity: set[str] = field(default_factory=set)

    def checksums(self) -> str:
        """What the data read was checksummed with, for the manifest: the checksums met,
        or why there were none (a format without them, a writer that left them out)."""
        seen = sorted(self.integrity - {"none"})
        if not self.integrity and self.kind in ("mcap", "rosbag2-mcap", "ros1"):
            return "not recorded: the file was read without its index"
        if not seen:
            return f"none: {NO_CHECKSUM.get(self.kind, 'the file carries no checksums')}"
        if "none" in self.integrity:
            return f"partly: {', '.join(seen)}; some parts carry none"
        return ", ".join(seen)

    def segments(self, topic: str) -> Iterator[Segment]:  # pragma: no cover - abstract
        raise NotImplementedError

    def damaged(self, what: str, err: Exception, *, offset: int | None = None,
                messages: dict[str, int] | None = None, start_ns: int | None = None,
                end_ns: int | None = None) -> None:
        """A damaged part of the file: an error without ``recover``, else recorded in
        :attr:`lost` (chunk, byte offset, messages per topic, time range) and skipped."""
        if not self.recover:
            raise FormatError(f"{self.path}: {what} is damaged ({why(err)}); {RECOVER_HINT} to "
                              "get the intact part (what is lost is reported)") from err
        lost: dict[str, Any] = self.lost if self.lost is not None else {
            "reason": "damaged chunks skipped"}
        self.lost = lost
        chunks = lost.setdefault("damaged_chunks", [])
        same = [c for c in chunks if c["what"] == what]
        if same:  # the same chunk met again while reading another topic
            same[0]["messages"].update(messages or {})
            return
        chunks.append({"what": what, "error": why(err)[:200], "offset": offset,
                       "messages": dict(messages or {}), "start_ns": start_ns,
                       "end_ns": end_ns})
        span = (f" (log time {start_ns / 1e9:.3f}-{end_ns / 1e9:.3f} s)"
                if start_ns is not None and end_ns is not None else "")
        self.warnings.append(f"{self.path}: {what} is damaged and was skipped{span}: "
                             f"{why(err)[:120]}")

    def close(self) -> None:
        """Let go of what the container holds open (a database connection, scratch
        files); a closed container reads nothing more. Closing twice is harmless."""

    def __enter__(self) -> Container:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def topic(self, name: str) -> TopicInfo:
        if name not in self.topics:
            have = ", ".join(sorted(self.topics)) or "none"
            raise InputError(f"{self.path}: no topic '{name}' (topics: {have})")
        return self.topics[name]


#: why a container's data has no checksum, by kind
NO_CHECKSUM = {
    "ros1": "uncompressed and lz4 ROS 1 chunks carry no checksum (bz2 ones do)",
    "db3": "SQLite has no checksums", "rosbag2-sqlite3": "SQLite has no checksums",
    "mcap": "the writer stored no chunk CRCs", "rosbag2-mcap": "the writer stored no chunk "
    "CRCs (rosbags writes none)",
}


def _segment(items: list[tuple[int, bytes]]) -> Segment:
    if not items:
        return Segment(b"", np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0, np.int64))
    times_t, datas = zip(*items, strict=True)
    lengths = np.fromiter(map(len, datas), np.int64, len(datas))
    starts = np.zeros(len(datas), np.int64)
    np.cumsum(lengths[:-1], out=starts[1:])
    return Segment(b"".join(datas), starts, lengths, np.array(times_t, np.int64))


# --------------------------------------------------------------------------- ROS 1 bag
class Bag1Container(Container):
    """ROS 1 bag v2.0 (uncompressed, bz2 or lz4 chunks, in any time order)."""

    def __init__(self, path: Path, recover: bool = False) -> None:
        from . import bag1

        super().__init__(path, "ros1", recover=recover)
        self._scanned: list[bag1.ChunkMessages] | None = None
        # each chunk's header and index records, read once for every topic read after
        self._chunk_indexes: dict[int, bag1.ChunkIndex | None] = {}
        self._cached_entries = 0
        try:
            self._idx = bag1.read_index(path)
        except FormatError:
            if not recover:
                raise
            conns, chunks, info = bag1.scan(path)
            self._idx = bag1.BagIndex(path, conns)
            self._scanned = chunks
            read = {c.topic: 0 for c in conns.values()}
            for c in conns.values():
                read[c.topic] += c.count
            self.lost = {"reason": "bag index damaged or missing; intact chunks read in order",
                         **info, "messages_read": read}
            self.warnings.append(f"{path}: index damaged; recovered {sum(read.values())} "
                                 f"messages from {len(chunks)} intact chunks (read "
                                 f"{info['bytes_read_before_damage']} of {info['file_bytes']} "
                                 "bytes)")
        for c in self._idx.connections.values():
            info_t = self.topics.get(c.topic)
            if info_t is None:
                self.topics[c.topic] = TopicInfo(c.topic, c.msgtype, c.count, "ros1",
                                                 c.msgdef or None, "ros1msg")
            else:  # several connections on one topic
                info_t.count = (info_t.count or 0) + c.count

    def _chunk_index(self, fh: Any, pos: int) -> bag1.ChunkIndex | None:
        """The chunk's index, read once (None if it could not be read: ``read_chunk``
        then reads it again and reports the damage)."""
        if pos in self._chunk_indexes:
            return self._chunk_indexes[pos]
        try:
            ci: bag1.ChunkIndex | None = bag1.chunk_index(fh, pos)
        except bag1.DAMAGE:
            ci = None
        if ci is not None and self._cached_entries < bag1.INDEX_CACHE_ENTRIES:
            self._cached_entries += sum(e.size for _, e in ci.parts)
            self._chunk_indexes[pos] = ci
        return ci

    def segments(self, topic: str) -> Iterator[Segment]:
        from . import bag1

        ids = {c.id for c in self._idx.connections.values() if c.topic == topic}

        def seg(cm: bag1.ChunkMessages) -> Segment | None:
            sel = np.isin(cm.conn, list(ids))
            if not sel.any():
                return None
            part = bag1.ChunkMessages(cm.data, cm.conn[sel], cm.time_ns[sel], cm.offset[sel])
            starts, lengths = bag1.payloads(part, self.path)
            order = np.argsort(part.time_ns, kind="stable")
            return Segment(part.data, starts[order], lengths[order], part.time_ns[order])

        if self._scanned is not None:
            for cm in self._scanned:
                s = seg(cm)
                if s is not None:
                    yield s
            return
        topic_of = {c.id: c.topic for c in self._idx.connections.values()}
        with open(self.path, "rb") as fh:
            for pos, counts in self._idx.chunks:
                if ids & set(counts):
                    try:
                        ci = self._chunk_index(fh, pos)
                        if ci is not None:
                            _check_chunk_counts(ci, counts, ids, topic)
                            self.integrity.add("bz2 CRCs" if ci.header.get(
                                "compression") == b"bz2" else "none")
                        s = seg(bag1.read_chunk(fh, pos, ids, self.path, ci))
                    except FormatError as err:
                        lost: dict[str, int] = {}
                        for cid, n in counts.items():
                            name = topic_of.get(cid, str(cid))
                            lost[name] = lost.get(name, 0) + n
                        t0, t1 = self._idx.chunk_times.get(pos, (None, None))
                        self.damaged(f"chunk at byte {pos}", err, offset=pos, messages=lost,
                                     start_ns=t0, end_ns=t1)
                        continue
                    if s is not None:
                        yield s


def _check_chunk_counts(ci: Any, counts: dict[int, int], ids: set[int], topic: str
                        ) -> None:
    """A ROS 1 chunk's index-data records hold as many messages of each wanted
    connection as the bag's chunk-info record promised (a flipped count or a damaged
    index record would otherwise drop or invent messages without a word)."""
    have: dict[int, int] = {}
    for c, e in ci.parts:
        have[c] = have.get(c, 0) + int(e.size)
    for c in sorted(ids & (set(counts) | set(have))):
        if have.get(c, 0) != counts.get(c, 0):
            raise FormatError(f"the bag's index promises {counts.get(c, 0)} messages of "
                              f"topic '{topic}' (connection {c}) in this chunk, its own "
                              f"index holds {have.get(c, 0)}")


# --------------------------------------------------------------------------- MCAP
_INDEX_ENTRY = np.dtype([("t", "<u8"), ("o", "<u8")])


def _message_index(fh: Any, at: int, channel: int | None = None
                   ) -> tuple[np.ndarray, np.ndarray]:
    """A message index record at byte ``at`` (of ``channel``, when given): its entries'
    log times and offsets."""
    size = fh.seek(0, 2)
    if not 0 <= at <= size - 15:
        raise ValueError(f"its message index at byte {at} lies outside the file ({size} "
                         "bytes)")
    fh.seek(at)
    head = fh.read(15)
    if head[0] != 0x07:
        raise ValueError(f"no message index record at byte {at} (opcode {head[0]:#04x}, "
                         "expected 0x07)")
    body_len, n_bytes = struct.unpack_from("<Q", head, 1)[0], struct.unpack_from(
        "<I", head, 11)[0]
    own = struct.unpack_from("<H", head, 9)[0]
    if channel is not None and own != channel:
        raise ValueError(f"the message index at byte {at} is channel {own}'s, the summary "
                         f"lists it for channel {channel}")
    if body_len > size - at - 9 or n_bytes + 6 > body_len or n_bytes % 16:
        raise ValueError(f"the message index at byte {at} says it holds {n_bytes} bytes of "
                         f"entries in a {body_len}-byte record, with {size - at - 9} bytes "
                         "left in the file")
    mi = head[9:] + fh.read(body_len - 6)
    e = np.frombuffer(mi, _INDEX_ENTRY, count=n_bytes // 16, offset=6)
    return e["t"].astype(np.int64), e["o"].astype(np.int64)


def _decompress_chunk(comp: str, raw: bytes, usize: int) -> bytes:
    """An MCAP chunk's records; ValueError when they do not decompress."""
    try:
        if comp == "zstd":
            import zstandard

            return zstandard.ZstdDecompressor().decompress(raw, max_output_size=usize)
        if comp == "lz4":
            import lz4.frame

            return bytes(lz4.frame.decompress(raw))
        if comp == "":
            return raw
    except ValueError:
        raise
    except MemoryError as err:  # a damaged size the decompressor believed
        raise ValueError(f"it claims to decompress to {usize} bytes, more than this "
                         "machine can hold") from err
    except Exception as err:  # zstandard.ZstdError, lz4's RuntimeError
        raise ValueError(f"{comp} data does not decompress "
                         f"({err or 'the compressed bytes are damaged'})") from err
    raise ValueError(f"unknown chunk compression {comp!r}")


class McapContainer(Container):
    def __init__(self, path: Path, recover: bool = False, kind: str = "mcap") -> None:
        super().__init__(path, kind, recover=recover)
        self._recover = recover
        from mcap.reader import make_reader

        self._summary = None
        try:
            with open(path, "rb") as fh:
                self._summary = make_reader(fh, validate_crcs=True).get_summary()
        except Exception as err:  # truncated or damaged footer / summary
            if not recover:
                raise FormatError(
                    f"{path}: MCAP file is truncated or its summary is damaged ({why(err)}); "
                    f"{RECOVER_HINT} to get the intact part") from err
        if self._summary is None:
            self._scan_stream()
        else:
            s = self._summary
            counts = s.statistics.channel_message_counts if s.statistics else {}
            for cid, ch in s.channels.items():
                self._add(ch, s.schemas.get(ch.schema_id), counts.get(cid))

    def _add(self, ch: Any, schema: Any, count: int | None) -> None:
        enc = ch.message_encoding
        name = schema.name if schema else ""
        if name.count("/") == 1:  # ROS 1 style pkg/Type -> pkg/msg/Type
            pkg, typ = name.split("/")
            name = f"{pkg}/msg/{typ}"
        info = TopicInfo(ch.topic, name, count,
                         "ros1" if enc == "ros1" else "cdr",
                         schema.data.decode("utf-8", "replace") if schema else None,
                         schema.encoding if schema else "")
        if schema is None or not schema.name:
            info.problem = "channel has no schema: its messages cannot be decoded"
        elif enc not in ("cdr", "ros1"):
            info.problem = f"message encoding '{enc}' is not ROS (cdr or ros1)"
        old = self.topics.get(ch.topic)
        if old is not None and old.count is not None and count is not None:
            info.count = old.count + count
        self.topics[ch.topic] = info

    def _stream(self) -> Iterator[tuple[Any, Any, Any]]:
        """(schema, channel, message) from a sequential read; stops at damage if recovering."""
        from mcap.reader import make_reader

        with open(self.path, "rb") as fh:
            reader = make_reader(fh, validate_crcs=True) if self._summary is not None else None
            if reader is not None:
                yield from reader.iter_messages(log_time_order=False)
                return
            from mcap.records import Channel, Message, Schema
            from mcap.stream_reader import StreamReader

            schemas: dict[int, Any] = {}
            channels: dict[int, Any] = {}
            try:
                for rec in StreamReader(fh, skip_magic=False, validate_crcs=True).records:
                    if isinstance(rec, Schema):
                        schemas[rec.id] = rec
                    elif isinstance(rec, Channel):
                        channels[rec.id] = rec
                    elif isinstance(rec, Message):
                        ch = channels.get(rec.channel_id)
                        yield schemas.get(ch.schema_id) if ch else None, ch, rec
            except Exception as err:
                if not self._recover:
                    raise FormatError(f"{self.path}: MCAP data is damaged ({why(err)}); "
                                      f"{RECOVER_HINT} to get the intact part") from err
                size = os.path.getsize(self.path)
                self.lost = {"reason": why(err), "file_bytes": size,
                             "bytes_read_before_damage": fh.tell()}

    def _scan_stream(self) -> None:
        counts: dict[str, int] = {}
        seen: dict[int, tuple[Any, Any]] = {}
        for schema, ch, _msg in self._stream():
            if ch is None:
                continue
            seen[ch.id] = (ch, schema)
            counts[ch.topic] = counts.get(ch.topic, 0) + 1
        for ch, schema in seen.values():
            self._add(ch, schema, None)
        for name, n in counts.items():
            self.topics[name].count = n
        if self.lost is not None:
            self.lost["messages_read"] = counts
            self.warnings.append(f"{self.path}: file is damaged; recovered "
                                 f"{sum(counts.values())} messages before byte "
                                 f"{self.lost['bytes_read_before_damage']} of "
                                 f"{self.lost['file_bytes']}")

    def _chunked(self, topic: str) -> Iterator[Segment] | None:
        """Chunk by chunk through the message indexes, without a record object per message."""
        s = self._summary
        if s is None or not s.chunk_indexes:
            return None
        ids = {cid for cid, ch in s.channels.items() if ch.topic == topic}
        if any(ids & set(ci.message_index_offsets) == set() and ci.message_index_length == 0
               for ci in s.chunk_indexes):
            return None  # chunks without message indexes: walk the records instead
        return self._iter_chunks(ids)

    def _iter_chunks(self, ids: set[int]) -> Iterator[Segment]:
        assert self._summary is not None
        with open(self.path, "rb") as fh:
            for ci in sorted(self._summary.chunk_indexes, key=lambda c: c.message_start_time):
                mine = [c for c in ids if c in ci.message_index_offsets]
                if not mine:
                    continue
                try:
                    if ci.chunk_start_offset + ci.chunk_length > fh.seek(0, 2):
                        raise ValueError("the file ends inside the chunk")
                    fh.seek(ci.chunk_start_offset)
                    head = fh.read(9 + 32)
                    if head[0] != 0x06:
                        raise ValueError(f"no chunk record at byte {ci.chunk_start_offset} "
                                         f"(opcode {head[0]:#04x})")
                    rec_len = struct.unpack_from("<Q", head, 1)[0]
                    if rec_len + 9 != ci.chunk_length:  # (a length no CRC covers)
                        raise ValueError(f"the chunk record says it is {rec_len + 9} bytes "
                                         f"long, the summary's chunk index "
                                         f"{ci.chunk_length}")
                    usize = struct.unpack_from("<Q", head, 9 + 16)[0]
                    crc = struct.unpack_from("<I", head, 9 + 24)[0]
                    clen = struct.unpack_from("<I", head, 9 + 28)[0]
                    if clen + 32 + 8 > rec_len:
                        raise ValueError(f"its compression name claims {clen} bytes of a "
                                         f"{rec_len}-byte record")
                    comp = fh.read(clen).decode("utf-8", "replace")
                    dlen = struct.unpack_from("<Q", fh.read(8))[0]
                    if dlen != rec_len - 32 - clen - 8:
                        raise ValueError(f"its records claim {dlen} bytes, the record "
                                         f"leaves {rec_len - 32 - clen - 8}")
                    records_at = ci.chunk_start_offset + 9 + 40 + clen
                    index = {cid: _message_index(fh, ci.message_index_offsets[cid], cid)
                             for cid in mine}
                    ends = None
                    sparse = self._sparse(fh, ci, index, records_at, usize) \
                        if comp == "" and not crc and dlen == usize else None
                    if sparse is not None:
                        data, remap, ends = sparse
                    else:
                        fh.seek(records_at)
                        raw = fh.read(dlen)
                        if len(raw) < dlen:
                            raise ValueError("the file ends inside the chunk")
                        data = _decompress_chunk(comp, raw, usize)
                        if len(data) != usize:
                            raise ValueError(f"chunk decompresses to {len(data)} bytes, its "
                                             f"record says {usize}")
                    if crc and zlib.crc32(data) != crc:
                        raise ValueError(f"CRC mismatch (recorded {crc:#010x}, computed "
                                         f"{zlib.crc32(data):#010x})")
                    self.integrity.add("chunk CRCs" if crc else "none")
                    times = [index[cid][0] for cid in mine]
                    offs = [index[cid][1] for cid in mine]
                    t = np.concatenate(times)
                    o = np.concatenate(offs)
                    order = np.argsort(t, kind="stable")
                    t, o = t[order], o[order]
                    span_end = None
                    if sparse is not None and ends is not None:  # into the packed spans
                        at = np.searchsorted(remap[0], o)
                        if o.size and not np.array_equal(remap[0][np.minimum(
                                at, remap[0].size - 1)], o):
                            raise ValueError("a message index entry was not read")
                        o, span_end = remap[1][at], ends[at]
                    u8 = np.frombuffer(data, np.uint8)
                    if o.size and (int(o.min()) < 0 or int(o.max()) + 31 > u8.size):
                        raise ValueError("a message index points outside its chunk")
                    length = u8[o[:, None] + 1 + np.arange(8)].copy().view("<u8").ravel()
                    if o.size and not np.all(u8[o] == 0x05):
                        raise ValueError("a message index points at a record that is not a "
                                         "message")
                    length = length.astype(np.int64) - 22
                    if o.size and (np.any(length < 0) or int((o + 31 + length).max())
                                   > u8.size):
                        raise ValueError("a message runs past the chunk's end")
                    if span_end is not None and bool(np.any(o + 31 + length > span_end)):
                        raise ValueError("a message runs into the next record")
                    # the index (outside the chunk's CRC) must agree with the records
                    rec_t = u8[o[:, None] + 15 + np.arange(8)].copy().view("<u8").ravel()
                    if o.size and not np.array_equal(rec_t.astype(np.int64), t):
                        raise ValueError("its message index disagrees with the messages' "
                                         "own log times")
                except (ValueError, struct.error, OSError) as err:
                    names = {cid: self._summary.channels[cid].topic for cid in mine
                             if cid in self._summary.channels}
                    self.damaged(f"chunk at byte {ci.chunk_start_offset}", err,
                                 offset=ci.chunk_start_offset,
                                 messages=self._chunk_counts(ci, fh, names),
                                 start_ns=ci.message_start_time, end_ns=ci.message_end_time)
                    continue
                yield Segment(data, o + 31, length, t)

    @staticmethod
    def _sparse(fh: Any, ci: Any, index: dict[int, tuple[np.ndarray, np.ndarray]],
                records_at: int, size: int
                ) -> tuple[bytes, tuple[np.ndarray, np.ndarray], np.ndarray] | None:
        """An uncompressed chunk without a CRC (nothing to verify over the whole) whose
        wanted messages (``index``: their channels' message indexes) are a small share of
        it: only their records' spans (each to the next message of any channel), packed.
        Returns (data, (wanted offsets sorted, their offsets in data), span ends in
        data), or None to read the chunk whole."""
        every = [index[cid][1] if cid in index else _message_index(fh, at, cid)[1]
                 for cid, at in ci.message_index_offsets.items()]
        wanted = np.concatenate([o for _, o in index.values()])
        out = read_spans(fh, records_at, size, wanted, every)
        if out is None:
            return None
        w, data, new_off, new_end = out
        return data, (w, new_off), new_end

    @staticmethod
    def _chunk_counts(ci: Any, fh: Any, names: dict[int, str]) -> dict[str, int]:
        """Messages per topic that a chunk's message indexes list (for a loss report)."""
        out: dict[str, int] = {}
        for cid, name in names.items():
            try:
                fh.seek(ci.message_index_offsets[cid])
                head = fh.read(15)
                n = struct.unpack_from("<I", head, 11)[0] // 16
            except (OSError, struct.error, ValueError, OverflowError):
                continue  # a damaged offset: the count is unknown
            out[name] = out.get(name, 0) + n
        return out

    def segments(self, topic: str) -> Iterator[Segment]:
        from mcap.reader import make_reader

        fast = self._chunked(topic)
        if fast is not None:
            yield from fast
            return
        items: list[tuple[int, bytes]] = []
        if self._summary is not None:
            with open(self.path, "rb") as fh:
                try:
                    for _s, _c, m in make_reader(fh, validate_crcs=True).iter_messages(
                            topics=[topic], log_time_order=False):
                        items.append((m.log_time, m.data))
                except Exception as err:
                    self.damaged("MCAP data", err)  # raises unless recovering
                items.sort(key=lambda x: x[0])
        else:
            for _s, ch, m in self._stream():
                if ch is not None and ch.topic == topic:
                    items.append((m.log_time, m.data))
            items.sort(key=lambda x: x[0])
        yield _segment(items)


# --------------------------------------------------------------------------- sqlite3
BATCH = 20_000  # rows per segment from the page reader (bounds the gathered copy)


class Db3Container(Container):
    """A rosbag2 sqlite3 storage file, opened read-only (its connection until
    :meth:`close`)."""

    def close(self) -> None:
        """Close the database connection."""
        db = getattr(self, "_db", None)
        if db is not None:
            db.close()

    def __init__(self, path: Path, kind: str = "db3", recover: bool = False) -> None:
        super().__init__(path, kind, recover=recover)
        from urllib.parse import quote

        self._head = _check_sqlite_size(path)
        try:  # a quoted URI: '%', '?' and '#' in the name are the name's own
            uri = f"file:{quote(str(path.resolve()))}?mode=ro&immutable=1"
            self._db = sqlite3.connect(uri, uri=True)
            tables = {r[0] for r in self._db.execute(
                "SELECT name FROM sqlite_master WHERE type='table'")}
        except sqlite3.DatabaseError as err:
            raise FormatError(f"{path}: not a readable rosbag2 sqlite3 file ({why(err)})") from err
        if not {"topics", "messages"} <= tables:
            raise FormatError(f"{path}: not a rosbag2 sqlite3 file (expected tables topics and "
                              f"messages, found {', '.join(sorted(tables)) or 'none'})")
        defs: dict[str, tuple[str, str]] = {}
        if "message_definitions" in tables:
            for t, enc, text in self._db.execute(
                    "SELECT topic_type, encoding, encoded_message_definition "
                    "FROM message_definitions"):
                defs[t] = (enc, text)
        try:
            self._scan = self._scan_pages()
            if self._scan is not None:  # the page reader counted them
                ids, n = np.unique(self._scan[1], return_counts=True)
                counts = dict(zip(ids.tolist(), n.tolist(), strict=True))
            else:
                counts = dict(self._db.execute(
                    "SELECT topic_id, count(*) FROM messages GROUP BY topic_id").fetchall())
            rows = [(*r, counts.get(r[0], 0)) for r in self._db.execute(
                "SELECT id, name, type, serialization_format FROM topics ORDER BY id")]
        except sqlite3.DatabaseError as err:
            raise FormatError(f"{path}: sqlite3 storage is damaged ({why(err)})") from err
        self._total = int(sum(counts.values()))
        self._ids: dict[str, list[int]] = {}
        for row in rows:
            tid, name, msgtype, ser, count = row
            if not (isinstance(tid, int) and isinstance(name, str) and isinstance(msgtype, str)):
                raise FormatError(f"{path}: table 'topics' has a malformed row {row[:4]!r} "
                                  "(expected an integer id and text name and type)")
            enc, text = defs.get(msgtype, ("", None))
            info = TopicInfo(name, msgtype, int(count), "cdr", text or None, enc or "ros2msg")
            if ser != "cdr":
                info.problem = f"serialization '{ser}' is not cdr"
            self.topics[name] = info
            self._ids.setdefault(name, []).append(tid)
        listed = {r[0] for r in rows}
        orphans = {t: int(n) for t, n in counts.items() if t not in listed}
        if orphans:  # rows whose topic is unknown: lost data, never silent gaps
            n_lost = sum(orphans.values())
            unknown = ", ".join(repr(t) for t in sorted(orphans, key=repr)[:5])
            self.damaged("table 'messages'", ValueError(
                f"{n_lost} of {self._total} rows ({n_lost / max(self._total, 1):.1%}) name "
                f"topic ids that table 'topics' does not list ({unknown}"
                f"{', ...' if len(orphans) > 5 else ''}; it lists "
                f"{', '.join(str(t) for t in sorted(listed)) or 'none'}): their messages "
                "cannot be placed in any topic"),
                messages={f"unknown topic id {t!r}": c for t, c in orphans.items()})

    def _scan_pages(self) -> tuple[np.ndarray, ...] | None:
        """Every row of the messages table read from the file's pages
        (:mod:`.sqlite_pages`, no Python object per row): (rowid, topic id, timestamp,
        blob offset, blob length, the file's memory map), or None to read through
        sqlite3: a write-ahead log beside the file, or anything the reader does not
        expect (it then leaves the judging to sqlite3). Its count is checked against
        sqlite3's."""
        wal = self.path.with_name(self.path.name + "-wal")
        if wal.exists() and wal.stat().st_size > 0:
            return None  # committed rows may still sit in the log
        try:
            (root,) = self._db.execute("SELECT rootpage FROM sqlite_master WHERE "
                                       "type='table' AND name='messages'").fetchone()
            (rows,) = self._db.execute("SELECT max(rowid) FROM messages").fetchone()
        except (sqlite3.DatabaseError, TypeError, ValueError):
            return None
        head = self._head
        page = int.from_bytes(head[16:18], "big")
        page = 65536 if page == 1 else page
        size = self.path.stat().st_size
        if not isinstance(root, int) or not isinstance(rows, int) or page < 512 \
                or size < page:
            return None
        buf = np.memmap(self.path, np.uint8, mode="r", shape=(size - size % page,))
        # rowids are unique and at most max(rowid): room for every row
        status, n, rowid, tid, stamp, off, length = sqlite_pages.messages(
            buf, page, page - head[20], root, max(rows, 0) + 1)
        if status != sqlite_pages.OK:
            return None
        try:
            (count,) = self._db.execute("SELECT count(*) FROM messages").fetchone()
        except sqlite3.DatabaseError:
            return None
        if count != n:
            return None
        return rowid[:n], tid[:n], stamp[:n], off[:n], length[:n], buf

    def _rows_from_pages(self, topic: str) -> list[Segment] | None:
        """The topic's rows from :meth:`_scan_pages`, ordered by timestamp and id, or None
        (no scan, or a wanted blob that continues on overflow pages)."""
        if self._scan is None:
            return None
        rowid, tid, stamp, off, length, buf = self._scan
        keep = np.isin(tid, np.asarray(self._ids.get(topic, []), np.int64))
        rowid, stamp, off, length = rowid[keep], stamp[keep], off[keep], length[keep]
        if off.size and int(off.min()) < 0:
            return None  # a wanted blob on overflow pages: sqlite3 reassembles it
        order = np.lexsort((rowid, stamp))  # ORDER BY timestamp, id
        data = buf.data
        return [Segment(data, off[order[i:i + BATCH]], length[order[i:i + BATCH]],
                        stamp[order[i:i + BATCH]]) for i in range(0, order.size, BATCH)]

    def segments(self, topic: str) -> Iterator[Segment]:
        compiled = self._rows_from_pages(topic)
        if compiled is not None:
            yield from compiled
            return
        ids = self._ids.get(topic, [])
        q = (f"SELECT timestamp, data FROM messages WHERE topic_id IN "
             f"({','.join('?' * len(ids))}) ORDER BY timestamp, id")
        try:
            cur = self._db.execute(q, ids)
            while True:  # in batches, so that raw payloads never all sit in memory at once
                items = cur.fetchmany(20000)
                if not items:
                    break
                bad = [r for r in items if not (isinstance(r[0], int) and isinstance(r[1],
                                                                                     bytes))]
                if bad:
                    self.damaged(f"table 'messages' (topic '{topic}')", ValueError(
                        f"{len(bad)} rows with a timestamp that is not an integer or data "
                        f"that is not a blob, e.g. {tuple(type(v).__name__ for v in bad[0])}"),
                        messages={topic: len(bad)})
                    items = [r for r in items if r not in bad]
                yield _segment(items)
        except sqlite3.DatabaseError as err:
            raise FormatError(f"{self.path}: sqlite3 storage is damaged ({why(err)})") from err


def _check_sqlite_size(path: Path) -> bytes:
    """SQLite has no checksums, but its header records the page size and count: a file
    shorter than that was cut (a copy that did not finish). Returns the 100-byte header."""
    with open(path, "rb") as fh:
        head = fh.read(100)
    if len(head) < 100:
        raise FormatError(f"{path}: the sqlite3 header is cut ({len(head)} of 100 bytes); "
                          "the file is truncated")
    page = int.from_bytes(head[16:18], "big")
    page = 65536 if page == 1 else page
    pages = int.from_bytes(head[28:32], "big")
    valid_for = int.from_bytes(head[92:96], "big")
    change = int.from_bytes(head[24:28], "big")
    size = path.stat().st_size
    if pages and valid_for == change and size < page * pages:
        raise FormatError(f"{path}: the sqlite3 file is truncated ({size} bytes; its header "
                          f"says {pages} pages of {page} bytes = {page * pages})")
    return head


# --------------------------------------------------------------------------- rosbag2 folder
MESSAGE_MAX = 1 << 30  # bytes one decompressed message may take (a zstd frame may not say)


class Rosbag2Container(Container):
    """A rosbag2 folder: its metadata and storage files (sqlite3 or MCAP), zstd files
    decompressed into a scratch folder that :meth:`close` removes."""

    def close(self) -> None:
        """Close every storage file and remove the scratch folder."""
        for part in getattr(self, "_parts", []):
            part.close()
        scratch: tempfile.TemporaryDirectory[str] | None = getattr(self, "_scratch", None)
        if scratch is not None:
            scratch.cleanup()
            setattr(self, "_scratch", None)  # noqa: B010 - typed in __init__

    def __init__(self, path: Path, recover: bool = False) -> None:
        super().__init__(path, "rosbag2", recover=recover)
        from ruamel.yaml import YAML

        meta_path = path / "metadata.yaml"
        try:
            meta = YAML(typ="safe").load(read_bytes(meta_path, 1 << 24).decode("utf-8"))
        except FormatError:
            raise
        except Exception as err:
            raise FormatError(f"{meta_path}: not a rosbag2 metadata file ({why(err)})") from err
        info = meta.get("rosbag2_bagfile_information") if isinstance(meta, dict) else None
        if not isinstance(info, dict):
            raise FormatError(f"{meta_path}: key 'rosbag2_bagfile_information': expected a "
                              f"mapping, found {type(info).__name__ if meta else 'nothing'}")
        files = info.get("relative_file_paths") or []
        if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
            raise FormatError(f"{meta_path}: key 'relative_file_paths': expected a list of "
                              f"file names, found {files!r}"[:300])
        twice = sorted({f for f in files if files.count(f) > 1})
        if twice:  # read twice, every message would be doubled
            raise FormatError(f"{meta_path}: key 'relative_file_paths': lists {twice[0]!r} "
                              f"{files.count(twice[0])} times; expected each storage file "
                              "once")
        topics_meta = info.get("topics_with_message_count") or []
        if not isinstance(topics_meta, list) or not all(
                isinstance(t, dict) and isinstance(t.get("topic_metadata"), dict)
                and isinstance(t["topic_metadata"].get("name"), str) for t in topics_meta):
            raise FormatError(f"{meta_path}: key 'topics_with_message_count': expected a list "
                              "of {topic_metadata: {name: ...}, message_count: N}")
        mode = str(info.get("compression_mode") or "").strip().lower()
        fmt = str(info.get("compression_format") or "").strip().lower()
        if mode not in ("", "none", "file", "message"):
            raise FormatError(f"{meta_path}: key 'compression_mode': expected file, message "
                              f"or none, found {info.get('compression_mode')!r}")
        if mode in ("file", "message") and fmt != "zstd":
            raise FormatError(f"{meta_path}: key 'compression_format': {fmt or 'nothing'!r} "
                              f"with compression_mode {mode}; only zstd is read (what ros2 "
                              "bag record writes)")
        self._message_zstd = mode == "message"
        self.compression = f"{fmt} per {mode}" if mode in ("file", "message") else None
        self._scratch: tempfile.TemporaryDirectory[str] | None = None
        self._names: dict[str, str] = {}  # decompressed scratch file -> the bag's file
        self._parts: list[Container] = []
        root = path.resolve()
        for rel in files:
            f = path / rel
            if root not in f.resolve().parents:
                raise FormatError(f"{meta_path}: storage file '{rel}' lies outside the bag "
                                  "folder; a rosbag2 bag's files must be inside it")
            if not f.is_file():
                raise FormatError(f"{path}: storage file {rel} listed in metadata.yaml is missing")
            if mode == "file":
                plain = self._decompressed(f)
                self._names[str(plain)] = str(f)
                f = plain
            with self._in_bag_names():
                self._parts.append(McapContainer(f, recover, "rosbag2-mcap")
                                   if f.suffix == ".mcap"
                                   else Db3Container(f, "rosbag2-sqlite3", recover))
        if not self._parts:
            raise FormatError(f"{meta_path}: lists no storage files")
        self.kind = self._parts[0].kind
        for part in self._parts:
            self._collect(part)
            for name, t in part.topics.items():
                have = self.topics.get(name)
                if have is None:
                    self.topics[name] = TopicInfo(**{**t.__dict__})
                elif have.count is not None and t.count is not None:
                    have.count += t.count
        reported = {t["topic_metadata"]["name"]: (t.get("message_count"),
                                                  t["topic_metadata"].get("offered_qos_profiles"))
                    for t in topics_meta}
        for name, t in self.topics.items():
            n_meta = reported.get(name, (None, None))[0]
            if n_meta is not None and t.count is not None and n_meta != t.count:
                self.warnings.append(
                    f"{path}: topic '{name}': metadata.yaml reports {n_meta} messages, the "
                    f"storage holds {t.count}; read from the storage")
        for name in reported:
            if name not in self.topics:
                self.warnings.append(f"{path}: topic '{name}' is in metadata.yaml but not in "
                                     "the storage files")
        self._check_metadata(info, topics_meta, meta_path)

    def checksums(self) -> str:
        """The parts' checksums (each storage file is read by its own container)."""
        inner = [p.checksums() for p in self._parts]
        return inner[0] if len(set(inner)) == 1 else "; ".join(sorted(set(inner)))

    def _check_metadata(self, info: dict[str, Any], topics_meta: list[dict[str, Any]],
                        meta_path: Path) -> None:
        """What else metadata.yaml says against what the storage holds: its storage kind,
        its total and per-file message counts, each topic's serialization. The storage is
        read as what it is; each disagreement is a warning naming the key."""
        kinds = {"rosbag2-sqlite3": "sqlite3", "rosbag2-mcap": "mcap"}
        have = sorted({kinds.get(p.kind, p.kind) for p in self._parts})
        said = str(info.get("storage_identifier") or "").strip()
        if said and [said] != have:
            self.warnings.append(f"{meta_path}: key 'storage_identifier' says {said!r}, the "
                                 f"storage files are {', '.join(have)}; read as they are")
        counts = [t.count for t in self.topics.values()]
        held_all = sum(c for c in counts if c is not None)
        total = info.get("message_count")
        if isinstance(total, int) and None not in counts and total != held_all:
            self.warnings.append(f"{meta_path}: key 'message_count' says {total}, the storage "
                                 f"holds {held_all} messages")
        for entry in info.get("files") or []:
            if not isinstance(entry, dict):
                continue
            part = next((p for p in self._parts if Path(self._names.get(
                str(p.path), str(p.path))).name == str(entry.get("path"))), None)
            n = entry.get("message_count")
            if part is not None and isinstance(n, int):
                held = [t.count for t in part.topics.values()]
                in_file = sum(c for c in held if c is not None)
                if None not in held and n != in_file:
                    self.warnings.append(
                        f"{meta_path}: key 'files' entry {entry.get('path')!r}: says {n} "
                        f"messages, the file holds {in_file}")
        for t in topics_meta:
            meta = t["topic_metadata"]
            ser = meta.get("serialization_format")
            mine = self.topics.get(meta["name"])
            if ser and mine is not None and mine.problem is None \
                    and ser != mine.serialization:
                self.warnings.append(f"{meta_path}: topic '{meta['name']}': "
                                     f"serialization_format says {ser!r}, the storage holds "
                                     f"{mine.serialization!r}")

    def _decompressed(self, f: Path) -> Path:
        """A zstd-compressed storage file (compression_mode file), decompressed as a stream
        into a scratch folder that lives as long as this container (the bag is not
        touched)."""
        import zstandard

        if self._scratch is None:
            self._scratch = tempfile.TemporaryDirectory(prefix="ballbot-rosbag2-")
        name = f.name[:-len(".zstd")] if f.name.endswith(".zstd") else f.name
        if Path(name).suffix not in (".db3", ".mcap"):
            raise FormatError(f"{f}: a compressed storage file should be NAME.db3.zstd or "
                              f"NAME.mcap.zstd, found '{f.name}'")
        out = Path(self._scratch.name) / name
        try:
            with open(f, "rb") as src, open(out, "wb") as dst:
                zstandard.ZstdDecompressor().copy_stream(src, dst)
        except zstandard.ZstdError as err:
            raise FormatError(f"{f}: not a readable zstd-compressed storage file ({why(err)}); "
                              "is it truncated or damaged?") from err
        except OSError as err:  # e.g. no room left in the scratch folder
            raise InputError(f"{f}: could not decompress it into {out.parent} ({why(err)}); set "
                             "TMPDIR to a folder with room for the decompressed bag") from err
        if out.stat().st_size == 0:
            raise FormatError(f"{f}: the zstd stream decompresses to nothing")
        return out

    @contextlib.contextmanager
    def _in_bag_names(self) -> Iterator[None]:
        """Errors about a decompressed scratch file name the bag's own file instead."""
        try:
            yield
        except FormatError as err:
            text = str(err)
            for tmp, mine in self._names.items():
                text = text.replace(tmp, mine)
            if text == str(err):
                raise
            raise FormatError(text) from err

    def segments(self, topic: str) -> Iterator[Segment]:
        for part in self._parts:
            if topic in part.topics:
                with self._in_bag_names():
                    for seg in part.segments(topic):
                        yield self._decompress_messages(part, topic, seg) \
                            if self._message_zstd else seg
                self._collect(part)

    def _decompress_messages(self, part: Container, topic: str, seg: Segment) -> Segment:
        """compression_mode message: every payload is its own zstd frame."""
        import zstandard

        dec = zstandard.ZstdDecompressor()
        datas: list[bytes] = []
        keep: list[int] = []
        view = memoryview(seg.buf)
        for i, (a, n) in enumerate(zip(seg.starts.tolist(), seg.lengths.tolist(), strict=True)):
            try:
                datas.append(dec.decompress(view[a:a + n], max_output_size=MESSAGE_MAX))
            except zstandard.ZstdError as err:
                part.damaged(f"the zstd-compressed message of topic '{topic}' at "
                             f"{int(seg.log_time[i])} ns", err, messages={topic: 1})
                continue
            keep.append(i)
        lengths = np.fromiter((len(d) for d in datas), np.int64, len(datas))
        starts = np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64)
        return Segment(b"".join(datas), starts, lengths, seg.log_time[np.asarray(keep, int)])

    def _collect(self, part: Container) -> None:
        """A part's losses and warnings become the bag's."""
        if part.lost:
            self.lost = self.lost or {}
            for k, v in part.lost.items():
                if k == "damaged_chunks":
                    have = self.lost.setdefault(k, [])
                    have += [c for c in v if c not in have]
                else:
                    self.lost.setdefault(k, v)
        for w in part.warnings:
            for tmp, mine in self._names.items():
                w = w.replace(tmp, mine)
            if w not in self.warnings:
                self.warnings.append(w)


BINARY_SUFFIX = {".bag": "ROS 1 bag", ".mcap": "MCAP file", ".db3": "rosbag2 sqlite3 file",
                 ".parquet": "Parquet file"}


def unknown_format(p: Path, magic: bytes, expected: str) -> FormatError:
    """The error for a file that does not start like any format read here: named after
    what its suffix promises, if it has a known one."""
    what = BINARY_SUFFIX.get(p.suffix.lower())
    if magic.startswith(b"PAR1"):  # a table, not a container (e.g. export of a Parquet log)
        return FormatError(f"{p}: a Parquet table, not {expected}")
    found = "is empty" if not magic else f"starts with {magic[:8]!r}"
    if what is not None:
        return FormatError(f"{p}: not a {what}: the file {found} (expected the format's "
                           "magic bytes; is it truncated or mis-named?)")
    return FormatError(f"{p}: not {expected}: the file {found}")


def magic_of(p: Path) -> bytes:
    with open(p, "rb") as fh:
        return fh.read(16)


def open_container(path: str | os.PathLike[str], recover: bool = False) -> Container:
    """Open a log container by what it is (not only by its name)."""
    p = Path(path)
    check_input(p)
    if p.is_dir():
        if (p / "metadata.yaml").exists():
            return Rosbag2Container(p, recover)
        raise FormatError(f"{p}: a folder but not a rosbag2 bag (no metadata.yaml)")
    magic = magic_of(p)
    if not magic:
        raise FormatError(f"{p}: the file is empty")
    if magic.startswith(b"\x89MCAP"):
        return McapContainer(p, recover)
    if magic.startswith(b"#ROSBAG V2.0"):
        return Bag1Container(p, recover)
    if magic.startswith(b"SQLite format 3"):
        return Db3Container(p, recover=recover)
    raise unknown_format(p, magic, "a ROS 1 bag, MCAP or rosbag2 sqlite3 file")

"""A reader of a rosbag2 sqlite3 file's ``messages`` table from the file's own pages.

It walks the table's b-tree in the memory-mapped file, level by level, and decodes every
leaf cell at once with numpy: per row the rowid, the topic id, the timestamp and where
the ``data`` blob lies in the file, so the blobs never become Python objects (sqlite3
hands them out one Python tuple at a time, which no bulk decode can hide). Anything it
does not expect — a page of another type, a cell, varint or record out of bounds, other
column types — makes it return a status other than :data:`OK`, and the caller reads the
table through sqlite3 instead. A blob that continues on overflow pages is reported with
offset -1 (the caller reads through sqlite3 when it wants one).

Every read is checked against the page it belongs to before it is made, so a damaged
file gives a status, never a read outside the file.

The format: https://www.sqlite.org/fileformat2.html (b-tree pages, cells, records).
"""

from __future__ import annotations

import numpy as np

__all__ = ["OK", "TOO_MANY", "UNEXPECTED", "messages"]

#: status: every page read as its header says
OK = 0
#: status: a page of a kind or size its place does not allow
UNEXPECTED = 1
#: status: more cells than the pages can hold
TOO_MANY = 3
INTERIOR, LEAF = 0x05, 0x0D
LEAF_BATCH = 4096  # leaf pages decoded together
_INT_SIZE = np.array([0, 1, 2, 3, 4, 6, 8, 8, 0, 0], np.int64)  # by serial type 0-9

Rows = tuple[int, int, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def _u8(buf: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Bytes at ``at`` (already checked to lie inside ``buf``) as int64."""
    return buf[at].astype(np.int64)


def _be(buf: np.ndarray, at: np.ndarray, n: int) -> np.ndarray:
    """Unsigned big-endian integers of ``n`` bytes at ``at`` (checked in bounds)."""
    v = np.zeros(at.shape, np.int64)
    for i in range(n):
        v = (v << 8) | _u8(buf, at + i)
    return v


def _varints(buf: np.ndarray, at: np.ndarray, end: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray]:
    """SQLite varints at ``at``, each bounded by its ``end``: (value, position after it);
    the position is -1 where a varint runs past its end."""
    val = np.zeros(at.shape, np.uint64)
    after = np.full(at.shape, -1, np.int64)
    active = np.ones(at.shape, bool)
    last = buf.size - 1
    for i in range(9):
        pos = at + i
        active &= pos < end  # past its end: stays -1
        if not active.any():
            break
        b = buf[np.minimum(pos, last)].astype(np.uint64)
        if i == 8:
            val = np.where(active, (val << np.uint64(8)) | b, val)
            after = np.where(active, pos + 1, after)
            break
        val = np.where(active, (val << np.uint64(7)) | (b & np.uint64(0x7F)), val)
        stop = active & (b < 0x80)
        after = np.where(stop, pos + 1, after)
        active &= ~stop
    return val.view(np.int64), after


def _ints(buf: np.ndarray, at: np.ndarray, serial: np.ndarray) -> np.ndarray:
    """Big-endian two's-complement integers of serial types 1-6, 8 (0) and 9 (1)."""
    n = _INT_SIZE[serial]
    v = np.zeros(at.shape, np.uint64)
    last = buf.size - 1
    for i in range(8):
        take = i < n
        if not take.any():
            break
        b = buf[np.minimum(at + i, last)].astype(np.uint64)
        v = np.where(take, (v << np.uint64(8)) | b, v)
    out = v.view(np.int64)
    short = (n > 0) & (n < 8)
    bits = (8 * n).astype(np.uint64)
    sign = short & (((v >> np.maximum(bits, 1) - np.uint64(1)) & np.uint64(1)) == 1)
    out = np.where(sign, out - (np.int64(1) << np.minimum(8 * n, 62)), out)
    out = np.where(serial == 9, 1, np.where(serial == 8, 0, out))
    return out


def _pages(buf: np.ndarray, page_size: int, usable: int, pages: np.ndarray
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """Each page's (kind, cell count, header position, page start), or None if a page
    number or its cell pointer array is out of bounds."""
    n_pages = buf.size // page_size
    if pages.size == 0 or pages.min() < 1 or pages.max() > n_pages:
        return None
    base = (pages - 1) * page_size
    head = base + np.where(pages == 1, 100, 0)
    kind = _u8(buf, head)
    cells = _be(buf, head + 3, 2)
    if np.any(head + np.where(kind == INTERIOR, 12, 8) + 2 * cells > base + usable):
        return None
    return kind, cells, head, base


def _cell_pointers(buf: np.ndarray, head: np.ndarray, cells: np.ndarray, first: int
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Every cell's position, pages in order and cells in order: (position, page index)."""
    page_of = np.repeat(np.arange(cells.size), cells)
    starts = np.cumsum(cells) - cells
    c = np.arange(page_of.size) - starts[page_of]
    p = head[page_of] + first + 2 * c
    return _be(buf, p, 2), page_of


def messages(buf: np.ndarray, page_size: int, usable: int, root: int, capacity: int
             ) -> Rows:
    """Rows of the table rooted at page ``root`` in rowid order: (status, count, rowid,
    topic_id, timestamp, data offset, data length); ``buf`` is the whole file (uint8)."""
    empty = np.zeros(0, np.int64)
    fail: Rows = (UNEXPECTED, 0, empty, empty, empty, empty, empty)
    n_pages = buf.size // page_size
    level = np.array([root], np.int64)
    visited = 0
    while True:  # interior levels, left to right: the next level's pages in order
        visited += level.size
        got = _pages(buf, page_size, usable, level)
        if got is None or visited > n_pages:
            return fail
        kind, cells, head, base = got
        if np.all(kind == LEAF):
            break
        if not np.all(kind == INTERIOR):
            return fail  # another page type, or leaves and interiors mixed
        if visited + int(cells.sum()) + level.size > n_pages:
            return fail  # more children than the file has pages
        ptr, page_of = _cell_pointers(buf, head, cells, 12)
        cell = base[page_of] + ptr
        if np.any((cell < base[page_of]) | (cell + 4 > base[page_of] + usable)):
            return fail
        child = _be(buf, cell, 4)
        right = _be(buf, head + 8, 4)
        # children of each page left to right, then its right-most child
        order_page = np.concatenate([page_of, np.arange(level.size)])
        order_pos = np.concatenate([np.arange(page_of.size), np.full(level.size, 1 << 62)])
        level = np.concatenate([child, right])[np.lexsort((order_pos, order_page))]
    # the leaves, a batch of pages at a time (bounds the temporary arrays)
    parts = []
    for i in range(0, cells.size, LEAF_BATCH):
        sl = slice(i, i + LEAF_BATCH)
        got_rows = _leaves(buf, usable, cells[sl], head[sl], base[sl])
        if got_rows is None:
            return fail
        parts.append(got_rows)
    rid, t_id, ts, off, dl = (np.concatenate([p[j] for p in parts]) for j in range(5))
    if rid.size > capacity:
        return TOO_MANY, 0, empty, empty, empty, empty, empty
    return OK, int(rid.size), rid, t_id, ts, off, dl


def _leaves(buf: np.ndarray, usable: int, cells: np.ndarray, head: np.ndarray,
            base: np.ndarray) -> tuple[np.ndarray, ...] | None:
    """The rows of some leaf pages, every cell at once: (rowid, topic id, timestamp,
    data offset, data length), or None for anything unexpected."""
    ptr, page_of = _cell_pointers(buf, head, cells, 8)
    end = base[page_of] + usable
    cell = base[page_of] + ptr
    if np.any((cell < head[page_of] + 8) | (cell >= end)):
        return None
    size, at = _varints(buf, cell, end)
    if np.any(at < 0):
        return None
    rid, at = _varints(buf, at, end)
    if np.any(at < 0) or np.any(size < 0):
        return None
    max_local = usable - 35
    spill = size > max_local
    m = ((usable - 12) * 32 // 255) - 23
    k = m + (size - m) % (usable - 4)
    local = np.where(k <= max_local, k, m)
    if np.any(np.where(spill, at + local + 4, at + size) > end):
        return None
    rec_end = np.where(spill, at + local, at + size)
    hsize, h = _varints(buf, at, rec_end)
    if np.any(h < 0) or np.any(at + hsize > rec_end):
        return None
    hend = at + hsize
    serial = []
    for _ in range(4):
        s, h = _varints(buf, np.maximum(h, 0), hend)
        if np.any(h < 0):
            return None
        serial.append(s)
    s_id, s_topic, s_stamp, s_data = serial
    ok_int = [(s >= 1) & (s <= 9) & (s != 7) for s in (s_topic, s_stamp)]
    if np.any((h != hend) | (s_id != 0) | ~ok_int[0] | ~ok_int[1] | (s_data < 12)
              | (s_data % 2 != 0)):
        return None
    v = hend
    n_topic, n_stamp = _INT_SIZE[s_topic], _INT_SIZE[s_stamp]
    if np.any(v + n_topic + n_stamp > rec_end):
        return None
    t_id = _ints(buf, v, s_topic)
    ts = _ints(buf, v + n_topic, s_stamp)
    v = v + n_topic + n_stamp
    dl = (s_data - 12) // 2
    if np.any(np.where(spill, v + dl != at + size, v + dl != rec_end)):
        return None
    # a blob on overflow pages has no place in the file to point at: -1
    return rid, t_id, ts, np.where(spill, -1, v), dl

"""Compiled helpers of the container readers (the ``fast`` extra: numba), imported only
when numba is installed: a reader of a rosbag2 sqlite3 file's ``messages`` table and a
gather of fixed-size payloads.

It walks the table's b-tree pages in the file itself and returns, per row, the rowid,
the topic id, the timestamp and where the ``data`` blob lies in the file, so the blobs
never become Python objects. Anything it does not expect (a page of another type, a
cell or record out of bounds, a payload on overflow pages, other column types) makes
it return a status other than 0, and the caller reads the table with sqlite3 instead.
A blob that continues on overflow pages is reported with offset -1 (the caller reads
through sqlite3 when it wants one).
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

OK, UNEXPECTED, TOO_MANY = 0, 1, 3


@numba.njit(cache=True, nogil=True, inline="always")
def _varint(buf: Any, at: int, end: int) -> tuple[int, int]:  # pragma: no cover - compiled
    """SQLite's varint at ``at``: (value, position after it); position -1 past ``end``."""
    v = 0
    for i in range(9):
        if at + i >= end:
            return 0, -1
        b = buf[at + i]
        if i == 8:
            return (v << 8) | b, at + 9
        v = (v << 7) | (b & 0x7F)
        if b < 0x80:
            return v, at + i + 1
    return v, at + 9


@numba.njit(cache=True, nogil=True, inline="always")
def _int_value(buf: Any, at: int, serial: int) -> int:  # pragma: no cover - compiled
    """A big-endian two's-complement integer of serial type 1-6, 8 (0) or 9 (1)."""
    if serial == 8:
        return 0
    if serial == 9:
        return 1
    n = serial if serial <= 4 else (6 if serial == 5 else 8)
    v = 0
    for i in range(n):
        v = (v << 8) | buf[at + i]
    if n < 8 and v >= (1 << (8 * n - 1)):  # 8 bytes wrap to the sign by themselves
        v -= 1 << (8 * n)
    return v


@numba.njit(cache=True, nogil=True, inline="always")
def _int_size(serial: int) -> int:  # pragma: no cover - compiled
    if serial <= 4:
        return serial
    if serial == 5:
        return 6
    if serial in (6, 7):
        return 8
    return 0


@numba.njit(cache=True, nogil=True)
def messages(buf: Any, page_size: int, usable: int, root: int, capacity: int
             ) -> tuple[int, int, Any, Any, Any, Any, Any]:  # pragma: no cover - compiled
    """Rows of the table rooted at page ``root`` in rowid order: (status, count, rowid,
    topic_id, timestamp, data offset, data length)."""
    rowid = np.empty(capacity, np.int64)
    topic = np.empty(capacity, np.int64)
    stamp = np.empty(capacity, np.int64)
    off = np.empty(capacity, np.int64)
    length = np.empty(capacity, np.int64)
    n_pages = buf.size // page_size
    stack = np.empty(n_pages + 16, np.int64)  # pages to visit, last on top
    stack[0] = root
    top = 1
    n = 0
    max_local = usable - 35
    visited = 0
    while top > 0:
        top -= 1
        page = stack[top]
        visited += 1
        if page < 1 or page > n_pages or visited > n_pages:
            return UNEXPECTED, n, rowid, topic, stamp, off, length
        base = (page - 1) * page_size
        head = base + (100 if page == 1 else 0)
        kind = buf[head]
        cells = (buf[head + 3] << 8) | buf[head + 4]
        # the cell pointer array must lie inside the page (numba does not bounds-check)
        if head + (12 if kind == 0x05 else 8) + 2 * cells > base + usable:
            return UNEXPECTED, n, rowid, topic, stamp, off, length
        if kind == 0x05:  # interior: children left to right, then the right-most
            if top + cells + 1 > stack.size:
                return UNEXPECTED, n, rowid, topic, stamp, off, length
            right = ((buf[head + 8] << 24) | (buf[head + 9] << 16) | (buf[head + 10] << 8)
                     | buf[head + 11])
            stack[top] = right
            top += 1
            for c in range(cells - 1, -1, -1):
                p = head + 12 + 2 * c
                cell = base + ((buf[p] << 8) | buf[p + 1])
                if cell < base or cell + 4 > base + usable:
                    return UNEXPECTED, n, rowid, topic, stamp, off, length
                stack[top] = ((buf[cell] << 24) | (buf[cell + 1] << 16)
                              | (buf[cell + 2] << 8) | buf[cell + 3])
                top += 1
        elif kind == 0x0D:  # leaf: the rows
            end = base + usable
            for c in range(cells):
                p = head + 8 + 2 * c
                cell = base + ((buf[p] << 8) | buf[p + 1])
                if cell < head + 8 or cell >= end:
                    return UNEXPECTED, n, rowid, topic, stamp, off, length
                size, at = _varint(buf, cell, end)
                if at < 0:
                    return UNEXPECTED, n, rowid, topic, stamp, off, length
                rid, at = _varint(buf, at, end)
                if at < 0:
                    return UNEXPECTED, n, rowid, topic, stamp, off, length
                spill = size > max_local
                if spill:  # the payload continues on overflow pages: what fits here
                    m = ((usable - 12) * 32 // 255) - 23
                    k = m + (size - m) % (usable - 4)
                    local = k if k <= max_local else m
                    if at + local + 4 > end:
                        return UNEXPECTED, n, rowid, topic, stamp, off, length
                    rec_end = at + local
                else:
                    if at + size > end:
                        return UNEXPECTED, n, rowid, topic, stamp, off, length
                    rec_end = at + size
                hsize, h = _varint(buf, at, rec_end)
                if h < 0 or at + hsize > rec_end:
                    return UNEXPECTED, n, rowid, topic, stamp, off, length
                s_id, h = _varint(buf, h, at + hsize)
                s_topic, h = (_varint(buf, h, at + hsize) if h >= 0 else (0, -1))
                s_stamp, h = (_varint(buf, h, at + hsize) if h >= 0 else (0, -1))
                s_data, h = (_varint(buf, h, at + hsize) if h >= 0 else (0, -1))
                if h != at + hsize or s_id != 0 or not (1 <= s_topic <= 9 and s_topic != 7) \
                        or not (1 <= s_stamp <= 9 and s_stamp != 7) \
                        or s_data < 12 or s_data % 2:
                    return UNEXPECTED, n, rowid, topic, stamp, off, length
                v = at + hsize
                if v + _int_size(s_topic) + _int_size(s_stamp) > rec_end:
                    return UNEXPECTED, n, rowid, topic, stamp, off, length
                t_id = _int_value(buf, v, s_topic)
                v += _int_size(s_topic)
                ts = _int_value(buf, v, s_stamp)
                v += _int_size(s_stamp)
                dl = (s_data - 12) // 2
                if v > rec_end or (not spill and v + dl != rec_end) \
                        or (spill and v + dl != at + size):
                    return UNEXPECTED, n, rowid, topic, stamp, off, length
                if n >= capacity:
                    return TOO_MANY, n, rowid, topic, stamp, off, length
                # a blob on overflow pages has no place in the file to point at: -1
                rowid[n], topic[n], stamp[n] = rid, t_id, ts
                off[n], length[n] = (-1 if spill else v), dl
                n += 1
        else:
            return UNEXPECTED, n, rowid, topic, stamp, off, length
    return OK, n, rowid, topic, stamp, off, length


@numba.njit(cache=True, nogil=True)
def gather(data: Any, starts: Any, size: int) -> Any:  # pragma: no cover - compiled
    """The ``size``-byte payloads at ``starts`` in ``data``, next to each other."""
    out = np.empty(starts.size * size, np.uint8)
    for i in range(starts.size):
        s = starts[i]
        out[i * size:(i + 1) * size] = data[s:s + size]
    return out

"""Message layouts: flatten ROS messages into columns, and decode fixed layouts in bulk.

A message type is walked once (rosbags' field definitions) into *leaves*: primitive
fields, fixed-size arrays (one column per element, ``name[i]``), strings, and
variable-size sequences (one column of numpy arrays). Two decoders share the leaves:

- :func:`decode_slow` deserialises each message with rosbags and reads the leaves;
- :func:`decode_bulk` builds a numpy structured dtype for the byte layout of the
  topic's messages (CDR with its alignment, or packed ROS 1) and views every payload
  at once. It applies only when every message has the same layout (no sequences,
  equal string lengths, same byte order) and says so by returning ``None`` otherwise.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from ...accelerate import compiled

Serialization = Literal["cdr", "ros1"]

_PRIM = {"bool": "u1", "byte": "u1", "char": "u1", "int8": "i1", "uint8": "u1",
         "int16": "i2", "uint16": "u2", "int32": "i4", "uint32": "u4", "int64": "i8",
         "uint64": "u8", "float32": "f4", "float64": "f8"}
_ROS1_TIME = {"builtin_interfaces/msg/Time", "builtin_interfaces/msg/Duration"}


@dataclass(frozen=True)
class Leaf:
    path: tuple[str, ...]
    kind: Literal["prim", "array", "string", "sequence"]
    base: str          # primitive type name, or "string", or a message type (sequences)
    count: int = 0     # fixed array length

    @property
    def name(self) -> str:
        return ".".join(self.path)


def leaves(store: Any, msgtype: str, prefix: tuple[str, ...] = ()) -> list[Leaf]:
    """The leaves of ``msgtype`` in serialisation order."""
    out: list[Leaf] = []
    _, fields = store.fielddefs[msgtype]
    for name, (node, spec) in fields:
        path = (*prefix, name)
        node = int(node)
        if node == 1:  # BASE
            base = spec[0]
            out.append(Leaf(path, "string" if base in ("string", "wstring") else "prim", base))
        elif node == 2:  # NAME (nested message)
            out.extend(leaves(store, spec, path))
        elif node == 3:  # ARRAY (fixed)
            (sub_node, sub_spec), count = spec
            if int(sub_node) == 1 and sub_spec[0] in _PRIM:
                out.append(Leaf(path, "array", sub_spec[0], int(count)))
            else:
                out.append(Leaf(path, "sequence", str(sub_spec), int(count)))
        else:  # SEQUENCE
            (sub_node, sub_spec), _bound = spec
            base = sub_spec[0] if int(sub_node) == 1 else str(sub_spec)
            out.append(Leaf(path, "sequence", base))
    return out


def column_names(lv: list[Leaf]) -> list[str]:
    names = []
    for leaf in lv:
        if leaf.kind == "array":
            names += [f"{leaf.name}[{i}]" for i in range(leaf.count)]
        else:
            names.append(leaf.name)
    return names


def out_dtype(base: str) -> np.dtype:
    """The column dtype of a primitive (bool stays bool, the rest as serialised)."""
    return np.dtype(bool) if base == "bool" else np.dtype(_PRIM[base])


def plain(v: Any) -> Any:
    """Messages inside sequences become dicts (and their arrays lists), so that a cell
    holds plain data that Parquet and JSON can store."""
    if hasattr(v, "__dataclass_fields__"):
        return {k: plain(getattr(v, k)) for k in v.__dataclass_fields__ if k != "__msgtype__"}
    if isinstance(v, list | tuple):
        return [plain(x) for x in v]
    return v


def _get(obj: Any, path: tuple[str, ...]) -> Any:
    for p in path:
        obj = getattr(obj, p)
    return obj


def decode_slow(store: Any, msgtype: str, ser: Serialization, payloads: list[bytes],
                lv: list[Leaf]) -> dict[str, Any]:
    """Per-message deserialisation with rosbags; columns in leaf order."""
    deser = store.deserialize_cdr if ser == "cdr" else store.deserialize_ros1
    cols: dict[str, list[Any]] = {n: [] for n in column_names(lv)}
    for raw in payloads:
        msg = deser(raw, msgtype)
        for leaf in lv:
            v = _get(msg, leaf.path)
            if leaf.kind == "array":
                for i in range(leaf.count):
                    cols[f"{leaf.name}[{i}]"].append(v[i])
            elif leaf.kind == "sequence":
                cols[leaf.name].append(np.array(v) if isinstance(v, np.ndarray) else plain(v))
            else:
                cols[leaf.name].append(v)
    out: dict[str, Any] = {}
    for leaf in lv:
        if leaf.kind == "prim":
            out[leaf.name] = np.asarray(cols[leaf.name], dtype=out_dtype(leaf.base))
        elif leaf.kind == "array":
            for i in range(leaf.count):
                n = f"{leaf.name}[{i}]"
                out[n] = np.asarray(cols[n], dtype=out_dtype(leaf.base))
        elif leaf.kind == "string":
            out[leaf.name] = np.asarray(cols[leaf.name], dtype=object)
        else:
            seq = np.empty(len(payloads), dtype=object)
            for k, v in enumerate(cols[leaf.name]):
                seq[k] = v
            out[leaf.name] = seq
    return out


def _byte_layout(lv: list[Leaf], first: bytes, ser: Serialization
                 ) -> tuple[list[tuple[str, str, int]], int] | None:
    """(field name, numpy format, offset) for every leaf and string length, and the size."""
    base = 4 if ser == "cdr" else 0
    off = 0
    fields: list[tuple[str, str, int]] = []

    def align(n: int) -> None:
        nonlocal off
        if ser == "cdr":
            off += -off % n

    for i, leaf in enumerate(lv):
        if leaf.kind == "sequence":
            return None
        if leaf.kind == "string":
            align(4)
            if base + off + 4 > len(first):
                return None
            n = int.from_bytes(first[base + off:base + off + 4], "little")
            fields.append((f"__len{i}", "<u4", off))
            off += 4
            fields.append((leaf.name, f"S{n}" if n else "V0", off))
            off += n
            continue
        size = int(_PRIM[leaf.base][1])
        align(size)
        fmt = "<" + _PRIM[leaf.base]
        if leaf.kind == "array":
            fields.append((leaf.name, f"({leaf.count},){fmt}", off))
            off += size * leaf.count
        else:
            fields.append((leaf.name, fmt, off))
            off += size
    return fields, off


def compiled_io() -> Any:
    """The compiled container helpers (:mod:`._numba_io`), or None: numba not installed,
    or switched off with ``BALLBOT_NUMBA=0`` (the same switch as the model's kernels)."""
    return compiled("io.containers._numba_io")


def decode_bulk(lv: list[Leaf], ser: Serialization, buf: bytes | memoryview,
                starts: np.ndarray,
                lengths: np.ndarray) -> dict[str, Any] | None:
    """Vectorised decode of payloads ``buf[starts[i]:starts[i] + lengths[i]]``, or None."""
    n = int(starts.size)
    if n == 0:
        return None
    L = int(lengths[0])
    if not np.all(lengths == L):
        return None
    data = np.frombuffer(buf, dtype=np.uint8)
    first = bytes(data[starts[0]:starts[0] + L])
    if ser == "cdr" and (L < 4 or first[:2] != b"\x00\x01"):
        return None  # big-endian or unknown encapsulation: per-message path
    layout = _byte_layout(lv, first, ser)
    if layout is None:
        return None
    fields, size = layout
    head = 4 if ser == "cdr" else 0
    if head + size != L:
        return None
    steps = np.diff(starts)
    stride = int(steps[0]) if n > 1 else L
    view = memoryview(buf)
    if n == 1 or (stride >= L and np.all(steps == stride)):
        # payloads at a constant stride (one topic per chunk): one copy of the region
        s0 = int(starts[0])
        region = bytes(view[s0:s0 + (n - 1) * stride + L]) + b"\x00" * (stride - L)
        records = np.frombuffer(region, np.uint8).reshape(n, stride)
        block = np.ascontiguousarray(records[:, :L]).reshape(-1)
    elif "numba" in sys.modules and (fast := compiled_io()) is not None:
        # scattered payloads, copied compiled (when numba is loaded already: importing
        # it costs more than it saves here)
        block = fast.gather(data, np.ascontiguousarray(starts, np.int64), L)
    else:  # scattered payloads: each an item of L bytes of a view at every byte
        items = np.ndarray((data.size - L + 1,), np.dtype((np.void, L)), data, 0, (1,))
        block = items[starts].view(np.uint8).reshape(-1)
    names = [f[0] for f in fields if not f[1] == "V0"]
    dtype = np.dtype({"names": names,
                      "formats": [f[1] for f in fields if f[1] != "V0"],
                      "offsets": [head + f[2] for f in fields if f[1] != "V0"],
                      "itemsize": L})
    arr = block.view(dtype)
    if ser == "cdr":
        enc = block.reshape(n, L)[:, :2]
        if not np.all(enc == enc[0]):
            return None
    out: dict[str, Any] = {}
    for i, leaf in enumerate(lv):
        if leaf.kind == "string":
            lens = arr[f"__len{i}"]
            if not np.all(lens == lens[0]):
                return None
            if leaf.name in names:
                raw = arr[leaf.name]
                uniq, inv = np.unique(raw, return_inverse=True)
                text = np.array([u.rstrip(b"\x00").decode("utf-8", "replace") for u in uniq],
                                dtype=object)
                out[leaf.name] = text[inv]
            else:
                out[leaf.name] = np.full(n, "", dtype=object)
        elif leaf.kind == "array":
            block2 = arr[leaf.name]
            for j in range(leaf.count):
                out[f"{leaf.name}[{j}]"] = block2[:, j].astype(out_dtype(leaf.base))
        else:
            out[leaf.name] = arr[leaf.name].astype(out_dtype(leaf.base))
    return out

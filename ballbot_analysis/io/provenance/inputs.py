"""Inputs are read, never modified: what a path must be before it is opened."""

from __future__ import annotations

from pathlib import Path

from ...errors import FormatError, InputError


def check_input(p: Path) -> None:
    """An input must exist and be a regular file or a folder (a FIFO or a device would
    block or never end)."""
    import stat

    try:
        mode = p.stat().st_mode
    except FileNotFoundError as err:
        raise InputError(f"{p}: no such file or folder") from err
    except OSError as err:
        raise InputError(f"{p}: cannot be read ({err.strerror})") from err
    if not (stat.S_ISREG(mode) or stat.S_ISDIR(mode)):
        raise InputError(f"{p}: not a regular file or folder (a device, FIFO or socket); "
                         "give the log file itself")


def read_bytes(p: Path, limit: int) -> bytes:
    """A small file's bytes (metadata, sidecars), refusing one larger than ``limit``
    and a folder."""
    check_input(p)
    if p.is_dir():
        raise InputError(f"{p}: is a folder; expected a file")
    size = p.stat().st_size
    if size > limit:
        raise FormatError(f"{p}: {size} bytes; a file of this kind is expected to hold at "
                          f"most {limit}")
    return p.read_bytes()

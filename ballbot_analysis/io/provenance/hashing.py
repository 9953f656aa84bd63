"""Content hashes of inputs (files or folders), for manifests and attrs."""

from __future__ import annotations

import hashlib
import threading
from pathlib import Path
from types import TracebackType


class _Stopped(Exception):
    pass


def sha256_path(path: str | Path, stop: threading.Event | None = None) -> str:
    """sha256 of a file; of a folder, over its files' relative names and contents, sorted.

    ``stop``, when set from another thread, abandons the hash (:class:`BackgroundHash`).
    """
    p = Path(path)
    h = hashlib.sha256()
    if p.is_dir():
        for f in sorted(x for x in p.rglob("*") if x.is_file()):
            h.update(f.relative_to(p).as_posix().encode())
            h.update(bytes.fromhex(sha256_path(f, stop)))
        return h.hexdigest()
    with open(p, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            if stop is not None and stop.is_set():
                raise _Stopped
            h.update(block)
    return h.hexdigest()


class BackgroundHash:
    """:func:`sha256_path` of ``path`` computed in a thread while the caller reads the
    file (hashlib and file reads release the GIL, so a big log's hash costs no wall time
    on a second core). Use as a context manager: leaving it early abandons the hash.

    >>> import tempfile, pathlib
    >>> f = pathlib.Path(tempfile.mkdtemp()) / "x.bin"
    >>> _ = f.write_bytes(b"abc")
    >>> with BackgroundHash(f) as h:
    ...     h.result() == sha256_path(f)
    True
    """

    def __init__(self, path: str | Path) -> None:
        self._stop = threading.Event()
        self._digest: str | None = None
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, args=(Path(path),), daemon=True,
                                        name="ballbot-sha256")
        self._thread.start()

    def _run(self, path: Path) -> None:
        try:
            self._digest = sha256_path(path, self._stop)
        except _Stopped:
            pass
        except BaseException as err:  # re-raised in the caller's thread by result()
            self._error = err

    def result(self) -> str:
        """The digest (waits for the thread); the hash's own error if it failed."""
        self._thread.join()
        if self._error is not None:
            raise self._error
        assert self._digest is not None, "the hash was abandoned"
        return self._digest

    def __enter__(self) -> BackgroundHash:
        return self

    def __exit__(self, kind: type[BaseException] | None, err: BaseException | None,
                 tb: TracebackType | None) -> None:
        self._stop.set()
        self._thread.join()

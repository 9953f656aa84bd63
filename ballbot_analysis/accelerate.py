"""The one switch of the compiled paths (the ``fast`` extra, numba).

The simulator's plant and its sensing and control tick, the identifier's prediction and
the container readers' payload gather have compiled versions that are used when numba
is installed, unless ``BALLBOT_NUMBA`` is ``0`` (or ``false``, ``no``, ``off``); every
compiled path has a numpy twin that gives the same results to rounding. Loading the
compiled code costs about half a second in a new process, so a short simulation (a report's
re-simulation of a few seconds) runs in numpy (:func:`numpy_only`) unless the variable
is ``always``.

>>> import os
>>> requested() == (os.environ.get(ENV, "1").strip().lower() not in OFF)
True
"""

from __future__ import annotations

import contextlib
import contextvars
import functools
import importlib
import os
from collections.abc import Iterator
from types import ModuleType

__all__ = ["ALWAYS", "ENV", "OFF", "compiled", "forced", "numpy_only", "requested"]

#: the environment variable that switches the compiled paths off
ENV = "BALLBOT_NUMBA"
#: the values of that variable (in any case) that switch them off
OFF = ("0", "false", "no", "off")
#: the value that uses the compiled paths even for work too small to repay their loading
ALWAYS = "always"

_NUMPY_ONLY: contextvars.ContextVar[bool] = contextvars.ContextVar("numpy_only",
                                                                   default=False)


def _setting() -> str:
    return os.environ.get(ENV, "1").strip().lower()


def requested() -> bool:
    """Whether the compiled paths may be used (numba may still be missing)."""
    return _setting() not in OFF and not _NUMPY_ONLY.get()


def forced() -> bool:
    """Whether ``BALLBOT_NUMBA`` asks for the compiled paths even for small work."""
    return _setting() == ALWAYS


@contextlib.contextmanager
def numpy_only() -> Iterator[None]:
    """Within this block the compiled paths are not used (nor numba loaded)."""
    token = _NUMPY_ONLY.set(True)
    try:
        yield
    finally:
        _NUMPY_ONLY.reset(token)


def compiled(module: str) -> ModuleType | None:
    """The compiled module ``module`` (a dotted name inside the package, e.g.
    ``"sim._numba_loop"``), or None: switched off, or numba not installed."""
    return _import(module) if requested() else None


@functools.cache
def _import(module: str) -> ModuleType | None:
    try:
        return importlib.import_module(f"{__package__}.{module}")
    except ImportError as exc:
        if exc.name is not None and exc.name.split(".")[0] == "numba":
            return None
        raise

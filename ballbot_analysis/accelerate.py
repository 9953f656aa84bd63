"""The one switch of the compiled paths (the ``fast`` extra, numba).

The simulator's plant and its sensing and control tick, the identifier's prediction and
the container readers' payload gather have compiled versions that are used when numba
is installed, unless ``BALLBOT_NUMBA`` is ``0`` (or ``false``, ``no``, ``off``); every
compiled path has a numpy twin that gives the same results to rounding.

>>> import os
>>> requested() == (os.environ.get(ENV, "1").strip().lower() not in OFF)
True
"""

from __future__ import annotations

import functools
import importlib
import os
from types import ModuleType

__all__ = ["ENV", "OFF", "compiled", "requested"]

#: the environment variable that switches the compiled paths off
ENV = "BALLBOT_NUMBA"
#: the values of that variable (in any case) that switch them off
OFF = ("0", "false", "no", "off")


def requested() -> bool:
    """Whether the compiled paths may be used (numba may still be missing)."""
    return os.environ.get(ENV, "1").strip().lower() not in OFF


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

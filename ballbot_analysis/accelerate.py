"""The one switch of the compiled paths (the ``fast`` extra, numba).

The simulator's plant, the identifier's predictor and the sqlite3 and payload readers
have compiled versions that are used when numba is installed, unless ``BALLBOT_NUMBA``
is ``0`` (or ``false``, ``no``, ``off``); every compiled path has a numpy or stdlib
twin that gives the same results to rounding.

>>> import os
>>> requested() == (os.environ.get(ENV, "1").strip().lower() not in OFF)
True
"""

from __future__ import annotations

import os

__all__ = ["ENV", "OFF", "requested"]

#: the environment variable that switches the compiled paths off
ENV = "BALLBOT_NUMBA"
OFF = ("0", "false", "no", "off")


def requested() -> bool:
    """Whether the compiled paths may be used (numba may still be missing)."""
    return os.environ.get(ENV, "1").strip().lower() not in OFF

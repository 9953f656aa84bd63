"""Compiled kernels (the ``fast`` extra: numba) for the simulator's inner loop.

:func:`rk4_kernel` gives the plant's RK4 over one control tick, compiled, or None when
numba is not installed or ``BALLBOT_NUMBA=0`` is set; :func:`~.plant.rk4` uses it when
there is one and keeps the numpy path otherwise. Both paths integrate the same
equations (:func:`~.plant.derivatives`) in the same order of operations; they agree to
about 1e-15 relative (numba calls the C library's ``sin`` and ``cos``, numpy its own
vectorised ones, which may round the last bit differently), which the tests hold to
1e-12.

The compiled code is cached on disk (numba's cache, beside this file or in
``NUMBA_CACHE_DIR``), so only the first run on a machine pays the compilation.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

__all__ = ["ENV", "enabled", "rk4_kernel"]

#: set to 0 to use the numpy path even with numba installed
ENV = "BALLBOT_NUMBA"

_KERNEL: list[Callable[..., Any] | None] = []


def enabled() -> bool:
    """Whether the compiled path is used: numba importable and not switched off."""
    return rk4_kernel() is not None


def rk4_kernel() -> Callable[..., Any] | None:
    """The compiled RK4 tick, or None (no numba, or ``BALLBOT_NUMBA=0``)."""
    if os.environ.get(ENV, "1").strip() in ("0", "false", "no", "off"):
        return None
    if not _KERNEL:
        _KERNEL.append(_compile())
    return _KERNEL[0]


def _compile() -> Callable[..., Any] | None:
    try:
        from ._numba import rk4
    except ImportError:
        return None
    return rk4

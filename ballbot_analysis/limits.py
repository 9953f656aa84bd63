"""Resource limits: refuse configurations that would need more memory than the budget,
before any work, with the estimate in the message.

The budget is ``$BALLBOT_MEMORY_BUDGET`` (a number of bytes or a string such as
``"4 GiB"``), else half of the machine's memory, at most 16 GiB.
"""

from __future__ import annotations

import math
import os
import re
from typing import Any

from .errors import ConfigError

ENV_VAR = "BALLBOT_MEMORY_BUDGET"
_UNITS = {"": 1, "b": 1, "kb": 1e3, "mb": 1e6, "gb": 1e9, "tb": 1e12, "kib": 2**10,
          "mib": 2**20, "gib": 2**30, "tib": 2**40}


def _physical_memory() -> float:
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not POSIX
        return 8 * 2.0**30


def memory_budget() -> float:
    """The memory budget in bytes."""
    text = os.environ.get(ENV_VAR, "").strip()
    if not text:
        return min(16 * 2.0**30, _physical_memory() / 2)
    m = re.fullmatch(r"([0-9.]+(?:[eE][+-]?[0-9]+)?)\s*([A-Za-z]*)", text)
    unit = m.group(2).lower() if m else ""
    if m is None or unit not in _UNITS:
        raise ConfigError(f"environment variable {ENV_VAR}: expected bytes or a size such as "
                          f"'4 GiB', found {text!r}")
    value = float(m.group(1)) * _UNITS[unit]
    if not (math.isfinite(value) and value > 0):
        raise ConfigError(f"environment variable {ENV_VAR}: expected a positive size, "
                          f"found {text!r}")
    return value


def _size(n: float) -> str:
    for unit, f in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= f:
            return f"{n / f:.3g} {unit}"
    return f"{n:.0f} B"


def check_memory(estimate_bytes: float, what: str, hint: str) -> None:
    """Raise :class:`ConfigError` when ``what`` would need more than the budget."""
    budget = memory_budget()
    if not estimate_bytes <= budget:
        raise ConfigError(f"{what} would need about {_size(estimate_bytes)} of memory, more "
                          f"than the budget of {_size(budget)}; {hint} (or raise the budget "
                          f"with {ENV_VAR})")


def is_finite_number(v: Any) -> bool:
    """Whether ``v`` is a finite int or float (not a bool, not None, not a string)."""
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def finite_number(value: float, name: str, *, positive: bool = False,
                  minimum: float | None = None) -> float:
    """``value`` as a float that is finite (and positive / at least ``minimum``), or a
    :class:`ConfigError` naming ``name``."""
    try:
        v = float(value)
    except (TypeError, ValueError) as err:
        raise ConfigError(f"{name}: expected a number, found {value!r}") from err
    if not math.isfinite(v):
        raise ConfigError(f"{name}: expected a finite number, found {value!r}")
    if positive and not v > 0:
        raise ConfigError(f"{name}: expected a positive number, found {v:g}")
    if minimum is not None and v < minimum:
        raise ConfigError(f"{name}: expected at least {minimum:g}, found {v:g}")
    return v

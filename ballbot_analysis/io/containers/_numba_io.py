"""Compiled helpers of the container readers (the ``fast`` extra: numba), imported only
when numba is installed: a gather of fixed-size payloads scattered in a buffer. The
readers use it when numba is loaded already (importing numba only for it would cost
more than it saves); numpy's gather is their other path.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def gather(data: Any, starts: Any, size: int) -> Any:  # pragma: no cover - compiled
    """The ``size``-byte payloads at ``starts`` in ``data``, next to each other."""
    out = np.empty(starts.size * size, np.uint8)
    for i in range(starts.size):
        s = starts[i]
        out[i * size:(i + 1) * size] = data[s:s + size]
    return out

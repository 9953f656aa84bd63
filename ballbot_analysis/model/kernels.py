"""Compiled kernels (the ``fast`` extra: numba) for the model's two inner loops: the
simulator's plant integration and the identifier's window prediction. (The simulator's
sensing and control tick has its own compiled twin, ``sim._numba_loop``, used by
:func:`ballbot_analysis.sim.engine.run`.)

:func:`kernel` gives a compiled function by name, or None when numba is not installed
or ``BALLBOT_NUMBA=0`` is set; the callers (:func:`ballbot_analysis.sim.plant.rk4`,
:func:`ballbot_analysis.identify.prediction.predict`) use it when there is one and
keep their numpy path otherwise. Both paths evaluate the same expressions in the same
order; they agree to about 1e-15 relative (numba calls the C library's ``sin`` and
``cos``, numpy its own vectorised ones, which may round the last bit differently),
which the tests hold to 1e-12.

- ``rk4``: the plant's RK4 over one control tick, both planes, yaw, the odometry
  integrals and the position, for a batch of robots;
- ``predict``: the planar model's RK4 over short windows with the torque held per tick;
- ``residuals``: the same prediction, several variants of each window (the
  finite-difference sensitivities), compared with the window's measurements.

The compiled code is cached on disk (numba's cache, beside the package's files or in
``NUMBA_CACHE_DIR``), so only the first run on a machine pays the compilation (a few
seconds).

>>> from ballbot_analysis import accelerate
>>> enabled() == (accelerate.requested() and kernel("rk4") is not None)
True
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ..accelerate import ENV, compiled

__all__ = ["ENV", "NAMES", "enabled", "kernel"]

#: the kernels there are
NAMES = ("rk4", "predict", "residuals", "kalman")

def enabled() -> bool:
    """Whether the compiled paths are used: numba importable and not switched off."""
    return kernel("rk4") is not None


def kernel(name: str) -> Callable[..., Any] | None:
    """The compiled function ``name`` (one of :data:`NAMES`), or None (no numba, or
    ``BALLBOT_NUMBA=0``)."""
    if name not in NAMES:
        raise KeyError(f"no kernel {name!r}; there are {', '.join(NAMES)}")
    mod = compiled("model._numba")
    return None if mod is None else getattr(mod, name)

"""The controller's gains as the log records them: firmwares that tune themselves (or a
student at a gamepad) change their PID gains within one log, and every stretch of
constant gains is then a controller of its own.

The canonical gain columns are ``kp_x, ki_x, kd_x, kp_y, ki_y, kd_y`` (plane x and y, in
the profile's ``controller.gain_unit``); a profile maps them like any column.

>>> import pandas as pd
>>> log = pd.DataFrame({"t": [0.0, 0.1, 0.2, 0.3], "kp_x": [8.5, 8.5, 8.6, 8.6]})
>>> [(s["start_s"], s["kp_x"]) for s in gain_stretches(log)]
[(0.0, 8.5), (0.2, 8.6)]
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

GAIN_COLUMNS = tuple(f"{k}_{ax}" for ax in "xy" for k in ("kp", "ki", "kd"))


def gain_columns(log: pd.DataFrame) -> list[str]:
    """The canonical gain columns the log has."""
    return [c for c in GAIN_COLUMNS if c in log.columns]


def gain_stretches(log: pd.DataFrame) -> list[dict[str, Any]]:
    """The stretches of constant gains, in time order: start and end time and each gain
    (empty when the log records no gains). A tick whose gains are missing (NaN) carries
    the previous ones."""
    cols = gain_columns(log)
    if not cols or len(log) == 0:
        return []
    g = log[cols].ffill().bfill().to_numpy(float)
    t = log["t"].to_numpy(float)
    change = np.r_[True, np.any(g[1:] != g[:-1], axis=1)]
    starts = np.nonzero(change)[0]
    ends = np.r_[starts[1:] - 1, t.size - 1]
    return [{"start_s": float(t[a]), "end_s": float(t[b]),
             **{c: float(g[a, j]) for j, c in enumerate(cols)}}
            for a, b in zip(starts, ends, strict=True)]


def gains_at(log: pd.DataFrame, t_s: float) -> dict[str, float] | None:
    """The gains in force at time ``t_s`` (None when the log records none)."""
    stretches = gain_stretches(log)
    if not stretches:
        return None
    now = [s for s in stretches if s["start_s"] <= t_s] or stretches[:1]
    return {k: v for k, v in now[-1].items() if k in GAIN_COLUMNS}

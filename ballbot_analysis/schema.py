"""The canonical log: one table every stage reads, whatever the robot logged.

Each row is one controller tick; ``t`` is in seconds from the log's start. A column is
either named (``lean_x``) or follows an indexed pattern (``mouse{i}_x``, ``wheel{i}``,
``u{i}``, ``x_NAME`` for extra columns, ``true_NAME`` for simulated ground truth). The
schema says each column's unit, dtype, whether it is required and whether NaN (a gap:
a tick without a sample) is allowed. Infinity and non-numeric cells are never allowed.

>>> from ballbot_analysis.schema import column_spec
>>> column_spec("lean_x").unit
'rad'
>>> column_spec("mouse2_y").unit, column_spec("mouse2_y").dtype
('count', 'int64')
>>> column_spec("battery") is None
True
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .errors import InputError

if TYPE_CHECKING:  # pandas only in annotations: importing the schema stays light
    import pandas as pd

__all__ = ["COLUMNS", "MODES", "ORDER", "PATTERNS", "ColumnSpec", "check_table", "check_times",
           "column_spec", "require", "unit_of"]


@dataclass(frozen=True)
class ColumnSpec:
    """One canonical column (or an indexed family of them).

    Attributes
    ----------
    name : str
        The column's name, or the pattern's readable form (``mouse{i}_x``).
    unit : str
        SI unit as text (``rad``, ``rad/s``, ``N*m``); ``count`` for sensor increments,
        ``1`` for dimensionless values, ``category`` for text labels.
    dtype : str
        ``float64``, ``int64`` (counts; float with NaN where a gap is) or ``category``.
    required : bool
        Every canonical log has it (only ``t``).
    nan_allowed : bool
        NaN marks a gap (a tick without a sample) rather than an error.
    description : str
        What the column holds, frames and signs included.
    optional : bool
        A robot profile's mapping of it is skipped when the source lacks it (unless the
        mapping says ``optional = false``); the stages that need it say so.
    """

    name: str
    unit: str
    dtype: str
    required: bool
    nan_allowed: bool
    description: str
    optional: bool = True


def _c(name: str, unit: str, description: str, dtype: str = "float64",
       required: bool = False, nan_allowed: bool = True, optional: bool = True
       ) -> ColumnSpec:
    return ColumnSpec(name, unit, dtype, required, nan_allowed, description, optional)


#: every named canonical column by name (the indexed ones are in :data:`PATTERNS`)
COLUMNS: dict[str, ColumnSpec] = {c.name: c for c in (
    _c("t", "s", "time of the tick from the log's start, strictly increasing",
       required=True, nan_allowed=False, optional=False),
    _c("lean_x", "rad", "lean of plane x: pitch about the body's +y axis, positive when "
       "the top of the body moves toward +x", optional=False),
    _c("lean_y", "rad", "lean of plane y: roll about the body's -x axis, positive when "
       "the top of the body moves toward +y", optional=False),
    _c("yaw", "rad", "body heading about the world z axis (up), counter-clockwise, "
       "unwrapped", optional=False),
    _c("rate_x", "rad/s", "body angular velocity about the body x axis (gyro)"),
    _c("rate_y", "rad/s", "body angular velocity about the body y axis (gyro)"),
    _c("rate_z", "rad/s", "body angular velocity about the body z axis (gyro)"),
    _c("tau_x", "N*m", "drive torque on the ball about the body x axis (reaction on the "
       "body is opposite)", optional=False),
    _c("tau_y", "N*m", "drive torque on the ball about the body y axis", optional=False),
    _c("tau_z", "N*m", "drive torque on the ball about the body z axis", optional=False),
    _c("force_x", "N", "horizontal push on the body along world x (a force sensor)"),
    _c("force_y", "N", "horizontal push on the body along world y"),
    _c("lean_x_ref", "rad", "lean reference of the x-axis controller"),
    _c("lean_y_ref", "rad", "lean reference of the y-axis controller"),
    _c("x_ref", "m", "position reference along world x"),
    _c("y_ref", "m", "position reference along world y"),
    _c("mode", "category", "what the robot was doing (balancing, station_keeping, ...)",
       dtype="category"),
    _c("enabled", "1", "1 while the balancing controller drives the motors, 0 otherwise"),
    *(_c(f"{k}_{ax}", "1", f"the PID's {name} gain of plane {ax} as the firmware ran it, in "
         "the profile's controller.gain_unit (a log whose firmware tunes itself changes it)")
      for ax in "xy" for k, name in (("kp", "proportional"), ("ki", "integral"),
                                     ("kd", "derivative"))),
)}

#: Indexed families: (regular expression, readable name, unit, dtype, description).
PATTERNS: tuple[tuple[str, ColumnSpec], ...] = (
    (r"^mouse\d+_[xy]$", _c("mouse{i}_{x|y}", "count", "optical mouse sensor i's count "
                             "increment since the previous tick, along its own x / y axis",
                             dtype="int64", optional=False)),
    (r"^wheel\d+$", _c("wheel{i}", "rad", "omniwheel i's encoder angle (cumulative; "
                        "the odometry differentiates it)", optional=False)),
    (r"^u\d+$", _c("u{i}", "1", "motor i's command (duty cycle or normalised)")),
    (r"^x_[A-Za-z0-9_]+$", _c("x_{NAME}", "1", "an extra column carried through unchanged")),
    (r"^true_[a-z0-9_]+$", _c("true_{NAME}", "1", "ground truth of a simulated log "
                               "(never used by the estimators)")),
)

#: The values of the ``mode`` column.
MODES = ("balancing", "station_keeping", "trajectory", "calibration")

#: The order of the leading columns of a canonical table.
ORDER = ("t", "lean_x", "lean_y", "yaw", "rate_x", "rate_y", "rate_z")


def column_spec(column: str) -> ColumnSpec | None:
    """The schema entry of ``column``, or None when it is not a canonical column."""
    if column in COLUMNS:
        return COLUMNS[column]
    for pattern, spec in PATTERNS:
        if re.match(pattern, column):
            return spec
    return None


def unit_of(column: str) -> str | None:
    """The unit of a canonical column (``count`` for mouse increments), or None."""
    spec = column_spec(column)
    return None if spec is None else spec.unit


def require(log: pd.DataFrame, columns: Iterable[str], what: str) -> None:
    """An :class:`~ballbot_analysis.errors.InputError` naming the log, the missing
    columns, what needs them and the columns the log has, when any is absent.

    >>> import pandas as pd
    >>> try:
    ...     require(pd.DataFrame({"t": [0.0]}), ["t", "lean_x"], "the lean")
    ... except InputError as err:
    ...     print(err)
    the log: missing column(s) lean_x needed for the lean; the log has t
    """
    missing = [c for c in columns if c not in log.columns]
    if missing:
        src = log.attrs.get("source", "the log")
        raise InputError(f"{src}: missing column(s) {', '.join(missing)} needed for {what}; "
                         f"the log has {', '.join(map(str, log.columns)) or 'no columns'}")


def check_times(t: np.ndarray, where: str) -> None:
    """Strictly increasing, finite time stamps, or an error that says where they are not."""
    if t.size == 0:
        raise InputError(f"{where}: no samples")
    bad = ~np.isfinite(t)
    if bad.any():
        raise InputError(f"{where}: {int(bad.sum())} time stamps are NaN/inf "
                         f"(first at row {int(np.argmax(bad))})")
    d = np.diff(t)
    if np.any(d == 0):
        i = int(np.argmax(d == 0))
        raise InputError(f"{where}: duplicate time stamp at rows {i} and {i + 1} "
                         f"(t = {float(t[i]):.9g}); expected strictly increasing stamps")
    if np.any(d < 0):
        i = int(np.argmax(d < 0))
        raise InputError(f"{where}: time goes backwards at row {i + 1} ({float(t[i]):.9g} "
                         f"-> {float(t[i + 1]):.9g}); expected strictly increasing stamps "
                         "(a clock jump?)")


def check_table(df: pd.DataFrame, where: str) -> dict[str, int]:
    """Check a canonical table against the schema; the NaN count of each column that has
    gaps. Unknown columns, a missing or non-increasing ``t``, non-numeric cells, infinity
    and NaN where the schema forbids it are :class:`InputError` naming the column and
    row."""
    if "t" not in df.columns:
        raise InputError(f"{where}: no column 't' (every canonical log needs it)")
    gaps: dict[str, int] = {}
    for c in df.columns:
        name = str(c)
        spec = column_spec(name)
        if spec is None:
            raise InputError(f"{where}: column '{name}' is not canonical (expected one of "
                             f"{', '.join(COLUMNS)}, or mouse{{i}}_x/y, wheel{{i}}, u{{i}}, "
                             "x_NAME, true_NAME)")
        if spec.dtype == "category" or name == "t":  # t: check_times, below
            continue
        if df[c].dtype.kind not in "fiub":
            raise InputError(f"{where}: column '{name}': non-numeric cells (dtype "
                             f"{df[c].dtype}, first {df[c].iloc[0]!r}); expected numbers "
                             f"({spec.unit})")
        v = df[c].to_numpy(float)
        inf = np.isinf(v)
        if inf.any():
            i = int(np.argmax(inf))
            raise InputError(f"{where}: column '{name}': value {v[i]} at row {i}; expected "
                             "a finite number (NaN for a gap)")
        nan = np.isnan(v)
        if nan.any():
            if not spec.nan_allowed:
                raise InputError(f"{where}: column '{name}': NaN at row {int(np.argmax(nan))}"
                                 f"; expected a number in every row")
            gaps[name] = int(nan.sum())
    if df["t"].dtype.kind not in "fiu":
        raise InputError(f"{where}: column 't': non-numeric cells (dtype {df['t'].dtype}); "
                         "expected seconds")
    check_times(df["t"].to_numpy(float), f"{where}: column 't'")
    return gaps

"""Mouse-sensor calibration: rolling-axis CPI and yaw-axis scales."""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..profiles import Profile
from .cpi import CpiCalibrator, analyse_series, l1_shares, pinv_sensitivity, turning_points
from .results import (
    CPI_SCHEMA,
    YAW_SCHEMA,
    Calibration,
    check_layout,
    layout_of,
    load_checked,
)
from .yaw import YawCalibrator

__all__ = ["CPI_SCHEMA", "YAW_SCHEMA", "Calibration", "CpiCalibrator", "YawCalibrator",
           "analyse_series", "check_layout", "effective_cpi", "l1_shares", "layout_of",
           "load_checked", "pinv_sensitivity", "turning_points"]


def _as_list(calibration: Any) -> list[tuple[Calibration, str]]:
    if calibration is None:
        return []
    items = calibration if isinstance(calibration, Sequence) and not isinstance(
        calibration, str | bytes) else [calibration]
    out = []
    for c in items:
        if isinstance(c, Calibration):
            out.append((c, "calibration"))
        elif isinstance(c, str | os.PathLike):
            out.append((Calibration.load(c), str(c)))
        else:
            raise ConfigError(f"calibration: expected a Calibration or a JSON path, found "
                              f"{type(c).__name__}")
    return out


def effective_cpi(profile: Profile, calibration: Any = None) -> np.ndarray:
    """CPI per mouse axis (x0, y0, x1, …): the profile's, overridden by calibrations."""
    odo = profile.odometry
    if odo.type != "mouse":
        raise ConfigError(f"robot profile '{profile.name}' has no mouse sensors")
    cpi = odo.cpi().copy()
    for cal, source in _as_list(calibration):
        check_layout(cal.layout, profile, source)
        for s in cal.sensors:
            cpi[2 * s.sensor + (0 if s.axis == "x" else 1)] = s.cpi_effective
    return cpi

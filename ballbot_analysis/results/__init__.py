"""Typed results and the protocol they follow (:mod:`.base`); the calibrations live here
because the reconstruction, below the calibration estimators, reads them."""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import attach

__all__ = [
    "CPI_SCHEMA",
    "TRAJECTORY_SCHEMA",
    "YAW_SCHEMA",
    "Calibration",
    "CpiCalibration",
    "Estimate",
    "Result",
    "SensorResult",
    "SeriesResult",
    "Trajectory",
    "YawCalibration",
    "as_calibrations",
    "check_layout",
    "effective_cpi",
    "layout_of",
    "load_checked",
]

__getattr__, __dir__ = attach(__name__, {
    "CPI_SCHEMA": ".calibration",
    "Calibration": ".calibration",
    "CpiCalibration": ".calibration",
    "Estimate": ".base",
    "Result": ".base",
    "SensorResult": ".calibration",
    "SeriesResult": ".calibration",
    "TRAJECTORY_SCHEMA": ".trajectory",
    "Trajectory": ".trajectory",
    "YAW_SCHEMA": ".calibration",
    "YawCalibration": ".calibration",
    "as_calibrations": ".calibration",
    "check_layout": ".calibration",
    "effective_cpi": ".calibration",
    "layout_of": ".calibration",
    "load_checked": ".calibration",
})

if TYPE_CHECKING:  # what the names are, for type checkers and editors
    from .base import Estimate, Result
    from .calibration import (
        CPI_SCHEMA,
        YAW_SCHEMA,
        Calibration,
        CpiCalibration,
        SensorResult,
        SeriesResult,
        YawCalibration,
        as_calibrations,
        check_layout,
        effective_cpi,
        layout_of,
        load_checked,
    )
    from .trajectory import TRAJECTORY_SCHEMA, Trajectory

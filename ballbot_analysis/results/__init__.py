"""Typed results and the protocol they follow (:mod:`.base`); the calibrations live here
because the reconstruction, below the calibration estimators, reads them."""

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

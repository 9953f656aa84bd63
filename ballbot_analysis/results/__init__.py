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

__all__ = ["CPI_SCHEMA", "YAW_SCHEMA", "Calibration", "CpiCalibration", "Estimate", "Result",
           "SensorResult", "SeriesResult", "YawCalibration", "as_calibrations", "check_layout",
           "effective_cpi", "layout_of", "load_checked"]

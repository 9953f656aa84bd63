"""Typed results shared across the stages (those the lower layers need to read)."""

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

__all__ = ["CPI_SCHEMA", "YAW_SCHEMA", "Calibration", "CpiCalibration", "SensorResult",
           "SeriesResult", "YawCalibration", "as_calibrations", "check_layout",
           "effective_cpi", "layout_of", "load_checked"]

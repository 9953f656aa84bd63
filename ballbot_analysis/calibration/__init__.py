"""Mouse-sensor calibration: rolling-axis CPI and yaw-axis scales.

The estimators (:class:`CpiCalibrator`, :class:`YawCalibrator`) live here; their
results (:class:`CpiCalibration`, :class:`YawCalibration`) in
:mod:`ballbot_analysis.results`, re-exported here.
"""

from ..results.calibration import (
    CPI_SCHEMA,
    YAW_SCHEMA,
    Calibration,
    CpiCalibration,
    YawCalibration,
    check_layout,
    effective_cpi,
    layout_of,
    load_checked,
)
from .cpi import CpiCalibrator, analyse_series, l1_shares, pinv_sensitivity, turning_points
from .yaw import YawCalibrator

__all__ = ["CPI_SCHEMA", "YAW_SCHEMA", "Calibration", "CpiCalibration", "CpiCalibrator",
           "YawCalibration", "YawCalibrator", "analyse_series", "check_layout",
           "effective_cpi", "l1_shares", "layout_of", "load_checked", "pinv_sensitivity",
           "turning_points"]

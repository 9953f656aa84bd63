"""Mouse-sensor calibration: rolling-axis CPI and yaw-axis scales.

The estimators (:class:`CpiCalibrator`, :class:`YawCalibrator`) live here; their
results (:class:`CpiCalibration`, :class:`YawCalibration`) in
:mod:`ballbot_analysis.results`, re-exported here.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import attach

__all__ = [
    "CPI_SCHEMA",
    "YAW_SCHEMA",
    "Calibration",
    "CpiCalibration",
    "CpiCalibrator",
    "YawCalibration",
    "YawCalibrator",
    "analyse_series",
    "check_layout",
    "effective_cpi",
    "l1_shares",
    "layout_of",
    "load_checked",
    "pinv_sensitivity",
    "turning_points",
]

__getattr__, __dir__ = attach(__name__, {
    "CPI_SCHEMA": "..results.calibration",
    "Calibration": "..results.calibration",
    "CpiCalibration": "..results.calibration",
    "CpiCalibrator": ".cpi",
    "YAW_SCHEMA": "..results.calibration",
    "YawCalibration": "..results.calibration",
    "YawCalibrator": ".yaw",
    "analyse_series": ".cpi",
    "check_layout": "..results.calibration",
    "effective_cpi": "..results.calibration",
    "l1_shares": ".cpi",
    "layout_of": "..results.calibration",
    "load_checked": "..results.calibration",
    "pinv_sensitivity": ".cpi",
    "turning_points": ".cpi",
})

if TYPE_CHECKING:  # what the names are, for type checkers and editors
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

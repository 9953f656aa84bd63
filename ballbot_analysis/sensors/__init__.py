"""Sensor models: IMU, optical mouse sensors, omniwheel encoders.

Each model is used twice: by the simulator to make readings from the true state,
and by the analysis (``sensor_matrix``) to turn readings back into ball rotation.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import attach

__all__ = [
    "INCH",
    "EncoderArray",
    "ImuModel",
    "MouseArray",
    "odometry_from_profile",
    "sensor_matrix",
]

__getattr__, __dir__ = attach(__name__, {
    "EncoderArray": ".encoders",
    "INCH": ".mouse",
    "ImuModel": ".imu",
    "MouseArray": ".mouse",
    "odometry_from_profile": ".odometry",
    "sensor_matrix": ".mouse",
})

if TYPE_CHECKING:  # what the names are, for type checkers and editors
    from .encoders import EncoderArray
    from .imu import ImuModel
    from .mouse import INCH, MouseArray, sensor_matrix
    from .odometry import odometry_from_profile

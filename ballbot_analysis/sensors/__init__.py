"""Sensor models: IMU, optical mouse sensors, omniwheel encoders.

Each model is used twice: by the simulator to make readings from the true state,
and by the analysis (``sensor_matrix``) to turn readings back into ball rotation.
"""

from .encoders import EncoderArray
from .imu import ImuModel
from .mouse import INCH, MouseArray, sensor_matrix
from .odometry import odometry_from_profile

__all__ = ["INCH", "EncoderArray", "ImuModel", "MouseArray", "odometry_from_profile",
           "sensor_matrix"]

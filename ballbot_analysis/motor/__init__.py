"""Drives: torque allocation and limits.

- :class:`StatorArray` — the spherical induction motor's stators.
- :class:`OmniwheelDrive` — omniwheels on the ball (Atlas-platform Jacobian).
- :func:`drive_from_profile` — the drive a robot profile describes.
"""

from .omniwheel import OmniwheelDrive
from .stators import StatorArray, drive_from_profile

__all__ = ["OmniwheelDrive", "StatorArray", "drive_from_profile"]

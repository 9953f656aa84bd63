"""Drives: torque allocation and limits.

- :class:`StatorArray` — the spherical induction motor's stators.
- :class:`OmniwheelDrive` — omniwheels on the ball (Atlas-platform Jacobian).
- :func:`drive_from_profile` — the drive a robot profile describes.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import attach

__all__ = [
    "OmniwheelDrive", "StatorArray", "drive_from_profile",
]

__getattr__, __dir__ = attach(__name__, {
    "OmniwheelDrive": ".omniwheel",
    "StatorArray": ".stators",
    "drive_from_profile": ".stators",
})

if TYPE_CHECKING:  # what the names are, for type checkers and editors
    from .omniwheel import OmniwheelDrive
    from .stators import StatorArray, drive_from_profile

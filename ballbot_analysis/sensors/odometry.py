"""Odometry of a profile: mouse sensors or wheel encoders, behind one interface."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..motor import OmniwheelDrive, drive_from_profile
from .encoders import EncoderArray
from .mouse import MouseArray

if TYPE_CHECKING:
    from ..profiles import Profile


def odometry_from_profile(profile: Profile, rng: np.random.Generator, batch: int,
                          cpi_true: np.ndarray | None = None) -> MouseArray | EncoderArray:
    """The simulated odometry a profile describes: mouse sensors or wheel encoders, for a batch of
    robots."""
    if profile.odometry.type == "mouse":
        return MouseArray.from_profile(profile, rng, batch, cpi_true)
    drive = drive_from_profile(profile)
    if not isinstance(drive, OmniwheelDrive):
        raise ValueError(f"robot profile {profile.name}: encoder odometry needs an omniwheel "
                         "drive (key 'drive.type' = 'omniwheel')")
    return EncoderArray(drive, profile.odometry.ticks_per_rev)

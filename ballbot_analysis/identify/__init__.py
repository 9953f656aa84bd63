"""Parameter identification of the planar model (MODEL.md §8) — work in progress.

Building blocks that exist and are tested: per-plane signals from a canonical log
(:mod:`.data`), the momentum-form equation error (:mod:`.equation_error`), vectorised
N-step prediction (:mod:`.prediction`) and multiple shooting with segment states and a
cluster-robust covariance (:mod:`.shooting`). ``PlanarIdentifier`` wraps them (per
plane, combined, physical parameters, physics check, held-out validation). Not yet
built: bootstrap intervals with a coverage test, friction, the ``ballbot identify``
command, and the speed the issue asks for (see the open issue).
"""

from .data import PlaneData, plane_data
from .equation_error import equation_error
from .identifier import IdentificationResult, PlanarIdentifier
from .shooting import ShootingFit, fit, segments

__all__ = [
           "IdentificationResult",
           "PlanarIdentifier",
           "PlaneData",
           "ShootingFit",
           "equation_error",
           "fit",
           "plane_data",
           "segments",
]

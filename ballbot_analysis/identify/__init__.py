"""Parameter identification of the planar model.

Per-plane signals from a canonical log (:mod:`.data`), the momentum-form equation error
(:mod:`.equation_error`), vectorised prediction over short windows (:mod:`.prediction`),
multiple shooting by variable projection with bootstrap-over-segments intervals
(:mod:`.shooting`). ``PlanarIdentifier`` wraps them: per plane and combined, optional
viscous and Coulomb friction, physical parameters, the ε/β check, held-out validation
and a condition-number warning.
"""

from .data import PlaneData, plane_data
from .equation_error import equation_error
from .identifier import IdentificationResult, PlanarIdentifier
from .momentum import estimate_force
from .shooting import ShootingFit, fit, segments

__all__ = [
           "IdentificationResult",
           "PlanarIdentifier",
           "PlaneData",
           "ShootingFit",
           "equation_error",
           "estimate_force",
           "fit",
           "plane_data",
           "segments",
]

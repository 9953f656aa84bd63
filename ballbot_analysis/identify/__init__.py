"""Parameter identification of the planar model.

Per-plane signals from a canonical log (:mod:`.data`), the momentum-form equation error
(:mod:`.equation`), vectorised prediction over short windows (:mod:`.prediction`),
multiple shooting by variable projection with bootstrap-over-segments intervals
(:mod:`.shooting`). ``PlanarIdentifier`` wraps them: per plane and combined, optional
viscous and Coulomb friction, physical parameters, the ε/β check, held-out validation
and a condition-number warning.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import attach

__all__ = [
    "IdentificationResult", "PlanarIdentifier", "PlaneData", "ShootingFit",
    "equation_error", "estimate_force", "fit", "plane_data", "segments",
]

__getattr__, __dir__ = attach(__name__, {
    "IdentificationResult": ".identifier",
    "PlanarIdentifier": ".identifier",
    "PlaneData": ".data",
    "ShootingFit": ".shooting",
    "equation_error": ".equation",
    "estimate_force": ".momentum",
    "fit": ".shooting",
    "plane_data": ".data",
    "segments": ".shooting",
})

if TYPE_CHECKING:  # what the names are, for type checkers and editors
    from .data import PlaneData, plane_data
    from .equation import equation_error
    from .identifier import IdentificationResult, PlanarIdentifier
    from .momentum import estimate_force
    from .shooting import ShootingFit, fit, segments

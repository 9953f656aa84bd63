"""The planar ballbot model and its linearisations (torque input and acceleration input)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import attach

__all__ = [
    "Lumped", "PlanarParams", "accelerations", "accelerations_lumped", "body_from_lumped",
    "computed_torque", "controllability_matrix", "discretize", "energy", "is_controllable",
    "linearize", "mass_matrix", "poles", "reduced_linear", "rk4_step",
]

__getattr__, __dir__ = attach(__name__, {
    "Lumped": ".planar",
    "PlanarParams": ".planar",
    "accelerations": ".planar",
    "accelerations_lumped": ".planar",
    "body_from_lumped": ".planar",
    "computed_torque": ".planar",
    "controllability_matrix": ".linear",
    "discretize": ".linear",
    "energy": ".planar",
    "is_controllable": ".linear",
    "linearize": ".linear",
    "mass_matrix": ".planar",
    "poles": ".linear",
    "reduced_linear": ".linear",
    "rk4_step": ".planar",
})

if TYPE_CHECKING:  # what the names are, for type checkers and editors
    from .linear import (
        controllability_matrix,
        discretize,
        is_controllable,
        linearize,
        poles,
        reduced_linear,
    )
    from .planar import (
        Lumped,
        PlanarParams,
        accelerations,
        accelerations_lumped,
        body_from_lumped,
        computed_torque,
        energy,
        mass_matrix,
        rk4_step,
    )

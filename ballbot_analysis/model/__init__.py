"""The planar ballbot model and its linearisations (torque input and acceleration input)."""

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

__all__ = [
    "Lumped",
    "PlanarParams",
    "accelerations",
    "accelerations_lumped",
    "body_from_lumped",
    "computed_torque",
    "controllability_matrix",
    "discretize",
    "energy",
    "is_controllable",
    "linearize",
    "mass_matrix",
    "poles",
    "reduced_linear",
    "rk4_step",
]

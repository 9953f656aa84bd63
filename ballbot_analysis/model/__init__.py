"""The planar ballbot model (MODEL.md §2) and its linearisation (§2.1, §3.1)."""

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

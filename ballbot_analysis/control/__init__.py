"""Controllers: LQR designs, cascaded PID, and the runtime control law."""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import attach

__all__ = [
    "CascadeGains", "ControlLaw", "LqrDesign", "Measurement", "MinJerkPlan", "Reference",
    "cascade_closed_loop", "cascade_poles", "control_law_from_profile", "design_lqr",
    "design_lqr_reduced", "is_stable", "lqr_gain", "plan_point_to_point",
]

__getattr__, __dir__ = attach(__name__, {
    "CascadeGains": ".cascade",
    "ControlLaw": ".runtime",
    "LqrDesign": ".lqr",
    "Measurement": ".runtime",
    "MinJerkPlan": ".planning",
    "Reference": ".runtime",
    "cascade_closed_loop": ".cascade",
    "cascade_poles": ".cascade",
    "control_law_from_profile": ".runtime",
    "design_lqr": ".lqr",
    "design_lqr_reduced": ".lqr",
    "is_stable": ".cascade",
    "lqr_gain": ".lqr",
    "plan_point_to_point": ".planning",
})

if TYPE_CHECKING:  # what the names are, for type checkers and editors
    from .cascade import CascadeGains, cascade_closed_loop, cascade_poles, is_stable
    from .lqr import LqrDesign, design_lqr, design_lqr_reduced, lqr_gain
    from .planning import MinJerkPlan, plan_point_to_point
    from .runtime import ControlLaw, Measurement, Reference, control_law_from_profile

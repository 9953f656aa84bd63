"""Controllers: LQR designs, cascaded PID, and the runtime control law."""

from .cascade import CascadeGains, cascade_closed_loop, cascade_poles, is_stable
from .lqr import LqrDesign, design_lqr, design_lqr_reduced, lqr_gain
from .planning import MinJerkPlan, plan_point_to_point
from .runtime import ControlLaw, Measurement, Reference, control_law_from_profile

__all__ = [
    "CascadeGains",
    "ControlLaw",
    "LqrDesign",
    "Measurement",
    "MinJerkPlan",
    "Reference",
    "cascade_closed_loop",
    "cascade_poles",
    "control_law_from_profile",
    "design_lqr",
    "design_lqr_reduced",
    "is_stable",
    "lqr_gain",
    "plan_point_to_point",
]

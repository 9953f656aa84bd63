"""Model validation: the linear and nonlinear planar models against a 3-D rigid-body
model of the same robot in MuJoCo (the ``mujoco`` extra).

- :func:`mjcf`: the MJCF text of a profile's robot (``ballbot validate-model
  --export-mjcf`` writes it, to open in MuJoCo's viewer);
- :class:`MujocoPlant`: that model stepped with the drive torque held per control tick,
  read back as the planar models' states;
- :func:`compare`: the open-loop scenarios through the three models, with the lean
  errors where the nonlinear planar lean crosses 5°, 10° and 45°;
- :func:`validate_model`: that and the closed loop (each controller balancing, after a
  push, following a move, planar beside 3-D), saved as ``validation.json`` and
  ``validation.html`` by :meth:`Validation.save`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import attach

__all__ = [
    "CROSSINGS", "MujocoPlant", "PlanarState", "Scenario", "Validation", "compare", "mjcf",
    "scenarios", "validate_model",
]

__getattr__, __dir__ = attach(__name__, {
    "CROSSINGS": ".openloop",
    "MujocoPlant": ".plant",
    "PlanarState": ".plant",
    "Scenario": ".openloop",
    "Validation": ".run",
    "compare": ".openloop",
    "mjcf": ".mjcf_model",
    "scenarios": ".openloop",
    "validate_model": ".run",
})

if TYPE_CHECKING:  # what the names are, for type checkers and editors
    from .mjcf_model import mjcf
    from .openloop import CROSSINGS, Scenario, compare, scenarios
    from .plant import MujocoPlant, PlanarState
    from .run import Validation, validate_model

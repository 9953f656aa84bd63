"""Parameter identification of the planar model (MODEL.md §8) — work in progress.

Building blocks that exist and are tested: per-plane signals from a canonical log
(:mod:`.data`), the momentum-form equation error (:mod:`.equation_error`), vectorised
N-step prediction (:mod:`.prediction`) and multiple shooting with segment states and a
cluster-robust covariance (:mod:`.shooting`). Not yet built: the ``PlanarIdentifier``
estimator, bootstrap intervals with a coverage test, derived physical parameters,
held-out validation, the ``ballbot identify`` command (see the open issue).
"""

from .data import PlaneData, plane_data
from .equation_error import equation_error
from .shooting import ShootingFit, fit, segments

__all__ = ["PlaneData", "ShootingFit", "equation_error", "fit", "plane_data", "segments"]

"""Controller gain tuning by Bayesian optimisation against the plant simulator.

- :class:`BayesOpt`: a Gaussian-process optimiser (Matérn kernel, expected improvement,
  bounds that widen when the optimum sits on one) with ``ask`` / ``tell``;
- :class:`CostConfig`, :func:`trial_cost`, :func:`log_cost`: the cost of a trial,
  simulated or logged;
- :func:`tune`: the optimiser over short noisy trials in the batch simulator.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import attach

__all__ = [
    "CONTROLLERS",
    "SCHEMA",
    "BayesOpt",
    "CostConfig",
    "Tuning",
    "evaluate",
    "log_cost",
    "loop_analysis",
    "search_space",
    "trial_cost",
    "tune",
]

__getattr__, __dir__ = attach(__name__, {
    "BayesOpt": ".bayesopt",
    "CONTROLLERS": ".tuner",
    "CostConfig": ".cost",
    "SCHEMA": ".tuner",
    "Tuning": ".tuner",
    "evaluate": ".tuner",
    "log_cost": ".cost",
    "loop_analysis": ".tuner",
    "search_space": ".tuner",
    "trial_cost": ".cost",
    "tune": ".tuner",
})

if TYPE_CHECKING:  # what the names are, for type checkers and editors
    from .bayesopt import BayesOpt
    from .cost import CostConfig, log_cost, trial_cost
    from .tuner import CONTROLLERS, SCHEMA, Tuning, evaluate, loop_analysis, search_space, tune

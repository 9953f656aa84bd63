"""Controller gain tuning by Bayesian optimisation against the plant simulator.

- :class:`BayesOpt`: a Gaussian-process optimiser (Matérn kernel, expected improvement,
  bounds that widen when the optimum sits on one) with ``ask`` / ``tell``;
- :class:`CostConfig`, :func:`trial_cost`, :func:`log_cost`: the cost of a trial,
  simulated or logged;
- :func:`tune`: the optimiser over short noisy trials in the batch simulator.
"""

from .bayesopt import BayesOpt
from .cost import CostConfig, log_cost, trial_cost
from .tuner import CONTROLLERS, SCHEMA, Tuning, evaluate, loop_analysis, search_space, tune

__all__ = ["CONTROLLERS", "SCHEMA", "BayesOpt", "CostConfig", "Tuning", "evaluate",
           "log_cost", "loop_analysis", "search_space", "trial_cost", "tune"]

"""Closed-loop plant simulator producing canonical logs with ground truth.

>>> from ballbot_analysis import sim
>>> log = sim.simulate("station-keeping", "simbot", seed=1, duration=2)
>>> round(float(log["t"].iloc[-1]), 3), "true_x" in log.columns
(2.0, True)
>>> from ballbot_analysis.model import PlanarParams
>>> from ballbot_analysis import profiles
>>> base = PlanarParams.from_profile(profiles.load("simbot"))
>>> batch = sim.simulate_batch("balancing", "simbot", seed=1, duration=1,
...                            params=[base, base.scaled(m_b=1.2)])
>>> batch.lean.shape[0], bool(batch.fallen.any())
(2, False)
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import attach

__all__ = [
    "SCENARIOS",
    "BatchResult",
    "Push",
    "simulate",
    "simulate_batch",
    "true_params",
]

__getattr__, __dir__ = attach(__name__, {
    "BatchResult": ".simulator",
    "Push": ".scenarios",
    "SCENARIOS": ".scenarios",
    "simulate": ".simulator",
    "simulate_batch": ".simulator",
    "true_params": ".simulator",
})

if TYPE_CHECKING:  # what the names are, for type checkers and editors
    from .scenarios import SCENARIOS, Push
    from .simulator import BatchResult, simulate, simulate_batch, true_params

"""The command-to-effect delay of the actuation, from the shooting fit's cost.

A robot whose controller runs on a computer and whose motors are driven by a
microcontroller acts on each command a little later than the log records it. With a
delay of ``n + f`` ticks (``0 <= f < 1``) the torque held over tick ``k`` is, to first
order, ``(1 - f) T[k - n] + f T[k - n - 1]``. The constants are fitted at every whole
number of ticks from 0 to ``MAX_TICKS`` on the same segments (the first ``MAX_TICKS + 1``
ticks of each log left out for all of them, so every candidate sees the same data);
the delay is the minimum of the summed segment costs, refined by a parabola through it
and its neighbours. Its interval comes from a bootstrap over the same segments (drawn
within each log): each replicate re-weights the per-segment costs and takes its own
minimum.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from ..errors import FitError
from .data import PlaneData
from .shooting import stratified_weights

MAX_TICKS = 8
REPLICATES = 400


def shifted(d: PlaneData, ticks: float, lead: int = MAX_TICKS + 1,
            prepared: bool = False) -> PlaneData:
    """``d`` with its torque acting ``ticks`` later (see the module); the first ``lead``
    ticks and those whose delayed torque falls in a gap are not usable. ``prepared``:
    ``d`` comes from :func:`common`, whose mask already leaves out every candidate's
    gaps (shifting that mask again would drop more ticks for the longer delays, and the
    candidates would no longer fit the same segments)."""
    n = int(np.floor(ticks))
    f = ticks - n
    ok = d.usable()

    def late(v: np.ndarray, by: int, fill: float) -> np.ndarray:
        return np.r_[np.full(by, fill), v[:v.size - by]] if by else v

    torque = late(d.torque, n, 0.0)
    valid = ok.copy() if prepared else ok & late(ok, n, False)
    if f > 0:
        torque = (1 - f) * torque + f * late(d.torque, n + 1, 0.0)
        if not prepared:
            valid &= late(ok, n + 1, False)
    valid[:lead] = False
    return replace(d, torque=np.asarray(torque, float), valid=valid)


def _refined_minimum(cost: np.ndarray) -> np.ndarray:
    """Per row of ``cost`` (..., G) over the grid 0..G-1: the parabola's vertex through
    the smallest value and its neighbours (the end of the grid when it is smallest)."""
    cost = np.atleast_2d(cost)
    G = cost.shape[-1]
    i = np.argmin(cost, axis=-1)
    j = np.clip(i, 1, G - 2)
    r = np.arange(cost.shape[0])
    c0, c1, c2 = cost[r, j - 1], cost[r, j], cost[r, j + 1]
    curv = c0 - 2 * c1 + c2
    with np.errstate(all="ignore"):
        step = np.where(np.isfinite(curv) & (curv > 0), 0.5 * (c0 - c2) / curv, 0.0)
    return np.clip(j + np.clip(step, -1.0, 1.0), 0.0, G - 1.0)


@dataclass(frozen=True)
class DelayScan:
    """One plane's delay in ticks: the estimate and its bootstrap replicates."""

    ticks: float
    replicates: np.ndarray


def common(data: list[PlaneData]) -> list[PlaneData]:
    """``data`` usable only where every candidate delay is: the candidates then fit the
    same segments."""
    out = []
    for d in data:
        ok = np.logical_and.reduce([shifted(d, g).usable() for g in range(MAX_TICKS + 1)])
        out.append(replace(d, valid=ok))
    return out


def scan(data: list[PlaneData], segment_costs: Callable[[list[PlaneData]], np.ndarray],
         logs_of_segments: np.ndarray, seed: int) -> DelayScan:
    """Fit every whole-tick delay (``segment_costs(data)``: the per-segment costs of a
    fit to these data; ``data`` from :func:`common`, so every candidate has the same
    segments), then take the refined minimum and its bootstrap over segments."""
    costs = np.array([segment_costs([shifted(d, g, prepared=True) for d in data])
                      for g in range(MAX_TICKS + 1)]).T          # (segments, candidates)
    # a candidate whose fit fails is out; a segment whose prediction overflows under a
    # remaining candidate cannot rank them, so it is left out of every candidate's sum
    alive = np.isfinite(costs).any(axis=0)
    finite = np.isfinite(costs[:, alive]).all(axis=1)
    if not finite.any():
        raise FitError(
            "the delay scan failed: under every delay from 0 to "
            f"{MAX_TICKS} ticks the predictions overflow (the model does not explain these "
            "logs; fit without the delay scan to see its residuals)")
    costs = costs[finite]
    logs_of_segments = np.asarray(logs_of_segments)[finite]
    W = stratified_weights(logs_of_segments, REPLICATES, np.random.default_rng(seed))
    # the replicates sum the live candidates' costs (a weight of 0 times a dead one's
    # inf would be NaN); a dead candidate is inf in every replicate
    boot = np.where(alive, W @ np.where(alive, costs, 0.0), np.inf)
    return DelayScan(float(_refined_minimum(np.where(alive, costs.sum(axis=0), np.inf))[0]),
                     _refined_minimum(boot))

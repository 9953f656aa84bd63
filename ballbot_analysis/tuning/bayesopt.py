"""Bayesian optimisation of a few positive parameters (controller gains).

A Gaussian process (scikit-learn's ``GaussianProcessRegressor``, a Matérn 5/2 kernel
with one length scale per parameter, plus a white-noise term) models the log of the
cost over the parameters' logarithms, scaled to the unit cube of the current bounds.
The next point maximises the expected improvement over the best observed cost, among
random candidates and perturbations of the best point. When the best point sits on a
bound (within 2 % of the cube's side), that bound is widened by half the range's
logarithm, as the source widened its bounds whenever the optimum converged to one.
Everything random comes from one seed: the same seed and costs give the same points.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import ConfigError


def valid_cost(cost: object) -> bool:
    """A cost the optimiser can take: a positive finite number (the process models
    log(cost))."""
    return (isinstance(cost, int | float | np.floating) and not isinstance(cost, bool)
            and math.isfinite(cost) and bool(cost > 0))


EDGE = 0.02          # the best point is on a bound within this share of the range
N_CANDIDATES = 2048  # random candidates for the acquisition's maximum
N_LOCAL = 256        # perturbations of the best point among them


@dataclass
class BayesOpt:
    """The optimiser's state: names, bounds (widened as it goes), the seed, and the
    history of (parameters, cost). :meth:`ask` proposes, :meth:`tell` records."""

    names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    seed: int = 0
    n_init: int = 0
    history: list[dict[str, Any]] = field(default_factory=list)
    widened: list[dict[str, Any]] = field(default_factory=list)
    start: dict[str, float] | None = None

    def __post_init__(self) -> None:
        self.lower = np.asarray(self.lower, float)
        self.upper = np.asarray(self.upper, float)
        if self.lower.shape != (len(self.names),) or self.upper.shape != self.lower.shape:
            raise ConfigError(f"bounds: expected {len(self.names)} lower and upper values")
        bad = [n for n, lo, hi in zip(self.names, self.lower, self.upper, strict=True)
               if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo < hi)]
        if bad:
            raise ConfigError(f"bounds of {', '.join(bad)}: expected 0 < lower < upper, "
                              "finite")
        if self.n_init <= 0:
            self.n_init = max(4, 2 * len(self.names))
        if not isinstance(self.seed, int | np.integer) or self.seed < 0:
            raise ConfigError(f"seed: expected an integer >= 0, found {self.seed!r}")

    # -- scaling
    def _to_unit(self, x: np.ndarray) -> np.ndarray:
        lo, hi = np.log(self.lower), np.log(self.upper)
        return (np.log(x) - lo) / (hi - lo)

    def _from_unit(self, u: np.ndarray) -> np.ndarray:
        lo, hi = np.log(self.lower), np.log(self.upper)
        return np.exp(lo + np.clip(u, 0.0, 1.0) * (hi - lo))

    def _rng(self) -> np.random.Generator:
        return np.random.default_rng([self.seed, len(self.history)])

    # -- the loop
    def ask(self) -> dict[str, float]:
        """The next parameters to try."""
        n = len(self.history)
        if n == 0 and self.start is not None:
            x = np.array([self.start[k] for k in self.names], float)
            return dict(zip(self.names, np.clip(x, self.lower, self.upper).tolist(),
                            strict=True))
        if n < self.n_init:
            from scipy.stats import qmc

            u = qmc.LatinHypercube(d=len(self.names), seed=self.seed).random(self.n_init)
            return dict(zip(self.names, self._from_unit(u[n]).tolist(), strict=True))
        u = self._next_unit()
        return dict(zip(self.names, self._from_unit(u).tolist(), strict=True))

    def tell(self, params: dict[str, float], cost: float) -> None:
        """Record the cost of ``params`` (the history keeps every evaluation)."""
        x = np.array([params[k] for k in self.names], float)
        if not valid_cost(cost):
            raise ConfigError(f"cost of {params}: expected a positive finite number, found "
                              f"{cost}")
        self.history.append({"params": dict(zip(self.names, x.tolist(), strict=True)),
                             "cost": float(cost)})
        self._widen()

    def best(self) -> dict[str, Any]:
        """The evaluation with the lowest cost."""
        if not self.history:
            raise ConfigError("the optimiser has no evaluations yet")
        return min(self.history, key=lambda h: h["cost"])

    def _xy(self) -> tuple[np.ndarray, np.ndarray]:
        X = np.array([[h["params"][k] for k in self.names] for h in self.history])
        y = np.log(np.array([h["cost"] for h in self.history]))
        return X, y

    def model(self) -> Any:
        """The Gaussian process fitted to the history (unit-cube inputs, log cost)."""
        from sklearn.gaussian_process import GaussianProcessRegressor
        from sklearn.gaussian_process.kernels import ConstantKernel, Matern, WhiteKernel

        X, y = self._xy()
        d = len(self.names)
        kernel = (ConstantKernel(1.0, (1e-3, 1e3))
                  * Matern(length_scale=np.full(d, 0.3), length_scale_bounds=(1e-2, 1e1),
                           nu=2.5)
                  + WhiteKernel(1e-3, (1e-8, 1e0)))
        gp = GaussianProcessRegressor(kernel, normalize_y=True, n_restarts_optimizer=3,
                                      random_state=self.seed)
        import warnings

        with warnings.catch_warnings():  # a length scale at its bound is not an error
            warnings.simplefilter("ignore")
            gp.fit(self._to_unit(X), y)
        return gp

    def predict(self, params: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The model's mean and standard deviation of the log cost at ``params`` (n, d)."""
        gp = self.model()
        mu, sd = gp.predict(self._to_unit(np.asarray(params, float)), return_std=True)
        return np.asarray(mu), np.asarray(sd)

    def _next_unit(self) -> np.ndarray:
        from scipy.stats import norm

        gp = self.model()
        X, y = self._xy()
        rng = self._rng()
        d = len(self.names)
        best_u = self._to_unit(X[int(np.argmin(y))])
        cand = np.vstack([rng.uniform(size=(N_CANDIDATES, d)),
                          np.clip(best_u + rng.normal(0, 0.05, (N_LOCAL, d)), 0, 1)])
        mu, sd = gp.predict(cand, return_std=True)
        imp = y.min() - mu - 0.01
        z = imp / np.maximum(sd, 1e-12)
        ei = imp * norm.cdf(z) + sd * norm.pdf(z)
        return np.asarray(cand[int(np.argmax(ei))])

    def _widen(self) -> None:
        u = self._to_unit(np.array([self.best()["params"][k] for k in self.names]))
        for j, name in enumerate(self.names):
            span = np.log(self.upper[j]) - np.log(self.lower[j])
            side = "lower" if u[j] <= EDGE else ("upper" if u[j] >= 1 - EDGE else None)
            if side is None:
                continue
            factor = float(np.exp(0.5 * span))
            if side == "lower":
                self.lower[j] /= factor
            else:
                self.upper[j] *= factor
            self.widened.append({"after": len(self.history), "param": name, "side": side,
                                 "lower": float(self.lower[j]), "upper": float(self.upper[j])})

    # -- state
    def to_dict(self) -> dict[str, Any]:
        """The state as JSON-ready data (:meth:`from_dict` reads it back)."""
        return {"names": list(self.names), "lower": self.lower.tolist(),
                "upper": self.upper.tolist(), "seed": self.seed, "n_init": self.n_init,
                "start": self.start, "history": self.history, "widened": self.widened}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> BayesOpt:
        """The optimiser of a :meth:`to_dict` state (ConfigError if malformed)."""
        try:
            opt = cls(tuple(d["names"]), np.asarray(d["lower"]), np.asarray(d["upper"]),
                      int(d["seed"]), int(d["n_init"]), list(d["history"]),
                      list(d["widened"]), d.get("start"))
        except (KeyError, TypeError, ValueError) as err:
            raise ConfigError(f"optimiser state: malformed ({err})") from err
        lo, hi = opt.lower, opt.upper
        if lo.shape != (len(opt.names),) or hi.shape != lo.shape or not (
                np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(lo < hi)):
            raise ConfigError("optimiser state: key 'lower'/'upper': expected finite bounds, "
                              f"lower below upper, one per parameter ({len(opt.names)})")
        for i, h in enumerate(opt.history):
            where = f"optimiser state: key 'history[{i}]'"
            cost = h.get("cost") if isinstance(h, dict) else None
            if not valid_cost(cost):
                raise ConfigError(f"{where}.cost: expected a positive finite cost, found "
                                  f"{cost!r} (a cost is never NaN, infinite, zero or "
                                  "negative; re-tell that trial)")
            params = h.get("params")
            if not isinstance(params, dict) or set(params) != set(opt.names) or not all(
                    isinstance(v, int | float) and not isinstance(v, bool)
                    and math.isfinite(v) for v in params.values()):
                raise ConfigError(f"{where}.params: expected a finite value of each of "
                                  f"{', '.join(opt.names)}, found {params!r}")
        return opt

"""Tune a controller's gains against the plant simulator by Bayesian optimisation.

Each evaluation runs a gain set's short noisy trials (``CostConfig.runs`` of
``CostConfig.duration`` s, balancing from a small lean, or with a push) in one call of
the batch simulator, on the profile's plant or an identified one, and scores them
(:mod:`.cost`). All candidates see the same noise (common random numbers), so their
costs differ by the gains, not by luck; the best and the profile's own gains are then
scored again on held-out seeds.

- ``pid``: ``kp``, ``ki``, ``kd`` (and with pushes the station keeping's ``kp_s``,
  ``kd_s``), bounds from a third to three times the profile's (``ki`` 1-500 when the
  profile's is 0);
- ``lqr``: the state weights ``q_theta``, ``q_phi``, ``q_dtheta``, ``q_dphi`` (``r``
  fixed: scaling Q and R together gives the same gain), bounds from a hundredth to a
  hundred times the profile's.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..control.cascade import CascadeGains, cascade_closed_loop
from ..control.lqr import design_lqr
from ..errors import ConfigError
from ..model import PlanarParams, discretize, linearize
from .bayesopt import BayesOpt
from .cost import CostConfig, trial_cost

if TYPE_CHECKING:
    from ..profiles import Profile

#: the ``schema`` of a tuning result file
SCHEMA = "ballbot.tuning/1"
#: the controllers the tuner tunes
CONTROLLERS = ("pid", "lqr")
HELD_OUT = 1_000_003  # added to the seed for the held-out trials
PID_NAMES = ("kp", "ki", "kd")
STATION_NAMES = ("kp_s", "kd_s")
LQR_NAMES = ("q_theta", "q_phi", "q_dtheta", "q_dphi")


def search_space(profile: Profile, controller: str, cfg: CostConfig
                 ) -> tuple[tuple[str, ...], dict[str, float], np.ndarray, np.ndarray]:
    """(names, the profile's values, lower and upper bounds) of what is tuned."""
    c = profile.controller
    if controller == "pid":
        if c.command_gains:
            raise ConfigError(f"{profile.name}: controller.gain_unit = 'command': tune gains "
                              "in N·m (set the profile's gains in N·m first)")
        base = {"kp": c.pid.kp, "ki": c.pid.ki, "kd": c.pid.kd}
        if cfg.pushes:
            base.update(kp_s=c.station.kp, kd_s=c.station.kd)
    elif controller == "lqr":
        q = np.diag(c.lqr.q_matrix())
        base = dict(zip(LQR_NAMES, q.tolist(), strict=True))
    else:
        raise ConfigError(f"controller: expected "
                          f"{' or '.join(CONTROLLERS)}, found {controller!r}")
    names = tuple(base)
    lo, hi = [], []
    for k in names:
        v = float(base[k])
        if controller == "lqr":
            lo.append(v / 100 if v > 0 else 1e-3)
            hi.append(v * 100 if v > 0 else 1e3)
        elif v > 0:
            lo.append(v / 3)
            hi.append(v * 3)
        else:
            lo.append(1.0 if k == "ki" else 1e-3)
            hi.append(500.0 if k == "ki" else 1.0)
            base[k] = lo[-1]
    return names, base, np.array(lo), np.array(hi)


def _with_lqr(profile: Profile, q: dict[str, float]) -> Profile:
    c = profile.controller
    lqr = c.lqr.model_copy(update={"q": [float(q[k]) for k in LQR_NAMES]})
    return profile.model_copy(update={"controller": c.model_copy(update={"lqr": lqr})})


def evaluate(profile: Profile, controller: str, sets: list[dict[str, float]],
             cfg: CostConfig, seed: int, plant: PlanarParams | None = None) -> np.ndarray:
    """The mean trial cost of each gain set: one batch simulation of its ``cfg.runs``
    trials per set, every set with ``seed`` (the same noise for every set: their costs
    differ by the gains)."""
    from .. import sim
    from ..sim.plant import DPX, DPY, POS, PX, PY

    plant = plant or PlanarParams.from_profile(profile)
    opts: dict[str, Any] = {}
    scenario = "balancing"
    if cfg.pushes:
        scenario = "station-keeping"
        opts["pushes"] = [{"t": 1.0, "duration": 0.5, "force": cfg.push_force,
                           "direction_deg": 30.0, "height": plant.l_b}]
    else:
        opts["initial_lean_deg"] = cfg.initial_lean_deg

    def score(res: Any, n: int) -> np.ndarray:
        state, tau = res.signals["state"], res.signals["tau"]
        out = np.empty(n)
        for i in range(n):
            s = state[i]
            dist = np.hypot(s[:, POS.start], s[:, POS.start + 1])
            torque = np.column_stack([tau[i][:, 1], -tau[i][:, 0]])
            out[i] = trial_cost(s[:, [PX, PY]], s[:, [DPX, DPY]], torque, dist,
                                bool(res.fallen[i]), cfg)
        return out

    runs = cfg.runs
    costs = []
    for g in sets:  # one batch per set, all with the seed: every set sees the same noise
        kw: dict[str, Any] = ({"gains": [g] * runs} if controller == "pid" else {})
        prof = profile if controller == "pid" else _with_lqr(profile, g)
        res = sim.simulate_batch(scenario, prof, [plant] * runs, seed=seed,
                                 duration=cfg.duration,
                                 controller="pid" if controller == "pid" else "lqr",
                                 record=("state", "tau"), **kw, **opts)
        costs.append(score(res, runs).mean())
    return np.asarray(costs)


def loop_analysis(profile: Profile, controller: str, gains: dict[str, float],
                  plant: PlanarParams | None = None, station: bool = False
                  ) -> dict[str, Any]:
    """The closed loop of ``gains`` on the linearised plant at the control rate: the
    poles (discrete; stable when all lie inside the unit circle, apart from the two at 1
    of the uncontrolled position when balancing without station keeping) and the margins
    of the loop broken at the torque input: the gain margin (dB) at the phase crossing —
    negative because the plant is unstable: the loop tolerates a gain reduction of that
    much — and the phase margin (degrees) at the gain crossing."""
    p = plant or PlanarParams.from_profile(profile)
    dt = 1.0 / profile.controller.rate
    A, B = linearize(p)
    Ad, Bd = discretize(A, B, dt)
    if controller == "pid":
        g = CascadeGains(gains["kp"], gains["ki"], gains["kd"],
                         gains.get("kp_s", profile.controller.station.kp),
                         gains.get("kd_s", profile.controller.station.kd), station)
        A_cl = cascade_closed_loop(p, g, dt=dt)
        n = A_cl.shape[0]
        A_ol = np.zeros((n, n))
        A_ol[:4, :4] = Ad
        A_ol[4:, :] = A_cl[4:, :]  # the integrator's row has no input
        B_ol = np.zeros((n, 1))
        B_ol[:4] = Bd
        # the closed loop is A_ol + B_ol K: the controller's gain row K
        K = np.linalg.lstsq(Bd, A_cl[:4, :] - A_ol[:4, :], rcond=None)[0]
    else:
        q = np.diag([gains[k] for k in LQR_NAMES])
        d = design_lqr(p, q, profile.controller.lqr.r)
        A_ol, B_ol = Ad, Bd
        K = -np.asarray(d.K).reshape(1, -1)
        A_cl = Ad + Bd @ K
    poles = np.linalg.eigvals(A_cl)
    w = np.geomspace(1e-2, np.pi / dt, 4000)
    eye = np.eye(A_ol.shape[0])
    L = np.array([(-K @ np.linalg.solve(np.exp(1j * wk * dt) * eye - A_ol, B_ol))[0, 0]
                  for wk in w])
    mag, ph = np.abs(L), np.unwrap(np.angle(L))
    gm = pm = None
    # phase crossing: the phase at -180° (mod 360); gain crossing: |L| = 1
    wrapped = (np.rad2deg(ph) + 180.0) % 360.0 - 180.0
    flips = np.nonzero(np.abs(np.diff(np.sign(np.sin(np.deg2rad(wrapped))))) > 0)[0]
    at180 = [int(k) for k in flips if abs(abs(wrapped[k]) - 180.0) < 20.0]
    if at180:  # the phase crossing nearest to instability
        gm = float(min((-20.0 * np.log10(mag[k]) for k in at180), key=abs))
    at1 = np.nonzero(np.diff(np.sign(mag - 1.0)))[0]
    if at1.size:
        pm = float(min(180.0 + wrapped[k] if wrapped[k] < 0 else wrapped[k] - 180.0
                       for k in at1))
    mags = np.abs(poles)
    # without station keeping the position is not controlled: poles at exactly 1
    marginal = np.isclose(poles, 1.0, atol=1e-9) if not station else np.zeros(mags.size, bool)
    return {"poles": [[float(z.real), float(z.imag)] for z in poles],
            "largest_pole_magnitude": float(mags[~marginal].max()),
            "uncontrolled_position_poles": int(marginal.sum()),
            "stable": bool(np.all(mags[~marginal] < 1.0)),
            "gain_margin_db": gm, "phase_margin_deg": pm}


@dataclass
class Tuning:
    """A finished tuning: the optimiser, and the best and the profile's gains scored on
    held-out trials."""

    profile: Profile
    controller: str
    cfg: CostConfig
    opt: BayesOpt
    baseline: dict[str, float]
    held_out: dict[str, float]
    plant: str
    seed: int
    plant_params: PlanarParams | None = None

    def best(self) -> dict[str, Any]:
        """The search's best evaluation (``params``, search ``cost``)."""
        return self.opt.best()

    def to_dict(self) -> dict[str, Any]:
        """The ``ballbot.tuning/1`` JSON."""
        best = self.best()
        plant = self.plant_params
        return {"schema": SCHEMA, "robot": self.profile.name, "controller": self.controller,
                "plant": self.plant, "seed": self.seed,
                "cost": {k: getattr(self.cfg, k) for k in self.cfg.__dataclass_fields__},
                "best": {"gains": best["params"], "cost": self.held_out["best"],
                         "cost_search": best["cost"]},
                "baseline": {"gains": self.baseline, "cost": self.held_out["baseline"]},
                "improvement": 1.0 - self.held_out["best"] / self.held_out["baseline"],
                "loop": {"best": loop_analysis(self.profile, self.controller,
                                               best["params"], plant, self.cfg.pushes),
                         "baseline": loop_analysis(self.profile, self.controller,
                                                   self.baseline, plant, self.cfg.pushes)},
                "bounds": {"lower": dict(zip(self.opt.names, self.opt.lower.tolist(),
                                             strict=True)),
                           "upper": dict(zip(self.opt.names, self.opt.upper.tolist(),
                                             strict=True)),
                           "widened": self.opt.widened},
                "history": self.opt.history}


def tune(profile: Profile, controller: str = "pid", evaluations: int = 30,
         cfg: CostConfig | None = None, seed: int = 0, plant: PlanarParams | None = None,
         progress: Callable[[int, int, float], None] | None = None) -> Tuning:
    """Bayesian optimisation of ``controller``'s gains over ``evaluations`` gain sets."""
    cfg = cfg or CostConfig()
    if not 2 <= evaluations <= 500:
        raise ConfigError(f"evaluations: expected 2 to 500 gain sets, found "
                          f"{evaluations}")
    names, base, lo, hi = search_space(profile, controller, cfg)
    opt = BayesOpt(names, lo, hi, seed=seed, start=base)
    for k in range(evaluations):
        params = opt.ask()
        cost = float(evaluate(profile, controller, [params], cfg, seed, plant)[0])
        opt.tell(params, cost)
        if progress is not None:
            progress(k + 1, evaluations, opt.best()["cost"])
    held = evaluate(profile, controller, [opt.best()["params"], base], cfg,
                    seed + HELD_OUT, plant)
    return Tuning(profile, controller, cfg, opt, base,
                  {"best": float(held[0]), "baseline": float(held[1])},
                  "identified" if plant is not None else "profile", seed, plant)


__all__ = ["CONTROLLERS", "SCHEMA", "Tuning", "evaluate", "loop_analysis", "search_space",
           "tune"]

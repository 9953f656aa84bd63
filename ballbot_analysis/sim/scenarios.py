"""Scenario definitions: references, pushes and excitation on the control tick grid.

A scenario turns options into :class:`ScenarioInputs`, arrays over ticks that the
engine reads; nothing here integrates anything. Every option has a default, and an
unknown option is an error that lists the known ones.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from itertools import pairwise
from typing import Any

import numpy as np

from ..control.planning import MinJerkPlan, plan_point_to_point
from ..errors import ConfigError
from ..limits import finite_number

#: the scenarios the simulator runs
SCENARIOS = ("balancing", "station-keeping", "trajectory", "cpi-series", "yaw-turns",
             "identification", "fall", "step")


@dataclass(frozen=True)
class Push:
    """A horizontal push on the body: start (s), duration (s), force (N), direction (deg,
    world frame, 0 = +x), height above the ball centre along the body axis (m)."""

    t: float
    duration: float
    force: float
    direction_deg: float = 0.0
    height: float = 0.5

    def to_dict(self) -> dict[str, float]:
        """The push as JSON data."""
        return {"t": self.t, "duration": self.duration, "force": self.force,
                "direction_deg": self.direction_deg, "height": self.height}


@dataclass
class ScenarioInputs:
    """Everything the engine needs besides the robot; arrays are (n_ticks, ...)."""

    name: str
    mode: str
    t: np.ndarray
    station_keeping: bool = True
    controller_on: bool = True
    x_ref: np.ndarray | None = None          # (n, 2) world position reference
    v_ref: np.ndarray | None = None          # (n, 2) world velocity reference
    a_ref: np.ndarray | None = None          # (n, 2) planned acceleration (for planned lean)
    j_ref: np.ndarray | None = None          # (n, 2) planned jerk (for planned lean rate)
    push_force: np.ndarray | None = None     # (n, 2) world frame
    push_height: np.ndarray | None = None    # (n,)
    torque_dither: np.ndarray | None = None  # (n, 2) added to the plane torques
    yaw_ref: np.ndarray | None = None        # (n,)
    yaw_rate_ref: np.ndarray | None = None   # (n,)
    initial_lean: tuple[float, float] = (0.0, 0.0)
    initial_rate: tuple[float, float] = (0.0, 0.0)
    initial_velocity: tuple[float, float] = (0.0, 0.0)
    meta: dict[str, Any] = field(default_factory=dict)

    def zeros2(self) -> np.ndarray:
        return np.zeros((self.t.size, 2))


def _pushes(value: Any) -> list[Push]:
    out = []
    for i, item in enumerate(value):
        if isinstance(item, Push):
            out.append(item)
            continue
        if not isinstance(item, Mapping):
            raise ConfigError(f"option 'pushes[{i}]': expected a table with t, duration, force "
                              f"(and direction_deg, height), found {item!r}")
        try:
            push = Push(**{k: float(v) for k, v in item.items()})
        except (TypeError, ValueError) as err:
            raise ConfigError(f"option 'pushes[{i}]': {err}") from err
        out.append(push)
    for i, p in enumerate(out):
        where = f"option 'pushes[{i}]'"
        for key in ("t", "duration", "force", "direction_deg", "height"):
            finite_number(getattr(p, key), f"{where}: '{key}'")
        if p.t < 0:
            raise ConfigError(f"{where}: 't' = {p.t:g} s; a push starts at 0 s or later")
        if p.duration <= 0:
            raise ConfigError(f"{where}: 'duration' = {p.duration:g} s; expected a positive "
                              "duration (a push that lasts no time never acts)")
        if p.height < 0:
            raise ConfigError(f"{where}: 'height' = {p.height:g} m; a push acts on the body, "
                              "at or above the ball's centre (height >= 0)")
    return out


def push_forces(t: np.ndarray, pushes: list[Push]) -> tuple[np.ndarray, np.ndarray]:
    """World push force (n, 2) and application height (n,) on the tick grid."""
    f = np.zeros((t.size, 2))
    h = np.full(t.size, pushes[0].height if pushes else 0.5)
    eps = 1e-9
    for p in pushes:
        on = (t >= p.t - eps) & (t < p.t + p.duration - eps)
        a = np.deg2rad(p.direction_deg)
        f[on] += p.force * np.array([np.cos(a), np.sin(a)])
        h[on] = p.height
    return f, h


def _yaw(inp: ScenarioInputs, yaw_rate_deg_s: float, t_start: float) -> None:
    if yaw_rate_deg_s:
        rate = np.where(inp.t >= t_start, np.deg2rad(yaw_rate_deg_s), 0.0)
        inp.yaw_rate_ref = rate
        inp.yaw_ref = np.concatenate([[0.0], np.cumsum(rate[:-1] * np.diff(inp.t))])
        inp.meta["yaw_rate_deg_s"] = yaw_rate_deg_s


def _plan(inp: ScenarioInputs, plans: list[MinJerkPlan]) -> None:
    x, v, a, j = (np.zeros((inp.t.size, 2)) for _ in range(4))
    x[:] = plans[0].start
    for plan in plans:
        px, pv, pa, pj = plan.at(inp.t)
        after = inp.t >= plan.t0
        x[after] = px[after]
        v += pv
        a += pa
        j += pj
    inp.x_ref, inp.v_ref, inp.a_ref, inp.j_ref = x, v, a, j
    inp.meta["plan"] = [{"start": list(p.start), "goal": list(p.goal), "t0": p.t0,
                         "duration": p.duration} for p in plans]


def _multisine(t: np.ndarray, rng: np.random.Generator, amplitude: float, f_lo: float,
               f_hi: float, n: int = 12) -> np.ndarray:
    freqs = np.geomspace(f_lo, f_hi, n)
    phases = rng.uniform(0, 2 * np.pi, (2, n))
    sig = np.sin(2 * np.pi * freqs[None, None, :] * t[:, None, None] + phases[None, :, :])
    out = sig.sum(-1)
    return amplitude * out / np.max(np.abs(out), axis=0)


def _balancing(inp: ScenarioInputs, initial_lean_deg: float = 0.3,
               yaw_rate_deg_s: float = 0.0) -> None:
    inp.station_keeping = False
    inp.initial_lean = (np.deg2rad(initial_lean_deg), -np.deg2rad(initial_lean_deg) * 0.5)
    _yaw(inp, yaw_rate_deg_s, 0.0)


def _station_keeping(inp: ScenarioInputs, pushes: Any = None, yaw_rate_deg_s: float = 0.0,
                     ) -> None:
    if pushes is None:  # the default pushes that fit in the run (a short run has fewer)
        pushes = [p for p in (Push(5.0, 2.0, 10.0, 0.0), Push(20.0, 2.0, 8.0, 90.0))
                  if p.t < inp.t[-1]]
    plist = _pushes(pushes)
    for i, p in enumerate(plist):
        if p.t >= inp.t[-1]:
            raise ConfigError(f"option 'pushes[{i}]': 't' = {p.t:g} s is after the run ends "
                              f"({inp.t[-1]:g} s): it would never act; push earlier or set a "
                              "longer duration")
    inp.push_force, inp.push_height = push_forces(inp.t, plist)
    inp.meta["pushes"] = [p.to_dict() for p in plist]
    _yaw(inp, yaw_rate_deg_s, 0.0)


def _trajectory(inp: ScenarioInputs, goal: Any = (0.7, 0.0), start: Any = (0.0, 0.0),
                t_start: float = 2.0, max_accel: float = 0.3, waypoints: Any = None,
                yaw_rate_deg_s: float = 0.0, hold: float = 1.0) -> None:
    points = [tuple(map(float, start))] + (
        [tuple(map(float, w)) for w in waypoints] if waypoints else [tuple(map(float, goal))])
    plans, t0 = [], float(t_start)
    for a, b in pairwise(points):
        plan = plan_point_to_point(a, b, t0, max_accel)  # type: ignore[arg-type]
        plans.append(plan)
        t0 += plan.duration + hold
    _plan(inp, plans)
    _yaw(inp, yaw_rate_deg_s, float(t_start))


def _identification(inp: ScenarioInputs, rng: np.random.Generator, torque_dither: float = 2.0,
                    f_lo: float = 0.2, f_hi: float = 6.0) -> None:
    inp.torque_dither = _multisine(inp.t, rng, torque_dither, f_lo, f_hi)
    inp.meta["excitation"] = {"kind": "multisine", "torque_amplitude": torque_dither,
                              "f_lo": f_lo, "f_hi": f_hi}


def _fall(inp: ScenarioInputs, initial_lean_deg: float = 1.0, motor_off: bool = True) -> None:
    inp.controller_on = not motor_off
    inp.station_keeping = False
    inp.initial_lean = (np.deg2rad(initial_lean_deg), 0.0)


def _step(inp: ScenarioInputs, step_m: float = 0.2, t_step: float = 1.0,
          direction_deg: float = 0.0) -> None:
    a = np.deg2rad(direction_deg)
    inp.x_ref = np.where((inp.t >= t_step)[:, None],
                         step_m * np.array([np.cos(a), np.sin(a)])[None, :], 0.0)
    inp.meta["step"] = {"step_m": step_m, "t_step": t_step, "direction_deg": direction_deg}


DEFAULT_DURATION = {"balancing": 30.0, "station-keeping": 40.0, "trajectory": 15.0,
                    "cpi-series": 20.0, "yaw-turns": 20.0, "identification": 60.0, "fall": 5.0,
                    "step": 15.0}
MODES = {"balancing": "balancing", "station-keeping": "station_keeping",
         "trajectory": "trajectory", "cpi-series": "calibration", "yaw-turns": "calibration",
         "identification": "station_keeping", "fall": "balancing", "step": "station_keeping"}
_BUILDERS: dict[str, Callable[..., None]] = {
    "balancing": _balancing, "station-keeping": _station_keeping, "trajectory": _trajectory,
    "identification": _identification, "fall": _fall, "step": _step}


COMMON_OPTIONS = ("initial_state",)
_INITIAL_KEYS = {"lean_deg": "initial_lean", "lean_rate_deg_s": "initial_rate",
                 "velocity": "initial_velocity"}


def option_names(scenario: str) -> list[str]:
    import inspect

    fn = _BUILDERS.get(scenario)
    if fn is None:
        return []
    return [n for n in inspect.signature(fn).parameters if n not in ("inp", "rng")] \
        + list(COMMON_OPTIONS)


def _initial_state(inp: ScenarioInputs, value: Any) -> None:
    """``initial_state = {lean_deg: [x, y], lean_rate_deg_s: [x, y], velocity: [vx, vy]}``
    (any subset; m/s for the velocity), applied after the scenario's own start."""
    if not isinstance(value, Mapping) or set(value) - set(_INITIAL_KEYS):
        raise ConfigError(f"option 'initial_state': expected a table with keys among "
                          f"{', '.join(_INITIAL_KEYS)}, found {value!r}")
    for key, attr in _INITIAL_KEYS.items():
        if key in value:
            pair = np.asarray(value[key], float)
            if pair.shape != (2,) or not np.all(np.isfinite(pair)):
                raise ConfigError(f"option 'initial_state.{key}': expected two finite "
                                  f"numbers, found {value[key]!r}")
            if key != "velocity":
                pair = np.deg2rad(pair)
            setattr(inp, attr, (float(pair[0]), float(pair[1])))


def build(scenario: str, t: np.ndarray, rng: np.random.Generator,
          options: Mapping[str, Any]) -> ScenarioInputs:
    """Scenario inputs for a dynamic scenario (``cpi-series`` is kinematic, see cpi.py)."""
    if scenario not in _BUILDERS:
        raise ConfigError(f"scenario '{scenario}': expected one of {', '.join(SCENARIOS)}")
    known = option_names(scenario)
    unknown = sorted(set(options) - set(known))
    if unknown:
        raise ConfigError(f"scenario '{scenario}': unknown option(s) {', '.join(unknown)}; "
                          f"known: {', '.join(known) or 'none'}")
    inp = ScenarioInputs(scenario, MODES[scenario], t)
    fn = _BUILDERS[scenario]
    kwargs = dict(options)
    init = kwargs.pop("initial_state", None)
    if "rng" in __import__("inspect").signature(fn).parameters:
        kwargs["rng"] = rng
    try:
        fn(inp, **kwargs)
    except ConfigError:
        raise  # already names the option
    except (TypeError, ValueError) as err:
        raise ConfigError(f"scenario '{scenario}': bad option value: {err}") from err
    if init is not None:
        _initial_state(inp, init)
    inp.meta.setdefault("options", {k: v for k, v in options.items() if k != "pushes"})
    return inp

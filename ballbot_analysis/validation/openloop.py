"""Open-loop comparison of three models of the same robot: the linear planar model
(zero-order hold at the control rate), the nonlinear planar model, and the 3-D
rigid-body model in MuJoCo.

Each scenario starts from rest and runs without control until the nonlinear planar
lean passes 60° (or ``max_s``). The lean of the other two models is compared with the
nonlinear planar lean at every control tick and at the moments that lean crosses 5°,
10° and 45° (:data:`CROSSINGS`), which an event of the adaptive integrator locates.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.integrate import solve_ivp

from ..model import PlanarParams, accelerations, discretize, linearize, mass_matrix

if TYPE_CHECKING:
    from ..profiles import Profile

#: the leans (degrees, nonlinear planar model) whose crossing times are compared
CROSSINGS = (5.0, 10.0, 45.0)
STOP_DEG = 60.0


@dataclass(frozen=True)
class Scenario:
    """An open-loop experiment: an initial lean (rad, planes x and y), a drive torque
    step in plane x (N·m, from t = 0), a push on the body (N along world x, from ``t0``
    for ``duration`` s, ``height`` m up the body axis)."""

    name: str
    description: str
    lean: tuple[float, float] = (0.0, 0.0)
    torque: float = 0.0
    push: tuple[float, float, float, float] | None = None  # force, t0, duration, height


def scenarios(profile: Profile) -> dict[str, Scenario]:
    """The validation's scenarios for a robot: a fall from 0.1°, a 1 N·m torque step,
    a push of 5 % of the body's weight for 0.1 s at its centre of mass, and the fall
    from 0.1° in both planes at once (the planes' coupling, which the planar models
    leave out)."""
    p = PlanarParams.from_profile(profile)
    f = 0.05 * p.m_b * p.g
    small = np.deg2rad(0.1)
    return {
        "fall": Scenario("fall", "falls from 0.1° of lean, no torque", (small, 0.0)),
        "step": Scenario("step", "a 1 N·m drive torque step from upright", torque=1.0),
        "push": Scenario("push", f"a {f:.3g} N push for 0.1 s on the body at its centre of "
                         f"mass ({p.l_b:.3g} m up its axis), from upright",
                         push=(f, 0.0, 0.1, p.l_b)),
        "fall-diagonal": Scenario("fall-diagonal", "falls from 0.1° of lean in both planes "
                                  "at once (toward 45° between them): the planes' coupling",
                                  (small, small)),
    }


def _inputs(sc: Scenario, t: float) -> tuple[float, float, float]:
    """(torque, force, height) at time ``t``."""
    if sc.push is not None:
        f, t0, dur, h = sc.push
        if t0 <= t < t0 + dur:
            return sc.torque, f, h
        return sc.torque, 0.0, h
    return sc.torque, 0.0, 0.0


def _breaks(sc: Scenario, t_end: float) -> list[float]:
    """Where the inputs change (integrate in between, never across)."""
    pts = [0.0, t_end]
    if sc.push is not None:
        pts += [sc.push[1], sc.push[1] + sc.push[2]]
    return sorted({min(max(v, 0.0), t_end) for v in pts})


def nonlinear(p: PlanarParams, sc: Scenario, plane: int, ticks: np.ndarray,
              rtol: float = 1e-11) -> tuple[np.ndarray, dict[float, float]]:
    """The nonlinear planar model's lean at ``ticks`` (rad) in ``plane`` (0: x, 1: y;
    the push and torque act in plane x), and the times its lean crosses each of
    :data:`CROSSINGS` (DOP853 with events, the inputs held between their changes)."""
    torque_plane = 1.0 if plane == 0 else 0.0
    x = np.array([0.0, sc.lean[plane], 0.0, 0.0])
    lean = np.full(ticks.size, np.nan)
    crossed: dict[float, float] = {}
    edges = _breaks(sc, float(ticks[-1]))
    for a, b in itertools.pairwise(edges):
        if b <= a:
            continue
        T, F, h = _inputs(sc, a)
        T, F = T * torque_plane, F * torque_plane

        def f(_t: float, y: np.ndarray, T: float = T, F: float = F, h: float = h
              ) -> np.ndarray:
            th_dd, ph_dd = accelerations(p, y, T, force=F, push_height=h)
            return np.array([y[2], y[3], float(th_dd), float(ph_dd)])

        events = []
        for deg in (*CROSSINGS, STOP_DEG):
            def ev(_t: float, y: np.ndarray, lim: float = np.deg2rad(deg)) -> float:
                return abs(y[1]) - lim
            ev.terminal = deg == STOP_DEG  # type: ignore[attr-defined]
            ev.direction = 1  # type: ignore[attr-defined]
            events.append(ev)
        inside = (ticks >= a) & (ticks <= b)
        sol = solve_ivp(f, (a, b), x, method="DOP853", rtol=rtol, atol=1e-13,
                        dense_output=True, events=events)
        keep = inside & (ticks <= sol.t[-1])
        assert sol.sol is not None and sol.t_events is not None
        lean[keep] = sol.sol(ticks[keep])[1]
        for deg, te in zip(CROSSINGS, sol.t_events[:len(CROSSINGS)], strict=True):
            if te.size and deg not in crossed:
                crossed[deg] = float(te[0])
        x = sol.y[:, -1]
        if sol.status == 1:  # past the stop angle
            break
    return lean, crossed


def linear_zoh(p: PlanarParams, sc: Scenario, plane: int, dt: float, ticks: np.ndarray,
               times: list[float]) -> tuple[np.ndarray, list[float]]:
    """The linear model with the inputs held over each control tick of ``dt`` (exact
    between ticks for held inputs): its lean at ``ticks`` and at ``times``."""
    A, B_T = linearize(p)
    M0 = mass_matrix(p.lumped(), 0.0)
    B = np.zeros((4, 2))
    B[:, :1] = B_T
    on = 1.0 if plane == 0 else 0.0
    h = sc.push[3] if sc.push is not None else 0.0
    B[2:, 1] = np.linalg.solve(M0, np.array([p.r_w, p.r_w + h]))  # the push, linearised
    Ad, Bd = discretize(A, B, dt)
    x = np.array([0.0, sc.lean[plane], 0.0, 0.0])
    states = np.empty((ticks.size, 4))
    us = np.empty((ticks.size, 2))
    for k, t in enumerate(ticks):
        states[k] = x
        T, F, _ = _inputs(sc, float(t))
        us[k] = (T * on, F * on)
        x = Ad @ x + Bd @ us[k]
    at = []
    for tc in times:
        k = int(np.searchsorted(ticks, tc, side="right") - 1)
        Ad_s, Bd_s = discretize(A, B, float(tc - ticks[k])) if tc > ticks[k] else (
            np.eye(4), np.zeros((4, 2)))
        at.append(float((Ad_s @ states[k] + Bd_s @ us[k])[1]))
    return states[:, 1], at


def mujoco_run(plant: Any, sc: Scenario, plane: int, dt: float, ticks: np.ndarray,
               times: list[float]) -> tuple[np.ndarray, list[float]]:
    """The 3-D model's lean in ``plane`` at ``ticks`` and (interpolated between its own
    steps) at ``times``."""
    plant.reset(lean=sc.lean)
    t_fine, lean_fine = [0.0], [plant.state().phi[plane]]
    n_sub = max(1, round(dt / plant.timestep))
    for t in ticks[:-1]:
        T, F, h = _inputs(sc, float(t))
        for _ in range(n_sub):
            plant.step(np.array([0.0, T, 0.0]), (F, 0.0), h)
            t_fine.append(float(plant.data.time))
            lean_fine.append(plant.state().phi[plane])
            if abs(lean_fine[-1]) > np.deg2rad(80):
                break
        if abs(lean_fine[-1]) > np.deg2rad(80):
            break
    tf, lf = np.asarray(t_fine), np.asarray(lean_fine)
    lean = np.interp(ticks, tf, lf, right=np.nan)
    return lean, [float(np.interp(tc, tf, lf, right=np.nan)) for tc in times]


def compare(profile: Profile, dt: float | None = None, max_s: float = 6.0,
            params: PlanarParams | None = None, plant: Any = None,
            which: tuple[str, ...] | None = None) -> dict[str, dict[str, Any]]:
    """Every scenario of :func:`scenarios` run through the three models: per scenario,
    the ticks, the three leans (plane x), and the crossings table."""
    from .plant import MujocoPlant

    p = params or PlanarParams.from_profile(profile)
    dt = dt or 1.0 / profile.controller.rate
    plant = plant or MujocoPlant(profile, p)
    out: dict[str, dict[str, Any]] = {}
    for name, sc in scenarios(profile).items():
        if which is not None and name not in which:
            continue
        ticks = np.arange(0.0, max_s + dt / 2, dt)
        nl, crossed = nonlinear(p, sc, 0, ticks)
        last = int(np.nonzero(np.isfinite(nl))[0][-1]) + 1
        ticks, nl = ticks[:last], nl[:last]
        times = [crossed[d] for d in CROSSINGS if d in crossed]
        lin, lin_at = linear_zoh(p, sc, 0, dt, ticks, times)
        mj, mj_at = mujoco_run(plant, sc, 0, dt, ticks, times)
        rows = []
        for deg, t_c, a_lin, a_mj in zip([d for d in CROSSINGS if d in crossed], times,
                                         lin_at, mj_at, strict=True):
            ref = np.sign(nl[min(int(t_c / dt), nl.size - 1)] or 1.0) * np.deg2rad(deg)
            rows.append({"lean_deg": deg, "t_s": t_c,
                         "err_linear_pct": 100.0 * (a_lin - ref) / ref,
                         "err_mujoco_pct": 100.0 * (a_mj - ref) / ref})
        out[name] = {"scenario": sc, "t": ticks, "nonlinear": nl, "linear": lin,
                     "mujoco": mj, "crossings": rows}
    return out

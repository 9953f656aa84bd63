"""Batch simulator vs the obvious baseline: one scipy ``solve_ivp`` call per run.

Workload: N closed-loop runs of 10 s at 200 Hz (zero-order-held torque), each with
different physical parameters, simbot cascaded PID with station keeping, a push.

- project: ``sim.simulate_batch`` — struct-of-arrays RK4 over the whole batch, with
  the full sensor models (IMU, mouse counts) and motor allocation in the loop; timed
  with the numpy plant and, when the ``fast`` extra is installed, the numba plant;
- baseline: per run, ``solve_ivp(RK45, max_step=dt)`` with the controller evaluated
  inside the right-hand side and its torque held per tick (computed the first time
  the integrator enters a tick), both planes, no sensor models (less work than ours).

The baseline is timed on ``--baseline-runs`` runs and scaled to N (it is linear in N).

    python benchmarks/sim_batch.py [--runs 1000] [--baseline-runs 40]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from scipy.integrate import solve_ivp

from ballbot_analysis import profiles, sim
from ballbot_analysis.model import PlanarParams, accelerations, kernels

DURATION, DT = 10.0, 1 / 200
PUSH = [{"t": 1.0, "duration": 1.0, "force": 10.0, "direction_deg": 30.0, "height": 0.5}]


def baseline_run(p: PlanarParams, l_b: float, r_w: float, gains: dict[str, float]) -> float:
    held: dict[int, tuple[float, float]] = {}
    integral = [0.0, 0.0]

    def push(t: float) -> tuple[float, float]:
        on = PUSH[0]["t"] <= t < PUSH[0]["t"] + PUSH[0]["duration"]
        a = np.deg2rad(PUSH[0]["direction_deg"])
        return (10.0 * np.cos(a), 10.0 * np.sin(a)) if on else (0.0, 0.0)

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        k = int(t / DT)
        if k not in held:  # zero-order hold: the first evaluation in a tick sets the torque
            torques = []
            for j in range(2):
                th, ph, dth, dph = x[4 * j:4 * j + 4]
                phi_d = gains["kp_s"] * (-r_w * (th + ph)) - gains["kd_s"] * r_w * dth
                e = l_b * np.sin(phi_d) - l_b * np.sin(ph)
                integral[j] += e * DT
                u = gains["kp"] * e + gains["ki"] * integral[j] - gains["kd"] * l_b * np.cos(
                    ph) * dph
                torques.append(float(np.clip(-u, -8.0, 8.0)))
            held[k] = (torques[0], torques[1])
        f = push(k * DT)
        out = np.empty(8)
        for j in range(2):
            xs = x[4 * j:4 * j + 4]
            th_dd, ph_dd = accelerations(p, xs, held[k][j], force=f[j], push_height=0.5)
            out[4 * j:4 * j + 4] = xs[2], xs[3], th_dd, ph_dd
        return out

    # the most obvious call: default tolerances, steps no longer than a tick (the fastest
    # baseline; tighter tolerances make it several times slower still)
    sol = solve_ivp(rhs, (0, DURATION), np.zeros(8), method="RK45", max_step=DT)
    return float(np.max(np.abs(sol.y[[1, 5]])))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--baseline-runs", type=int, default=40)
    args = ap.parse_args()
    prof = profiles.load("simbot")
    base = PlanarParams.from_profile(prof)
    rng = np.random.default_rng(0)
    plist = [base.scaled(m_b=a, l_b=b, I_b=c)
             for a, b, c in rng.uniform(0.8, 1.2, (args.runs, 3))]

    def batch() -> tuple[float, np.ndarray]:
        t0 = time.perf_counter()
        res = sim.simulate_batch("station-keeping", prof, plist, seed=1, duration=DURATION,
                                 pushes=PUSH)
        assert not res.fallen.any()
        return time.perf_counter() - t0, res.lean

    def single() -> float:  # one run, as a test or a report's re-simulation does
        t0 = time.perf_counter()
        sim.simulate("station-keeping", prof, seed=1, duration=DURATION, pushes=PUSH)
        return time.perf_counter() - t0

    times, leans, singles = {}, {}, {}
    for path, flag in (("numpy", "0"), ("numba", "1")):
        os.environ[kernels.ENV] = flag
        if flag == "1" and not kernels.enabled():
            continue  # the fast extra is not installed
        if flag == "1":  # compile (or load the cached kernel) outside the timing
            sim.simulate_batch("station-keeping", prof, plist[:2], seed=1, duration=0.1)
        times[path], leans[path] = batch()
        singles[path] = single()

    c = prof.controller
    gains = {"kp": c.pid.kp, "ki": c.pid.ki, "kd": c.pid.kd, "kp_s": c.station.kp,
             "kd_s": c.station.kd}
    nb = min(args.baseline_runs, args.runs)
    t0 = time.perf_counter()
    for p in plist[:nb]:
        baseline_run(p, base.l_b, base.r_w, gains)
    t_base = (time.perf_counter() - t0) / nb * args.runs

    print(f"workload: {args.runs} runs x {DURATION:.0f} s at {1 / DT:.0f} Hz "
          f"({args.runs * DURATION / DT:.0f} run-ticks)")
    print(f"baseline solve_ivp per run (timed on {nb}, scaled):        {t_base:8.2f} s")
    for path, t in times.items():
        print(f"batch simulator, {path} plant RK4 (1 step per tick, sensors): {t:8.2f} s, "
              f"speed-up {t_base / t:.1f}x")
    for path, t in singles.items():
        print(f"one run of {DURATION:.0f} s (sim.simulate), {path} plant: {t:.2f} s")
    if len(times) == 2:
        diff = float(np.max(np.abs(leans["numba"] - leans["numpy"])))
        print(f"numba over numpy: {times['numpy'] / times['numba']:.2f}x (batch), "
              f"{singles['numpy'] / singles['numba']:.2f}x (one run); largest lean "
              f"difference between the two paths {diff:.1e} rad")
    else:
        print("numba is not installed (pip install '.[fast]'): the compiled path was not run")


if __name__ == "__main__":
    main()

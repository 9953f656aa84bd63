"""Do the identification's 95 % intervals cover the truth?

    python benchmarks/interval_coverage.py [--logs 240] [--workers 2] [--bootstrap 400]
                                           [--count-noise C] [--cpis exact|drawn]
                                           [--method auto|kalman|shooting]

A study over seeded synthetic logs whose ground truth the identifier never sees: each
case draws a robot (``simbot``, mouse odometry, calibrated; ``ball_rider``, wheel
encoders), a length (8, 30 or 120 s), a gyro or none (the rates then derived from the
angles, as the reader does for a log without one) and a body 0.7-1.5x the profile's
(mass, height of the centre of mass and inertia drawn independently). The simulator
integrates the plant with 6 RK4 substeps per control tick, the identifier's predictor
with one step per tick, so their discretisations differ.

For every constant, length and condition the table gives the coverage (share of the
cases whose 95 % interval holds the truth), the mean error in standard deviations
(bias / std), the spread of those z-scores (1 when the std is honest) and the count of
"trustworthy" verdicts whose truth lies more than 3 std away (false trust).
``--count-noise C`` sets the mouse sensors' count noise (counts per tick; ``simbot``'s
profile has 0.3): with 0 the loop's only noise is the IMU's, the case where the
controller's feedback of the lean noise biases a fit without a gyro most.
``--cpis drawn``: ``simbot``'s true CPIs are drawn about the profile's (its simulator
spread, 3 % per axis; each case another unit of the robot) and identified without a
calibration, the profile's
``odometry.cpi_tolerance`` (3 %) standing for what is not known; the default, ``exact``,
gives the sensors the profile's CPIs and tells the identifier so (tolerance 0), as a
calibrated robot's would be.
Record the output in ``benchmarks/README.md``. (Not named ``coverage.py``: run as a
script, this folder comes first on the path, and that name would shadow the coverage
package numba imports, for every script here.)
"""

from __future__ import annotations

import argparse
import time
import warnings
from collections import defaultdict
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

NAMES = ("alpha", "beta", "gamma", "eps")
ROBOTS = ("simbot", "ball_rider")
LENGTHS = (8.0, 30.0, 120.0)
SUBSTEPS = 6


@dataclass(frozen=True)
class Case:
    seed: int
    robot: str
    length: float
    gyro: bool
    body: tuple[float, float, float]   # factors of m_b, l_b, I_b


def cases(n: int, seed: int = 0, lengths: tuple[float, ...] = LENGTHS) -> list[Case]:
    """``n`` cases, balanced over robot, length and gyro, bodies drawn at random."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        robot = ROBOTS[i % 2]
        length = lengths[(i // 2) % len(lengths)]
        gyro = (i // (2 * len(lengths))) % 2 == 0
        body = tuple(float(v) for v in rng.uniform(0.7, 1.5, 3))
        out.append(Case(1000 + i, robot, length, gyro, body))  # type: ignore[arg-type]
    return out


def run_case(case: Case, bootstrap: int = 400, count_noise: float | None = None,
             cpis: str = "exact", method: str = "auto") -> dict:
    """Simulate, identify, compare with the truth: one row of the study."""
    from ballbot_analysis import profiles, sim
    from ballbot_analysis.identify import PlanarIdentifier
    from ballbot_analysis.io.ingest.logs import with_derived_rates

    prof = profiles.load(case.robot)
    if count_noise is not None and prof.odometry.type == "mouse":
        prof = prof.model_copy(update={"mouse_noise": prof.mouse_noise.model_copy(
            update={"count_noise": count_noise})})
    scale = dict(zip(("m_b", "l_b", "I_b"), case.body, strict=True))
    kw: dict = {}
    if prof.odometry.type == "mouse" and cpis == "exact":
        # a calibrated robot: the true CPIs are the profile's, and the profile says so
        kw["cpi_true"] = prof.odometry.cpi()
        prof = prof.model_copy(update={"odometry": prof.odometry.model_copy(
            update={"cpi_tolerance": 0.0})})
    elif prof.odometry.type == "mouse":
        # drawn: each case another unit of the robot (the sensors belong to the robot, so
        # the seed alone would give every case the same CPIs)
        prof = prof.model_copy(update={"mouse_noise": prof.mouse_noise.model_copy(
            update={"unit": case.seed})})
    log = sim.simulate("identification", prof, seed=case.seed, duration=case.length,
                       substeps=SUBSTEPS, param_scale=scale, **kw)
    truth = np.array([log.attrs["truth"]["lumped"][k] for k in NAMES])
    if not case.gyro:
        attrs = dict(log.attrs)
        log = log.drop(columns=["rate_x", "rate_y", "rate_z"])
        log.attrs = attrs
        log = with_derived_rates(log)
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            res = PlanarIdentifier(profile=prof, bootstrap=bootstrap, seed=case.seed,
                                   method=method).fit([log]).result_
        except Exception as exc:  # a failed fit is a row too: it covers nothing
            return {"case": case, "error": f"{type(exc).__name__}: {exc}"}
    est = [res.combined[k] for k in NAMES]
    value = np.array([e.value for e in est])
    std = np.array([e.std for e in est])
    lo = np.array([e.ci95[0] for e in est])
    hi = np.array([e.ci95[1] for e in est])
    return {"case": case, "value": value, "truth": truth, "std": std,
            "covered": (lo <= truth) & (truth <= hi), "z": (value - truth) / std,
            "rel_std": std / np.abs(truth),
            "trustworthy": bool(res.trustworthy), "seconds": time.perf_counter() - t0}


def study(all_cases: list[Case], workers: int = 2, bootstrap: int = 400,
          count_noise: float | None = None, cpis: str = "exact", method: str = "auto"
          ) -> list[dict]:
    if workers <= 1:
        return [run_case(c, bootstrap, count_noise, cpis, method) for c in all_cases]
    n = len(all_cases)
    with ProcessPoolExecutor(workers) as pool:
        return list(pool.map(run_case, all_cases, [bootstrap] * n, [count_noise] * n,
                             [cpis] * n, [method] * n, chunksize=1))


def table(rows: list[dict]) -> str:
    """Coverage per constant, by length and by condition, and overall."""
    groups: dict[str, list[dict]] = defaultdict(list)
    for r in rows:
        c = r["case"]
        groups["all"].append(r)
        groups[f"{c.length:g} s"].append(r)
        groups[c.robot].append(r)
        groups["gyro" if c.gyro else "no gyro"].append(r)
    lines = [f"{'group':<12}{'n':>5}{'failed':>7}  " + "  ".join(
        f"{k + ' cov':>10}{'bias/std':>9}{'z sd':>6}" for k in NAMES)
        + f"{'false trust':>13}"]
    for g, rs in groups.items():
        ok = [r for r in rs if "error" not in r]
        cells = []
        for i in range(len(NAMES)):
            cov = np.mean([r["covered"][i] for r in ok]) if ok else np.nan
            z = np.array([r["z"][i] for r in ok])
            cells.append(f"{cov:>10.1%}{np.mean(z) if z.size else np.nan:>9.2f}"
                         f"{np.std(z) if z.size else np.nan:>6.2f}")
        false = sum(r["trustworthy"] and bool(np.any(np.abs(r["z"]) > 3)) for r in ok)
        lines.append(f"{g:<12}{len(rs):>5}{len(rs) - len(ok):>7}  " + "  ".join(cells)
                     + f"{false:>13}")
    lines.append("\nmedian relative std (the intervals' width), %:")
    lines.append(f"{'group':<12}" + "".join(f"{k:>9}" for k in NAMES))
    for g, rs in groups.items():
        ok = [r for r in rs if "error" not in r]
        lines.append(f"{g:<12}" + "".join(
            f"{100 * np.median([r['rel_std'][i] for r in ok]) if ok else np.nan:>9.3f}"
            for i in range(len(NAMES))))
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--logs", type=int, default=240)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--bootstrap", type=int, default=400)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--count-noise", type=float, default=None,
                    help="the mouse sensors' count noise, counts per tick (default: the "
                         "profile's)")
    ap.add_argument("--cpis", choices=("exact", "drawn"), default="exact",
                    help="simbot's true CPIs: the profile's, declared exact (default), or "
                         "drawn about them and left to the profile's cpi_tolerance")
    ap.add_argument("--method", choices=("auto", "kalman", "shooting"), default="auto",
                    help="the identifier's fit (default auto: the Kalman predictor's "
                         "with a gyro, multiple shooting without)")
    a = ap.parse_args()
    t0 = time.perf_counter()
    rows = study(cases(a.logs, a.seed), a.workers, a.bootstrap, a.count_noise, a.cpis,
                 a.method)
    print(table(rows))
    for r in rows:
        if "error" in r:
            print(f"failed: {r['case']}: {r['error']}")
        elif r["trustworthy"] and np.any(np.abs(r["z"]) > 3):
            print(f"false trust: {r['case']}: z " + ", ".join(
                f"{k} {z:+.2f}" for k, z in zip(NAMES, r["z"], strict=True)))
    secs = [r["seconds"] for r in rows if "seconds" in r]
    print(f"\n{len(rows)} logs in {time.perf_counter() - t0:.0f} s "
          f"(identification {np.mean(secs):.2f} s a log on average)")


if __name__ == "__main__":
    main()

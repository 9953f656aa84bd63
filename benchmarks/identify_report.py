"""Identification of a 60-s log and a full station-keeping report: wall times.

The issue's goals are under 5 s for the identification and under 10 s for the report.
The baseline for the identification is the obvious use of the same model: one
``scipy.optimize.least_squares`` over the constants and all segment states together,
with a sparse finite-difference Jacobian (one prediction call per colour group), the
way this project did it before variable projection. Both fit the same training
segments from the same start; the script prints both times, the ratio and the
estimates' agreement.

    python benchmarks/identify_report.py
"""

from __future__ import annotations

import os
import tempfile
import time

import numpy as np
from scipy.optimize import least_squares
from scipy.sparse import lil_matrix

from ballbot_analysis import profiles, sim
from ballbot_analysis.identify import PlanarIdentifier, plane_data, segments
from ballbot_analysis.identify.shooting import _Problem
from ballbot_analysis.model import PlanarParams, kernels
from ballbot_analysis.report import build_report, write_report


def baseline_fit(seg, p0, r_w, sigma) -> np.ndarray:
    """All-in-one sparse least squares (states and constants), FD Jacobian."""
    prob = _Problem(seg, p0, r_w, sigma, friction=False)
    K = prob.K

    def f(z):
        x = prob.st.x_meas + z[4:].reshape(K, 4) * prob.scale_x
        return prob.residual(prob.params(z[:4]), x).reshape(-1)

    per = (seg.n + 1) * 3
    sp = lil_matrix((K * per, 4 + 4 * K), dtype=int)
    sp[:, :4] = 1
    for i in range(K):
        sp[i * per:(i + 1) * per, 4 + 4 * i:8 + 4 * i] = 1
    sol = least_squares(f, np.zeros(4 + 4 * K), jac_sparsity=sp, x_scale="jac",
                        method="trf", xtol=1e-8, ftol=1e-9, gtol=1e-8, max_nfev=100)
    return prob.params(sol.x[:4])


def main() -> None:
    prof = profiles.load("simbot")
    log = sim.simulate("identification", prof, seed=3, duration=60,
                       param_scale={"m_b": 1.25, "I_b": 0.75, "l_b": 1.2},
                       cpi_true=prof.odometry.cpi())
    truth = np.array(list(log.attrs["truth"]["lumped"].values()))
    t_paths: dict[str, float] = {}
    fits: dict[str, str] = {}   # the fit the default (auto) took on each path
    errs: dict[str, float] = {}
    for path, flag in (("numpy", "0"), ("numba", "1")):
        os.environ[kernels.ENV] = flag
        if flag == "1" and not kernels.enabled():
            continue  # the fast extra is not installed
        if flag == "1":  # compile (or load the cached kernels) outside the timing
            PlanarIdentifier(profile=prof, bootstrap=50).fit([log.iloc[:2000]])
        t0 = time.perf_counter()
        ident = PlanarIdentifier(profile=prof).fit([log])
        t_paths[path] = time.perf_counter() - t0
        fits[path] = "/".join(sorted({pl.method for pl in ident.result_.planes.values()}))
        errs[path] = float(np.max(np.abs(ident.result_.lumped() / truth - 1)))
    t_id = min(t_paths.values())

    p0 = np.array(PlanarParams.from_profile(prof).lumped())
    sigma = np.array([1.5e-4, np.deg2rad(0.05), np.deg2rad(0.05)])
    t0 = time.perf_counter()
    base = {}
    for k, d in plane_data(log, prof).items():
        all_seg = segments([d], 0.5)
        keep = [np.arange(all_seg.starts[0].size) % 5 != 0]
        base[k] = baseline_fit(segments([d], 0.5, keep), p0, prof.ball.radius, sigma)
    t_base = time.perf_counter() - t0
    agree = max(np.max(np.abs(base[k] / ident.fits_[k].params - 1)) for k in base)

    sk = sim.simulate("station-keeping", prof, seed=4, duration=50, cpi_true=prof.odometry.cpi(),
                      pushes=[{"t": 3, "duration": 2, "force": 10},
                              {"t": 20, "duration": 2, "force": 8, "direction_deg": 90},
                              {"t": 37, "duration": 1.5, "force": 9, "direction_deg": 200}])
    sk = sk.drop(columns=["force_x", "force_y"])  # pushes from the momentum balance
    t0 = time.perf_counter()
    rep = build_report(sk, prof, kind="station-keeping", params=ident.result_)
    with tempfile.TemporaryDirectory() as tmp:
        write_report(rep, tmp)
    t_rep = time.perf_counter() - t0
    for path, t in t_paths.items():
        print(f"identification, 60 s log, both planes (fit, 2000 bootstrap replicates, "
              f"start choice, validation), {path} path ({fits[path]} fit): {t:6.2f} s; "
              f"worst relative error {errs[path]:.2%}")
    print(f"baseline: one sparse least_squares per plane over constants and states (fit "
          f"only): {t_base:6.2f} s; ratio {t_base / t_id:.1f}x; per-plane estimates agree "
          f"to {agree:.1e}")
    print(f"station-keeping report, 50 s log, pushes from the momentum balance, with "
          f"re-simulation: {t_rep:6.2f} s (goal 10 s); pushes detected: "
          f"{rep.metrics['station_keeping']['pushes_detected']}")


if __name__ == "__main__":
    main()

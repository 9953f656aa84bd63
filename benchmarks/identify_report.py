"""Identification of a 60-s log and a full station-keeping report: wall times.

The issue's goals are under 5 s for the identification and under 10 s for the report;
the script prints both times against those goals.

    python benchmarks/identify_report.py
"""

from __future__ import annotations

import tempfile
import time

import numpy as np

from ballbot_analysis import profiles, sim
from ballbot_analysis.identify import PlanarIdentifier
from ballbot_analysis.report import build_report, write_report


def main() -> None:
    prof = profiles.load("simbot")
    log = sim.simulate("identification", prof, seed=3, duration=60,
                       param_scale={"m_b": 1.25, "I_b": 0.75, "l_b": 1.2},
                       cpi_true=prof.odometry.cpi())
    truth = np.array(list(log.attrs["truth"]["lumped"].values()))
    t0 = time.perf_counter()
    ident = PlanarIdentifier(profile=prof).fit([log])
    t_id = time.perf_counter() - t0
    err = np.max(np.abs(ident.result_.lumped() / truth - 1))
    sk = sim.simulate("station-keeping", prof, seed=4, duration=50, cpi_true=prof.odometry.cpi(),
                      pushes=[{"t": 3, "duration": 2, "force": 10},
                              {"t": 20, "duration": 2, "force": 8, "direction_deg": 90},
                              {"t": 37, "duration": 1.5, "force": 9, "direction_deg": 200}])
    t0 = time.perf_counter()
    rep = build_report(sk, prof, params=ident.result_.to_dict())
    with tempfile.TemporaryDirectory() as tmp:
        write_report(rep, tmp)
    t_rep = time.perf_counter() - t0
    print(f"identification, 60 s log, both planes: {t_id:6.1f} s (goal 5 s, "
          f"{t_id / 5:.1f}x over); worst relative error {err:.2%}")
    print(f"station-keeping report, 50 s log, with re-simulation: {t_rep:6.1f} s (goal 10 s)")


if __name__ == "__main__":
    main()

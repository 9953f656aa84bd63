"""The identification's intervals cover the truth: a small version of the coverage study
(``benchmarks/interval_coverage.py``) over seeded logs whose truth the identifier never sees,
simulated with six RK4 substeps per tick (the identifier predicts with one)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from benchmarks import interval_coverage as coverage


@pytest.mark.slow
def test_intervals_cover_the_truth_on_both_robots_with_and_without_a_gyro():
    cases = coverage.cases(24, seed=7, lengths=(8.0, 30.0))
    assert {c.robot for c in cases} == set(coverage.ROBOTS)
    assert {c.gyro for c in cases} == {True, False}
    rows = coverage.study(cases, workers=1, bootstrap=150)
    assert not [r for r in rows if "error" in r]
    covered = np.array([r["covered"] for r in rows])       # (logs, constants)
    z = np.array([r["z"] for r in rows])
    # each constant's interval holds the truth in at least 85 % of the logs
    assert np.all(covered.mean(axis=0) >= 0.85), covered.mean(axis=0)
    # no systematic error: the mean z-score is well inside what 24 logs allow
    assert np.all(np.abs(z.mean(axis=0)) < 0.6), z.mean(axis=0)
    print(coverage.table(rows))

"""The analyst's walk-through in examples/ runs as shipped, and its numbers match the
sample logs' ground truth."""

from __future__ import annotations

import runpy
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_walkthrough_runs_and_recovers_the_truth(tmp_path, capsys):
    ns = runpy.run_path(str(ROOT / "examples" / "walkthrough.py"), run_name="walkthrough")
    got = ns["main"](ROOT / "sample_data", tmp_path / "wt")
    text = capsys.readouterr().out
    for n in range(1, 8):
        assert f"\n{n}. " in f"\n{text}", n
    assert got["cpi_error"] < 1e-3 and got["path_error_m"] < 1e-3
    assert got["id_error"] < 0.03 and got["pushes"] == 1 and got["pipeline_exit"] == 0
    for f in ("cal.json", "lean.png", "report/report.html", "pipeline/index.html",
              "pipeline/junit.xml"):
        assert (tmp_path / "wt" / f).is_file(), f

"""Every code block of the README runs as written, in order, from a folder laid out as
the repository (its ``pipelines`` and ``sample_data``): the shell blocks with the
installed ``ballbot`` on the PATH and ``set -e`` (a failed command, a failed check or a
fit that fails its verdict stops it), the Python blocks in one namespace, each in the
order the reader meets it. The quick start's ``make`` block is the suite itself."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def blocks() -> list[tuple[str, str]]:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    found = re.findall(r"^```(sh|python)\n(.*?)^```", text, re.S | re.M)
    return [(kind, code) for kind, code in found if not code.lstrip().startswith("make ")]


def test_the_readme_has_blocks_of_both_kinds():
    kinds = [k for k, _ in blocks()]
    assert kinds.count("sh") >= 5 and kinds.count("python") >= 2


@pytest.mark.slow
def test_every_readme_block_runs_as_written(tmp_path, monkeypatch):
    for name in ("pipelines", "sample_data"):
        (tmp_path / name).symlink_to(ROOT / name)
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}"
           f"{os.environ.get('PATH', '')}", "MPLBACKEND": "Agg"}
    monkeypatch.chdir(tmp_path)
    namespace: dict[str, object] = {"__name__": "readme"}
    for i, (kind, code) in enumerate(blocks()):
        if kind == "sh":
            run = subprocess.run(["bash", "-e", "-c", code], cwd=tmp_path, env=env,
                                 capture_output=True, text=True, timeout=600)
            assert run.returncode == 0, f"block {i}:\n{code}\n{run.stdout[-3000:]}" \
                                        f"\n{run.stderr[-3000:]}"
        else:
            exec(compile(code, f"README block {i}", "exec"), namespace)
    # what the blocks claim to make is there
    for f in ("sk.mcap", "cal.json", "yaw.json", "traj.parquet", "params.json", "mine.toml",
              "reports/sk/report.html", "reports/bal/lean.png",
              "reports/compare/compare.html", "rescued/damaged.parquet"):
        assert (tmp_path / f).exists(), f
    assert namespace["res"].trustworthy  # type: ignore[attr-defined]

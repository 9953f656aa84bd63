"""The layers of the package, as `make lint` checks them (import-linter contracts in
pyproject.toml): a wrong-way import fails."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LINT = Path(sys.executable).with_name("lint-imports")


def _lint(tree: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(LINT), "--config", str(tree / "pyproject.toml"),
                           "--no-cache"], cwd=tree, capture_output=True, text=True,
                          env={"PYTHONPATH": str(tree), "PATH": ""}, timeout=120)


def _copy(tmp_path: Path) -> Path:
    tree = tmp_path / "tree"
    shutil.copytree(ROOT / "ballbot_analysis", tree / "ballbot_analysis",
                    ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", tree / "pyproject.toml")
    return tree


def test_the_layers_hold_and_a_wrong_way_import_breaks_them(tmp_path):
    tree = _copy(tmp_path)
    ok = _lint(tree)
    assert ok.returncode == 0, ok.stdout + ok.stderr
    assert "0 broken" in ok.stdout
    # the reconstruction reaching up into the calibration estimators (the old cycle)
    recon = tree / "ballbot_analysis" / "reconstruct.py"
    recon.write_text(recon.read_text() + "\nfrom .calibration import cpi as _cpi  # noqa\n")
    bad = _lint(tree)
    assert bad.returncode != 0
    assert "ballbot_analysis.reconstruct is not allowed to import" in bad.stdout
    assert "ballbot_analysis.calibration" in bad.stdout


def test_container_decoding_does_not_know_profiles(tmp_path):
    tree = _copy(tmp_path)
    src = tree / "ballbot_analysis" / "io" / "containers" / "layout.py"
    src.write_text(src.read_text() + "\nfrom ...profiles import Profile  # noqa\n")
    bad = _lint(tree)
    assert bad.returncode != 0
    assert "Container decoding knows nothing of robot profiles BROKEN" in bad.stdout

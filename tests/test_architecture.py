"""The layers of the package, as `make lint` checks them (import-linter contracts in
pyproject.toml): a wrong-way import fails."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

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


# Records, while every module of the package is imported once, which package modules each
# module's code imports (``builtins.__import__`` sees every import statement as it runs,
# with the importer's globals): the runtime graph, facades and lazy loaders included.
_RECORD = r'''
import builtins, importlib, importlib.util, json, pkgutil, sys
edges = {}
plain = builtins.__import__
def record(name, globals=None, locals=None, fromlist=(), level=0):
    mod = plain(name, globals, locals, fromlist, level)
    g = globals or {}
    who = g.get("__name__") or ""
    if who.startswith("ballbot_analysis"):
        full = importlib.util.resolve_name("." * level + name, g.get("__package__")) \
            if level else name
        if full.startswith("ballbot_analysis"):
            got = edges.setdefault(who, set())
            got.add(full)
            got.update(f"{full}.{f}" for f in fromlist or () if f"{full}.{f}" in sys.modules)
    return mod
builtins.__import__ = record
import ballbot_analysis
names = [m.name for m in pkgutil.walk_packages(ballbot_analysis.__path__, "ballbot_analysis.")
         if not m.name.endswith("__main__")]   # __main__ runs the command line
for n in names:
    importlib.import_module(n)
builtins.__import__ = plain
with open(sys.argv[1], "w") as fh:
    json.dump({"modules": names, "edges": {k: sorted(v) for k, v in edges.items()}}, fh)
'''


def _runtime_graph(tree: Path, out: Path) -> dict:
    import json

    run = subprocess.run([sys.executable, "-c", _RECORD, str(out)], cwd=tree,
                         capture_output=True, text=True, timeout=300,
                         env={"PYTHONPATH": str(tree), "PATH": "", "MPLBACKEND": "Agg"})
    assert run.returncode == 0, run.stderr
    return json.loads(out.read_text())


def _layer_places(tree: Path) -> dict[str, tuple[int, int]]:
    """Each layer entry's (layer index from the top, sibling index; 0 for siblings that
    may import each other, ``a : b``)."""
    import tomllib

    contracts = tomllib.loads((tree / "pyproject.toml").read_text())["tool"]["importlinter"]
    layers = next(c for c in contracts["contracts"] if c["type"] == "layers")["layers"]
    place = {}
    for i, layer in enumerate(layers):
        independent = "|" in layer
        for j, name in enumerate(n.strip() for n in layer.replace(":", "|").split("|")):
            place[name] = (i, j if independent else 0)
    # the io package's own __init__ loads nothing (its names are loaded lazily): it sits
    # with the lowest io layer, so an eager facade there shows as a wrong-way import
    place["ballbot_analysis.io"] = place["ballbot_analysis.io.provenance"]
    return place


def wrong_way_loads(graph: dict, place: dict[str, tuple[int, int]]) -> list[tuple[str, str]]:
    """(module, a module its import loads that sits above it or beside it as an
    independent sibling). What ``import m`` loads: its parent packages, and everything
    their and its code imports, transitively; its own parent packages are not
    counted against it (they are loaded by any import of it)."""
    edges = {k: set(v) for k, v in graph["edges"].items()}

    def where(m: str) -> tuple[int, int] | None:
        names = [n for n in place if m == n or m.startswith(n + ".")]
        return place[max(names, key=len)] if names else None

    def parents(m: str) -> list[str]:
        parts = m.split(".")
        return [".".join(parts[:i]) for i in range(1, len(parts))]

    bad = []
    for m in graph["modules"]:
        here = where(m)
        assert here is not None, f"{m} is in no layer of the contract"
        seen, todo = set(), [m, *parents(m)]
        while todo:
            x = todo.pop()
            if x not in seen:
                seen.add(x)
                for y in edges.get(x, ()):
                    todo += [y, *parents(y)]
        for y in sorted(seen - set(parents(m)) - {m}):
            there = where(y)
            if there is not None and (there[0] < here[0] or (there[0] == here[0]
                                                             and there[1] != here[1])):
                bad.append((m, y))
    return bad


def test_the_runtime_import_graph_is_the_layer_graph(tmp_path):
    """What importing each module really loads (facades, package __init__ files and
    their lazy names included) obeys the layers; an eager facade import that the static
    contract cannot see, because the io package itself is in no layer, breaks it."""
    tree = _copy(tmp_path)
    place = _layer_places(tree)
    graph = _runtime_graph(tree, tmp_path / "graph.json")
    assert len(graph["modules"]) > 100 and graph["edges"]
    assert wrong_way_loads(graph, place) == []
    init = tree / "ballbot_analysis" / "io" / "__init__.py"
    init.write_text(init.read_text() + "\nfrom .ingest.logs import read_log  # noqa\n")
    assert _lint(tree).returncode == 0   # the static contract does not see it
    bad = wrong_way_loads(_runtime_graph(tree, tmp_path / "eager.json"), place)
    assert ("ballbot_analysis.results.base", "ballbot_analysis.io.ingest.logs") in bad
    assert ("ballbot_analysis.io.writers.logs", "ballbot_analysis.io.ingest.logs") in bad


LAZY_PACKAGES = ("io", "identify", "model", "tuning", "profiles", "report", "pipeline", "sim",
                 "motor", "sensors", "control", "validation", "results", "calibration")


@pytest.mark.parametrize("package", LAZY_PACKAGES)
def test_a_package_loads_its_names_on_first_use(package):
    """Importing a package loads none of its submodules; each exported name loads its
    home on first use; no exported name is also a submodule's (the import system would
    overwrite the one with the other); an unknown name is an AttributeError."""
    name = f"ballbot_analysis.{package}"
    code = (f"import sys, importlib, pkgutil\nP = importlib.import_module({name!r})\n"
            f"loaded = [m for m in sys.modules if m.startswith({name + '.'!r})]\n"
            "assert not loaded, loaded\n"
            "subs = {{m.name for m in pkgutil.iter_modules(P.__path__)}}\n"
            "assert not subs & set(P.__all__), subs & set(P.__all__)\n"
            "assert set(P.__all__) <= set(dir(P))\n"
            "for n in P.__all__:\n    getattr(P, n)\n"
            "try:\n    P.no_such_name\nexcept AttributeError as e:\n    print(e)\n")
    run = subprocess.run([sys.executable, "-c", code.replace("{{", "{").replace("}}", "}")],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert "has no attribute 'no_such_name'" in run.stdout

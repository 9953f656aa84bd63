"""The documentation: every public class and function has a docstring, the API reference
covers every public module, and the user's documents point only at each other."""

from __future__ import annotations

import inspect
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _docs_script(name: str):
    """A script of docs/ loaded as a module."""
    import importlib.util
    import types

    spec = importlib.util.spec_from_file_location(name, ROOT / "docs" / f"{name}.py")
    assert spec and spec.loader
    mod = types.ModuleType(name)
    spec.loader.exec_module(mod)
    return mod


def _modules():
    """The package's modules, but the command line: the ones the API site must cover."""
    return _docs_script("check_api").package_modules()


def _public():
    """(qualified name, object) of every exported class and function and of the public
    methods of the exported classes."""
    seen = set()
    for mod in _modules():
        for name in getattr(mod, "__all__", []):
            obj = getattr(mod, name)
            if not (inspect.isclass(obj) or inspect.isfunction(obj)) or id(obj) in seen:
                continue
            if not getattr(obj, "__module__", "").startswith("ballbot_analysis"):
                continue
            seen.add(id(obj))
            yield f"{obj.__module__}.{obj.__qualname__}", obj
            if inspect.isclass(obj):
                for mname, meth in vars(obj).items():
                    if mname.startswith("_") or not callable(meth):
                        continue
                    if isinstance(meth, staticmethod | classmethod):
                        meth = meth.__func__
                    yield f"{obj.__module__}.{obj.__qualname__}.{mname}", meth


def test_every_public_class_and_function_has_a_docstring():
    missing = [name for name, obj in _public() if not (inspect.getdoc(obj) or "").strip()]
    assert not missing, "no docstring: " + ", ".join(missing)


def test_the_api_reference_covers_every_module_that_exports_names():
    pages = "\n".join(p.read_text() for p in (ROOT / "docs" / "api").glob("*.md"))
    documented = set(re.findall(r"automodule:: (\S+)", pages))
    for mod in _modules():
        if getattr(mod, "__all__", None) and mod.__name__ not in documented:
            # a package's names are documented in the modules that define them
            defined = {getattr(mod, n).__module__ for n in mod.__all__
                       if hasattr(getattr(mod, n), "__module__")}
            assert defined <= documented | {mod.__name__}, (mod.__name__, defined - documented)


def test_user_documents_refer_only_to_documents_in_the_repository():
    texts = [*ROOT.glob("docs/*.md"), *ROOT.glob("docs/api/*.md"), ROOT / "README.md",
             *ROOT.glob("ballbot_analysis/**/*.py")]
    for f in texts:
        s = f.read_text(encoding="utf-8")
        assert not re.search(r"MODEL\.md|LOGS\.md|\.\./shared|spec/", s), f
        for target in re.findall(r"\]\(([\w./-]+\.md)(?:#[\w-]*)?\)", s):
            assert (f.parent / target).exists(), (f, target)


def test_the_profile_key_reference_is_current_and_complete():
    """docs/profile-keys.md is what docs/make_profile_keys.py writes now, and it names
    every key the loader accepts: each is tried in a profile and found in the table."""
    import tomllib

    from ballbot_analysis.profiles import shipped_dir

    root = ROOT
    mod = _docs_script("make_profile_keys")
    assert (root / "docs" / "profile-keys.md").read_text(encoding="utf-8") == mod.text(), \
        "docs/profile-keys.md is stale: run python docs/make_profile_keys.py"
    table = (root / "docs" / "profile-keys.md").read_text(encoding="utf-8")
    documented = set(re.findall(r"^\| `([^`]+)`", table, re.M))

    def keys(d, prefix=""):
        for k, v in d.items():
            if isinstance(v, dict):
                yield from keys(v, f"{prefix}{k}.")
            elif isinstance(v, list) and v and isinstance(v[0], dict):
                for item in v:
                    yield from keys(item, f"{prefix}{k}[].")
            else:
                yield prefix + k

    used = set()
    for name in ("simbot", "ball_rider"):
        used |= set(keys(tomllib.loads((shipped_dir() / f"{name}.toml").read_text())))
    used |= set(keys(tomllib.loads((root / "benchmarks" / "real_logs" / "rob311.toml")
                                   .read_text())))
    missing = sorted(k for k in used if k not in documented)
    assert not missing, missing
    for key in ("safety.fall_test", "source.columns", "source.header", "source.extra_values",
                "source.files[].join", "source.command_limit", "controller.gain_unit"):
        assert key in documented, key


CI = ROOT / "docs" / "ci"


def _ci_jobs():
    """(the GitHub workflow's run lines, the GitLab job's script lines)."""
    from ruamel.yaml import YAML

    yaml = YAML(typ="safe")
    gh = yaml.load((CI / "github-logs.yml").read_text())
    gl = yaml.load((CI / "gitlab-ci.yml").read_text())
    steps = gh["jobs"]["analyse"]["steps"]
    return [s["run"] for s in steps if "run" in s], list(gl["analyse-logs"]["script"])


def test_the_ci_recipes_are_valid_workflows_of_their_ci_systems():
    """Both files against the GitHub-workflow and GitLab-CI schemas (the validator's own
    copies, no network)."""
    exe = Path(sys.executable).with_name("check-jsonschema")
    for schema, name in (("vendor.github-workflows", "github-logs.yml"),
                         ("vendor.gitlab-ci", "gitlab-ci.yml")):
        run = subprocess.run([str(exe), "--builtin-schema", schema, str(CI / name)],
                             capture_output=True, text=True, timeout=120)
        assert run.returncode == 0, run.stdout + run.stderr


def test_the_ci_recipes_run_the_documented_commands_and_save_a_red_runs_cache():
    """The jobs install pinned and run the lines the suite runs (docs/ci.md's
    ci-commands block, executed by tests/test_cli.py); the cache is saved when the run
    fails too; the JUnit action has its permission; no Parquet table is uploaded."""
    import re

    from ruamel.yaml import YAML

    doc = (ROOT / "docs" / "ci.md").read_text()
    block = re.search(r"<!-- ci-commands -->\s*```sh\n(.*?)```", doc, re.S).group(1)
    runs = [ln for ln in block.splitlines() if ln.startswith("ballbot ")]
    install = "pip install . -c docs/ci/constraints.txt"
    for lines in _ci_jobs():
        assert [ln for ln in lines if ln.startswith("ballbot ")] == runs
        assert install in lines and lines.index(install) < lines.index(runs[0])
    yaml = YAML(typ="safe")
    gh = yaml.load((CI / "github-logs.yml").read_text())
    assert gh["permissions"]["checks"] == "write"
    steps = gh["jobs"]["analyse"]["steps"]
    save = next(s for s in steps if s.get("uses", "").startswith("actions/cache/save"))
    assert save["if"] == "always()" and "hashFiles('docs/ci/constraints.txt')" in save[
        "with"]["key"] and "demo.toml" not in save["with"]["key"]
    upload = next(s for s in steps if s.get("uses", "").startswith("actions/upload-artifact"))
    assert "!reports/ci/**/*.parquet" in upload["with"]["path"]
    gl = yaml.load((CI / "gitlab-ci.yml").read_text())["analyse-logs"]
    assert any(c.get("when") == "always" and "reports/ci" in c["paths"] for c in gl["cache"])
    assert "reports/ci/**/*.parquet" in gl["artifacts"]["exclude"]


def test_the_ci_constraints_pin_every_dependency_within_its_declared_range():
    """Every runtime dependency of pyproject.toml is pinned, inside its declared range,
    and at most once."""
    import tomllib

    from packaging.requirements import Requirement
    from packaging.utils import canonicalize_name

    pins: dict[str, str] = {}
    for line in (CI / "constraints.txt").read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            name, version = line.split("==")
            assert canonicalize_name(name) not in pins, name
            pins[canonicalize_name(name)] = version.strip()
    declared = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    for text in declared:
        req = Requirement(text)
        got = pins.get(canonicalize_name(req.name))
        assert got is not None, f"{req.name} is not pinned in docs/ci/constraints.txt"
        assert req.specifier.contains(got, prereleases=True), (req.name, got, str(req))

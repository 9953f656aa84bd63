"""The documentation: every public class and function has a docstring, the API reference
covers every public module, and the user's documents point only at each other."""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import re
from pathlib import Path

import ballbot_analysis

ROOT = Path(__file__).resolve().parents[1]


def _modules():
    """The package's modules, but the command line (its help texts are its documentation)."""
    for m in pkgutil.walk_packages(ballbot_analysis.__path__, "ballbot_analysis."):
        if m.name.endswith("__main__") or m.name.startswith("ballbot_analysis.cli"):
            continue
        yield importlib.import_module(m.name)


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
    import importlib.util
    import tomllib
    import types

    from ballbot_analysis.profiles import shipped_dir

    root = Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location("make_keys", root / "docs" /
                                                  "make_profile_keys.py")
    assert spec and spec.loader
    mod = types.ModuleType("make_keys")
    spec.loader.exec_module(mod)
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

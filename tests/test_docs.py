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

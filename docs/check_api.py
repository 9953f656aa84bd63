"""Does the built API site document every name the package exports?

    python docs/check_api.py build/docs

Reads the site's object inventory (``objects.inv``, written by Sphinx) and checks every
name in every ``__all__`` of the package (the command line aside: its help texts are its
documentation). A name counts as documented when the inventory holds it under the module
that exports it or under the module that defines it. Run by ``make docs``, after the
build; exits 1 and lists the missing names.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import sys
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType


def package_modules() -> Iterator[ModuleType]:
    """The package's modules, imported, but the command line (its help texts are its
    documentation) and ``__main__`` (which runs it)."""
    import ballbot_analysis

    for m in pkgutil.walk_packages(ballbot_analysis.__path__, "ballbot_analysis."):
        if m.name.endswith("__main__") or m.name.startswith("ballbot_analysis.cli"):
            continue
        yield importlib.import_module(m.name)


def exported() -> Iterator[tuple[str, set[str]]]:
    """(exported name, the dotted names it may be documented under) per export: the
    exporting module, the defining module of a class or function, and for a constant
    any module of the package that holds the same object under that name."""
    modules = list(package_modules())
    for mod in modules:
        for name in getattr(mod, "__all__", []):
            obj = getattr(mod, name)
            where = {f"{mod.__name__}.{name}"}
            home = getattr(obj, "__module__", None)
            if (inspect.isclass(obj) or inspect.isfunction(obj)) and home:
                where.add(f"{home}.{obj.__qualname__}")
            elif not inspect.ismodule(obj):
                where |= {f"{m.__name__}.{name}" for m in modules
                          if getattr(m, name, None) is obj}
            yield f"{mod.__name__}.{name}", where


def documented(site: Path) -> set[str]:
    """Every Python object's dotted name in the site's inventory."""
    from sphinx.util.inventory import InventoryFile

    with open(site / "objects.inv", "rb") as fh:
        inv = InventoryFile.load(fh, "", lambda base, uri: uri)
    return {name for kind, items in inv.items() if kind.startswith("py:") for name in items}


def missing(site: Path) -> list[str]:
    """The exported names the site does not document."""
    have = documented(site)
    return sorted({name for name, where in exported() if not where & have})


def main(argv: list[str]) -> int:
    site = Path(argv[0] if argv else "build/docs")
    if not (site / "objects.inv").is_file():
        print(f"{site}: no objects.inv (build the site first: make docs)", file=sys.stderr)
        return 2
    gone = missing(site)
    if gone:
        print(f"the API site ({site}) does not document {len(gone)} exported name(s):\n  "
              + "\n  ".join(gone), file=sys.stderr)
        return 1
    print(f"the API site documents every exported name ({site})")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

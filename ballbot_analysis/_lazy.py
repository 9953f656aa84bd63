"""Packages that load their submodules on first use (the scientific-Python convention).

A package's ``__init__`` names what it exports and where each name lives; ``attach``
gives it a module ``__getattr__`` that imports the home module when the name is first
read, so that importing a package loads nothing but the package itself, and the import
graph at run time is the graph of what each module imports at its top::

    __all__ = ["load"]
    __getattr__, __dir__ = attach(__name__, {"load": ".loading"})

A submodule is an attribute too (``package.submodule`` loads it). The package keeps its
names under ``if TYPE_CHECKING:`` for type checkers and editors.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping
from typing import Any


def attach(package: str, homes: Mapping[str, str]
           ) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``(__getattr__, __dir__)`` for ``package``, whose exported names (its ``__all__``)
    live in ``homes`` (name -> module, relative to the package as in an import
    statement)."""

    def __getattr__(name: str) -> Any:
        home = homes.get(name)
        module = sys.modules[package]
        if home is None:  # a submodule, or no such name
            try:
                return importlib.import_module(f"{package}.{name}")
            except ModuleNotFoundError as err:
                if err.name != f"{package}.{name}":
                    raise
                raise AttributeError(f"module {package!r} has no attribute {name!r}"
                                     ) from None
        value = getattr(importlib.import_module(home, package), name)
        setattr(module, name, value)  # later look-ups skip this function
        return value

    def __dir__() -> list[str]:
        return sorted({*vars(sys.modules[package]), *homes})

    return __getattr__, __dir__

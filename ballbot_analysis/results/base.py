"""The protocol every result follows: ``to_dict`` / ``from_dict``, ``save`` / ``load``,
``to_frame``, ``plot``; frozen; its provenance (``manifest``) carried with it, so that
``save`` writes the bytes the command line writes.

>>> from ballbot_analysis.results import Estimate
>>> e = Estimate.from_dict({"value": 2.0, "std": 0.1, "ci95": [1.8, 2.2]})
>>> e.relative_std, e.contains(2.15), e.to_dict()["ci95"]
(0.05, True, [1.8, 2.2])
"""

from __future__ import annotations

import dataclasses
import html
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Self

from ..errors import ConfigError
from ..io.writers.canonical import read_json, write_json

__all__ = ["Estimate", "Result"]


@dataclass(frozen=True)
class Estimate:
    """An estimated quantity: value, standard deviation and 95 % interval."""

    value: float
    std: float | None = None
    ci95: tuple[float, float] | None = None

    @property
    def relative_std(self) -> float | None:
        """``std / |value|`` (None without a std or for a zero value)."""
        if self.std is None or self.value == 0:
            return None
        return self.std / abs(self.value)

    def contains(self, x: float) -> bool:
        """Whether ``x`` lies in the 95 % interval."""
        if self.ci95 is None:
            raise ValueError("this estimate has no interval")
        return self.ci95[0] <= x <= self.ci95[1]

    def to_dict(self) -> dict[str, Any]:
        """``{"value", "std", "ci95"}`` as JSON data."""
        return {"value": self.value, "std": self.std,
                "ci95": None if self.ci95 is None else list(self.ci95)}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Estimate:
        """From ``{"value", "std"?, "ci95"?}`` (other keys are ignored)."""
        ci = d.get("ci95")
        return cls(float(d["value"]), None if d.get("std") is None else float(d["std"]),
                   None if ci is None else (float(ci[0]), float(ci[1])))


class Result:
    """Base of the results. Subclasses are frozen dataclasses with a ``manifest`` field,
    a ``schema`` and their own ``to_dict`` / ``_from_dict`` / ``to_frame`` / ``plot``."""

    schema: ClassVar[str] = ""
    manifest: dict[str, Any] | None
    #: how :meth:`load` words a file whose keys are missing or malformed
    malformed: ClassVar[str] = "not a readable {what} (key {err} is missing or malformed)"

    @classmethod
    def file_kind(cls) -> str:
        """What a file of this result is called in messages."""
        return f"{cls.schema or cls.__name__} file"

    def to_dict(self) -> dict[str, Any]:
        """The result as JSON data, its manifest included when it has one."""
        raise NotImplementedError

    @classmethod
    def _from_dict(cls, d: dict[str, Any]) -> Self:
        raise NotImplementedError

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Self:
        """The result from its JSON data (``d["schema"]`` must be the class's)."""
        if d.get("schema") != cls.schema:
            raise ConfigError(f"key 'schema': expected {cls.schema}, found "
                              f"{d.get('schema')!r}")
        return cls._from_dict(d)

    def to_frame(self) -> Any:
        """The result as a table (each subclass defines its own)."""
        raise NotImplementedError

    def _repr_html_(self) -> str:
        """How a notebook shows the result: its kind and its table (:meth:`to_frame`,
        which pandas cuts to its display rows), not the dataclass's field dump."""
        head = html.escape(f"{type(self).__name__} ({self.schema})" if self.schema
                           else type(self).__name__)
        return f"<p><b>{head}</b></p>\n" + self.to_frame()._repr_html_()

    def with_manifest(self, manifest: dict[str, Any] | None, **fields: Any) -> Self:
        """A copy carrying ``manifest`` (and other provenance fields, e.g. ``inputs``)."""
        return dataclasses.replace(self, manifest=manifest, **fields)  # type: ignore[type-var]

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write :meth:`to_dict` as JSON, atomically: the bytes the command line writes
        for a result with the same manifest."""
        return write_json(path, self.to_dict())

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Self:
        """Read a result's JSON file; an error names the file and the key."""
        p = Path(path)
        d = read_json(p, cls.file_kind())
        try:
            return cls.from_dict(d)
        except ConfigError as err:
            raise ConfigError(f"{p}: {err}") from err
        except (KeyError, TypeError, ValueError, AttributeError, IndexError) as err:
            raise ConfigError(f"{p}: " + cls.malformed.format(what=cls.file_kind(), err=err)) \
                from err

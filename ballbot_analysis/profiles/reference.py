"""Every key of a robot profile, from the schema itself: where it lives, its unit, its
default and what it means (``docs/profile-keys.md`` is this table).

>>> rows = {r["key"]: r for r in key_reference()}
>>> rows["safety.fall_lean"]["unit"], rows["safety.fall_test"]["default"]
('rad', "'combined'")
"""

from __future__ import annotations

import typing
from typing import Any

from pydantic import BaseModel

from .schema import Profile
from .units import SIUnit

HEADER = ("| key | unit (stored in) | default | meaning |\n"
          "|---|---|---|---|\n")


def _models(annotation: Any) -> list[type[BaseModel]]:
    args = typing.get_args(annotation) or (annotation,)
    return [a for a in args if isinstance(a, type) and issubclass(a, BaseModel)]


def _unit(field: Any) -> str:
    return next((str(m) for m in field.metadata if isinstance(m, SIUnit)), "")


def key_reference(model: type[BaseModel] = Profile, prefix: str = "") -> list[dict[str, str]]:
    """One row per key (a list of tables as ``key[]``, its keys as ``key[].sub``; the
    variants of a section, e.g. the drive's types, each with their own keys)."""
    rows: list[dict[str, str]] = []
    for name, f in model.model_fields.items():
        key = prefix + (f.alias or name)
        origin = typing.get_origin(f.annotation)
        inner = _models(typing.get_args(f.annotation)[0]) if origin is list and \
            typing.get_args(f.annotation) else []
        subs = _models(f.annotation)
        if inner:
            rows.append({"key": f"{key}[]", "unit": "", "default": "",
                         "meaning": f.description or f"tables of {inner[0].__name__}"})
            rows += key_reference(inner[0], f"{key}[].")
        elif subs and origin is not list:
            for sub in subs:
                rows += key_reference(sub, f"{key}.")
        else:
            default = "required" if f.is_required() else repr(f.get_default(
                call_default_factory=True))
            choices = [c for a in (typing.get_args(f.annotation) if origin is not
                                   typing.Literal else (f.annotation,))
                       if typing.get_origin(a) is typing.Literal
                       for c in typing.get_args(a)] if origin is not typing.Literal else \
                list(typing.get_args(f.annotation))
            meaning = (f.description or "").replace("|", "/")
            if choices:
                meaning = f"one of {', '.join(repr(c) for c in choices)}" + (
                    f"; {meaning}" if meaning else "")
            rows.append({"key": key, "unit": _unit(f), "default": default, "meaning": meaning})
    return _dedupe(rows)


def _dedupe(rows: list[dict[str, str]]) -> list[dict[str, str]]:
    """A key that several variants share (``drive.type``) listed once."""
    seen: dict[str, dict[str, str]] = {}
    for r in rows:
        if r["key"] in seen:
            had = seen[r["key"]]
            if r["default"] not in had["default"].split(" / "):
                had["default"] += f" / {r['default']}"
            if r["meaning"] and r["meaning"] != had["meaning"]:
                both = had["meaning"].startswith("one of ") and r["meaning"].startswith(
                    "one of ")
                had["meaning"] = (f"{had['meaning']}, {r['meaning'][7:]}" if both else
                                  f"{had['meaning']} / {r['meaning']}" if had["meaning"]
                                  else r["meaning"])
        else:
            seen[r["key"]] = dict(r)
    return list(seen.values())


def markdown() -> str:
    """The table, as the docs show it."""
    return HEADER + "".join(f"| `{r['key']}` | {r['unit']} | {r['default']} | {r['meaning']} |\n"
                            for r in key_reference())

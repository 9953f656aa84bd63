"""Parsing of repeated ``key=value`` CLI options into typed values."""

from __future__ import annotations

import json
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from ..errors import ConfigError


@contextmanager
def options_named(names: Mapping[str, str]) -> Iterator[None]:
    """The library's errors about its parameters (``segment_s: expected ...``) said with
    the command-line option that set them: ``{"segment_s": "--segment"}`` turns that
    message into ``option --segment: segment_s: expected ...``."""
    try:
        yield
    except ConfigError as err:
        text = str(err)
        for param, option in names.items():
            if text.startswith((f"{param}:", f"{param} (", f"{param}[", f"{param} '")):
                raise ConfigError(f"option {option}: {text}") from err
        raise


def parse_value(text: str) -> Any:
    """JSON if it parses (numbers, lists, true/false), else the string itself."""
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def parse_pairs(items: list[str] | None, option: str) -> dict[str, Any]:
    """``["a=1", "b=[1,2]"]`` -> ``{"a": 1, "b": [1, 2]}``; errors name the option."""
    out: dict[str, Any] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"option {option}: expected KEY=VALUE, found {item!r}")
        out[key.strip()] = parse_value(value.strip())
    return out


def parse_push(text: str) -> dict[str, float]:
    """``"t=5,duration=2,force=10,direction_deg=90,height=0.5"`` -> a push table."""
    out: dict[str, float] = {}
    for part in text.split(","):
        key, sep, value = part.partition("=")
        if not sep:
            raise ConfigError(f"option --push: expected t=..,duration=..,force=..[,direction_deg="
                              f"..][,height=..], found {text!r}")
        try:
            out[key.strip()] = float(value)
        except ValueError as err:
            raise ConfigError(f"option --push: '{key.strip()}' must be a number, found "
                              f"{value!r}") from err
    missing = {"t", "duration", "force"} - set(out)
    if missing:
        raise ConfigError(f"option --push: missing {', '.join(sorted(missing))} in {text!r}")
    return out


# The options most commands share, with one help text each.
def robot_option(default: Any = ...) -> Any:
    import typer

    return typer.Option(default, "--robot", help="Robot profile: a name (simbot, ball_rider) "
                                                 "or the path of a .toml profile.")


def calibration_option() -> Any:
    import typer

    return typer.Option(None, "--calibration", help="CPI (ballbot.cpi/1) and/or yaw "
                                                    "(ballbot.yaw/1) calibration JSON; repeat "
                                                    "the option for both.")


def recover_option() -> Any:
    import typer

    return typer.Option(False, "--recover", help="Read what is intact of damaged files "
                                                 "(truncated MCAP, broken bag index); "
                                                 "what was lost is reported.")


def overwrite_option() -> Any:
    import typer

    return typer.Option(False, "--overwrite", help="Replace outputs that exist and were not "
                                                   "written by this command before (files "
                                                   "other than its own are never deleted).")


def input_paths(profile: Any, *groups: Any) -> list[Path]:
    """Every path a command reads (logs, calibrations, params, the profile's file), so that
    no output can land on one of them."""
    from ..profiles import source_of

    out: list[Path] = []
    src = source_of(profile) if profile is not None else "<dict>"
    if not src.startswith("<"):
        out.append(Path(src))
    for g in groups:
        if g is None:
            continue
        out += [Path(p) for p in (g if isinstance(g, list | tuple) else [g])]
    return out


def plant_of(result: Any, path: Path, hint: str = "") -> dict[str, float]:
    """The identified plant of the ``--params`` file ``path`` (its
    :meth:`~ballbot_analysis.identify.IdentificationResult.plant_values`), refused naming
    the option and file, before any work, when it is not a body."""
    try:
        return dict(result.plant_values())
    except ConfigError as err:
        raise ConfigError(f"option --params {path}: {err}{hint}") from err


def load_calibrations(paths: list[Path] | None, profile: Any) -> list[Any] | None:
    """The ``--calibration`` files, read and checked against the robot before any work
    (a bad file is an error naming it, never a silently skipped stage)."""
    from ..calibration import load_checked

    return load_checked(paths, profile)

"""Find, load and validate robot profiles; write a profile with new values."""

from __future__ import annotations

import os
import re
import tomllib
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from ..errors import ConfigError
from .paths import available
from .schema import SCHEMA, Profile

#: the largest profile file read (a larger one is not a profile)
PROFILE_BYTES_MAX = 1 << 20


def _not_a_file(path: Path) -> str:
    """Why ``path`` is not a profile file to read: what it is instead."""
    import stat

    try:
        mode = path.stat().st_mode
    except FileNotFoundError:
        return ("a symbolic link to nothing" if path.is_symlink() else "no such file")
    except OSError as err:  # a loop of links, a name too long, no permission
        return f"cannot be read ({err.strerror or err})"
    kind = ("a folder" if stat.S_ISDIR(mode) else "a FIFO" if stat.S_ISFIFO(mode)
            else "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode)
            else "a socket" if stat.S_ISSOCK(mode) else "not a regular file")
    return f"is {kind}, not a profile file (a .toml file)"


def _resolve(name_or_path: str | os.PathLike[str]) -> Path:
    text = os.fspath(name_or_path)
    candidate = Path(text)
    if candidate.suffix == ".toml" or os.sep in text or "/" in text:
        if not candidate.is_file():
            raise ConfigError(f"robot profile {text}: {_not_a_file(candidate)}")
        return candidate
    found = available()
    if text not in found:
        names = ", ".join(sorted(found)) or "none"
        raise ConfigError(
            f"robot profile '{text}': not found by name (shipped and on the search path: {names}); "
            "give a path to a .toml file for your own robot"
        )
    return found[text]


def _key(loc: Iterable[Any], tags: Callable[[list[str], Any], bool] | None = None) -> str:
    parts: list[str] = []
    for p in loc:
        if isinstance(p, int):
            parts[-1:] = [f"{parts[-1]}[{p}]" if parts else f"[{p}]"]
        elif (p in ("sim", "omniwheel", "mouse", "encoders") and parts and parts[-1] in (
                "drive", "odometry")) or (tags is not None and tags(parts, p)):
            continue  # discriminated-union tag, not a key the user wrote
        else:
            parts.append("schema" if p == "schema_" else str(p))
    return ".".join(parts) or "(top level)"


def _shown(value: Any) -> str:
    """A value as a message shows it: a table by its keys (never the whole of it), any
    other value's repr cut to 80 characters."""
    if isinstance(value, dict):
        keys = ", ".join(map(str, list(value)[:8])) + (", ..." if len(value) > 8 else "")
        return f"a table with keys {keys}" if value else "an empty table"
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def format_validation_error(source: str, err: ValidationError,
                            tags: Callable[[list[str], Any], bool] | None = None) -> str:
    """One line per problem, naming its key; ``tags(parts, p)`` tells which location
    parts are the tags of discriminated unions (not keys the user wrote)."""
    lines = [f"{source}: invalid ({err.error_count()} problem{'s' * (err.error_count() > 1)})"]
    for e in err.errors():
        key = _key(e["loc"], tags)
        if e["type"] == "missing":
            what = "required key is missing"
        elif e["type"] == "extra_forbidden":
            what = f"unknown key (found value {_shown(e['input'])})"
        elif e["type"] == "union_tag_not_found":  # the key that says which kind of table
            tag = str((e.get("ctx") or {}).get("discriminator", "type")).strip("'\"")
            key, what = f"{key}.{tag}", "required key is missing (it says which kind of " \
                "table this is)"
        else:
            msg = e["msg"].removeprefix("Value error, ")
            if key == "(top level)" and isinstance(e["input"], dict):
                what = msg  # a check of the whole file: its text names what it checked
            elif "found" in msg:
                what = msg
            else:
                what = f"{msg} (found {_shown(e['input'])})"
            # a check of the whole profile names its key first ("controller.x: ...")
            head, sep, rest = what.partition(": ")
            if key == "(top level)" and sep and re.fullmatch(r"[a-z_]+(\.[A-Za-z0-9_-]+)*",
                                                             head):
                key, what = head, rest
        lines.append(f"  key '{key}': {what}")
    return "\n".join(lines)


def load_dict(data: dict[str, Any], source: str = "<dict>") -> Profile:
    """Validate a profile given as a mapping (what a TOML file parses to)."""
    try:
        profile = Profile.model_validate(data)
    except ValidationError as err:
        raise ConfigError(format_validation_error(f"robot profile {source}", err)) from err
    if profile.schema_ != SCHEMA:  # pragma: no cover - Literal already enforces it
        raise ConfigError(f"robot profile {source}: key 'schema': expected {SCHEMA}")
    object.__setattr__(profile, "__source__", source)
    return profile


def load(name_or_path: str | os.PathLike[str] | Profile) -> Profile:
    """Load and validate a robot profile by shipped name or by path.

    Raises :class:`~ballbot_analysis.errors.ConfigError` naming the file and key.
    """
    if isinstance(name_or_path, Profile):
        return name_or_path
    path = _resolve(name_or_path)
    return load_dict(_parse(read_profile_text(path), path), str(path))


def read_profile_text(path: Path) -> str:
    """The text of a profile file: a regular file of at most 1 MiB of UTF-8."""
    return read_config_text(path, "robot profile")


def read_config_text(path: Path, what: str) -> str:
    """The text of a small config file (a profile, a pipeline): a regular file of at most
    1 MiB of UTF-8; errors name ``what`` and the file."""
    import stat

    try:
        st = path.stat()
        if not stat.S_ISREG(st.st_mode):
            raise ConfigError(f"{what} {path}: not a regular file")
        if st.st_size > PROFILE_BYTES_MAX:
            raise ConfigError(f"{what} {path}: {st.st_size} bytes; a {what} is a small TOML "
                              f"file (at most {PROFILE_BYTES_MAX} bytes)")
        raw = path.read_bytes()
    except FileNotFoundError as err:
        raise ConfigError(f"{what} {path}: no such file") from err
    except OSError as err:
        raise ConfigError(f"{what} {path}: cannot read ({err.strerror})") from err
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ConfigError(f"{what} {path}: not UTF-8 text (byte {raw[err.start]:#04x} "
                          f"at position {err.start}); save it as UTF-8 TOML") from err


TOML_DEPTH_MAX = 16        # a profile, pipeline or cost file nests three or four deep
TOML_INT_MAX = 2**63 - 1   # what TOML itself promises to hold


def parse_toml(text: str, what: str, path: Path | str) -> dict[str, Any]:
    """``text`` parsed as TOML, with the errors a hostile file could cause named: invalid
    TOML, nesting deeper than :data:`TOML_DEPTH_MAX`, an integer beyond 64 bits."""
    where = f"{what} {path}"
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{where}: not valid TOML: {err}") from err
    except RecursionError as err:  # arrays or inline tables nested thousands deep
        raise ConfigError(f"{where}: nested thousands of levels deep; a {what} nests "
                          f"at most {TOML_DEPTH_MAX}") from err
    except ValueError as err:      # an integer of more digits than Python converts
        raise ConfigError(f"{where}: holds an integer of thousands of digits; expected "
                          f"integers within ±{TOML_INT_MAX} (64 bits)") from err

    def walk(value: Any, key: str, depth: int) -> None:
        if depth > TOML_DEPTH_MAX:
            raise ConfigError(f"{where}: key '{key}': nested {depth} levels deep; a {what} "
                              f"nests at most {TOML_DEPTH_MAX}")
        if isinstance(value, dict):
            for k, v in value.items():
                walk(v, f"{key}.{k}" if key else str(k), depth + 1)
        elif isinstance(value, list):
            for i, v in enumerate(value):
                walk(v, f"{key}[{i}]", depth + 1)
        elif isinstance(value, int) and not isinstance(value, bool) \
                and abs(value) > TOML_INT_MAX:
            raise ConfigError(f"{where}: key '{key}': the integer has {len(str(abs(value)))} "
                              f"digits; expected one within ±{TOML_INT_MAX} (64 bits)")

    walk(data, "", 0)
    return data


def _parse(text: str, path: Path) -> dict[str, Any]:
    return parse_toml(text, "robot profile", path)


def source_of(profile: Profile) -> str:
    """The file a profile was loaded from (or ``<dict>``)."""
    return str(getattr(profile, "__source__", "<dict>"))


def resolve_profile(profile: Profile | str | os.PathLike[str] | None,
                    logs: Sequence[Any]) -> Profile:
    """The profile given, else the one the logs were ingested or simulated with (their
    ``attrs["robot"]``, which must name one robot)."""
    if profile is not None:
        return load(profile)
    names = {log.attrs.get("robot") for log in logs}
    if len(names) != 1 or None in names:
        raise ConfigError("no robot profile given and the logs do not name one robot "
                          f"(attrs['robot']: {sorted(map(str, names))})")
    return load(str(names.pop()))


def updated_toml(profile: Profile, updates: Mapping[str, Mapping[str, Any]], name: str,
                 description: str) -> str:
    """The TOML text of ``profile``'s own file with the tables in ``updates`` updated
    (values with units as text: ``{"body": {"mass": "9.1 kg"}}``), renamed. The result
    is validated as a profile before it is returned."""
    import tomli_w

    src = Path(source_of(profile))
    data = _parse(read_profile_text(src), src)
    for table, values in updates.items():
        data.setdefault(table, {}).update(values)
    data["name"] = name
    data["description"] = description
    load_dict(data, name)  # still a valid profile
    return tomli_w.dumps(data)

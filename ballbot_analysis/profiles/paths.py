"""Where robot profiles are found by name (no profile is read here, so listing them
loads neither pydantic nor numpy)."""

from __future__ import annotations

import os
from pathlib import Path

#: the environment variable of extra profile folders (``os.pathsep``-separated)
ENV_VAR = "BALLBOT_PROFILE_PATH"


def shipped_dir() -> Path:
    """The folder of the profiles shipped inside the package (``simbot``, ``ball_rider``)."""
    from importlib.resources import files

    return Path(str(files(__package__) / "robots"))


def search_path() -> list[Path]:
    """Folders searched for a profile given by name, first match wins.

    ``$BALLBOT_PROFILE_PATH`` (os.pathsep-separated), then ``./pipelines/robots``,
    then the profiles shipped inside the package.
    """
    dirs = [Path(p) for p in os.environ.get(ENV_VAR, "").split(os.pathsep) if p]
    dirs.append(Path.cwd() / "pipelines" / "robots")
    dirs.append(shipped_dir())
    seen: list[Path] = []
    for d in dirs:
        if d not in seen:
            seen.append(d)
    return seen


def available() -> dict[str, Path]:
    """Profile names that :func:`load` finds by name, with their files."""
    found: dict[str, Path] = {}
    for d in search_path():
        if d.is_dir():
            for f in sorted(d.glob("*.toml")):
                found.setdefault(f.stem, f)
    return found

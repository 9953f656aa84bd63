"""Robot profiles: find, load and validate.

>>> from ballbot_analysis import profiles
>>> simbot = profiles.load("simbot")          # a shipped profile, by name
>>> simbot.ball.radius
0.1013
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import attach

__all__ = [
    "ENV_VAR",
    "PROFILE_BYTES_MAX",
    "SCHEMA",
    "Profile",
    "available",
    "format_validation_error",
    "load",
    "load_dict",
    "parse_toml",
    "read_config_text",
    "read_profile_text",
    "resolve_profile",
    "search_path",
    "shipped_dir",
    "source_of",
    "updated_toml",
]

__getattr__, __dir__ = attach(__name__, {
    "ENV_VAR": ".paths",
    "PROFILE_BYTES_MAX": ".loading",
    "Profile": ".schema",
    "SCHEMA": ".schema",
    "available": ".paths",
    "format_validation_error": ".loading",
    "load": ".loading",
    "load_dict": ".loading",
    "parse_toml": ".loading",
    "read_config_text": ".loading",
    "read_profile_text": ".loading",
    "resolve_profile": ".loading",
    "search_path": ".paths",
    "shipped_dir": ".paths",
    "source_of": ".loading",
    "updated_toml": ".loading",
})

if TYPE_CHECKING:  # what the names are, for type checkers and editors
    from .loading import (
        PROFILE_BYTES_MAX,
        format_validation_error,
        load,
        load_dict,
        parse_toml,
        read_config_text,
        read_profile_text,
        resolve_profile,
        source_of,
        updated_toml,
    )
    from .paths import ENV_VAR, available, search_path, shipped_dir
    from .schema import SCHEMA, Profile

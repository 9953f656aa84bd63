"""Robot profiles: find, load and validate.

>>> from ballbot_analysis import profiles
>>> simbot = profiles.load("simbot")          # a shipped profile, by name
>>> simbot.ball.radius
0.1013
"""

from .loading import (
    ENV_VAR,
    PROFILE_BYTES_MAX,
    available,
    format_validation_error,
    load,
    load_dict,
    parse_toml,
    read_config_text,
    read_profile_text,
    resolve_profile,
    search_path,
    shipped_dir,
    source_of,
    updated_toml,
)
from .schema import SCHEMA, Profile

__all__ = ["ENV_VAR", "PROFILE_BYTES_MAX", "SCHEMA", "Profile", "available",
           "format_validation_error", "load", "load_dict", "parse_toml", "read_config_text",
           "read_profile_text", "resolve_profile", "search_path", "shipped_dir", "source_of",
           "updated_toml"]

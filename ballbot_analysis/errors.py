"""The project's exception hierarchy.

Every error that a user can cause (bad file, bad config, bad option) is a
:class:`BallbotError`. The CLI maps these, and only these, to exit code 2 with the
message and no traceback; anything else is a bug and keeps its traceback.
"""

from __future__ import annotations


class BallbotError(Exception):
    """Base class of the project's own errors."""


class ConfigError(BallbotError, ValueError):
    """A robot profile, pipeline config or option is invalid.

    The message names the file and the key, what was expected and what was found.
    """


class InputError(BallbotError, ValueError):
    """An input log or table is unusable (missing column, NaN, bad time stamps...)."""


class FormatError(InputError):
    """A file is corrupt, truncated or not of the format it claims to be."""


class SimulationError(BallbotError, RuntimeError):
    """A simulation could not run as asked (bad scenario, unstable integrator...)."""

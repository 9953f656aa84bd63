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


class OutputError(ConfigError):
    """An output cannot be written where asked (it is an input, exists and is not ours,
    is a device, or the folder is not writable). Nothing was written."""


class InputError(BallbotError, ValueError):
    """An input log or table is unusable (missing column, NaN, bad time stamps...)."""


class FormatError(InputError):
    """A file is corrupt, truncated or not of the format it claims to be."""


class SimulationError(BallbotError, RuntimeError):
    """A simulation could not run as asked (bad scenario, unstable integrator...)."""


class FitError(BallbotError, RuntimeError):
    """An estimator could not produce a trustworthy result from valid input (the fit
    diverged, the data do not determine the constants). The CLI exits with code 1."""


class BallbotWarning(UserWarning):
    """Something the user should know about a result (recorded in the result too). The CLI
    prints each once on stderr; warnings of numpy, pandas or matplotlib are not shown."""


class RecoveryWarning(BallbotWarning):
    """A damaged file was read with ``recover=True``: part of it was lost (the result's
    ``lost`` record says which chunks, messages and time ranges)."""


class IdentificationWarning(BallbotWarning):
    """An identification result is to be read with care (poor excitation, far from the
    profile, a large residual, rates derived from the angles); also in its ``warnings``."""


class NotFittedError(BallbotError, AttributeError):
    """A learned attribute (``name_``) of an estimator was read before ``fit``."""


#: how a message about a damaged file says to read what is intact, for the command line
#: and for Python alike
RECOVER_HINT = "read it with recover (--recover, or recover=True in Python)"

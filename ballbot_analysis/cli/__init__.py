"""The ``ballbot`` command line. Commands are thin: parse, call one library function,
write results. The project's own errors become exit code 2, in one place
(:mod:`.app`)."""

from .app import app, main

__all__ = ["app", "main"]

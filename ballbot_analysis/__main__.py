"""``python -m ballbot_analysis`` is the ``ballbot`` command."""

from .cli import main

main()

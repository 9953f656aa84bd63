"""Progress of long commands on stderr: a bar on a terminal, time-stamped lines
otherwise (a CI log, a pipe), so a long run is never silent."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager


@contextmanager
def progress_bar(label: str) -> Iterator[Callable[[int, int], None] | None]:
    """A rich progress bar on stderr when it is a terminal; silent otherwise."""
    if not sys.stderr.isatty():
        yield None
        return
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    with Progress(TextColumn(label), BarColumn(), TextColumn("{task.percentage:>3.0f}%"),
                  TimeRemainingColumn(), console=Console(stderr=True), transient=True) as bar:
        task = bar.add_task(label, total=1)

        def update(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total)

        yield update


@contextmanager
def stage_progress(label: str) -> Iterator[Callable[[int, int, str], None]]:
    """``say(done, total, what)`` for a job of a few long stages: a bar with the current
    stage on a terminal; a time-stamped line per stage otherwise."""
    if sys.stderr.isatty():
        from rich.console import Console
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

        with Progress(TextColumn(label), BarColumn(), TextColumn("{task.description}"),
                      TimeElapsedColumn(), console=Console(stderr=True),
                      transient=True) as bar:
            task = bar.add_task("", total=1)

            def update(done: int, total: int, what: str) -> None:
                bar.update(task, completed=done, total=total, description=what)

            yield update
        return
    start = time.monotonic()

    def line(done: int, total: int, what: str) -> None:
        stamp = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
        print(f"{stamp} {label} [{done}/{total}, {time.monotonic() - start:.1f} s] {what}",
              file=sys.stderr, flush=True)

    yield line

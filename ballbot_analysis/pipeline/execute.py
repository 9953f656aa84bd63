"""Where tasks run: in this process, in local worker processes, or on a Dask
distributed cluster; and how their progress is shown.

Every executor maps :func:`~.tasks.run_task` over tasks and yields ``(index, outcome)``
as tasks finish. The outputs do not depend on the executor: a task reads its inputs by
path and writes its own folder, and nothing in it depends on the process it ran in.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Iterator, Sequence
from typing import IO, Any, Protocol

from ..errors import ConfigError
from .tasks import Outcome, Task, run_task

# BLAS threads per worker process: the workers are the parallelism
_WORKER_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
               "MPLBACKEND": "Agg"}


class Executor(Protocol):
    name: str

    def map(self, tasks: Sequence[Task], root: str) -> Iterator[tuple[int, Outcome]]: ...

    def cancel(self) -> None: ...

    def close(self) -> None: ...


class InProcess:
    """``--workers 1``: one task after another in this process."""

    name = "in-process"

    def __init__(self) -> None:
        self._stop = False

    def map(self, tasks: Sequence[Task], root: str) -> Iterator[tuple[int, Outcome]]:
        self._stop = False
        for i, t in enumerate(tasks):
            if self._stop:
                return
            yield i, run_task(t, root)

    def cancel(self) -> None:
        self._stop = True

    def close(self) -> None:
        pass


class Processes:
    """``--workers N``: a pool of N local processes (started fresh, not forked)."""

    def __init__(self, workers: int) -> None:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        self.name = f"{workers} local processes"
        old = {k: os.environ.get(k) for k in _WORKER_ENV}
        os.environ.update(_WORKER_ENV)  # spawned children inherit it from the start
        try:
            self._pool = ProcessPoolExecutor(max_workers=workers,
                                             mp_context=multiprocessing.get_context("spawn"))
        finally:
            for k, v in old.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v
        self._futures: list[Any] = []

    def map(self, tasks: Sequence[Task], root: str) -> Iterator[tuple[int, Outcome]]:
        from concurrent.futures import as_completed

        self._futures = [self._pool.submit(run_task, t, root) for t in tasks]
        index = {f: i for i, f in enumerate(self._futures)}
        for f in as_completed(self._futures):
            if f.cancelled():
                continue
            yield index[f], _result(f)

    def cancel(self) -> None:
        for f in self._futures:
            f.cancel()

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


class Dask:
    """``--scheduler tcp://host:8786``: a running Dask distributed scheduler. Its workers
    need this package at the same version (checked on connecting) and the inputs and
    the output root at the same paths (a shared filesystem)."""

    def __init__(self, address: str) -> None:
        try:
            from distributed import Client
        except ImportError as err:
            raise ConfigError("scheduler: needs dask.distributed; install it with "
                              "pip install 'ballbot-analysis[dask]'") from err
        try:
            self._client = Client(address, timeout="10s", set_as_default=False)
        except (OSError, TimeoutError, ValueError) as err:
            raise ConfigError(f"scheduler {address!r}: cannot connect ({err})") from err
        self.name = f"Dask scheduler {address}"
        self._check_versions(address)
        self._futures: list[Any] = []

    def _check_versions(self, address: str) -> None:
        from ..io.provenance.manifest import versions

        mine = versions()
        try:
            theirs = self._client.run(_worker_versions)
        except Exception as err:
            self.close()
            raise ConfigError(f"scheduler {address!r}: a worker cannot import "
                              f"ballbot_analysis ({err}); install the package on every "
                              "worker") from err
        if not theirs:
            self.close()
            raise ConfigError(f"scheduler {address!r}: the cluster has no workers")
        for worker, v in sorted(theirs.items()):
            diff = sorted(k for k in mine if v.get(k) != mine[k])
            if diff:
                self.close()
                raise ConfigError(
                    f"scheduler {address!r}: worker {worker} runs different versions "
                    "(" + ", ".join(f"{k} {v.get(k)} here {mine[k]}" for k in diff[:4])
                    + "); outputs would not match a local run — install the same versions")

    def map(self, tasks: Sequence[Task], root: str) -> Iterator[tuple[int, Outcome]]:
        from distributed import as_completed

        self._futures = [self._client.submit(run_task, t, root, pure=False) for t in tasks]
        index = {f.key: i for i, f in enumerate(self._futures)}
        for f in as_completed(self._futures, loop=self._client.loop):
            if f.status == "cancelled":
                continue
            yield index[f.key], _result(f)

    def cancel(self) -> None:
        self._client.cancel(self._futures)

    def close(self) -> None:
        self._client.close()


def _result(future: Any) -> Outcome:
    """A finished task's outcome; a worker that died under it (killed, out of memory,
    a crash in compiled code) fails that task, not the run."""
    try:
        out = future.result()
    except Exception as err:
        return Outcome("failed", f"the worker process died running it ({type(err).__name__}: "
                       f"{err}); the machine may be out of memory")
    assert isinstance(out, Outcome)
    return out


def _worker_versions() -> dict[str, str | None]:
    from ..io.provenance.manifest import versions

    return versions()


def check_executor(workers: int | None, scheduler: str | None) -> None:
    """Conflicting or impossible options, before any work."""
    if scheduler is not None and workers is not None:
        raise ConfigError("workers and scheduler: give one; the cluster's "
                          "workers run the tasks")
    if workers is not None and workers < 1:
        raise ConfigError(f"workers: expected at least 1, found {workers}")


def executor(workers: int | None, scheduler: str | None) -> Executor:
    check_executor(workers, scheduler)
    if scheduler is not None:
        return Dask(scheduler)
    n = workers if workers is not None else (os.cpu_count() or 1)
    return InProcess() if n == 1 else Processes(n)


class Progress:
    """A bar per step with counts and ETA on a terminal; plain timestamped lines
    otherwise (CI). Every line also goes to the log file."""

    def __init__(self, stream: IO[str] | None = None, log: IO[str] | None = None,
                 tty: bool | None = None) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.log = log
        self.tty = self.stream.isatty() if tty is None else tty
        self._bar: dict[str, Any] = {}

    @staticmethod
    def stamp() -> str:
        return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())

    def line(self, text: str, *, console: bool = True) -> None:
        if self.log is not None:
            self.log.write(f"{self.stamp()} {text}\n")
            self.log.flush()
        if console:
            if self.tty and self._bar:
                self.stream.write("\r\x1b[2K")
            self.stream.write(text if self.tty else f"{self.stamp()} {text}")
            self.stream.write("\n")
            if self.tty and self._bar:
                self._draw()
            self.stream.flush()

    def start(self, step: str, stage: str, total: int, cached: int) -> None:
        self._bar = {"step": step, "stage": stage, "total": total, "done": 0, "failed": 0,
                     "t0": time.monotonic()}
        self.line(f"[{step}] {stage}: {total} to run, {cached} cached", console=not self.tty)
        if self.tty:
            self._draw()

    def done(self, unit: str, outcome: Outcome) -> None:
        b = self._bar
        b["done"] += 1
        b["failed"] += outcome.status == "failed"
        text = f"[{b['step']}] {b['done']}/{b['total']} {unit}: {outcome.status}" + (
            f" ({outcome.reason})" if outcome.reason else "") + f" in {outcome.seconds:.1f} s"
        if self.log is not None and outcome.detail:
            self.log.write(outcome.detail)
        if self.tty:
            if outcome.status == "failed":
                self.line(f"{unit}: failed: {outcome.reason}")
            else:
                self.line(text, console=False)
            self._draw()
        else:
            self.line(text)

    def finish(self) -> None:
        if self.tty and self._bar:
            self._draw()
            self.stream.write("\n")
            self.stream.flush()
        self._bar = {}

    def _draw(self) -> None:
        b = self._bar
        n, k = b["total"], b["done"]
        width = 28
        fill = int(width * k / n) if n else width
        elapsed = time.monotonic() - b["t0"]
        eta = f"ETA {_clock(elapsed / k * (n - k))}" if 0 < k < n else _clock(elapsed)
        failed = f"  {b['failed']} failed" if b["failed"] else ""
        self.stream.write(f"\r\x1b[2K{b['step']:<14} |{'█' * fill}{' ' * (width - fill)}| "
                          f"{k}/{n}{failed}  {eta}")
        self.stream.flush()


def _clock(seconds: float) -> str:
    s = round(seconds)
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"

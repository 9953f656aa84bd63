"""Outputs that appear whole or not at all, and never destroy what the command did not make.

Two levels:

- :func:`atomic_path` writes one file (or one rosbag2 folder) to a temporary name beside
  the target and renames it when complete. It replaces an existing regular *file*; it
  never deletes a folder and refuses devices, FIFOs and sockets.
- :func:`staged_outputs` serves a whole command: it checks every target before any work
  is done (not an input, not inside an input, not a special file, writable, not an
  existing output of something else unless ``overwrite``), stages every file in a
  temporary folder beside its target, and publishes them together when the command
  succeeds. If publishing fails half-way, what was already moved is put back.

A folder output (``ingest``, ``report``, ``demo``) is *ours* when it holds a
``manifest.json`` written by the same command; its listed outputs may then be replaced
and stale ones removed. Anything else in the folder is left alone.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import stat
import tempfile
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from ...errors import OutputError

MANIFEST = "manifest.json"


_FULL = ("No space left on device", "Disk quota exceeded", "database or disk is full")


def disk_full(err: BaseException) -> bool:
    """Whether ``err`` says the disk (or the user's quota) is full: an OSError with
    ENOSPC or EDQUOT, or a library's error that only says so in its text (sqlite's
    "database or disk is full", pyarrow's wrapped OSError)."""
    import errno

    if isinstance(err, OSError) and err.errno in (errno.ENOSPC, errno.EDQUOT):
        return True
    return any(m in str(err) for m in _FULL)


def _size(path: Path) -> int:
    """Bytes under ``path`` (a file or a folder), 0 when it is gone."""
    try:
        if path.is_file():
            return path.stat().st_size
        return sum(f.stat().st_size for f in path.rglob("*") if f.is_file())
    except OSError:
        return 0


def _mib(n: float) -> str:
    return f"{n / 2**20:.1f} MiB"


class DiskFullError(OutputError):
    """A write ran out of disk space (nothing was published); ``written`` bytes had been
    written by then."""

    written: int = 0


def full_disk_error(target: Path, written: int) -> DiskFullError:
    """The message of a write that filled the disk: the path, what had been written, the
    space left."""
    folder = target.parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    try:
        free = shutil.disk_usage(folder).free
    except OSError:
        free = None
    left = f"{_mib(free)} free in {folder}" if free is not None else f"in {folder}"
    out = DiskFullError(
        f"output {target}: the disk is full ({left}); the command had written "
        f"{_mib(written)} when it ran out, so it needs more than that: free at least "
        f"{_mib(max(written, 2**20))} more and rerun (nothing was written, no output "
        f"was replaced)")
    out.written = written
    return out


def _special(path: Path) -> bool:
    """An existing path that is neither a regular file nor a folder (device, FIFO, socket)."""
    try:
        mode = path.lstat().st_mode
    except OSError:  # missing, or a parent is a file (checked by the caller)
        return False
    if stat.S_ISLNK(mode):
        try:
            mode = path.stat().st_mode
        except OSError:
            return False  # a dangling link: replacing it is harmless
    return not (stat.S_ISREG(mode) or stat.S_ISDIR(mode))


def check_target(target: Path, *, what: str = "output") -> None:
    """Refuse special files and targets whose parent is a file."""
    if _special(target):
        raise OutputError(f"{what} {target}: exists and is not a regular file or folder "
                          "(a device, FIFO or socket); choose another path")
    for parent in target.parents:
        if parent.exists():
            if not parent.is_dir():
                raise OutputError(f"{what} {target}: {parent} is a file, not a folder")
            break
    if len(target.name.encode()) > 255:
        raise OutputError(f"{what} {target}: the file name is {len(target.name.encode())} "
                          "bytes long; at most 255 are allowed")


def _mkdir(folder: Path, what: str) -> list[Path]:
    """Create ``folder`` and its missing parents; return those created (deepest last)."""
    created = []
    for p in reversed([folder, *folder.parents]):
        if not p.exists():
            created.append(p)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise OutputError(f"{what} {folder}: cannot create the folder ({err.strerror})") from err
    return created


def _rmdirs(created: list[Path]) -> None:
    for p in reversed(created):
        with contextlib.suppress(OSError):
            p.rmdir()  # only if still empty


def _mkdtemp(folder: Path, name: str, what: str) -> Path:
    try:
        return Path(tempfile.mkdtemp(prefix=f".{name[:60]}.", suffix=".partial", dir=folder))
    except OSError as err:
        raise OutputError(f"{what} {folder / name}: cannot write in {folder} "
                          f"({err.strerror})") from err


@contextlib.contextmanager
def atomic_path(target: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path for ``target`` (a file, or a rosbag2 folder that does not
    exist yet); it is renamed onto ``target`` when the block succeeds.

    The temporary path does not exist yet (writers that refuse to overwrite, like
    rosbag2's, can create it). An existing folder is never deleted: writing onto one is
    an :class:`~ballbot_analysis.errors.OutputError`.
    """
    target = Path(target)
    check_target(target)
    if target.is_dir() and not target.is_symlink():
        raise OutputError(f"output {target}: is an existing folder; it is not replaced "
                          "(remove it, or choose another name)")
    created = _mkdir(target.parent, "output")
    tmp_root = _mkdtemp(target.parent, target.name, "output")
    tmp = tmp_root / target.name
    done = False
    try:
        yield tmp
        if not tmp.exists():
            raise FileNotFoundError(f"{target}: the writer produced no output")
        os.replace(tmp, target)
        done = True
    except Exception as err:
        if disk_full(err) and not isinstance(err, DiskFullError):
            raise full_disk_error(target, _size(tmp_root)) from err
        raise
    finally:
        shutil.rmtree(tmp_root, ignore_errors=True)
        if not done:
            _rmdirs(created)


def _manifest_command(path: Path) -> tuple[str | None, list[str]]:
    """(command, outputs) recorded in a JSON output or a folder's manifest.json."""
    f = path / MANIFEST if path.is_dir() else path
    if f.suffix != ".json" or not f.is_file():
        return None, []
    try:
        data = json.loads(f.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None, []
    if not isinstance(data, dict):
        return None, []
    man = data.get("manifest", data)
    if not isinstance(man, dict) or man.get("schema") != "ballbot.manifest/1":
        return None, []
    outs = man.get("outputs")
    return man.get("command"), [str(o) for o in outs] if isinstance(outs, list) else []


def _inside(a: Path, b: Path) -> bool:
    """``a`` is ``b`` or lies inside it (both resolved)."""
    return a == b or b in a.parents


@dataclass
class Stage:
    """Where a command writes its files before they are published."""

    command: str
    files: list[Path]
    folder: Path | None
    overwrite: bool
    inputs: list[Path]
    _dirs: dict[Path, Path] = field(default_factory=dict)
    _created: list[Path] = field(default_factory=list)

    # -- staging paths
    def path(self, target: str | os.PathLike[str]) -> Path:
        """The staging path of ``target`` (one of the declared files)."""
        target = Path(target)
        if target not in self.files:
            raise ValueError(f"{target} is not a declared output of {self.command}")
        return self._dir_for(target.parent) / target.name

    @property
    def dir(self) -> Path:
        """The staging folder of a folder output (its entries become the folder's)."""
        if self.folder is None:
            raise ValueError(f"{self.command} declared no output folder")
        return self._dir_for(self.folder)

    def _dir_for(self, parent: Path) -> Path:
        if parent not in self._dirs:
            self._created += _mkdir(parent, "output")
            self._dirs[parent] = _mkdtemp(parent, f"ballbot-{self.command.split()[0]}",
                                          "output")
        return self._dirs[parent]

    # -- checks before any work
    def check(self) -> None:
        inputs = [p.resolve() for p in self.inputs if os.fspath(p)]
        for target in [*self.files, *([self.folder] if self.folder else [])]:
            check_target(target)
            rt = target.resolve()
            for i in inputs:
                if _inside(rt, i):
                    raise OutputError(f"output {target}: is {'' if rt == i else 'inside '}"
                                      f"the input {i}; inputs are never written to — "
                                      "choose another output path")
                if target in self.files and _inside(i, rt):
                    raise OutputError(f"output {target}: would replace the folder holding "
                                      f"the input {i}; choose another output path")
        for target in self.files:
            if not target.exists() and not target.is_symlink():
                continue
            if target.is_dir() and not target.is_symlink():
                if not self._replaceable_folder(target):
                    raise OutputError(
                        f"output {target}: is an existing folder that is not a previous output "
                        "of this command; it is not replaced (remove it, or choose another name)")
                continue
            if not self.overwrite and not self._ours(target):
                raise OutputError(f"output {target}: exists and is not a previous output of "
                                  f"'ballbot {self.command}'; pass --overwrite to replace it")
        if self.folder is not None and self.folder.exists():
            if not self.folder.is_dir():
                raise OutputError(f"output folder {self.folder}: exists and is a file")
            cmd, _ = _manifest_command(self.folder)
            busy = any(not e.name.startswith(".") for e in self.folder.iterdir())
            if busy and cmd != self.command and not self.overwrite:
                raise OutputError(
                    f"output folder {self.folder}: is not empty and not a previous output of "
                    f"'ballbot {self.command}'; pass --overwrite to write into it (only the "
                    "files this command writes are replaced), or choose another folder")

    def _ours(self, target: Path) -> bool:
        """``target`` was written by this command (by its own or a sibling's manifest)."""
        for f in self.files:
            cmd, outs = _manifest_command(f) if f.exists() else (None, [])
            if cmd == self.command and (f == target or target.name in outs):
                return True
        return False

    def _replaceable_folder(self, target: Path) -> bool:
        """A rosbag2 folder we wrote (its sidecar says so), holding nothing else."""
        if not (self.overwrite or self._ours(target)):
            return False
        if not (target / "metadata.yaml").is_file():
            return False
        try:
            from ruamel.yaml import YAML

            meta = YAML(typ="safe").load((target / "metadata.yaml").read_text("utf-8"))
            files = set(meta["rosbag2_bagfile_information"]["relative_file_paths"])
        except Exception:
            return False
        return {e.name for e in target.iterdir()} <= files | {"metadata.yaml"}

    # -- publishing
    def _moves(self) -> list[tuple[Path, Path]]:
        moves = [(self.path(t), t) for t in self.files]
        if self.folder is not None:
            staged = self.dir
            moves += [(e, self.folder / e.name) for e in sorted(staged.iterdir())]
        for src, _dst in moves:
            if not src.exists():
                raise FileNotFoundError(f"{_dst}: the command produced no output")
        return moves

    def publish(self) -> None:
        moves = self._moves()
        inputs = [p.resolve() for p in self.inputs if os.fspath(p)]
        for _src, dst in moves:
            if any(_inside(dst.resolve(), i) for i in inputs):
                raise OutputError(f"output {dst}: is an input; not replaced")
        stale: list[Path] = []
        if self.folder is not None:
            cmd, outs = _manifest_command(self.folder)
            names = {d.name for _s, d in moves}
            if cmd == self.command:
                stale = [self.folder / o.rstrip("/") for o in outs
                         if o.rstrip("/") not in names and "/" not in o.rstrip("/")
                         and o not in ("", ".", "..")]
        moved_old: list[tuple[Path, Path]] = []
        moved_new: list[Path] = []
        try:
            for k, (src, dst) in enumerate(moves):
                if dst.exists() or dst.is_symlink():
                    # aside into the staging folder beside it (same filesystem), so that a
                    # failure can put it back; removed with the staging folder
                    old = src.parent / f".replaced.{k}"
                    os.replace(dst, old)
                    moved_old.append((old, dst))
                os.replace(src, dst)
                moved_new.append(dst)
        except OSError as err:
            for dst in moved_new:  # roll back
                with contextlib.suppress(OSError):
                    shutil.rmtree(dst) if dst.is_dir() else dst.unlink()
            for old, dst in moved_old:
                with contextlib.suppress(OSError):
                    os.replace(old, dst)
            raise OutputError(f"output {err.filename or ''}: cannot be written "
                              f"({err.strerror}); nothing was changed") from err
        for s in stale:
            with contextlib.suppress(OSError):
                shutil.rmtree(s) if s.is_dir() and not s.is_symlink() else s.unlink()

    def cleanup(self, failed: bool) -> None:
        for d in self._dirs.values():
            shutil.rmtree(d, ignore_errors=True)
        if failed:
            _rmdirs(self._created)


@contextlib.contextmanager
def staged_outputs(command: str, files: Sequence[str | os.PathLike[str]] = (), *,
                   folder: str | os.PathLike[str] | None = None,
                   inputs: Sequence[str | os.PathLike[str]] = (),
                   overwrite: bool = False) -> Iterator[Stage]:
    """Stage a command's outputs and publish them together when the block succeeds.

    ``files`` are single targets (``stage.path(target)`` gives where to write each);
    ``folder`` is a run folder (write into ``stage.dir``). Every target is checked on
    entry, before any work: a failure there, or anywhere in the block, leaves nothing
    new on disk.
    """
    stage = Stage(command, [Path(f) for f in files], Path(folder) if folder else None,
                  overwrite, [Path(i) for i in inputs])
    stage.check()
    failed = True
    try:
        yield stage
        stage.publish()
        failed = False
    except Exception as err:
        if isinstance(err, DiskFullError) or (disk_full(err)
                                              and not isinstance(err, OutputError)):
            # named by the command's own target, not the staging path it was writing
            target = stage.folder or (stage.files[0] if stage.files else Path("."))
            written = sum(_size(d) for d in stage._dirs.values())
            raise full_disk_error(target, max(written, getattr(err, "written", 0))) from err
        raise
    finally:
        stage.cleanup(failed)

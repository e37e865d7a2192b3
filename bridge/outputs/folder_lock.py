"""Claiming a run folder, so a run never writes into another run's results.

A run claims its folder before writing anything: it creates the folder (or finds it empty) and
takes its lock, a file :data:`LOCK_NAME` created with ``O_EXCL`` holding the writer's pid,
removed when the run ends. A second run into a locked folder is refused; the lock of a process
that no longer exists (a run killed with SIGKILL) is stale and taken over. A default folder
name that exists gets the first free suffix ``-2``, ``-3`` ...; a folder named explicitly that
already holds files is refused, unless ``force``, which clears it first (only a folder that
holds a run: one with one of :data:`RUN_MARKERS`; anything else is never cleared).

Every refusal is an :class:`OutputFolderError` (bad input, exit status 2) naming the path at
fault in one line.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import shutil
from pathlib import Path
from types import TracebackType

from bridge.config.errors import InputError

LOCK_NAME = ".uavsearch.lock"
"""The lock file in a run folder being written: the writer's pid."""

RUN_MARKERS = ("scenario.resolved.json", "summary.json", "metrics.csv")
"""Files that show a folder holds a run (what ``force`` is allowed to clear)."""

MAX_SUFFIX = 10_000
"""Most suffixes tried for a free default folder name."""


class OutputFolderError(InputError):
    """An output folder a run cannot use (holds a run, locked, a file, unwritable); exit 2."""


class Claim:
    """A run folder claimed by this process: its path and its lock, released by :meth:`release`."""

    def __init__(self, path: Path, created: bool) -> None:
        self.path = path
        self.created = created
        self._held = True

    @property
    def lock(self) -> Path:
        """The lock file."""
        return self.path / LOCK_NAME

    def release(self, *, discard_if_empty: bool = False) -> None:
        """Remove the lock; ``discard_if_empty`` also removes a folder it created, if left empty."""
        if not self._held:
            return
        self._held = False
        with contextlib.suppress(FileNotFoundError):
            self.lock.unlink()
        if discard_if_empty and self.created:
            with contextlib.suppress(OSError):
                self.path.rmdir()  # only succeeds when empty

    def __enter__(self) -> Claim:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.release(discard_if_empty=True)


def claim_folder(
    path: str | Path, *, fresh: bool = False, force: bool = False, resume: bool = False,
    what: str = "--out",
) -> Claim:
    """Create or check the run folder ``path`` and take its lock; ``what`` names it in messages.

    ``fresh``: ``path`` is a default name; if it exists, the first free ``path-2``, ``path-3`` ...
    is used instead. Otherwise an existing folder must be empty, or a run folder with ``force``
    (then cleared), or anything with ``resume`` (kept: an experiment goes on where it stopped).
    Raises :class:`OutputFolderError`.
    """
    if str(path) == "":
        raise OutputFolderError(f"{what} '': expected the name of a folder for the run")
    path = Path(path)
    _no_file_on_the_way(path, what)
    if fresh:
        return _claim_fresh(path, what)
    created = not path.exists()
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise _cannot_create(path, err, what) from None
    claim = _lock(path, created, what)
    if resume:
        return claim
    try:
        _check_contents(path, force, what)
    except BaseException:
        claim.release(discard_if_empty=True)
        raise
    return claim


def _claim_fresh(path: Path, what: str) -> Claim:
    """Create ``path`` or the first free ``path-k`` (atomically, by ``mkdir``) and lock it."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise _cannot_create(path.parent, err, what) from None
    for k in range(1, MAX_SUFFIX + 1):
        candidate = path if k == 1 else path.with_name(f"{path.name}-{k}")
        try:
            candidate.mkdir()
        except FileExistsError:
            continue
        except OSError as err:
            raise _cannot_create(candidate, err, what) from None
        return _lock(candidate, True, what)
    raise OutputFolderError(f"{what} {path}: {MAX_SUFFIX} run folders of this name exist already")


def _lock(path: Path, created: bool, what: str) -> Claim:
    """Take ``path``'s lock (taking over a stale one); refuse when a live process holds it.

    The lock appears whole (a pid file linked into place), so a reader never sees it empty.
    """
    lock = path / LOCK_NAME
    mine = path / f"{LOCK_NAME}.{os.getpid()}"
    try:
        mine.write_text(f"{os.getpid()}\n", encoding="utf-8")
    except OSError as err:
        raise OutputFolderError(
            f"{what} {path}: cannot write into it ({os.strerror(err.errno or errno.EIO)})"
        ) from None
    try:
        for _ in range(3):
            try:
                os.link(mine, lock)
                return Claim(path, created)
            except FileExistsError:
                _take_over_stale(lock, path, what)
        raise OutputFolderError(f"{what} {path}: another run keeps taking its lock {lock}")
    finally:
        mine.unlink()


def _take_over_stale(lock: Path, path: Path, what: str) -> None:
    """Remove ``lock`` if its writer is gone; refuse if a live process holds it.

    The lock is first renamed to a name of this process (atomic: of two runs taking over one
    stale lock, one renames it); one found live after all is linked back.
    """
    pid = _lock_pid(lock)
    if pid is None or not _alive(pid):
        taken = lock.with_name(f"{LOCK_NAME}.stale.{os.getpid()}")
        try:
            os.rename(lock, taken)
        except FileNotFoundError:  # another run took it over first
            return
        pid = _lock_pid(taken)
        if pid is None or not _alive(pid):
            taken.unlink()
            return
        with contextlib.suppress(OSError):  # a live lock taken by mistake: give it back
            os.link(taken, lock)
        taken.unlink()
    raise OutputFolderError(
        f"{what} {path}: another run (pid {pid}) is writing into it; wait for it to end or "
        "choose another folder"
    )


def _lock_pid(lock: Path) -> int | None:
    """Read the pid a lock file holds; None when unreadable (damaged)."""
    try:
        return int(lock.read_text(encoding="utf-8").split()[0])
    except (OSError, ValueError, IndexError):
        return None


def _alive(pid: int) -> bool:
    """Whether process ``pid`` exists (a lock is stale when its writer is gone)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    return True


def _check_contents(path: Path, force: bool, what: str) -> None:
    """Refuse a folder holding files unless ``force`` and it holds a run, which is cleared."""
    entries = [e for e in path.iterdir() if not e.name.startswith(LOCK_NAME)]
    if not entries:
        return
    if not force:
        raise OutputFolderError(
            f"{what} {path}: the folder holds {_what_is_there(path)}; choose a new folder, or "
            "add --force to clear it first"
        )
    if not any((path / m).exists() for m in RUN_MARKERS):
        raise OutputFolderError(
            f"{what} {path}: the folder holds files but no run (no {RUN_MARKERS[0]}); --force "
            "clears only run folders"
        )
    for entry in entries:
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry)
        else:
            entry.unlink()


def _what_is_there(path: Path) -> str:
    """Describe a folder's contents for a refusal: a run and its status, or files."""
    try:
        status = json.loads((path / "summary.json").read_text(encoding="utf-8"))["status"]
    except (OSError, ValueError, KeyError, TypeError):
        status = None
    if status is not None:
        return f'a run (summary.json status "{status}")'
    if any((path / m).exists() for m in RUN_MARKERS):
        return "a run (no summary)"
    return "other files"


def _no_file_on_the_way(path: Path, what: str) -> None:
    """Refuse a ``path`` that is a file or lies under one, naming that file."""
    for part in (path, *path.parents):
        if part.exists() and not part.is_dir():
            if part == path:
                raise OutputFolderError(f"{what} {path}: is a file, expected a folder for the run")
            raise OutputFolderError(f"{what} {path}: {part} is a file, not a folder")


def _cannot_create(path: Path, err: OSError, what: str) -> OutputFolderError:
    """Say why ``path`` could not be created, naming the nearest existing folder above it."""
    above = next((p for p in path.parents if p.exists()), Path("."))
    reason = os.strerror(err.errno) if err.errno else str(err)
    return OutputFolderError(f"{what} {path}: cannot create it in {above} ({reason})")

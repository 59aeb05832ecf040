"""A command's output folder: made, held by one writer at a time, cleared of an earlier run's files.

Two commands writing one folder at once would mix their files (and a sweep's rows): the
folder is locked (``.hqp.lock``, an advisory ``flock`` holding the writer's PID) while a
command writes it, and a second one is refused, naming the first. A reused folder loses
the files an earlier run wrote there (:data:`OUTPUTS`), so that what is in it is one
run's. Every failure to make, lock or clear it is an :class:`~hqp.InputError` naming the
folder and why, never a traceback.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

from ..errors import InputError

#: the files a run or a comparison writes (a sweep's own are its own business)
OUTPUTS = (
    "trajectory.csv",
    "summary.json",
    "figure.png",
    "animation.gif",
    "run.mcap",
    "run.rrd",
    "compare.json",
    "compare.png",
)
LOCK = ".hqp.lock"


def _why(exc: OSError) -> str:
    return exc.strerror or type(exc).__name__


@contextmanager
def held(folder: Path, *, clear: Sequence[str] = OUTPUTS, option: str = "--out") -> Iterator[list[str]]:
    """Inside, ``folder`` exists, is this process's alone, and has none of ``clear``; yields the names cleared."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{option} {folder}: cannot make the folder ({_why(exc)})") from None
    if not folder.is_dir():
        raise InputError(f"{option} {folder}: not a folder")
    fd = _lock(folder, option)
    try:
        yield _clear(folder, clear, option)
    finally:
        _unlock(folder, fd)


def _lock(folder: Path, option: str) -> int:
    path = folder / LOCK
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        raise InputError(f"{option} {folder}: cannot write there ({_why(exc)})") from None
    try:
        import fcntl

        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except ImportError:  # no flock (Windows): the lock file is advisory only
        pass
    except OSError:
        other = os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"
        os.close(fd)
        raise InputError(f"{option} {folder}: another hqp command (pid {other}) is writing there") from None
    os.ftruncate(fd, 0)
    os.pwrite(fd, str(os.getpid()).encode(), 0)
    return fd


def _unlock(folder: Path, fd: int) -> None:
    try:
        os.ftruncate(fd, 0)
    finally:
        os.close(fd)  # closing releases the flock; the empty file stays (removing it would race a next writer)


def _clear(folder: Path, names: Sequence[str], option: str) -> list[str]:
    cleared = []
    for name in names:
        path = folder / name
        if path.is_dir() and not path.is_symlink():
            raise InputError(f"{option} {folder}: {name} is a folder; the run writes a file there")
        try:
            path.unlink()
        except FileNotFoundError:
            continue
        except OSError as exc:
            raise InputError(f"{option} {folder}: cannot replace {name} ({_why(exc)})") from None
        cleared.append(name)
    return cleared

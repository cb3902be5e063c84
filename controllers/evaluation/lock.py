"""One ``zonoenv bench`` per output folder: ``DIR/.bench.lock``, held through ``filelock``.

Two sweeps writing the same folder would race on its tables and summary and
run the same episodes twice, so a sweep holds ``DIR/.bench.lock`` while it
runs. The lock is a :class:`filelock.FileLock` (an OS lock, ``flock`` on
Linux and macOS): the kernel drops it when its holder ends, however it ends
(SIGKILL included), so a lock left by a dead process is simply taken. The
holder writes its PID to ``DIR/.bench.pid`` after taking the lock, so that a
second sweep on a held folder gets a
:class:`~controllers.evaluation.errors.BenchError` naming the folder and the PID.

Within one process the lock is re-entrant (``run_sweep`` holds it around
``run_episodes``, which takes it too): ``is_singleton=True`` gives every
``folder_lock`` of a folder the same lock object, which counts its holds.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path

from filelock import FileLock, Timeout

from controllers.evaluation.errors import BenchError
from zonoenv.fileio import atomic_write, read_bounded

LOCK_NAME = ".bench.lock"
PID_NAME = ".bench.pid"


def _holder(root: Path) -> str:
    """The PID the holder wrote, as text ('unknown' if unreadable)."""
    try:
        text = read_bounded(root / PID_NAME, 64, follow_links=False).decode("ascii", "replace")
        text = text.strip()
    except OSError:
        return "unknown"
    return text if text.isdigit() else "unknown"


def _write_pid(root: Path) -> None:
    """Write this process's PID, for the message of a refused sweep (a hint only)."""
    with contextlib.suppress(OSError):
        atomic_write(root / PID_NAME, f"{os.getpid()}\n")


@contextlib.contextmanager
def folder_lock(root: str | os.PathLike[str]) -> Iterator[Path]:
    """Hold the lock of output folder ``root`` (made if missing) for the ``with`` block.

    Raises:
        BenchError: another live process holds it (the message names the folder and
            PID), or the folder or its lock file is not what it must be.
    """
    root = Path(root)
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise BenchError(f"--out {str(root)!r} cannot be made: {err}") from None
    if not root.is_dir():
        raise BenchError(f"--out {str(root)!r} is not a folder")
    path = root.resolve() / LOCK_NAME
    if path.is_symlink() or (path.exists() and not path.is_file()):
        raise BenchError(f"--out {str(root)!r}: {LOCK_NAME} is not a regular file; remove it")
    lock = FileLock(path, timeout=0, is_singleton=True)
    try:
        lock.acquire()
    except Timeout:
        raise BenchError(
            f"--out {str(root)!r} is in use by another zonoenv bench (PID {_holder(root)}, "
            f"lock file {LOCK_NAME}); wait for it to finish, or give another --out folder"
        ) from None
    try:
        if lock.lock_counter == 1:
            _write_pid(root)
        yield root
    finally:
        if lock.lock_counter == 1:
            with contextlib.suppress(OSError):
                (root / PID_NAME).unlink()
        lock.release()


__all__ = ["LOCK_NAME", "PID_NAME", "folder_lock"]

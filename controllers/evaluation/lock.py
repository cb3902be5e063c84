"""One ``zonoenv bench`` per output folder: a lock file that names the PID holding it.

Two sweeps writing the same folder would race on its tables and summary and
run the same episodes twice, so a sweep holds ``DIR/.bench.lock`` while it
runs. Where ``fcntl`` exists (Linux, macOS) the lock is an exclusive
``flock`` on that file: the kernel drops it when its holder ends, however it
ends (SIGKILL included), so a lock left by a dead process is simply taken.
Elsewhere the file is created exclusively and holds the PID; a file whose PID
is no longer running is taken over. A second sweep on a held folder gets a
:class:`~controllers.evaluation.errors.BenchError` naming the folder and the PID.

Within one process the lock is re-entrant (``run_sweep`` holds it around
``run_episodes``, which takes it too).
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path

from controllers.evaluation.errors import BenchError
from zonoenv.fileio import read_bounded

try:
    import fcntl
except ImportError:  # pragma: no cover (Windows)
    fcntl = None  # type: ignore[assignment]

LOCK_NAME = ".bench.lock"
_O_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)

_HELD: dict[str, tuple[int, int]] = {}  # resolved folder -> (fd, depth) in this process


def _holder(path: Path) -> str:
    """The PID written in the lock file, as text ('unknown' if unreadable)."""
    try:
        text = read_bounded(path, 64, follow_links=False).decode("ascii", "replace").strip()
    except OSError:
        return "unknown"
    return text if text.isdigit() else "unknown"


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process
        return True
    return True


def _refuse(root: Path, pid: str) -> BenchError:
    return BenchError(
        f"--out {str(root)!r} is in use by another zonoenv bench (PID {pid}, lock file "
        f"{LOCK_NAME}); wait for it to finish, or give another --out folder"
    )


def _acquire(root: Path) -> int:
    """Take the lock of ``root``; returns the open file descriptor that holds it."""
    path = root / LOCK_NAME
    if path.is_symlink() or (path.exists() and not path.is_file()):
        raise BenchError(f"--out {str(root)!r}: {LOCK_NAME} is not a regular file; remove it")
    if fcntl is not None:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | _O_NOFOLLOW, 0o644)
        except OSError as err:  # a link swapped in after the check
            why = f"{LOCK_NAME}: {err.strerror}; remove it"
            raise BenchError(f"--out {str(root)!r}: {why}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            raise _refuse(root, _holder(path)) from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        return fd
    for _ in range(2):  # pragma: no cover (Windows)
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_EXCL | _O_NOFOLLOW, 0o644)
        except FileExistsError:
            pid = _holder(path)
            if pid.isdigit() and not _pid_alive(int(pid)):
                with contextlib.suppress(OSError):
                    path.unlink()  # a dead holder's lock: take it over
                continue
            raise _refuse(root, pid) from None
        os.write(fd, f"{os.getpid()}\n".encode())
        return fd
    raise _refuse(root, _holder(path))  # pragma: no cover


@contextlib.contextmanager
def folder_lock(root: str | os.PathLike[str]) -> Iterator[Path]:
    """Hold the lock of output folder ``root`` (made if missing) for the ``with`` block.

    Raises:
        BenchError: another live process holds it (the message names the folder and PID).
    """
    root = Path(root)
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise BenchError(f"--out {str(root)!r} cannot be made: {err}") from None
    if not root.is_dir():
        raise BenchError(f"--out {str(root)!r} is not a folder")
    key = str(root.resolve())
    if key in _HELD:
        fd, depth = _HELD[key]
        _HELD[key] = (fd, depth + 1)
    else:
        _HELD[key] = (_acquire(root), 1)
    try:
        yield root
    finally:
        fd, depth = _HELD[key]
        if depth > 1:
            _HELD[key] = (fd, depth - 1)
        else:
            del _HELD[key]
            if fcntl is None:  # pragma: no cover (Windows)
                with contextlib.suppress(OSError):
                    (root / LOCK_NAME).unlink()
            else:
                with contextlib.suppress(OSError):
                    os.ftruncate(fd, 0)  # the file stays (unlinking it would race)
            os.close(fd)


__all__ = ["LOCK_NAME", "folder_lock"]

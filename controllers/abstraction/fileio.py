"""Safe file primitives: atomic writes with per-process temp names, stale temp clean-up,
bounded reads of regular files only.

Temp files are named ``.{name}.{pid}.{token}.tmp`` beside their target, so
two writers (processes or threads) never share one. A writer killed with
SIGKILL leaves its temp file behind; :func:`clean_stale_temps` removes such
files once their process is gone (or they are older than
:data:`STALE_SECONDS`, in case the PID was reused), and never touches the
temp file of a writer that is still running.
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import secrets
import stat
import time
from pathlib import Path

STALE_SECONDS = 3600.0  # [s] a temp file older than this is stale whatever its PID says
_TEMP = re.compile(r"^\.(?P<name>.+)\.(?P<pid>\d+)\.(?:[0-9a-f]+\.)?tmp$")


def temp_path(path: Path) -> Path:
    """A fresh temp name beside ``path`` (carries this process's PID)."""
    return path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")


def atomic_write(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temp file and a rename (never a partial file).

    Folders above ``path`` are created. On any failure the temp file is removed
    and the old ``path`` (if any) is left as it was.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temp_path(path)
    try:
        with open(tmp, "xb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    return path


def _pid_alive(pid: int) -> bool:
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's live process
        return True
    except OSError as err:  # pragma: no cover - unusual platforms
        return err.errno != errno.ESRCH
    return True


def clean_stale_temps(
    folder: str | os.PathLike[str], name: str | None = None, max_age: float = STALE_SECONDS
) -> list[Path]:
    """Remove the temp files of dead writers in ``folder`` (of target ``name`` only, if given).

    A temp file (see the module) is stale when its PID is not a running process,
    or it is older than ``max_age`` seconds. This process's own temp files are
    only removed by age. Errors (a folder that cannot be listed, a file another
    process removed first) are ignored.

    Returns:
        The files removed.
    """
    removed: list[Path] = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    now = time.time()
    me = os.getpid()
    for entry in entries:
        m = _TEMP.match(entry.name)
        if m is None or (name is not None and m.group("name") != name):
            continue
        try:
            st = entry.stat(follow_symlinks=False)
        except OSError:
            continue
        if not stat.S_ISREG(st.st_mode):
            continue
        pid = int(m.group("pid"))
        old = now - st.st_mtime > max_age
        if old or (pid != me and not _pid_alive(pid)):
            try:
                os.unlink(entry.path)
                removed.append(Path(entry.path))
            except OSError:
                pass
    return removed


def read_regular(path: Path, max_bytes: int) -> bytes:
    """The bytes of ``path``, which must be a regular file of at most ``max_bytes`` bytes.

    Never blocks on a FIFO or reads a device: the file is opened non-blocking and
    checked with ``fstat`` before any byte is read.

    Raises:
        FileNotFoundError, PermissionError, OSError: the file cannot be opened.
        IsADirectoryError: ``path`` is not a regular file (a folder, FIFO, device).
        ValueError: the file is larger than ``max_bytes`` (message gives its size).
    """
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0)
    fd = os.open(path, flags)
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise IsADirectoryError(errno.EISDIR, "not a regular file", str(path))
        if st.st_size > max_bytes:
            raise ValueError(f"{st.st_size} bytes, more than the {max_bytes} allowed")
        chunks = []
        left = max_bytes + 1
        want = st.st_size + 1  # os.read allocates what it is asked for: ask for the size
        while left > 0:
            chunk = os.read(fd, min(left, want, 1 << 24))
            if not chunk:
                break
            chunks.append(chunk)
            left -= len(chunk)
            want = 1 << 16
        data = b"".join(chunks)
    finally:
        os.close(fd)
    if len(data) > max_bytes:
        raise ValueError(f"more than the {max_bytes} bytes allowed (the file grew while read)")
    return data

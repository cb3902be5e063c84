"""The project's one atomic write and one bounded read.

Every file zonoenv and its controllers write goes through :func:`atomic_write`
(or :func:`atomic_writer` for a writer that wants a file object), and every
file of untrusted size they read goes through :func:`read_bounded`.

Writes:

- the data goes to a temporary file in the destination's folder, named
  ``.{name}.{pid}.{16 hex digits}.tmp`` (the digits from :mod:`secrets`, so
  the name cannot be guessed and planted in advance), created with
  ``O_CREAT | O_EXCL | O_NOFOLLOW`` (a file or link already there is never
  opened), mode ``0o666`` less the umask;
- the file is flushed with ``fsync``, moved over the destination with
  ``os.replace`` (which replaces a name, never what a link points to), and the
  folder is flushed with ``fsync`` too, so that after a crash the name holds
  the old content or the new, whole;
- the destination must be absent or a regular file: a link, folder, FIFO or
  device there is refused (:class:`~zonoenv.errors.LinkRefusedError`,
  :class:`~zonoenv.errors.NotRegularFileError`), nothing is written;
- with ``root=``, the destination must lie under ``root`` and no folder
  between ``root`` and it may be a link: each is opened with ``O_NOFOLLOW``
  relative to the one above (``dir_fd``), so a link swapped in at any moment
  is refused rather than followed. Missing folders are created.

Reads: :func:`read_bounded` opens without blocking (a FIFO never waits),
refuses anything but a regular file, refuses a file over ``max_bytes`` from
``fstat`` before reading a byte, and allocates for the file's real size, not
for ``max_bytes``. With ``follow_links=False`` a link at the path is refused;
with ``root=`` the same no-link walk as for writes applies.

A writer killed with SIGKILL leaves its temporary file behind;
:func:`clean_stale_temps` removes those whose process is gone (or that are
older than :data:`STALE_SECONDS`, in case the PID was reused). It removes only
regular files whose names match the temporary-file pattern.
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import secrets
import stat
import time
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO

from zonoenv.errors import FileTooLargeError, LinkRefusedError, NotRegularFileError

STALE_SECONDS = 3600.0  # [s] a temporary file older than this is stale whatever its PID says
# (the name is matched lazily: the random token may be all decimal digits, and a greedy
# name would take the PID into it and read the token as the PID)
_TEMP = re.compile(r"^\.(?P<name>.+?)\.(?P<pid>\d+)\.(?:[0-9a-f]+\.)?tmp$")
_NAME_IN_TEMP = 120  # characters of the target's name kept in its temp name (NAME_MAX 255)
_TEMP_ATTEMPTS = 8  # fresh random temp names tried when one is taken
_CHUNK = 1 << 20  # [B] read size once a file turns out longer than fstat said
_O_CLOEXEC = getattr(os, "O_CLOEXEC", 0)
_O_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)
_O_DIRECTORY = getattr(os, "O_DIRECTORY", 0)
_O_BINARY = getattr(os, "O_BINARY", 0)
_DIR_FD = bool(
    {os.open, os.rename, os.stat, os.mkdir, os.unlink} <= os.supports_dir_fd
    and os.stat in os.supports_follow_symlinks
    and _O_NOFOLLOW
)


def temp_path(path: str | os.PathLike[str]) -> Path:
    """A fresh temporary name beside ``path`` (this process's PID and 64 random bits)."""
    path = Path(path)
    return path.with_name(_temp_name(path.name))


def is_temp_name(name: str) -> bool:
    """Whether ``name`` has the form of this module's temporary files."""
    return _TEMP.match(name) is not None


def _temp_name(name: str) -> str:
    return f".{name[:_NAME_IN_TEMP]}.{os.getpid()}.{secrets.token_hex(8)}.tmp"


def _kind(mode: int) -> str:
    if stat.S_ISLNK(mode):
        return "a symbolic link"
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def _refuse(mode: int, path: str, action: str) -> OSError:
    if stat.S_ISLNK(mode):
        return LinkRefusedError(path, f"is a symbolic link; not followed when {action}")
    return NotRegularFileError(path, f"is {_kind(mode)}, not a regular file")


def _parts_under(root: Path, path: Path) -> list[str]:
    """The names leading from ``root`` to ``path`` (lexically; no ``..``, not empty)."""
    root_abs = Path(os.path.abspath(root))
    path_abs = Path(os.path.abspath(path))
    try:
        rel = path_abs.relative_to(root_abs)
    except ValueError:
        raise LinkRefusedError(str(path), f"is not inside {root}") from None
    parts = list(rel.parts)
    if not parts or any(p in ("", ".", "..") for p in parts):
        raise LinkRefusedError(str(path), f"is not a file inside {root}")
    return parts


def _open_folder(root: Path, names: list[str], create: bool) -> int:
    """A descriptor of ``root / names...``, walked without following links below ``root``."""
    flags = os.O_RDONLY | _O_DIRECTORY | _O_CLOEXEC
    if create:
        root.mkdir(parents=True, exist_ok=True)
    fd = os.open(root, flags)
    here = root
    try:
        for name in names:
            here = here / name
            try:
                nxt = os.open(name, flags | _O_NOFOLLOW, dir_fd=fd)
            except FileNotFoundError:
                if not create:
                    raise
                with contextlib.suppress(FileExistsError):
                    os.mkdir(name, 0o777, dir_fd=fd)
                nxt = os.open(name, flags | _O_NOFOLLOW, dir_fd=fd)
            except OSError as err:
                if err.errno not in (errno.ELOOP, errno.ENOTDIR, errno.EMLINK):
                    raise
                mode = os.stat(name, dir_fd=fd, follow_symlinks=False).st_mode
                raise _refuse(mode, str(here), "walking a folder") from None
            os.close(fd)
            fd = nxt
    except BaseException:
        os.close(fd)
        raise
    return fd


def _locate(path: Path, root: str | os.PathLike[str] | None, create: bool) -> tuple[int, str]:
    """(descriptor of the folder holding ``path``, its name in there)."""
    if root is None:
        parent = path.parent
        if create:
            parent.mkdir(parents=True, exist_ok=True)
        return os.open(parent, os.O_RDONLY | _O_DIRECTORY | _O_CLOEXEC), path.name
    parts = _parts_under(Path(root), path)
    return _open_folder(Path(root), parts[:-1], create), parts[-1]


def _create_temp(dfd: int, name: str) -> tuple[str, int]:
    """A new temporary file beside ``name``: (its name, a descriptor open for writing).

    ``O_EXCL | O_NOFOLLOW``: a file or link already at the name (planted, or a
    one-in-2^64 clash) is never opened; another random name is tried instead.
    """
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | _O_NOFOLLOW | _O_CLOEXEC | _O_BINARY
    for attempt in range(_TEMP_ATTEMPTS):
        tmp = _temp_name(name)
        try:
            return tmp, os.open(tmp, flags, 0o666, dir_fd=dfd)
        except FileExistsError:
            if attempt == _TEMP_ATTEMPTS - 1:
                raise
    raise AssertionError("unreachable")  # pragma: no cover


def _check_target(dfd: int, name: str, shown: str) -> None:
    try:
        mode = os.stat(name, dir_fd=dfd, follow_symlinks=False).st_mode
    except FileNotFoundError:
        return
    if not stat.S_ISREG(mode):
        raise _refuse(mode, shown, "writing")


@contextlib.contextmanager
def atomic_writer(
    path: str | os.PathLike[str], *, root: str | os.PathLike[str] | None = None
) -> Iterator[BinaryIO]:
    """A binary file object whose content replaces ``path`` when the block ends.

    If the block raises, the temporary file is removed and ``path`` is left as
    it was. See the module docstring for the rules.

    Args:
        path: the destination.
        root: a folder ``path`` must stay in (no links followed below it).

    Raises:
        LinkRefusedError: a link at ``path`` or between ``root`` and it, or ``path``
            outside ``root``.
        NotRegularFileError: a folder, FIFO or device at ``path`` (or in the way).
        OSError: the file cannot be written.
    """
    path = Path(path)
    if not _DIR_FD:  # pragma: no cover - platforms without dir_fd (Windows)
        yield from _atomic_writer_by_path(path, root)
        return
    dfd, name = _locate(path, root, create=True)
    try:
        _check_target(dfd, name, str(path))
        tmp, fd = _create_temp(dfd, name)
        try:
            with os.fdopen(fd, "wb", closefd=True) as fh:
                yield fh
                fh.flush()
                os.fsync(fh.fileno())
            _check_target(dfd, name, str(path))
            os.replace(tmp, name, src_dir_fd=dfd, dst_dir_fd=dfd)
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(tmp, dir_fd=dfd)
            raise
        with contextlib.suppress(OSError):  # some file systems cannot sync a folder
            os.fsync(dfd)
    finally:
        os.close(dfd)


def _atomic_writer_by_path(
    path: Path, root: str | os.PathLike[str] | None
) -> Iterator[BinaryIO]:  # pragma: no cover - platforms without dir_fd
    if root is not None:
        here = Path(root)
        for name in _parts_under(here, path)[:-1]:
            here = here / name
            if here.is_symlink():
                raise LinkRefusedError(str(here), "is a symbolic link; not followed")
    path.parent.mkdir(parents=True, exist_ok=True)
    with contextlib.suppress(FileNotFoundError):
        mode = path.lstat().st_mode
        if not stat.S_ISREG(mode):
            raise _refuse(mode, str(path), "writing")
    tmp = temp_path(path)
    try:
        with open(tmp, "xb") as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def atomic_write(
    path: str | os.PathLike[str],
    data: bytes | bytearray | memoryview | str,
    *,
    root: str | os.PathLike[str] | None = None,
) -> Path:
    """Replace ``path`` with ``data`` (text is written as UTF-8), atomically.

    Folders above ``path`` are created. See :func:`atomic_writer` for ``root``
    and the errors. Returns ``path``.
    """
    if isinstance(data, str):
        data = data.encode("utf-8")
    with atomic_writer(path, root=root) as fh:
        fh.write(data)
    return Path(path)


def read_bounded(
    path: str | os.PathLike[str],
    max_bytes: int,
    *,
    follow_links: bool = True,
    root: str | os.PathLike[str] | None = None,
) -> bytes:
    """The bytes of the regular file ``path``, of at most ``max_bytes`` bytes.

    Memory is allocated for the file's real size (``fstat``), never for
    ``max_bytes``; a file that grows while read is read on in 1 MiB chunks, up to
    the cap.

    Args:
        path: the file.
        max_bytes: the most bytes accepted [B].
        follow_links: if False, a link at ``path`` is refused.
        root: a folder ``path`` must stay in (no links followed below it, nor at
            ``path`` itself).

    Raises:
        FileNotFoundError, PermissionError, OSError: the file cannot be opened.
        LinkRefusedError: a link where links are not followed.
        NotRegularFileError: a folder, FIFO, device or socket.
        FileTooLargeError: over ``max_bytes`` (its ``size`` and ``limit`` say by how much).
    """
    path = Path(path)
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0)
    flags |= _O_CLOEXEC | _O_BINARY
    nofollow = (not follow_links or root is not None) and _O_NOFOLLOW
    dfd: int | None = None
    try:
        if root is not None and _DIR_FD:
            dfd, name = _locate(path, root, create=False)
            where: str | Path = name
        else:
            where = path
        try:
            fd = os.open(where, flags | nofollow, dir_fd=dfd)
        except OSError as err:
            if not nofollow or err.errno not in (errno.ELOOP, errno.EMLINK):
                raise
            raise LinkRefusedError(str(path), "is a symbolic link; not followed") from None
    finally:
        if dfd is not None:
            os.close(dfd)
    try:
        info = os.fstat(fd)  # of what was opened: no swap between a check and the open
        if not stat.S_ISREG(info.st_mode):
            raise _refuse(info.st_mode, str(path), "reading")
        if info.st_size > max_bytes:
            raise FileTooLargeError(str(path), info.st_size, max_bytes)
        buf = bytearray(info.st_size)
        view = memoryview(buf)
        got = 0
        while got < info.st_size:
            n = os.readv(fd, [view[got:]]) if hasattr(os, "readv") else _read_into(fd, view, got)
            if n == 0:
                break
            got += n
        view.release()
        del buf[got:]
        while len(buf) <= max_bytes:  # longer than fstat said: never past the cap
            chunk = os.read(fd, min(_CHUNK, max_bytes + 1 - len(buf)))
            if not chunk:
                break
            buf += chunk
    finally:
        os.close(fd)
    if len(buf) > max_bytes:
        raise FileTooLargeError(str(path), len(buf), max_bytes, grew=True)
    return bytes(buf)


def _read_into(fd: int, view: memoryview, at: int) -> int:  # pragma: no cover - no readv
    chunk = os.read(fd, min(_CHUNK, len(view) - at))
    view[at : at + len(chunk)] = chunk
    return len(chunk)


def _pid_alive(pid: int) -> bool:
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except (ProcessLookupError, OverflowError):  # OverflowError: larger than any pid_t
        return False
    except PermissionError:  # another user's live process
        return True
    except OSError as err:  # pragma: no cover - unusual platforms
        return err.errno != errno.ESRCH
    return True


def clean_stale_temps(
    folder: str | os.PathLike[str], name: str | None = None, max_age: float = STALE_SECONDS
) -> list[Path]:
    """Remove the temporary files of dead writers in ``folder`` (of target ``name`` only).

    A temporary file (``.{name}.{pid}[.{hex}].tmp``, a regular file, not a link)
    is stale when its PID is not a running process, or it is older than
    ``max_age`` seconds. This process's own are removed only by age. Errors (a
    folder that cannot be listed, a file another process removed first) are
    ignored.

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
    want = None if name is None else name[:_NAME_IN_TEMP]
    for entry in entries:
        m = _TEMP.match(entry.name)
        if m is None or (want is not None and m.group("name") not in (name, want)):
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


__all__ = [
    "STALE_SECONDS",
    "atomic_write",
    "atomic_writer",
    "clean_stale_temps",
    "is_temp_name",
    "read_bounded",
    "temp_path",
]

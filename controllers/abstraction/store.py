"""Controller files: versioned, checksummed (header and payload), written atomically; a cache.

File layout, format version 2 (all integers little-endian)::

    8 bytes   magic b"ZONOCTRL"
    4 bytes   format version (uint32)
    8 bytes   header length H (uint64)
    8 bytes   payload length P (uint64)
    32 bytes  SHA-256 of every other byte of the file (prefix, header and payload)
    H bytes   header: UTF-8 JSON {producer, producer_hash, code, grid, inputs, tau,
              growth, exact_rest, shape, dtype, meta}
    P bytes   payload: an .npz archive holding "value" (int16 or int32, (n_theta, n_y, n_x))

Loading reads only regular files no larger than the memory limit
(:mod:`controllers.abstraction.limits`), and checks, in order, raising a typed
error, never a partial controller: the magic (:class:`ForeignFileError`), the
format version (:class:`StaleControllerError`; version 1 files, whose checksum
left the header out, are stale), the lengths (:class:`TruncatedControllerError`,
trailing bytes are corruption), the checksum over header *and* payload, the
header's schema (:mod:`controllers.abstraction.store_schema`) and the payload's
declared sizes before inflating it (:class:`CorruptControllerError`), the
memory the arrays need (:class:`ControllerTooLargeError`), and, when the caller
says what it expects, the producer hash (:class:`StaleControllerError`).

The checksum finds damage and hand edits of any byte; it is not a signature
(anyone can recompute it), so a file from an untrusted source is still only
data: it is parsed without pickle and bounded in size, but it may hold a
different controller.

The producer hash covers what produced the controller: the problem or
scenario, the parameters and the code version (:data:`ALGORITHM_VERSION` and
the package version). :class:`ControllerCache` keys files by it, so a second
run of the same work loads instead of recomputing.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import struct
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

import zonoenv
from controllers.abstraction.controller import StaticController
from controllers.abstraction.limits import format_bytes, memory_limit
from controllers.abstraction.lru import ByteLRU
from controllers.abstraction.posts import UnicyclePosts, unicycle_posts
from controllers.abstraction.store_schema import (
    MAX_HEADER_BYTES,
    hash_producer,
    parse_header,
    read_value,
)
from controllers.errors import (
    ControllerError,
    ControllerFileError,
    CorruptControllerError,
    ForeignFileError,
    StaleControllerError,
    TruncatedControllerError,
)
from zonoenv.errors import FileRefusedError, FileTooLargeError, NotRegularFileError
from zonoenv.fileio import atomic_write, clean_stale_temps, read_bounded

MAGIC = b"ZONOCTRL"
FORMAT_VERSION = 2
ALGORITHM_VERSION = "1"  # bump when synthesis results would change
_PREFIX = struct.Struct("<8sIQQ")
_DIGEST = 32
_START = _PREFIX.size + _DIGEST  # first header byte
MEMORY_CACHE_BYTES = 256 * 2**20  # [bytes] budget of a cache that fell back to memory


class ControllerCacheWarning(UserWarning):
    """The controller cache cannot use its folder or one of its files (it carries on)."""


def code_version() -> str:
    """The code version that producer hashes include."""
    return f"zonoenv {zonoenv.__version__} / synthesis {ALGORITHM_VERSION}"


def producer_hash(producer: dict[str, Any]) -> str:
    """SHA-256 of a JSON-able description of what produces a controller, plus the code version."""
    return hash_producer(producer, code_version())


def _digest(prefix: bytes, body: bytes) -> bytes:
    h = hashlib.sha256(prefix)
    h.update(body)
    return h.digest()


def pack(header: dict[str, Any] | bytes, payload: bytes) -> bytes:
    """The bytes of a controller file with ``header`` (a dict, or its JSON bytes) and
    ``payload``, with lengths and checksum filled in (what :func:`save` writes)."""
    hbytes = header if isinstance(header, bytes) else json.dumps(header, sort_keys=True).encode()
    prefix = _PREFIX.pack(MAGIC, FORMAT_VERSION, len(hbytes), len(payload))
    body = hbytes + payload
    return prefix + _digest(prefix, body) + body


def _header(controller: StaticController, producer: dict[str, Any], dtype: np.dtype) -> dict:
    posts = controller.posts
    return {
        "producer": producer,
        "producer_hash": producer_hash(producer),
        "code": code_version(),
        "grid": posts.grid.to_dict(),
        "inputs": posts.inputs.to_dict(),
        "tau": float(posts.tau),
        "growth": float(posts.growth),
        "exact_rest": bool(posts.exact_rest),
        "shape": list(controller.value_tyx.shape),
        "dtype": dtype.str,
        "meta": controller.meta,
    }


def save(
    controller: StaticController, path: str | os.PathLike[str], producer: dict[str, Any]
) -> Path:
    """Write ``controller`` to ``path`` atomically (a crash never leaves a partial file).

    The temp file carries this process's PID (see :mod:`controllers.abstraction.fileio`);
    ``zonoenv synth`` and :class:`ControllerCache` remove those of killed writers.

    Args:
        controller: the controller.
        path: destination.
        producer: JSON-able description of what produced it (hashed into the header).

    Returns:
        The path written.

    Raises:
        ControllerError: a controller with a growth factor below 1 (unsound; such a
            file could not be loaded).
        OSError: the file cannot be written.
    """
    if controller.posts.growth < 1.0:
        raise ControllerError(
            f"save: growth {controller.posts.growth} < 1 is an unsound growth bound; "
            "such a controller is not written"
        )
    value = controller.value_tyx
    vmax = int(value.max(initial=0))
    dtype = np.dtype("<i2" if vmax < 2**15 - 1 else "<i4")
    buf = io.BytesIO()
    np.savez_compressed(buf, value=value.astype(dtype))
    header = json.loads(json.dumps(_header(controller, producer, dtype), default=str))
    path = Path(path)
    atomic_write(path, pack(header, buf.getvalue()))
    return path


def _read(path: Path, limit: int | None) -> tuple[bytes, int, int]:
    """The file's bytes, after the magic, version, length and checksum checks."""
    cap = memory_limit(limit)
    try:
        data = read_bounded(path, cap)
    except NotRegularFileError:
        raise ControllerFileError(f"{path}: not a regular file") from None
    except FileTooLargeError as err:
        raise ControllerFileError(
            f"{path}: too large to load ({err.size} bytes, more than the "
            f"{err.limit} allowed; memory limit {format_bytes(cap)})"
        ) from None
    except OSError as err:
        raise ControllerFileError(f"{path}: cannot be read ({err.strerror})") from None
    if data[: len(MAGIC)] != MAGIC:
        raise ForeignFileError(f"{path}: not a zonoenv controller file (bad magic)")
    if len(data) < len(MAGIC) + 4:
        raise TruncatedControllerError(f"{path}: truncated inside the file prefix")
    (version,) = struct.unpack_from("<I", data, len(MAGIC))
    if version != FORMAT_VERSION:
        raise StaleControllerError(
            f"{path}: controller format version {version}, this code reads {FORMAT_VERSION}; "
            "recompute it"
        )
    if len(data) < _START:
        raise TruncatedControllerError(f"{path}: truncated inside the file prefix")
    _, _, hlen, plen = _PREFIX.unpack_from(data)
    if hlen > MAX_HEADER_BYTES:
        raise CorruptControllerError(
            f"{path}: header length {hlen} exceeds {MAX_HEADER_BYTES} bytes; corrupted prefix"
        )
    end = _START + hlen + plen
    if len(data) < end:
        where = "header" if len(data) < _START + hlen else "payload"
        raise TruncatedControllerError(
            f"{path}: truncated inside the {where} ({len(data)} of {end} bytes); "
            "the file is incomplete"
        )
    if len(data) > end:
        raise CorruptControllerError(f"{path}: {len(data) - end} unexpected trailing bytes")
    body = memoryview(data)[_START:]
    if _digest(data[: _PREFIX.size], body) != data[_PREFIX.size : _START]:
        raise CorruptControllerError(
            f"{path}: checksum mismatch (header or payload changed); the file is corrupted"
        )
    return data, _START, hlen


def read_header(path: str | os.PathLike[str], limit: int | None = None) -> dict[str, Any]:
    """The checked JSON header of a controller file (see the module for the checks)."""
    path = Path(path)
    data, start, hlen = _read(path, limit)
    return parse_header(data[start : start + hlen], str(path), limit).raw


def load(
    path: str | os.PathLike[str],
    expected_hash: str | None = None,
    limit: int | None = None,
    posts: UnicyclePosts | None = None,
) -> StaticController:
    """Read a controller file written by :func:`save`.

    Args:
        path: the file.
        expected_hash: if given, the producer hash the caller expects; a file
            produced by other inputs or another code version is stale.
        limit: memory limit in bytes (default ``ZONOENV_MEMORY_LIMIT`` or 3/4 of RAM).
        posts: the caller's posts of the controller, used instead of computing them
            again when the header names the same grid, inputs, tau, growth and rest mode.

    Raises:
        ControllerFileError: unreadable, not a regular file, or too large to read;
            its subclasses ForeignFileError, StaleControllerError,
            TruncatedControllerError, CorruptControllerError and ControllerTooLargeError:
            see the module docstring.
    """
    path = Path(path)
    data, start, hlen = _read(path, limit)
    header = parse_header(data[start : start + hlen], str(path), limit)
    raw = header.raw
    if expected_hash is not None and raw["producer_hash"] != expected_hash:
        raise StaleControllerError(
            f"{path}: produced by other inputs or code (hash {raw['producer_hash']}, "
            f"expected {expected_hash})"
        )
    value = read_value(data[start + hlen :], header, str(path))
    facts = (header.grid, header.inputs, header.tau, header.growth, header.exact_rest)
    try:
        if posts is None or (posts.grid, posts.inputs, posts.tau, posts.growth,
                             posts.exact_rest) != facts:  # fmt: skip
            posts = unicycle_posts(*facts)
        meta = dict(raw["meta"])
        meta.setdefault("producer", raw["producer"])
        meta["producer_hash"] = raw["producer_hash"]
        return StaticController(posts=posts, value_tyx=value, meta=meta)
    except (ValueError, TypeError) as err:
        raise CorruptControllerError(f"{path}: malformed content ({err})") from None


def default_cache_dir() -> Path:
    """``$ZONOENV_CACHE``, else the platform's user cache folder for zonoenv.

    The platform folder comes from ``platformdirs.user_cache_dir("zonoenv")``:
    ``$XDG_CACHE_HOME/zonoenv`` (default ``~/.cache/zonoenv``) on Linux,
    ``~/Library/Caches/zonoenv`` on macOS, ``%LOCALAPPDATA%\\zonoenv\\Cache`` on Windows.
    """
    env = os.environ.get("ZONOENV_CACHE")
    if env:
        return Path(env).expanduser()
    try:
        import platformdirs
    except ModuleNotFoundError:  # pragma: no cover - platformdirs is a base dependency
        base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
        return Path(base) / "zonoenv"
    return Path(platformdirs.user_cache_dir("zonoenv", appauthor=False))


def _matches(ctrl: StaticController, producer: dict[str, Any]) -> bool:
    """Whether a loaded controller has the grid, inputs and dynamics ``producer`` names."""
    posts = ctrl.posts
    facts = {
        "grid": posts.grid.to_dict(),
        "inputs": posts.inputs.to_dict(),
        "tau": posts.tau,
        "exact_rest": posts.exact_rest,
    }
    problem = producer.get("problem")
    if isinstance(problem, dict):  # zonoenv synth's producer: the PROBLEM.toml's tables
        from controllers.abstraction.problem import problem_from_dict

        try:
            p = problem_from_dict(problem)
        except (ControllerError, ValueError, TypeError, KeyError):  # not a problem: no check
            p = None
        if p is not None and (
            p.grid.to_dict() != facts["grid"]
            or p.inputs.to_dict() != facts["inputs"]
            or p.tau != facts["tau"]
        ):
            return False
    return all(producer[k] == v for k, v in facts.items() if k in producer)


class ControllerCache:
    """Controllers on disk, keyed by producer hash.

    A file that cannot be used (damaged, stale, foreign, too large, or not the
    controller its producer describes) is rebuilt and replaced, with a
    :class:`ControllerCacheWarning`. One entry that cannot be written (a folder
    or a link at its path) is kept in memory (an LRU of
    :data:`MEMORY_CACHE_BYTES`), with a warning naming it; the other entries
    stay on disk. A folder that cannot be written (read-only) is still read:
    its valid controllers are loaded, and new ones kept in memory, with one
    warning. A folder that cannot be created (a file stands where it should
    be) is not used at all: everything is kept in memory. Temp files left by
    killed writers are removed on first use of a writable folder.

    Args:
        directory: the folder (default :func:`default_cache_dir`).
        enabled: False: never load or store, always build.

    Attributes:
        directory: where the files live.
        hits: number of loads served from the cache since creation.
        misses: number of controllers computed since creation.
        in_memory: True once the cache fell back to memory for new entries (the
            folder is unusable or read-only).
        read_only: True if the folder is read but not written.
    """

    def __init__(self, directory: str | os.PathLike[str] | None = None, enabled: bool = True):
        self.directory = Path(directory) if directory is not None else default_cache_dir()
        self.enabled = enabled
        self.hits = 0
        self.misses = 0
        self.in_memory = False
        self.read_only = False
        self._no_disk = False  # the folder is not there to read either
        self._memory: ByteLRU[StaticController] = ByteLRU(MEMORY_CACHE_BYTES)
        self._prepared = False

    def path(self, key: str) -> Path:
        """File path of a producer hash."""
        return self.directory / f"{key}.zctl"

    def _fall_back(self, reason: str, readable: bool = False) -> None:
        if not self.in_memory:
            kept = (
                "reading its controllers, keeping new ones" if readable else "keeping controllers"
            )
            warnings.warn(
                f"ControllerCache: {self.directory}: {reason}; {kept} in memory "
                "for this session (set ZONOENV_CACHE to a writable folder)",
                ControllerCacheWarning,
                stacklevel=3,
            )
        self.in_memory = True
        self.read_only = readable
        self._no_disk = not readable

    def _prepare(self) -> None:
        if self._prepared:
            return
        self._prepared = True
        try:
            if self.directory.exists() and not self.directory.is_dir():
                self._fall_back("is not a folder")
                return
            self.directory.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            self._fall_back(f"cannot be created ({err.strerror or err})")
            return
        if not os.access(self.directory, os.W_OK | os.X_OK):
            self._fall_back("is not writable", readable=os.access(self.directory, os.R_OK))
            return
        clean_stale_temps(self.directory)

    def _lookup(
        self, key: str, producer: dict[str, Any], posts: UnicyclePosts | None = None
    ) -> StaticController | None:
        kept = self._memory.get(key)
        if kept is not None or self._no_disk:
            return kept
        path = self.path(key)
        if not (path.exists() or path.is_symlink()):
            return None
        try:
            ctrl = load(path, expected_hash=key, posts=posts)
        except ControllerFileError as err:
            warnings.warn(
                f"ControllerCache: {err}; rebuilding it", ControllerCacheWarning, stacklevel=3
            )
            return None
        if not _matches(ctrl, producer):
            warnings.warn(
                f"ControllerCache: {path} holds another controller than its producer "
                "describes; rebuilding it",
                ControllerCacheWarning,
                stacklevel=3,
            )
            return None
        return ctrl

    def _store(self, key: str, ctrl: StaticController, producer: dict[str, Any]) -> None:
        if not self.in_memory:
            path = self.path(key)
            try:
                save(ctrl, path, producer)
                return
            except FileRefusedError as err:  # this entry's path only: the others stay on disk
                warnings.warn(
                    f"ControllerCache: {err}; this controller is kept in memory, the "
                    "others on disk",
                    ControllerCacheWarning,
                    stacklevel=3,
                )
            except OSError as err:
                self._fall_back(
                    f"cannot be written ({err.strerror or err})",
                    readable=os.access(self.directory, os.R_OK),
                )
        self._memory.put(key, ctrl, ctrl.value_tyx.nbytes * 2)

    def get_or_build(
        self,
        producer: dict[str, Any],
        build: Callable[[], StaticController],
        posts: UnicyclePosts | None = None,
    ) -> StaticController:
        """Load the controller of ``producer`` if cached (and intact), else build and store it.

        A damaged, stale or foreign cache file is rebuilt and replaced (with a
        warning), never used and never raised. ``posts``: as for :func:`load`.
        """
        key = producer_hash(producer)
        if self.enabled:
            self._prepare()
            ctrl = self._lookup(key, producer, posts)
            if ctrl is not None:
                self.hits += 1
                return ctrl
        ctrl = build()
        self.misses += 1
        if self.enabled:
            self._store(key, ctrl, producer)
        return ctrl

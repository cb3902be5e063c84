"""Controller files: versioned, hashed, checksummed, written atomically; and a cache.

File layout (all integers little-endian)::

    8 bytes   magic b"ZONOCTRL"
    4 bytes   format version (uint32)
    8 bytes   header length H (uint64)
    H bytes   header: UTF-8 JSON {producer, producer_hash, payload_length,
              payload_sha256, grid, inputs, tau, growth, shape, meta}
    payload   an .npz archive holding "value" (int16 or int32, (n_theta, n_y, n_x))

Loading checks, in order, and raises a typed error, never a partial controller:
the magic (:class:`ForeignFileError`), the format version
(:class:`StaleControllerError`), the lengths (:class:`TruncatedControllerError`),
the checksum and the arrays (:class:`CorruptControllerError`), and, when the
caller says what it expects, the producer hash (:class:`StaleControllerError`).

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
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

import zonoenv
from controllers.abstraction.controller import StaticController
from controllers.abstraction.grid import UniformGrid
from controllers.abstraction.posts import unicycle_posts
from controllers.errors import (
    ControllerFileError,
    CorruptControllerError,
    ForeignFileError,
    StaleControllerError,
    TruncatedControllerError,
)

MAGIC = b"ZONOCTRL"
FORMAT_VERSION = 1
ALGORITHM_VERSION = "1"  # bump when synthesis results would change
_PREFIX = struct.Struct("<8sIQ")


def code_version() -> str:
    """The code version that producer hashes include."""
    return f"zonoenv {zonoenv.__version__} / synthesis {ALGORITHM_VERSION}"


def producer_hash(producer: dict[str, Any]) -> str:
    """SHA-256 of a JSON-able description of what produces a controller, plus the code version."""
    blob = json.dumps({"producer": producer, "code": code_version()}, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()


def _atomic_write(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def save(
    controller: StaticController, path: str | os.PathLike[str], producer: dict[str, Any]
) -> Path:
    """Write ``controller`` to ``path`` atomically (a crash never leaves a partial file).

    Args:
        controller: the controller.
        path: destination.
        producer: JSON-able description of what produced it (hashed into the header).

    Returns:
        The path written.
    """
    value = controller.value_tyx
    vmax = int(value.max(initial=0))
    stored = value.astype(np.int16 if vmax < 2**15 - 1 else np.int32)
    buf = io.BytesIO()
    np.savez_compressed(buf, value=stored)
    payload = buf.getvalue()
    posts = controller.posts
    header = {
        "producer": producer,
        "producer_hash": producer_hash(producer),
        "code": code_version(),
        "payload_length": len(payload),
        "payload_sha256": hashlib.sha256(payload).hexdigest(),
        "grid": posts.grid.to_dict(),
        "inputs": posts.inputs.to_dict(),
        "tau": posts.tau,
        "growth": posts.growth,
        "exact_rest": posts.exact_rest,
        "shape": list(value.shape),
        "meta": controller.meta,
    }
    hbytes = json.dumps(header, sort_keys=True, default=str).encode()
    path = Path(path)
    _atomic_write(path, _PREFIX.pack(MAGIC, FORMAT_VERSION, len(hbytes)) + hbytes + payload)
    return path


def read_header(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The JSON header of a controller file (checks magic, version and header length)."""
    _data, header, _ = _read(Path(path))
    return header


def _read(path: Path) -> tuple[bytes, dict[str, Any], int]:
    try:
        data = path.read_bytes()
    except OSError as err:
        raise ControllerFileError(f"{path}: cannot be read ({err.strerror})") from None
    if len(data) < len(MAGIC) or data[: len(MAGIC)] != MAGIC:
        raise ForeignFileError(f"{path}: not a zonoenv controller file (bad magic)")
    if len(data) < _PREFIX.size:
        raise TruncatedControllerError(f"{path}: truncated inside the file prefix")
    _, version, hlen = _PREFIX.unpack_from(data)
    if version != FORMAT_VERSION:
        raise StaleControllerError(
            f"{path}: controller format version {version}, this code reads {FORMAT_VERSION}; "
            "recompute it"
        )
    end = _PREFIX.size + hlen
    if len(data) < end:
        raise TruncatedControllerError(
            f"{path}: truncated inside the header ({len(data)} of at least {end} bytes)"
        )
    try:
        header = json.loads(data[_PREFIX.size : end].decode())
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise CorruptControllerError(f"{path}: corrupted header ({err})") from None
    if not isinstance(header, dict) or "payload_length" not in header:
        raise CorruptControllerError(f"{path}: corrupted header (fields missing)")
    return data, header, end


def load(path: str | os.PathLike[str], expected_hash: str | None = None) -> StaticController:
    """Read a controller file written by :func:`save`.

    Args:
        path: the file.
        expected_hash: if given, the producer hash the caller expects; a file
            produced by other inputs or another code version is stale.

    Raises:
        ForeignFileError, StaleControllerError, TruncatedControllerError,
        CorruptControllerError: see the module docstring.
    """
    path = Path(path)
    data, header, start = _read(path)
    n = int(header["payload_length"])
    payload = data[start : start + n]
    if len(payload) < n:
        raise TruncatedControllerError(
            f"{path}: truncated payload ({len(payload)} of {n} bytes); the file is incomplete"
        )
    if len(data) > start + n:
        raise CorruptControllerError(f"{path}: {len(data) - start - n} unexpected trailing bytes")
    if hashlib.sha256(payload).hexdigest() != header.get("payload_sha256"):
        raise CorruptControllerError(f"{path}: checksum mismatch; the file is corrupted")
    if expected_hash is not None and header.get("producer_hash") != expected_hash:
        raise StaleControllerError(
            f"{path}: produced by other inputs or code (hash {header.get('producer_hash')}, "
            f"expected {expected_hash})"
        )
    try:
        with np.load(io.BytesIO(payload)) as npz:
            value = npz["value"].astype(np.int32)
        g, i = header["grid"], header["inputs"]
        grid = UniformGrid(
            tuple(g["lower"]), tuple(g["upper"]), tuple(g["eta"]), tuple(g["periodic"])
        )
        inputs = UniformGrid(
            tuple(i["lower"]), tuple(i["upper"]), tuple(i["eta"]), tuple(i["periodic"])
        )
        posts = unicycle_posts(
            grid,
            inputs,
            float(header["tau"]),
            growth=float(header["growth"]),
            exact_rest=bool(header.get("exact_rest", False)),
        )
    except (KeyError, ValueError, TypeError, OSError) as err:
        raise CorruptControllerError(f"{path}: malformed content ({err})") from None
    if list(value.shape) != list(header["shape"]) or value.shape != (
        grid.shape[2],
        grid.shape[1],
        grid.shape[0],
    ):
        raise CorruptControllerError(
            f"{path}: value array of shape {value.shape} does not match the grid {grid.shape}"
        )
    meta = dict(header.get("meta") or {})
    meta.setdefault("producer", header.get("producer"))
    meta["producer_hash"] = header.get("producer_hash")
    return StaticController(posts=posts, value_tyx=value, meta=meta)


def default_cache_dir() -> Path:
    """``$ZONOENV_CACHE`` or ``~/.cache/zonoenv``."""
    env = os.environ.get("ZONOENV_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "zonoenv"


class ControllerCache:
    """Controllers on disk, keyed by producer hash.

    Attributes:
        directory: where the files live.
        hits: number of loads served from disk since creation.
        misses: number of controllers computed since creation.
    """

    def __init__(self, directory: str | os.PathLike[str] | None = None, enabled: bool = True):
        self.directory = Path(directory) if directory is not None else default_cache_dir()
        self.enabled = enabled
        self.hits = 0
        self.misses = 0

    def path(self, key: str) -> Path:
        """File path of a producer hash."""
        return self.directory / f"{key}.zctl"

    def get_or_build(
        self, producer: dict[str, Any], build: Callable[[], StaticController]
    ) -> StaticController:
        """Load the controller of ``producer`` if cached (and intact), else build and store it.

        A damaged or stale cache file is rebuilt and replaced, never used.
        """
        key = producer_hash(producer)
        if self.enabled:
            path = self.path(key)
            if path.is_file():
                try:
                    ctrl = load(path, expected_hash=key)
                    self.hits += 1
                    return ctrl
                except ControllerFileError:
                    pass
        ctrl = build()
        self.misses += 1
        if self.enabled:
            save(ctrl, self.path(key), producer)
        return ctrl

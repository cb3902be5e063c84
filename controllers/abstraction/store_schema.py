"""The controller file's header schema and its payload reader (no pickle, bounded sizes).

:func:`parse_header` turns the header bytes into checked values: known keys
only, each of its type and range, nesting depth at most :data:`MAX_DEPTH`
(checked before the JSON parser runs, so a deeply nested header is a
:class:`~controllers.errors.CorruptControllerError`, never a ``RecursionError``),
grids that build, a ``shape`` equal to the grid's ``(n_theta, n_y, n_x)`` and
arrays whose memory estimate is within the limit
(:class:`~controllers.errors.ControllerTooLargeError` otherwise).

:func:`read_value` reads the ``.npz`` payload without ``np.load``: the zip
must hold exactly ``value.npy``, whose *declared* uncompressed size, ``.npy``
header shape and dtype must agree with the header before a byte is inflated,
and at most the declared size is ever inflated (a zip bomb is refused before
it expands; a member that inflates to more or less fails its CRC).
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import re
import zipfile
from dataclasses import dataclass
from typing import Any

import numpy as np

from controllers.abstraction.grid import UniformGrid
from controllers.abstraction.limits import limit_and_reason, posts_bytes
from controllers.errors import ControllerTooLargeError, CorruptControllerError

MAX_DEPTH = 32  # deepest JSON nesting a header may have
MAX_HEADER_BYTES = 1 << 20  # [bytes]
DTYPES = ("<i2", "<i4")
REQUIRED = (
    "code",
    "dtype",
    "exact_rest",
    "grid",
    "growth",
    "inputs",
    "meta",
    "producer",
    "producer_hash",
    "shape",
    "tau",
)
_NPY_HEADER_MAX = 4096  # [bytes] slack for the .npy header inside the member
_STRINGS = re.compile(rb'"(?:[^"\\]|\\.)*"')
_HEX64 = re.compile(r"^[0-9a-f]{64}$")


@dataclass(frozen=True)
class Header:
    """A checked header: everything a controller is rebuilt from."""

    raw: dict[str, Any]
    grid: UniformGrid
    inputs: UniformGrid
    tau: float
    growth: float
    exact_rest: bool
    shape: tuple[int, int, int]
    dtype: np.dtype


def hash_producer(producer: Any, code: str) -> str:
    """SHA-256 of a producer description and the code version (the cache key)."""
    blob = json.dumps({"producer": producer, "code": code}, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()


def json_depth(blob: bytes) -> int:
    """Deepest nesting of ``[`` and ``{`` in JSON text (strings skipped), vectorised."""
    stripped = _STRINGS.sub(b'""', blob)
    arr = np.frombuffer(stripped, dtype=np.uint8)
    step = (np.isin(arr, (ord("["), ord("{"))).astype(np.int64)) - np.isin(
        arr, (ord("]"), ord("}"))
    )
    return int(np.cumsum(step).max(initial=0))


def _bad(source: str, key: str, reason: str, value: object = None) -> CorruptControllerError:
    shown = "" if value is None else f", got {_short(value)}"
    return CorruptControllerError(f"{source}: header {key}: {reason}{shown}")


def _short(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _number(h: dict, key: str, source: str) -> float:
    v = h[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise _bad(source, key, "must be a finite number", v)
    return float(v)


def _grid(h: dict, key: str, d: int, source: str) -> UniformGrid:
    g = h[key]
    if not isinstance(g, dict) or set(g) != {"lower", "upper", "eta", "periodic"}:
        raise _bad(source, key, "must have exactly lower, upper, eta, periodic", g)
    for part in ("lower", "upper", "eta"):
        vals = g[part]
        if (
            not isinstance(vals, list)
            or len(vals) != d
            or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in vals)
        ):
            raise _bad(source, f"{key}.{part}", f"must be a list of {d} numbers", vals)
    per = g["periodic"]
    if not isinstance(per, list) or len(per) != d or not all(isinstance(p, bool) for p in per):
        raise _bad(source, f"{key}.periodic", f"must be a list of {d} booleans", per)
    if per[0] or per[1]:
        raise _bad(source, f"{key}.periodic", "x, y (or v, omega) cannot be periodic", per)
    try:
        return UniformGrid(tuple(g["lower"]), tuple(g["upper"]), tuple(g["eta"]), tuple(per))
    except (ValueError, OverflowError) as err:
        raise _bad(source, key, f"not a grid ({err})") from None


def parse_header(blob: bytes, source: str, limit: int | None = None) -> Header:
    """Check and decode a header (see the module docstring).

    Args:
        blob: the header's UTF-8 JSON bytes.
        source: the file's name, for messages.
        limit: memory limit in bytes (default :func:`~controllers.abstraction.limits.memory_limit`).

    Raises:
        CorruptControllerError: bad JSON, unknown or missing keys, a bad type or range.
        ControllerTooLargeError: the arrays it describes exceed the memory limit.
    """
    depth = json_depth(blob)
    if depth > MAX_DEPTH:
        raise CorruptControllerError(
            f"{source}: header nested {depth} levels deep, at most {MAX_DEPTH} allowed"
        )
    try:
        h = json.loads(blob.decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError) as err:
        raise CorruptControllerError(f"{source}: corrupted header ({err})") from None
    if not isinstance(h, dict):
        raise CorruptControllerError(f"{source}: corrupted header (not a JSON object)")
    missing = [k for k in REQUIRED if k not in h]
    if missing:
        raise _bad(source, missing[0], "missing")
    unknown = sorted(set(h) - set(REQUIRED))
    if unknown:
        raise _bad(source, unknown[0], f"unknown key (allowed: {list(REQUIRED)})")
    for key in ("producer", "meta"):
        if not isinstance(h[key], dict):
            raise _bad(source, key, "must be an object", h[key])
    if not isinstance(h["code"], str):
        raise _bad(source, "code", "must be a string", h["code"])
    if not isinstance(h["producer_hash"], str) or not _HEX64.match(h["producer_hash"]):
        raise _bad(source, "producer_hash", "must be 64 hex digits", h["producer_hash"])
    if hash_producer(h["producer"], h["code"]) != h["producer_hash"]:
        raise _bad(source, "producer_hash", "does not match the producer and code")
    tau = _number(h, "tau", source)
    if tau <= 0:
        raise _bad(source, "tau", "must be positive", tau)
    growth = _number(h, "growth", source)
    if growth < 1.0:
        raise _bad(source, "growth", "must be >= 1 (a smaller growth bound is unsound)", growth)
    if not isinstance(h["exact_rest"], bool):
        raise _bad(source, "exact_rest", "must be a boolean", h["exact_rest"])
    if h["dtype"] not in DTYPES:
        raise _bad(source, "dtype", f"must be one of {list(DTYPES)}", h["dtype"])
    grid = _grid(h, "grid", 3, source)
    inputs = _grid(h, "inputs", 2, source)
    shape = h["shape"]
    want = (grid.shape[2], grid.shape[1], grid.shape[0])
    if (
        not isinstance(shape, list)
        or len(shape) != 3
        or any(isinstance(s, bool) or not isinstance(s, int) for s in shape)
        or tuple(shape) != want
    ):
        raise _bad(source, "shape", f"must be the grid's (n_theta, n_y, n_x) {list(want)}", shape)
    dtype = np.dtype(h["dtype"])
    cells = math.prod(want)
    # stored array, its int32 copy and the controller's padded copy, plus the posts
    estimate = cells * (dtype.itemsize + 8) + 4 * (want[1] + 130) * (want[2] + 130) * want[0]
    estimate += posts_bytes(want[0], inputs.size)
    cap, reason = limit_and_reason(limit)
    if estimate > cap:
        raise ControllerTooLargeError("shape", list(want), estimate, cap, source, reason)
    return Header(h, grid, inputs, tau, growth, h["exact_rest"], want, dtype)


def read_value(payload: bytes, header: Header, source: str) -> np.ndarray:
    """The ``value`` array ``header.shape`` int32 of an ``.npz`` payload (see the module).

    Raises:
        CorruptControllerError: anything but one ``value.npy`` of the header's shape and
            dtype, of the declared size, with a good CRC.
    """
    nbytes = math.prod(header.shape) * header.dtype.itemsize
    try:
        with zipfile.ZipFile(io.BytesIO(payload)) as zf:
            infos = zf.infolist()
            if [i.filename for i in infos] != ["value.npy"]:
                raise _bad(source, "payload", "must hold exactly value.npy", zf.namelist()[:5])
            info = infos[0]
            if info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
                raise _bad(source, "payload", "unsupported compression", info.compress_type)
            if not nbytes <= info.file_size <= nbytes + _NPY_HEADER_MAX:
                raise _bad(
                    source,
                    "payload",
                    f"value.npy declares {info.file_size} bytes uncompressed, the header's "
                    f"shape needs {nbytes} (+ its .npy header)",
                )
            with zf.open(info) as fp:
                version = np.lib.format.read_magic(fp)
                if version == (1, 0):
                    shape, fortran, dtype = np.lib.format.read_array_header_1_0(fp)
                elif version == (2, 0):
                    shape, fortran, dtype = np.lib.format.read_array_header_2_0(fp)
                else:
                    raise _bad(source, "payload", "unsupported .npy version", version)
                if tuple(shape) != header.shape or fortran or dtype != header.dtype:
                    raise _bad(
                        source,
                        "payload",
                        f"value.npy is {dtype} {tuple(shape)} (fortran={fortran}), the header "
                        f"says {header.dtype.str} {header.shape}",
                    )
                data = fp.read(nbytes)
                if len(data) != nbytes or fp.read(1):
                    raise _bad(source, "payload", "value.npy has the wrong length")
    except CorruptControllerError:
        raise
    except (zipfile.BadZipFile, zipfile.LargeZipFile, ValueError, OSError, EOFError) as err:
        raise CorruptControllerError(f"{source}: malformed payload ({err})") from None
    value = np.frombuffer(data, dtype=header.dtype).reshape(header.shape).astype(np.int32)
    if value.size and int(value.min()) < -1:
        raise _bad(source, "payload", "values must be -1 (unreachable) or >= 0", int(value.min()))
    return value

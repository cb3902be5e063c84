"""Memory limits: estimate what a grid, a synthesis or a file will take, before allocating.

Every size a user controls (grid steps, input steps, the shape in a
controller file's header) is turned into an estimate of the bytes it needs,
and compared with one limit before anything large is allocated; over the
limit a typed error names the field, the estimate and the limit.

The limit is the bytes a piece of work may still allocate:

1. the ``limit`` argument of the function asked, if given (as it is);
2. else the environment variable ``ZONOENV_MEMORY_LIMIT``: bytes, or a number
   with a binary suffix ``K``, ``M``, ``G``, ``T`` (``"8G"``, ``"512M"``), or
   three quarters of the machine's physical memory (8 GiB where it cannot be
   read);
3. and in case 2 never more than what the process may still take: the
   address space left under ``RLIMIT_AS`` (``ulimit -v``: its soft limit minus
   the process's ``VmSize``) and the memory left in its cgroup (v2
   ``memory.max`` minus ``memory.current`` of its group and of every group above
   it; v1 ``memory.limit_in_bytes`` minus ``memory.usage_in_bytes``).

The estimates are upper bounds of what the work adds to the process, both
resident memory and address space (the synthesis's is measured against both in
``tests/controllers/abstraction/test_memory_estimate.py`` and
``benchmarks/synthesis_memory.py``); they err on the large side.
"""

from __future__ import annotations

import math
import os
import re

from controllers.errors import ControllerError, MemoryLimitError, format_bytes

ENV_VAR = "ZONOENV_MEMORY_LIMIT"
FALLBACK_LIMIT = 8 * 2**30  # [bytes] when the physical memory cannot be read
_UNITS = {"": 1, "K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40}

# Bytes per cell and per (orientation, input) pair; see the estimates below.
SYNTH_BYTES_PER_CELL = 16  # value int32, the masks, their transposes and the per-level unpack
PLANE_BYTES_PER_CELL = 512  # one shapely box per (x, y) cell and the masks built from it
POST_BYTES_PER_PAIR = 160  # lo, hi, centre, block index and the flow temporaries
CHUNK_WORDS = 4_000_000  # the solver's default temporary size (64-bit words)
CHUNK_COPIES = 6  # live copies of one chunk in a level: gathers, AND, the x shift's carries
POST_SHAPES = 64  # distinct (x width, y width, y offset) post shapes the solver keeps tables of
TABLE_PAD = 32  # [rows] padding of a post-shape table's source rows (the largest y offset)
PROCESS_RESERVE = 256 * 2**20  # [B] address space the first solve maps whatever its size
# (numba and the solver's cached kernels, thread stacks, malloc arenas: measured 218-221 MiB
# on the smallest grids, Linux x86-64, glibc)


def parse_bytes(text: str) -> int:
    """Bytes of ``"123"``, ``"1.5e9"``, ``"512M"``, ``"8G"`` (binary units).

    Raises:
        ValueError: anything else, or a value that is not positive.
    """
    m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*([KMGT]?)i?B?\s*", text, re.I)
    if m is None:
        raise ValueError(f"{ENV_VAR}: expected bytes such as 8G or 512M, got {text!r}")
    value = float(m.group(1)) * _UNITS[m.group(2).upper()]
    if not math.isfinite(value) or value < 1:
        raise ValueError(f"{ENV_VAR}: must be at least one byte, got {text!r}")
    return int(value)


def physical_memory() -> int | None:
    """Bytes of physical memory of this machine, None where the OS does not say."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, ValueError, OSError):  # pragma: no cover - not on Linux / macOS
        return None


def _status_bytes(key: str) -> int | None:
    """A ``kB`` field of ``/proc/self/status`` (``VmSize``, ``VmRSS``) in bytes, or None."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith(key + ":"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def address_space_left() -> int | None:
    """Bytes of address space the process may still map under ``RLIMIT_AS``, None if no
    limit (or no ``resource`` module)."""
    try:
        import resource
    except ImportError:  # pragma: no cover - Windows
        return None
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft == resource.RLIM_INFINITY or soft < 0:
        return None
    used = _status_bytes("VmSize") or 0
    return max(0, int(soft) - used)


def _read_int(path: str) -> int | None:
    try:
        with open(path, encoding="ascii") as fh:
            text = fh.read(64).strip()
    except OSError:
        return None
    return int(text) if text.isdigit() else None  # "max": no limit


def cgroup_memory_left(
    root: str = "/sys/fs/cgroup", membership: str = "/proc/self/cgroup"
) -> int | None:
    """Bytes the process's cgroup may still take (the tightest of its groups), None if
    none is limited or the cgroup files cannot be read.

    Args:
        root: where the cgroup file systems are mounted.
        membership: the process's ``cgroup`` file (which groups it is in).
    """
    try:
        with open(membership, encoding="ascii") as fh:
            lines = fh.read(4096).splitlines()
    except OSError:
        return None
    lefts = []
    for line in lines:
        hier, _, rest = line.partition(":")
        controllers, _, path = rest.partition(":")
        if hier == "0" and controllers == "":  # v2: the group and every group above it
            parts = [p for p in path.split("/") if p]
            for k in range(len(parts), -1, -1):
                folder = os.path.join(root, *parts[:k])
                cap = _read_int(os.path.join(folder, "memory.max"))
                if cap is not None:
                    used = _read_int(os.path.join(folder, "memory.current")) or 0
                    lefts.append(cap - used)
        elif "memory" in controllers.split(","):  # v1: the group, or the mount's root
            parts = [p for p in path.split("/") if p]
            for k in range(len(parts), -1, -1):
                folder = os.path.join(root, "memory", *parts[:k])
                cap = _read_int(os.path.join(folder, "memory.limit_in_bytes"))
                if cap is not None and cap < 2**62:  # "no limit" is a huge number
                    used = _read_int(os.path.join(folder, "memory.usage_in_bytes")) or 0
                    lefts.append(cap - used)
    return max(0, min(lefts)) if lefts else None


def memory_limit(limit: int | None = None) -> int:
    """The memory limit in bytes (see the module docstring for the order).

    Raises:
        ControllerError: ``ZONOENV_MEMORY_LIMIT`` set to something that is not a size.
    """
    return limit_and_reason(limit)[0]


def limit_and_reason(limit: int | None = None) -> tuple[int, str]:
    """The memory limit in bytes and what sets it, as a hint for a message: how to
    change it (``"set ZONOENV_MEMORY_LIMIT to change it"``, ``"the address space left
    under ulimit -v"``, ``"the memory left in the cgroup"``).

    Raises:
        ControllerError: ``ZONOENV_MEMORY_LIMIT`` set to something that is not a size.
    """
    if limit is not None:
        return int(limit), "the limit given"
    text = os.environ.get(ENV_VAR, "").strip()
    if text:
        try:
            cap = parse_bytes(text)
        except ValueError as err:
            raise ControllerError(str(err)) from None
    else:
        phys = physical_memory()
        cap = int(0.75 * phys) if phys else FALLBACK_LIMIT
    reason = f"set {ENV_VAR} to change it"
    for left, why in (
        (address_space_left(), "the address space left under ulimit -v (RLIMIT_AS)"),
        (cgroup_memory_left(), "the memory left in the process's cgroup"),
    ):
        if left is not None and left < cap:
            cap, reason = left, why
    return cap, reason


def posts_bytes(n_theta: int, n_inputs: int) -> int:
    """Bytes of the posts of ``n_theta`` orientations under ``n_inputs`` inputs, and the
    solver's ``(n_theta, n_theta)`` table of which slice reads which."""
    return POST_BYTES_PER_PAIR * n_theta * n_inputs + n_theta * n_theta


def plane_bytes(nx: int, ny: int) -> int:
    """Bytes of the region masks over an ``(nx, ny)`` plane (one shapely box per cell)."""
    return PLANE_BYTES_PER_CELL * nx * ny


def synthesis_bytes(shape: tuple[int, int, int], n_inputs: int) -> int:
    """Upper bound of the bytes one reach-avoid synthesis on a grid of ``shape`` adds.

    Both to the process's resident memory and to its address space (what
    ``RLIMIT_AS`` counts), for ``(nx, ny, nt)`` cells under ``n_inputs`` inputs:

    - the per-cell arrays (:data:`SYNTH_BYTES_PER_CELL`);
    - the solver's post-shape tables: ``POST_SHAPES * nt + 1`` packed copies of the
      winning set (``ny`` rows of ``ceil(nx / 64)`` words), their padded sources
      and the eroded copies;
    - :data:`CHUNK_COPIES` copies of one chunk of the level's temporaries (the
      solver takes as many orientations as fit :data:`CHUNK_WORDS` words, at least
      one: ``n_inputs * ny * words`` each);
    - the region masks of the plane, the posts, and :data:`PROCESS_RESERVE`.

    Measured against peak ``VmHWM`` and ``VmPeak`` in
    ``tests/controllers/abstraction/test_memory_estimate.py`` and
    ``benchmarks/synthesis_memory.py``.
    """
    nx, ny, nt = (int(s) for s in shape)
    words = -(-nx // 64)
    per_k = n_inputs * ny * words  # [words] of one orientation's temporaries
    orientations = max(1, min(nt, CHUNK_WORDS // max(per_k, 1)))
    winning = nt * ny * words * 8  # [B] one packed copy of the winning set
    tables = (POST_SHAPES * nt + 1) * ny * words * 8 + 2 * nt * (ny + 2 * TABLE_PAD) * words * 8
    return (
        SYNTH_BYTES_PER_CELL * nx * ny * nt
        + tables
        + 4 * winning
        + CHUNK_COPIES * 8 * orientations * per_k
        + plane_bytes(nx, ny)
        + posts_bytes(nt, n_inputs)
        + PROCESS_RESERVE
    )


def check_memory(
    estimate: int,
    field: str,
    value: object,
    limit: int | None = None,
    source: str | None = None,
) -> None:
    """Raise :class:`~controllers.errors.MemoryLimitError` if ``estimate`` exceeds the limit.

    Args:
        estimate: bytes the work would need.
        field: what sets the size (named in the message).
        value: its value (shown in the message).
        limit: bytes allowed (default :func:`memory_limit`).
        source: file or object the field belongs to, if any.
    """
    cap, reason = limit_and_reason(limit)
    if estimate > cap:
        raise MemoryLimitError(field, value, estimate, cap, source, reason)


def check_offline_memory(
    shape: tuple[int, int, int],
    n_inputs: list[int],
    windows: list[tuple[int, int, int]] | None,
    etas: tuple[object, object],
    source: str | None = None,
) -> None:
    """Refuse an offline stage whose grids would exceed the memory limit.

    Args:
        shape: ``(nx, ny, nt)`` of the common grid.
        n_inputs: the number of inputs of each distinct input set.
        windows: the grid shapes of the cells' windows; None before the covering
            exists (then the common grid's (x, y) masks are counted instead of the
            largest window's synthesis).
        etas: ``(state_eta, input_eta)``, named in the message: ``input_eta`` when the
            estimate fits with one input per set (the inputs alone make it too large).
        source: what the parameters belong to (named in the message).

    Raises:
        MemoryLimitError: naming ``abstraction.state_eta`` or ``abstraction.input_eta``.
    """
    nx, ny, nt = shape

    def estimate_for(counts: list[int]) -> int:
        posts = sum(posts_bytes(nt, n) for n in counts)
        if windows is None:
            return plane_bytes(nx, ny) + posts
        return posts + max((synthesis_bytes(w, max(counts)) for w in windows), default=0)

    estimate = estimate_for(n_inputs)
    field, value = "abstraction.state_eta", etas[0]
    if estimate_for([1]) <= memory_limit():
        field, value = "abstraction.input_eta", etas[1]
    check_memory(estimate, field, value, source=source)


MAX_POST_SPAN = 63  # [cells] the solver shifts 64-bit words by at most one word


__all__ = [
    "ENV_VAR",
    "MAX_POST_SPAN",
    "address_space_left",
    "cgroup_memory_left",
    "check_memory",
    "check_offline_memory",
    "format_bytes",
    "limit_and_reason",
    "memory_limit",
    "parse_bytes",
    "plane_bytes",
    "posts_bytes",
    "synthesis_bytes",
]

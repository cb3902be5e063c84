"""Reach-avoid synthesis: the minimal worst-case number of steps to a target.

The value function ``V`` of the abstraction is the least fixed point of::

    V(c) = 0                                        if c is a target cell
    V(c) = min_u (1 + max_{c' in post(c, u)} V(c'))  otherwise, over allowed u
    V(c) = inf                                      for avoid cells and losers

computed level by level: ``W_0`` is the target, ``W_{k+1}`` adds every non-avoid
cell with an allowed input whose whole post lies in ``W_k``, and a cell's value
is the level at which it enters. "The post lies in ``W``" is an erosion of
``W`` by the post's offset box (see :mod:`controllers.abstraction.posts`).

Three facts keep a level cheap (:mod:`controllers.abstraction.synthesis_kernels`):

* **Minimal boxes.** An input whose offset box contains another input's box
  (at the same orientation) never gives a smaller value, so per orientation
  only the inclusion-minimal boxes are tested (about a third of the inputs at
  the paper's grid). Duplicates go the same way.
* **Erosion tables.** With ``W`` packed as bits along x, ``W`` eroded by each
  distinct ``wx x wy`` window is one table per window; a box test is then one
  shifted word per theta slice of the box. The tables are updated only on the
  rows that changed in the last level.
* **Frontier.** A cell not won at level ``k`` can be won at ``k + 1`` only if
  one of its posts reads a cell won at level ``k`` (else the same post was in
  ``W_{k-1}``). Only cells whose union of boxes meets the last level's new
  cells are tested, and a cell stops testing inputs once won.

Inputs whose post leaves the grid are not allowed: the zero padding outside
the packed grid makes such posts fail the test automatically. The result is
the same value function, cell for cell, as the plain fixed point (the SCOTS
reference and an explicit-transition oracle in the tests check it).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from controllers.abstraction import bitset
from controllers.abstraction import synthesis_kernels as kernels
from controllers.abstraction.posts import UnicyclePosts

UNREACHABLE = -1

ProgressFn = Callable[[int, int, int], None]  # (level, cells won so far, cells in grid)
_BOXES_LOCK = threading.Lock()
_COMPILED = [False]


def compile_synthesis() -> None:
    """Compile (or load from numba's disk cache) the synthesis kernels, once per
    process, out of the collector's way: what the first :func:`solve_reach_avoid`
    does, and what a thread may do before it (the first reset's, while the offline
    stage is planned); a solve that comes while the thread compiles waits for the
    kernels it needs (numba compiles each signature once, under its lock)."""
    if not _COMPILED[0]:
        kernels.compile_kernels()
        _COMPILED[0] = True


@dataclass(frozen=True)
class ReachAvoidResult:
    """The solution of a reach-avoid game on the abstraction.

    Attributes:
        value_tyx: ``(n_theta, n_y, n_x)`` int32 minimal worst-case steps to
            the target, :data:`UNREACHABLE` (-1) where the target cannot be
            reached (avoid cells included).
        levels: number of fixed-point levels computed.
        seconds: wall time of the solve.
    """

    value_tyx: NDArray[np.int32]
    levels: int
    seconds: float

    @property
    def value(self) -> NDArray[np.int32]:
        """``(n_x, n_y, n_theta)`` view of the value function, indexed ``[x, y, theta]``."""
        return self.value_tyx.transpose(2, 1, 0)

    @property
    def winning(self) -> NDArray[np.bool_]:
        """``(n_x, n_y, n_theta)`` the winning domain (cells with a finite value)."""
        return self.value >= 0


def solve_reach_avoid(
    posts: UnicyclePosts,
    target: NDArray[np.bool_],
    avoid: NDArray[np.bool_],
    *,
    max_levels: int | None = None,
    progress: ProgressFn | None = None,
) -> ReachAvoidResult:
    """Solve the reach-avoid game: minimal worst-case steps to ``target`` avoiding ``avoid``.

    Args:
        posts: the abstraction's offset boxes.
        target: ``(n_x, n_y, n_theta)`` bool, the target cells (already rounded inward).
        avoid: ``(n_x, n_y, n_theta)`` bool, the avoid cells (already rounded outward).
            Avoid cells never win, even when also targets.
        max_levels: stop after this many levels (``None``: until the fixed point).
        progress: called after every level with (level, cells won, grid size).

    Returns:
        The value function and solve statistics.

    Raises:
        ValueError: masks of another shape than the grid, or posts spanning more
            than 63 cells in x.
    """
    grid = posts.grid
    nx, ny, nt = grid.shape
    for name, arr in (("target", target), ("avoid", avoid)):
        if arr.shape != (nx, ny, nt):
            raise ValueError(
                f"solve_reach_avoid: {name} must have the grid's shape {(nx, ny, nt)}, "
                f"got {arr.shape}"
            )
    compile_synthesis()
    t0 = time.perf_counter()
    boxes = _boxes_of(posts)
    target_tyx = np.ascontiguousarray(np.transpose(target, (2, 1, 0)))
    avoid_tyx = np.ascontiguousarray(np.transpose(avoid, (2, 1, 0)))
    win = bitset.pack(target_tyx & ~avoid_tyx)  # (nt, ny, nw)
    nw = win.shape[-1]
    allowed = bitset.pack(~avoid_tyx) & bitset.valid_bits(nx)  # cells that may be added
    value = np.full((nt, ny, nx), UNREACHABLE, dtype=np.int32)
    value[target_tyx & ~avoid_tyx] = 0
    table = np.zeros((len(boxes.widths), nt, ny + 2 * boxes.pad_y, nw + 4), dtype=np.uint64)
    # the kernels' outputs and scratch, allocated here (see synthesis_kernels)
    buf = np.zeros(nw + 4, dtype=np.uint64)
    rows = np.zeros((ny, nw + 4), dtype=np.uint64)
    dil = np.zeros((ny, nw + 4), dtype=np.uint64)
    rows_t, rows_r = np.divmod(np.arange(nt * ny, dtype=np.int64), ny)
    kernels.erode_rows(win, table, boxes.widths, boxes.pad_y, rows_t, rows_r, buf)
    fresh = win.copy()
    fresh_t = fresh.any(axis=(1, 2))
    slices = np.zeros(nt, dtype=np.bool_)
    new = np.zeros_like(win)
    level = 0
    won = int(np.count_nonzero(value >= 0))
    total = nx * ny * nt
    while (max_levels is None or level < max_levels) and fresh_t.any():
        new[:] = 0
        gained = kernels.level(
            win, allowed, fresh, fresh_t, table, boxes.pad_y, *boxes.arrays, new, rows, dil
        )
        if gained == 0:
            break
        level += 1
        n = kernels.commit(win, new, value, level, nx, rows_t, rows_r, slices)
        fresh_t = slices  # level() above was its last reader
        kernels.erode_rows(win, table, boxes.widths, boxes.pad_y, rows_t[:n], rows_r[:n], buf)
        fresh, new = new, fresh
        won += gained
        if progress is not None:
            progress(level, won, total)
    return ReachAvoidResult(value_tyx=value, levels=level, seconds=time.perf_counter() - t0)


_BOXES: list[tuple[tuple[NDArray, ...], bool, _Boxes]] = []  # newest first
_BOXES_KEPT = 8


def _boxes_of(posts: UnicyclePosts) -> _Boxes:
    """:class:`_Boxes` of ``posts``, computed once per process for equal offset boxes.

    The boxes depend on the posts' offsets and orientations only, not on the window's
    size or place: every local problem of a map (33 on ``paper``) has the same ones,
    and building them (the inclusion-minimal boxes of 341 inputs at 126 orientations)
    cost as much as a small synthesis each time. The kernels only read them. Equal
    means equal arrays (compared, not hashed: a hash of the 2 MB of offsets cost
    more than the comparison).
    """
    arrays = (posts.lo, posts.hi, posts.theta_ok)
    periodic = bool(posts.grid.periodic[2])
    with _BOXES_LOCK:
        for kept, kept_periodic, boxes in _BOXES:
            if kept_periodic == periodic and all(
                a.shape == b.shape and a.dtype == b.dtype and np.array_equal(a, b)
                for a, b in zip(arrays, kept, strict=True)
            ):
                return boxes
    boxes = _Boxes(posts)
    with _BOXES_LOCK:
        _BOXES.insert(0, (tuple(a.copy() for a in arrays), periodic, boxes))
        del _BOXES[_BOXES_KEPT:]
    return boxes


class _Boxes:
    """The kept (inclusion-minimal) post boxes of every orientation, as kernel arrays.

    Attributes:
        widths: ``(n_combo, 2)`` the distinct ``(wx, wy)`` windows of the kept boxes.
        pad_y: row padding of the erosion tables (more than any box's y offset).
        arrays: the ``box_*``, ``n_box`` and ``uni_*`` arguments of
            :func:`controllers.abstraction.synthesis_kernels.level`, in order.
    """

    def __init__(self, posts: UnicyclePosts):
        grid = posts.grid
        nt = grid.shape[2]
        lo, hi = posts.lo, posts.hi
        if max(abs(int(lo[..., 0].min())), abs(int(hi[..., 0].max()))) >= bitset.WORD:
            raise ValueError(
                "solve_reach_avoid: posts span more than 63 cells in x; refine tau or eta"
            )
        volume = np.prod(hi - lo + 1, axis=2)  # (nt, nu)
        order = np.argsort(volume, axis=1, kind="stable")
        keep = np.zeros(order.shape, dtype=np.int64)
        n_box = np.zeros(nt, dtype=np.int64)
        kernels.minimal_boxes(lo, hi, np.ascontiguousarray(posts.theta_ok), order, keep, n_box)
        nb = max(1, int(n_box.max()))
        keep = keep[:, :nb]
        valid = np.arange(nb)[None, :] < n_box[:, None]  # (nt, nb)
        k_idx = np.arange(nt)[:, None]
        blo = lo[k_idx, keep]  # (nt, nb, 3)
        bhi = hi[k_idx, keep]
        wx = bhi[..., 0] - blo[..., 0] + 1
        wy = bhi[..., 1] - blo[..., 1] + 1
        span = int(max(wx.max(), wy.max())) + 1
        pair_key = wx * span + wy
        if valid.any():  # unused slots take a used window (never read)
            pair_key = np.where(valid, pair_key, pair_key[valid].min())
        keys, combo = np.unique(pair_key, return_inverse=True)
        self.widths = np.stack([keys // span, keys % span], axis=1).astype(np.int64)
        box_c = combo.reshape(nt, nb).astype(np.int64)
        self.pad_y = int(np.abs(blo[..., 1][valid]).max(initial=0)) + 1
        # theta slices of each box: absolute indices, wrapped on a periodic grid
        box_nt = np.where(valid, bhi[..., 2] - blo[..., 2] + 1, 0).astype(np.int64)
        mt = max(1, int(box_nt.max()))
        tidx = blo[..., 2][..., None] + np.arange(mt)[None, None, :]
        if grid.periodic[2]:
            tidx = (np.arange(nt)[:, None, None] + tidx) % nt
        box_t = np.where(np.arange(mt) < box_nt[..., None], tidx, 0)
        box_t = np.clip(box_t, 0, nt - 1).astype(np.int64)
        # union of the kept boxes per orientation: the frontier test
        reads = np.zeros((nt, nt), dtype=bool)
        used = np.arange(mt) < box_nt[..., None]  # (nt, nb, mt), False on unused slots
        reads[np.broadcast_to(k_idx[..., None], used.shape)[used], box_t[used]] = True
        n_uni = reads.sum(axis=1).astype(np.int64)
        uni_t = np.argsort(~reads, axis=1, kind="stable").astype(np.int64)  # read slices first
        big = np.iinfo(np.int64).max
        uni = []
        for d in (0, 1):
            lo_d = np.where(valid, blo[..., d], big).min(axis=1)
            hi_d = np.where(valid, bhi[..., d], -big).max(axis=1)
            uni.append(np.stack([np.where(n_box > 0, lo_d, 0), np.where(n_box > 0, hi_d, 0)], 1))
        self.arrays = (
            np.ascontiguousarray(blo[..., 0]),
            np.ascontiguousarray(blo[..., 1]),
            box_c,
            box_t,
            box_nt,
            n_box.astype(np.int64),
            uni_t,
            n_uni,
            uni[0].astype(np.int64),
            uni[1].astype(np.int64),
        )

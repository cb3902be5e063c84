"""Reach-avoid synthesis: the minimal worst-case number of steps to a target.

The value function ``V`` of the abstraction is the least fixed point of::

    V(c) = 0                                        if c is a target cell
    V(c) = min_u (1 + max_{c' in post(c, u)} V(c'))  otherwise, over allowed u
    V(c) = inf                                      for avoid cells and losers

computed level by level: ``W_0`` is the target, ``W_{k+1}`` adds every non-avoid
cell with an allowed input whose whole post lies in ``W_k``, and a cell's value
is the level at which it enters. "The post lies in ``W``" is an erosion of
``W`` by the post's offset box (see :mod:`controllers.abstraction.posts`),
so one level is, per orientation cell and input, an AND over the post's theta
slices, an AND over its rows and an AND over bit-shifts of packed x words.
Inputs whose post leaves the grid are not allowed: the zero fill outside the
packed grid makes such posts fail the test automatically.

Only orientation slices whose posts read a slice that changed in the previous
level are recomputed (a slice none of whose inputs sees new cells cannot gain
any), which is what keeps late, thin levels cheap.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from controllers.abstraction import bitset
from controllers.abstraction.posts import UnicyclePosts

UNREACHABLE = -1

ProgressFn = Callable[[int, int, int], None]  # (level, cells won so far, cells in grid)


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
    chunk_words: int = 4_000_000,
    progress: ProgressFn | None = None,
) -> ReachAvoidResult:
    """Solve the reach-avoid game: minimal worst-case steps to ``target`` avoiding ``avoid``.

    Args:
        posts: the abstraction's offset boxes.
        target: ``(n_x, n_y, n_theta)`` bool, the target cells (already rounded inward).
        avoid: ``(n_x, n_y, n_theta)`` bool, the avoid cells (already rounded outward).
            Avoid cells never win, even when also targets.
        max_levels: stop after this many levels (``None``: until the fixed point).
        chunk_words: bound on the size of the temporaries (in 64-bit words); lower
            it to trade speed for memory.
        progress: called after every level with (level, cells won, grid size).

    Returns:
        The value function and solve statistics.
    """
    grid = posts.grid
    nx, ny, nt = grid.shape
    for name, arr in (("target", target), ("avoid", avoid)):
        if arr.shape != (nx, ny, nt):
            raise ValueError(
                f"solve_reach_avoid: {name} must have the grid's shape {(nx, ny, nt)}, "
                f"got {arr.shape}"
            )
    t0 = time.perf_counter()
    target_tyx = np.ascontiguousarray(np.transpose(target, (2, 1, 0)))
    avoid_tyx = np.ascontiguousarray(np.transpose(avoid, (2, 1, 0)))
    win = bitset.pack(target_tyx & ~avoid_tyx)  # (nt, ny, nw)
    nw = win.shape[-1]
    allowed = bitset.pack(~avoid_tyx) & bitset.valid_bits(nx)  # cells that may be added
    value = np.full((nt, ny, nx), UNREACHABLE, dtype=np.int32)
    value[bitset.unpack(win, nx)] = 0
    plan = _Plan(posts)
    per_k = posts.n_inputs * ny * nw
    chunk = max(1, min(nt, chunk_words // max(per_k, 1)))
    dirty = np.ones(nt, dtype=bool)
    level = 0
    won = int((value >= 0).sum())
    total = nx * ny * nt
    while max_levels is None or level < max_levels:
        todo = np.flatnonzero(plan.reads[:, dirty].any(axis=1))
        if len(todo) == 0:
            break
        table = plan.table(win)
        new = np.zeros_like(win)
        for start in range(0, len(todo), chunk):
            ks = todo[start : start + chunk]
            new[ks] = plan.level(table, ks) & allowed[ks] & ~win[ks]
        gained = new.any(axis=(1, 2))
        if not gained.any():
            break
        level += 1
        win |= new
        value[bitset.unpack(new, nx)] = level
        dirty = gained
        if progress is not None:
            won += bitset.count(new)
            progress(level, won, total)
    return ReachAvoidResult(value_tyx=value, levels=level, seconds=time.perf_counter() - t0)


class _Plan:
    """Index tables that turn one level into block gathers and one bit shift per input.

    The test "the post of (i, j, k) under u lies in W" is, with the post's x and
    y widths ``wx, wy``, offsets ``lo_x, lo_y`` and theta slices ``T``::

        AND_{t in T} EY[wx, wy, lo_y][t][j][i + lo_x]

    where ``EY`` is ``W`` eroded by ``wx`` along x and by ``wy`` along y and
    shifted by ``lo_y`` rows. ``EY`` has one copy of ``W`` per distinct
    ``(wx, wy, lo_y)`` triple, a few dozen, far fewer than the (k, u) pairs,
    so it is cheap to rebuild each level; the per-input work is then gathering
    whole ``(n_y, n_words)`` blocks and one shift along x.
    """

    def __init__(self, posts: UnicyclePosts):
        grid = posts.grid
        self.nt = nt = grid.shape[2]
        self.ny = grid.shape[1]
        lo, hi = posts.lo, posts.hi
        if max(abs(int(lo[..., 0].min())), abs(int(hi[..., 0].max()))) >= bitset.WORD:
            raise ValueError(
                "solve_reach_avoid: posts span more than 63 cells in x; refine tau or eta"
            )
        wx = hi[..., 0] - lo[..., 0] + 1
        wy = hi[..., 1] - lo[..., 1] + 1
        ly = lo[..., 1]
        base = int(max(wx.max(), wy.max(), np.abs(ly).max())) * 2 + 3
        key = (wx * base + wy) * base + (ly + base // 2)
        keys, tri_id = np.unique(key.ravel(), return_inverse=True)
        triples = np.stack(
            [keys // (base * base), (keys // base) % base, keys % base - base // 2], axis=1
        )
        self.triples = triples  # (n_tri, 3) (wx, wy, lo_y)
        self.widths_x = np.unique(triples[:, 0])
        tri_id = tri_id.reshape(wx.shape)
        # theta slices of each post, padded by repetition (AND is idempotent)
        lt, ht = lo[..., 2], hi[..., 2]
        mt = int((ht - lt).max()) + 1
        steps = np.minimum(np.arange(mt)[None, None, :], (ht - lt)[..., None])
        tidx = lt[..., None] + steps
        if grid.periodic[2]:
            tidx = (np.arange(nt)[:, None, None] + tidx) % nt
        tidx = np.clip(tidx, 0, nt - 1)
        zero_block = len(triples) * nt  # index of an all-zero block: disallowed inputs
        self.block = np.where(
            posts.theta_ok[..., None], tri_id[..., None] * nt + tidx, zero_block
        )  # (nt, nu, mt)
        self.shift = bitset.shift_amounts(lo[..., 0])  # per (k, u) x shift of the gathered block
        reads = np.zeros((nt, nt), dtype=bool)
        for m in range(mt):
            reads[np.arange(nt)[:, None], tidx[..., m]] |= posts.theta_ok
        self.reads = reads  # reads[k, t]: orientation k's posts read slice t

    def table(self, win: NDArray[np.uint64]) -> NDArray[np.uint64]:
        """``(n_tri * nt + 1, ny, nw)`` eroded, row-shifted copies of ``win``, plus a zero block."""
        nt, ny, nw = win.shape
        ex = {}
        for w in self.widths_x:
            acc = win.copy()
            for a in range(1, int(w)):
                acc &= bitset.shift_x(win, np.int64(a))
            ex[int(w)] = acc
        pad = int(np.abs(self.triples[:, 2]).max() + self.triples[:, 1].max()) + 1
        out = np.zeros((len(self.triples) * nt + 1, ny, nw), dtype=np.uint64)
        for n, (w_x, w_y, l_y) in enumerate(self.triples):
            src = np.zeros((nt, ny + 2 * pad, nw), dtype=np.uint64)
            src[:, pad : pad + ny] = ex[int(w_x)]
            acc = src[:, pad + l_y : pad + l_y + ny].copy()
            for b in range(1, int(w_y)):
                acc &= src[:, pad + l_y + b : pad + l_y + b + ny]
            out[n * nt : (n + 1) * nt] = acc
        return out

    def level(self, table: NDArray[np.uint64], ks: NDArray[np.int64]) -> NDArray[np.uint64]:
        """``(len(ks), ny, nw)`` cells of orientations ``ks`` with an input whose post is in W."""
        block = self.block[ks]  # (K, U, mt)
        acc = np.take(table, block[..., 0], axis=0)  # (K, U, ny, nw)
        for m in range(1, block.shape[2]):
            acc &= np.take(table, block[..., m], axis=0)
        sp, sn = self.shift
        acc = bitset.shift_x(acc, amounts=(sp[ks][..., None], sn[ks][..., None]))
        return np.bitwise_or.reduce(acc, axis=1)

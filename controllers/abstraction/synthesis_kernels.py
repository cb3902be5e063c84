"""Compiled inner loops of the reach-avoid fixed point (numba, cached on disk).

Sets are bit-packed along x (:mod:`controllers.abstraction.bitset`): ``(n_theta,
n_y, n_words)`` uint64. The kernels here work on *padded* copies where a
fixed point needs to read outside the grid: rows ``[-pad_y, n_y + pad_y)`` and
words ``[-2, n_words + 2)`` exist and are zero outside the grid, so that a post
that leaves the grid reads zeros and fails its test with no bounds check.

Four kernels, each a loop over words with no allocation (the callers pass the
outputs and scratch arrays: an allocation in a kernel compiles numpy's allocator
for its dtype and rank, ~0.1-0.3 s of every cold start each), and without the GIL
(a thread compiling other kernels meanwhile, as at the first reset, is not held up):

* :func:`minimal_boxes`: per orientation cell, the inputs whose offset box
  contains no other input's box (a post that contains another one can never
  do better in a minimal-time game: its worst successor is at least as bad);
* :func:`erode_rows`: the erosion tables ``E[c][t, r] = AND`` of the set over
  the ``wx x wy`` window starting at row ``r``, one table per distinct window
  ``c``, updated only on the rows that changed in the last level;
* :func:`level`: one level of the fixed point over the candidate cells (the
  cells whose posts can read a cell won in the last level);
* :func:`commit`: add a level's cells to the set and write the level into the
  value function.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from controllers.compiling import compiling

ALL = np.uint64(0xFFFFFFFFFFFFFFFF)
_ZERO = np.uint64(0)
_ONE = np.uint64(1)


@njit(cache=True, error_model="numpy")
def _bits_at(row, start):  # pragma: no cover - compiled
    """The 64 bits of a padded row (2 zero words each side) from bit ``start`` on."""
    q = (start >> 6) + 2
    r = start & 63
    if r == 0:
        return row[q]
    return (row[q] >> np.uint64(r)) | (row[q + 1] << np.uint64(64 - r))


@njit(cache=True, error_model="numpy")
def popcount(x):  # pragma: no cover - compiled
    """Number of set bits of a uint64."""
    x = x - ((x >> np.uint64(1)) & np.uint64(0x5555555555555555))
    x = (x & np.uint64(0x3333333333333333)) + ((x >> np.uint64(2)) & np.uint64(0x3333333333333333))
    x = (x + (x >> np.uint64(4))) & np.uint64(0x0F0F0F0F0F0F0F0F)
    return (x * np.uint64(0x0101010101010101)) >> np.uint64(56)


@njit(cache=True, error_model="numpy", nogil=True)
def minimal_boxes(lo, hi, ok, order, keep, n_keep):  # pragma: no cover - compiled
    """Per orientation, the allowed inputs whose offset box contains no other one.

    Boxes are visited in ``order`` (by increasing volume), and one is kept
    unless a kept box lies inside it. A box inside another has at most its
    volume, so it was visited first; of equal boxes the first visited is kept.

    Args:
        lo, hi: ``(n_theta, n_u, 3)`` int64 offset boxes (inclusive).
        ok: ``(n_theta, n_u)`` bool, inputs allowed at the orientation.
        order: ``(n_theta, n_u)`` int64, each row the inputs by increasing volume.
        keep: ``(n_theta, n_u)`` int64 zeros, out: the kept input indices, the first
            ``n_keep[k]`` of row ``k`` valid.
        n_keep: ``(n_theta,)`` int64, out.
    """
    nt, nu = ok.shape
    for k in range(nt):
        n = 0
        for i in range(nu):
            u = order[k, i]
            if not ok[k, u]:
                continue
            inside = False
            for m in range(n):
                a = keep[k, m]
                if (
                    lo[k, a, 0] >= lo[k, u, 0]
                    and hi[k, a, 0] <= hi[k, u, 0]
                    and lo[k, a, 1] >= lo[k, u, 1]
                    and hi[k, a, 1] <= hi[k, u, 1]
                    and lo[k, a, 2] >= lo[k, u, 2]
                    and hi[k, a, 2] <= hi[k, u, 2]
                ):
                    inside = True
                    break
            if not inside:
                keep[k, n] = u
                n += 1
        n_keep[k] = n


@njit(cache=True, error_model="numpy", nogil=True)
def erode_rows(win, table, widths, pad_y, rows_t, rows_r, buf):  # pragma: no cover - compiled
    """Recompute the erosion tables on the rows whose window meets a changed row.

    ``table[c, t, pad_y + r, 2 + w]`` gets the word ``w`` of ``AND_{dy < wy_c,
    dx < wx_c} win[t, r + dy, i + dx]`` (zero where the window leaves the grid).

    Args:
        win: ``(n_theta, n_y, n_words)`` the set.
        table: ``(n_combo, n_theta, n_y + 2 pad_y, n_words + 4)`` padded tables, updated.
        widths: ``(n_combo, 2)`` int64 window widths ``(wx, wy)``.
        pad_y: the tables' row padding.
        rows_t, rows_r: ``(m,)`` the changed rows (theta index, y index), sorted.
        buf: ``(n_words + 4,)`` uint64 zeros, scratch (its 2 words each side stay zero).
    """
    _, ny, nw = win.shape
    for c in range(widths.shape[0]):
        wx = widths[c, 0]
        wy = widths[c, 1]
        prev_t = -1
        prev_r = -1
        for n in range(rows_t.shape[0]):
            t = rows_t[n]
            r1 = rows_r[n]
            r0 = max(0, r1 - wy + 1)
            if t == prev_t:  # rows come sorted: skip those the previous one redid
                r0 = max(r0, prev_r + 1)
            prev_t = t
            prev_r = r1
            for r in range(r0, r1 + 1):
                out = table[c, t, pad_y + r]
                if r + wy > ny:
                    for w in range(out.shape[0]):
                        out[w] = _ZERO
                    continue
                for w in range(nw):
                    acc = ALL
                    for dy in range(wy):
                        acc &= win[t, r + dy, w]
                    buf[2 + w] = acc
                for w in range(nw):
                    acc = ALL
                    base = w * 64
                    for dx in range(wx):
                        acc &= _bits_at(buf, base + dx)
                    out[2 + w] = acc


@njit(cache=True, error_model="numpy", nogil=True)
def level(
    win,
    allowed,
    fresh,
    fresh_t,
    table,
    pad_y,
    box_x,
    box_y,
    box_c,
    box_t,
    box_nt,
    n_box,
    uni_t,
    n_uni,
    uni_x,
    uni_y,
    out,
    rows,
    dil,
):  # pragma: no cover - compiled
    """One level: ``out`` gets the cells not in ``win`` with an input whose post is in ``win``.

    Only candidates are tested: cells of orientation ``k`` whose union of
    kept post boxes reads a cell of ``fresh`` (the cells won in the last level).
    A cell that no post touches in ``fresh`` had the same posts inside ``win``
    one level earlier, so it would already have been won.

    Args:
        win, allowed: ``(n_theta, n_y, n_words)`` the won cells and the cells that
            may be won (not avoid, inside the grid).
        fresh: ``(n_theta, n_y, n_words)`` cells won in the last level.
        fresh_t: ``(n_theta,)`` bool, slices of ``fresh`` with a cell.
        table: erosion tables (see :func:`erode_rows`), of ``win``.
        pad_y: the tables' row padding.
        box_x, box_y, box_c: ``(n_theta, n_box_max)`` per kept box: x offset of its
            first column, y offset of its first row, index of its window in ``table``.
        box_t: ``(n_theta, n_box_max, mt)`` theta slices of each box (absolute).
        box_nt: ``(n_theta, n_box_max)`` number of theta slices of each box.
        n_box: ``(n_theta,)`` kept boxes per orientation.
        uni_t, n_uni: ``(n_theta, n_theta)``, ``(n_theta,)`` slices read by any box of ``k``.
        uni_x, uni_y: ``(n_theta, 2)`` offset ranges (inclusive) of the union of the boxes.
        out: ``(n_theta, n_y, n_words)`` zeroed output.
        rows, dil: ``(n_y, n_words + 4)`` uint64 zeros, scratch (the fresh cells seen
            by ``k`` by row, and those dilated along y; the 2 words each side stay zero).

    Returns:
        The number of cells won at this level.
    """
    nt, ny, nw = win.shape
    won = 0
    for k in range(nt):
        seen = False
        for m in range(n_uni[k]):
            if fresh_t[uni_t[k, m]]:
                seen = True
                break
        if not seen or n_box[k] == 0:
            continue
        for j in range(ny):
            for w in range(nw):
                rows[j, 2 + w] = _ZERO
        for m in range(n_uni[k]):
            t = uni_t[k, m]
            if fresh_t[t]:
                for j in range(ny):
                    for w in range(nw):
                        rows[j, 2 + w] |= fresh[t, j, w]
        y0 = uni_y[k, 0]
        y1 = uni_y[k, 1]
        for j in range(ny):
            for w in range(nw):
                acc = _ZERO
                for dy in range(y0, y1 + 1):
                    r = j + dy
                    if 0 <= r < ny:
                        acc |= rows[r, 2 + w]
                dil[j, 2 + w] = acc
        x0 = uni_x[k, 0]
        x1 = uni_x[k, 1]
        for j in range(ny):
            for w in range(nw):
                cand = allowed[k, j, w] & ~win[k, j, w]
                if cand == 0:
                    continue
                near = _ZERO
                for dx in range(x0, x1 + 1):
                    near |= _bits_at(dil[j], w * 64 + dx)
                cand &= near
                if cand == 0:
                    continue
                got = _ZERO
                for b in range(n_box[k]):
                    r = pad_y + j + box_y[k, b]
                    c = box_c[k, b]
                    start = w * 64 + box_x[k, b]
                    acc = cand & ~got
                    for m in range(box_nt[k, b]):
                        acc &= _bits_at(table[c, box_t[k, b, m], r], start)
                        if acc == 0:
                            break
                    got |= acc
                    if got == cand:
                        break
                if got != 0:
                    out[k, j, w] = got
                    won += popcount(got)
    return won


@njit(cache=True, error_model="numpy", nogil=True)
def commit(win, new, value, level_no, nx, rows_t, rows_r, slices):  # pragma: no cover - compiled
    """Add ``new`` to ``win`` and write ``level_no`` into ``value`` at its cells.

    Args:
        win: ``(n_theta, n_y, n_words)`` the won cells, updated.
        new: ``(n_theta, n_y, n_words)`` the cells won at this level.
        value: ``(n_theta, n_y, n_x)`` int32 value function, updated.
        level_no: the level.
        nx: cells along x.
        rows_t, rows_r: ``(n_theta * n_y,)`` int64, out: the changed rows (theta
            index, y index), sorted, in the first ``n`` entries.
        slices: ``(n_theta,)`` bool, out: the changed slices.

    Returns:
        ``n``, the number of changed rows.
    """
    nt, ny, nw = win.shape
    n = 0
    for t in range(nt):
        slices[t] = False
        for j in range(ny):
            changed = False
            for w in range(nw):
                x = new[t, j, w]
                if x == 0:
                    continue
                changed = True
                win[t, j, w] |= x
                base = w * 64
                for b in range(min(64, nx - base)):
                    if (x >> np.uint64(b)) & _ONE:
                        value[t, j, base + b] = level_no
            if changed:
                rows_t[n] = t
                rows_r[n] = j
                n += 1
                slices[t] = True
    return n


# Compile cost of each kernel, relative (measured on a 2-core VM: level ~1.1 s CPU,
# erode_rows ~0.6, minimal_boxes and commit ~0.35 each): how the local workers
# share the first compilation (:func:`kernel_shares`).
COMPILE_WEIGHT = {"level": 4, "erode_rows": 2, "minimal_boxes": 1, "commit": 1}


def kernel_shares(n: int) -> list[tuple[str, ...]]:
    """The kernels split into ``n`` shares of about equal compile cost (heaviest first,
    each to the lightest share so far; ties to the first share): worker ``k`` of a pool
    compiles share ``k``, and loads the others from numba's disk cache."""
    shares: list[list[str]] = [[] for _ in range(max(1, n))]
    load = [0] * len(shares)
    for name in sorted(COMPILE_WEIGHT, key=lambda k: -COMPILE_WEIGHT[k]):
        k = load.index(min(load))
        shares[k].append(name)
        load[k] += COMPILE_WEIGHT[name]
    return [tuple(s) for s in shares]


def compile_kernels(names: tuple[str, ...] = tuple(COMPILE_WEIGHT)) -> None:
    """Compile (or load from numba's disk cache) the named kernels, each with the one
    signature that :func:`~controllers.abstraction.synthesis.solve_reach_avoid` calls
    it with, on empty arguments (no loop runs), in :func:`~controllers.compiling.compiling`.

    Raises:
        ValueError: a name that is not a kernel of this module.
    """
    unknown = [n for n in names if n not in COMPILE_WEIGHT]
    if unknown:
        raise ValueError(
            f"compile_kernels: names must be among {sorted(COMPILE_WEIGHT)}, got {unknown}"
        )
    with compiling():
        _compile(names)


def _compile(names: tuple[str, ...]) -> None:
    u64, i64 = np.uint64, np.int64
    set3 = np.zeros((0, 1, 1), u64)
    table = np.zeros((0, 0, 1, 5), u64)
    row = np.zeros((1, 5), u64)
    none1 = np.zeros(0, i64)
    none2 = np.zeros((0, 2), i64)
    if "minimal_boxes" in names:
        box = np.zeros((0, 0, 3), i64)
        minimal_boxes(box, box, np.zeros((0, 0), np.bool_), none2[:, :0], none2[:, :0], none1)
    if "erode_rows" in names:
        erode_rows(set3, table, none2, 0, none1, none1, np.zeros(5, u64))
    if "level" in names:
        flags = np.zeros(0, np.bool_)
        box_t = np.zeros((0, 0, 1), i64)
        b2 = none2[:, :0].copy()
        level(set3, set3, set3, flags, table, 0, b2, b2, b2, box_t, b2, none1, b2, none1,
              none2, none2, set3, row, row)  # fmt: skip
    if "commit" in names:
        commit(set3, set3, np.zeros((0, 1, 1), np.int32), 0, 0, none1, none1, np.zeros(0, np.bool_))

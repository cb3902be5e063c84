"""Compiled expansion step of the local search (numba, cached on disk).

For a batch of parents it does what :meth:`controllers.coordination.search.
LocalSearch._search` would do with numpy for the box constraints, in one pass with
no temporaries: every child's exact flow (``LocalSearch._children``'s formula), its
cell (:func:`geometry.quantise`'s formula), whether the cell is safe, whether the
step's swept eps-box meets a constraint box of the step (:func:`geometry.boxes_meet`,
touching counts), its orientation cell, and the compaction of the admissible children
in row-major ``(parent, input)`` order (the order of ``np.nonzero``). Every value is
the same floating-point operations in the same order as the numpy path, so the same
bits (checked in the tests). :func:`doomed_boxes` is the box part of
``Constraints.doomed``; :func:`stage_cost` the cost to go of cells under one stage.
"""

from __future__ import annotations

import math
import threading

import numpy as np
from numba import njit

from controllers.compiling import compiling

ALL, FIRST_PER_CELL, WINNING = 0, 1, 2
"""Modes of :func:`expand_children`: every admissible child; only the first admissible
child of each cell ``(i, j, k)`` not seen before (the domination cut, across the calls
of one depth); only the children that end in a winning domain, with their cost to go."""


@njit(cache=True)
def expand_children(
    states,
    sin_t,
    cos_t,
    a,
    b,
    dth,
    pcells,
    first,
    step,
    shape,
    safe_pad,
    boxes,
    hx,
    hy,
    mode,
    seen,
    v0,
    v1,
    v2,
    meta,
    n_stages,
    big,
):  # pragma: no cover - compiled; checked against the numpy path in the tests
    """The admissible children of a batch of parents, compacted (see the module).

    The child of parent ``p`` under input ``u`` is ``x + a_u sin + b_u cos``,
    ``y + b_u sin - a_u cos``, ``theta + dth_u`` (``LocalSearch._children``'s
    formula, the same operations in the same order, so the same bits); ``sin_t`` and
    ``cos_t`` are numpy's sine and cosine of the parents' headings (computed there,
    once per parent). Only the children that ``mode`` keeps are written.

    Args:
        states: ``(n, 3)`` float64 parent poses.
        sin_t, cos_t: ``(n,)`` float64 sine and cosine of the parents' headings.
        a, b, dth: ``(U,)`` float64 per-input constants of the flow.
        pcells: ``(n, 2)`` int64 parent cells.
        first, step: ``(3,)`` float64 the common grid's first point and step.
        shape: ``(3,)`` int64 the common grid's shape ``(n_x, n_y, n_theta)``.
        safe_pad: ``(n_x + 2, n_y + 2)`` bool safe cells padded by one unsafe cell.
        boxes: ``(M, 4)`` float64 constraint boxes of this step (grid units).
        hx, hy: eps in grid units.
        mode: :data:`ALL`, :data:`FIRST_PER_CELL` or :data:`WINNING`.
        seen: ``(n_x n_y n_theta,)`` int32, -1 for a cell not yet kept at this depth
            (FIRST_PER_CELL marks the kept ones; the caller restores -1).
        v0, v1, v2: ``(n_theta, n_y, n_x)`` int32 values of up to three stages on the
            common grid (WINNING; unused ones any array).
        meta: ``(3, 3)`` int64 per stage ``(i0, j0, worst_exit)``: its window's offset
            and the steps after it.
        n_stages: how many of ``v0, v1, v2`` are stages (WINNING).
        big: the cost of a cell outside every winning domain.

    Returns:
        ``(par, inp, kc, kept, kt, cost)``: ``(m,)`` parent and input indices,
        ``(m, 2)`` cells, ``(m, 3)`` poses, ``(m,)`` orientation cells (wrapped into
        ``0 .. n_theta - 1``) and, for WINNING, ``(m,)`` costs to go (``LocalSearch.
        _cost``: the least over the stages of value + worst_exit) of the ``m`` children.
    """
    n, n_u = states.shape[0], a.shape[0]
    ny, nt = shape[1], shape[2]
    nxp, nyp = safe_pad.shape[0], safe_pad.shape[1]
    m_boxes = boxes.shape[0]
    par = np.empty(n * n_u, dtype=np.int64)
    inp = np.empty(n * n_u, dtype=np.int64)
    kc = np.empty((n * n_u, 2), dtype=np.int64)
    kept = np.empty((n * n_u, 3), dtype=np.float64)
    kt = np.empty(n * n_u, dtype=np.int64)
    cost = np.zeros(n * n_u if mode == 2 else 0, dtype=np.int64)
    m = 0
    for p in range(n):
        pi, pj = pcells[p, 0], pcells[p, 1]
        px, py, pt = states[p, 0], states[p, 1], states[p, 2]
        s, c = sin_t[p], cos_t[p]
        for u in range(n_u):
            x = (px + a[u] * s) + b[u] * c
            y = (py + b[u] * s) - a[u] * c
            ci = np.int64(math.floor((x - first[0]) / step[0] + 0.5))
            cj = np.int64(math.floor((y - first[1]) / step[1] + 0.5))
            si = min(max(ci + 1, 0), nxp - 1)
            sj = min(max(cj + 1, 0), nyp - 1)
            if not safe_pad[si, sj]:
                continue
            x_lo = min(pi, ci) - hx
            x_hi = max(pi, ci) + hx
            y_lo = min(pj, cj) - hy
            y_hi = max(pj, cj) + hy
            hit = False
            for k in range(m_boxes):
                if (
                    x_lo <= boxes[k, 1]
                    and boxes[k, 0] <= x_hi
                    and y_lo <= boxes[k, 3]
                    and boxes[k, 2] <= y_hi
                ):
                    hit = True
                    break
            if hit:
                continue
            t = pt + dth[u]
            ck = np.int64(math.floor((t - first[2]) / step[2] + 0.5)) % nt
            if mode == 1:  # a safe cell lies in the grid: its key is in range
                key = (ci * ny + cj) * nt + ck
                if seen[key] != -1:
                    continue
                seen[key] = 1
            elif mode == 2:
                best = big
                for q in range(n_stages):
                    value = v0 if q == 0 else (v1 if q == 1 else v2)
                    li = ci - meta[q, 0]
                    lj = cj - meta[q, 1]
                    cq = big
                    if 0 <= li < value.shape[2] and 0 <= lj < value.shape[1]:
                        v = value[ck, lj, li]
                        if v >= 0:
                            cq = v + meta[q, 2]
                    if cq < best:
                        best = cq
                if best >= big:
                    continue
                cost[m] = best
            par[m] = p
            inp[m] = u
            kc[m, 0] = ci
            kc[m, 1] = cj
            kept[m, 0] = x
            kept[m, 1] = y
            kept[m, 2] = t
            kt[m] = ck
            m += 1
    return par[:m], inp[:m], kc[:m], kept[:m], kt[:m], cost[: m if mode == 2 else 0]


@njit(cache=True)
def doomed_boxes(cells, boxes, hx, hy):  # pragma: no cover - compiled; tested against numpy
    """Mask ``(n,)`` of cells ``(n, 2)`` whose eps-box (half-width ``(hx, hy)``, grid
    units) meets a box ``(M, 4)`` (touching counts): the box part of
    ``Constraints.doomed``, the same comparisons."""
    n, m_boxes = cells.shape[0], boxes.shape[0]
    out = np.zeros(n, dtype=np.bool_)
    for p in range(n):
        x_lo = cells[p, 0] - hx
        x_hi = cells[p, 0] + hx
        y_lo = cells[p, 1] - hy
        y_hi = cells[p, 1] + hy
        for k in range(m_boxes):
            if (
                x_lo <= boxes[k, 1]
                and boxes[k, 0] <= x_hi
                and y_lo <= boxes[k, 3]
                and boxes[k, 2] <= y_hi
            ):
                out[p] = True
                break
    return out


@njit(cache=True)
def stage_cost(best, ci, cj, ck, value, oi, oj, worst_exit, big):  # pragma: no cover - compiled
    """Lower ``best`` ``(m,)`` int64 in place to the cost to go of common-grid cells
    ``(ci, cj, ck)`` ``(m,)`` under one stage: its value ``(n_theta, n_y, n_x)`` on its
    window at offset ``(oi, oj)``, plus ``worst_exit``; cells outside the window or
    losing (value < 0) give ``big`` (what ``LocalSearch._cost`` does per stage)."""
    ny, nx = value.shape[1], value.shape[2]
    for m in range(best.shape[0]):
        li = ci[m] - oi
        lj = cj[m] - oj
        c = big
        if 0 <= li < nx and 0 <= lj < ny:
            v = value[ck[m], lj, li]
            if v >= 0:
                c = v + worst_exit
        if c < best[m]:
            best[m] = c


_WARM = [False]  # compiled, or being compiled by a thread's warm_up
_WARM_LOCK = threading.Lock()
_WARMED = threading.Event()  # the warm-up has ended (compiled, or failed)


def warm_up(wait: bool = False) -> None:
    """Compile (or load from numba's disk cache) the expansion once per process, at
    the first reset rather than in the first timed decision.

    A call while another thread compiles them returns at once (``wait``: once that
    thread is done): the first reset's compile thread goes on beside the first steps,
    and a kernel called before it is done waits for it (numba compiles each signature
    once, under its lock), so the search computes the same either way.
    """
    with _WARM_LOCK:
        start = not _WARM[0]
        _WARM[0] = True
    if not start:
        if wait:
            _WARMED.wait()
        return
    try:
        with compiling():  # out of the collector's way
            one3 = np.zeros((1, 1, 1), np.int32)
            for mode in (ALL, FIRST_PER_CELL, WINNING):
                expand_children(
                    np.zeros((1, 3)),
                    np.zeros(1),
                    np.ones(1),
                    np.zeros(1),
                    np.zeros(1),
                    np.zeros(1),
                    np.zeros((1, 2), np.int64),
                    np.zeros(3),
                    np.ones(3),
                    np.ones(3, np.int64),
                    np.ones((3, 3), bool),
                    np.zeros((0, 4)),
                    1.0,
                    1.0,
                    mode,
                    np.full(1, -1, np.int32),
                    one3,
                    one3,
                    one3,
                    np.zeros((3, 3), np.int64),
                    1,
                    2**30,
                )
            doomed_boxes(np.zeros((1, 2), np.int64), np.zeros((0, 4)), 1.0, 1.0)
            one = np.zeros(1, np.int64)
            stage_cost(one, one, one, one, np.zeros((1, 1, 1), np.int32), 0, 0, 0, 2**30)
    except BaseException:
        with _WARM_LOCK:
            _WARM[0] = False  # the kernels compile on their first call instead
        raise
    finally:
        _WARMED.set()


__all__ = [
    "ALL",
    "FIRST_PER_CELL",
    "WINNING",
    "doomed_boxes",
    "expand_children",
    "stage_cost",
    "warm_up",
]

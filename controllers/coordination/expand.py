"""Compiled expansion step of the local search (numba, cached on disk).

For a batch of parents and all their children (one per input) it does what
:meth:`controllers.coordination.search.LocalSearch._search` does with numpy for
the box constraints: the child's cell (:func:`geometry.quantise`'s formula, the
same floating-point operations in the same order, so the same cells), whether
the cell is safe, whether the step's swept eps-box meets a constraint box of
the step (:func:`geometry.boxes_meet`, touching counts), and the compaction of
the admissible children in row-major ``(parent, input)`` order (the order of
``np.nonzero``). One pass, no temporaries: this is what lets the complete
fallback search cover its state space within its time budget.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

from controllers.compiling import compiling


def expand_boxes(
    kids: NDArray[np.float64],
    pcells: NDArray[np.int64],
    first_x: float,
    first_y: float,
    step_x: float,
    step_y: float,
    safe_pad: NDArray[np.bool_],
    boxes: NDArray[np.float64],
    hx: float,
    hy: float,
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]:
    """Admissible children of a batch, compacted (the compiled :func:`_expand_boxes`
    into arrays allocated here: an allocation inside the kernel would compile numpy's
    allocator for each dtype and rank, part of every cold start).

    Args:
        kids: ``(n, U, 3)`` float64 child poses.
        pcells: ``(n, 2)`` int64 parent cells.
        first_x, first_y, step_x, step_y: the common grid's first point and step [m].
        safe_pad: ``(n_x + 2, n_y + 2)`` bool safe cells padded by one unsafe cell.
        boxes: ``(M, 4)`` float64 constraint boxes of this step (grid units).
        hx, hy: eps in grid units.

    Returns:
        ``(par, inp, kc, kept)``: ``(m,)`` parent and input indices, ``(m, 2)`` cells,
        ``(m, 3)`` poses of the ``m`` admissible children.
    """
    size = kids.shape[0] * kids.shape[1]
    par = np.empty(size, dtype=np.int64)
    inp = np.empty(size, dtype=np.int64)
    kc = np.empty((size, 2), dtype=np.int64)
    kept = np.empty((size, 3), dtype=np.float64)
    m = _expand_boxes(
        kids, pcells, first_x, first_y, step_x, step_y, safe_pad, boxes, hx, hy, par, inp, kc, kept
    )
    return par[:m], inp[:m], kc[:m], kept[:m]


@njit(cache=True)
def _expand_boxes(
    kids, pcells, first_x, first_y, step_x, step_y, safe_pad, boxes, hx, hy, par, inp, kc, kept
):  # pragma: no cover - compiled; checked against the numpy path in the tests
    """:func:`expand_boxes` into ``par``, ``inp`` ``(n U,)``, ``kc`` ``(n U, 2)`` and
    ``kept`` ``(n U, 3)``; returns the number ``m`` of admissible children written."""
    n, n_u = kids.shape[0], kids.shape[1]
    nxp, nyp = safe_pad.shape[0], safe_pad.shape[1]
    m_boxes = boxes.shape[0]
    m = 0
    for p in range(n):
        pi, pj = pcells[p, 0], pcells[p, 1]
        for u in range(n_u):
            x, y = kids[p, u, 0], kids[p, u, 1]
            ci = np.int64(math.floor((x - first_x) / step_x + 0.5))
            cj = np.int64(math.floor((y - first_y) / step_y + 0.5))
            si = min(max(ci + 1, 0), nxp - 1)
            sj = min(max(cj + 1, 0), nyp - 1)
            if not safe_pad[si, sj]:
                continue
            x_lo = min(pi, ci) - hx
            x_hi = max(pi, ci) + hx
            y_lo = min(pj, cj) - hy
            y_hi = max(pj, cj) + hy
            hit = False
            for b in range(m_boxes):
                if (
                    x_lo <= boxes[b, 1]
                    and boxes[b, 0] <= x_hi
                    and y_lo <= boxes[b, 3]
                    and boxes[b, 2] <= y_hi
                ):
                    hit = True
                    break
            if hit:
                continue
            par[m] = p
            inp[m] = u
            kc[m, 0] = ci
            kc[m, 1] = cj
            kept[m, 0] = x
            kept[m, 1] = y
            kept[m, 2] = kids[p, u, 2]
            m += 1
    return m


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


_WARM = [False]


def warm_up() -> None:
    """Compile (or load from numba's disk cache) the expansion once per process, at
    the first reset rather than in the first timed decision (out of the collector's
    way, :func:`~controllers.compiling.compiling`)."""
    if not _WARM[0]:
        one = np.zeros(1, np.int64)
        with compiling():
            expand_boxes(
                np.zeros((1, 1, 3)),
                np.zeros((1, 2), np.int64),
                0.0,
                0.0,
                1.0,
                1.0,
                np.ones((3, 3), bool),
                np.zeros((0, 4)),
                1.0,
                1.0,
            )
            stage_cost(one, one, one, one, np.zeros((1, 1, 1), np.int32), 0, 0, 0, 2**30)
        _WARM[0] = True


__all__ = ["expand_boxes", "stage_cost", "warm_up"]

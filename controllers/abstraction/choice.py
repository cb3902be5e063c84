"""Compiled input choice of the refined controller (numba, cached on disk).

``C_a(q)`` picks, among the inputs allowed at cell ``q``, one whose post has
the smallest worst value; ties are broken by the smallest *mean* value over the
post (the post that lies deepest inside the lower levels), then by the largest
forward speed ``|v|``, then by the smallest turn rate ``|omega|``, then by input
index (see :mod:`controllers.abstraction.controller`). Every candidate has the
same worst value ``V - 1``, so the tie-break changes how fast a robot goes, never
what is guaranteed.

Why the mean and not the sum: a post's cells all have values ``>= V - 1``, so
its sum grows with its number of cells, and a sum tie-break prefers the small
posts of slow inputs (a post is the cell grown by the flow's uncertainty, which
grows with ``|v|``): robots on the shipped maps drove at ~0.83 m/s of 1 m/s,
weaving (``docs/arrival.md``, "Input choice"). The mean is compared exactly in
integers (``total_a * count_b`` against ``total_b * count_a``).

Computed with numpy this gathers every post in full (``U x M`` values, ~100 us
at 341 inputs); the loop here stops reading a post as soon as one of its values
exceeds the cell's value minus one (no input does better: that is what the value
of a minimal-time problem is), and it is what a robot's first visit of a cell
costs on the REG path.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from controllers.compiling import compiling


@njit(cache=True)
def _better_motion(u, a, b):  # pragma: no cover - compiled
    """Whether input ``a`` beats input ``b`` on the motion tie-break: larger ``|v|``,
    then smaller ``|omega|`` (the index decides after that: the earlier stays)."""
    va, vb = abs(u[a, 0]), abs(u[b, 0])
    if va != vb:
        return va > vb
    return abs(u[a, 1]) < abs(u[b, 1])


@njit(cache=True)
def choose_input(
    values, base, t, y, x, nyp, nxp, once, count, u, allowed, bound
):  # pragma: no cover
    """Index of the chosen input at one cell, and its worst post value.

    Args:
        values: flat padded value array ``(n_theta, nyp, nxp)`` raveled (int32,
            a huge value where losing or outside).
        base: flat index of the cell's ``(x, y)`` in ``values`` (theta is in ``t``).
        t, y, x: ``(U, M)`` int32 post cells of each input: absolute theta index,
            ``y`` and ``x`` relative to the cell (padded by repetition).
        nyp, nxp: the padded grid's y and x sizes.
        once: ``(U, M)`` bool, which offsets count each post cell once (for the mean).
        count: ``(U,)`` int64, the number of cells of each post (``once`` per row).
        u: ``(U, 2)`` float64 inputs ``(v, omega)`` [m/s, rad/s] (for the motion tie-break).
        allowed: ``(U,)`` bool, inputs allowed at this orientation.
        bound: only inputs whose worst value is ``<= bound`` are considered; with the
            cell's value ``V``, ``V - 1`` (the least worst value of a minimal-time value
            function), which prunes every other post at its first larger value.

    Returns:
        ``(index, worst)``; ``index`` is -1 when no input meets ``bound``.
    """
    n_u, m = t.shape
    best, best_total, best_count, choice = bound, 0, 1, -1
    for w in range(n_u):
        if not allowed[w]:
            continue
        worst = 0
        pruned = False
        for c in range(m):
            v = values[base + (t[w, c] * nyp + y[w, c]) * nxp + x[w, c]]
            if v > worst:
                worst = v
                if worst > best:
                    pruned = True
                    break
        if pruned:
            continue
        tie = choice >= 0 and worst == best
        n = count[w]
        total = 0
        for c in range(m):
            if once[w, c]:
                total += values[base + (t[w, c] * nyp + y[w, c]) * nxp + x[w, c]]
                if tie and total * best_count > best_total * n:
                    pruned = True  # its mean is already above the best one's
                    break
        if pruned:
            continue
        if tie and total * best_count == best_total * n and not _better_motion(u, w, choice):
            continue  # the same mean and no faster: ties keep the earlier index
        best, best_total, best_count, choice = worst, total, n, w
    return choice, best


_WARM = [False]


def warm_up() -> None:
    """Compile (or load from numba's disk cache) :func:`choose_input` once per process,
    with the argument types :meth:`StaticController.input_index` passes."""
    if not _WARM[0]:
        idx = np.zeros((1, 1), np.int32)
        once = np.ones((1, 1), np.bool_)
        count = np.ones(1, np.int64)
        u = np.zeros((1, 2), np.float64)
        with compiling():
            choose_input(np.zeros(1, np.int32), 0, idx, idx, idx, 1, 1, once, count, u, once[0], 0)
        _WARM[0] = True

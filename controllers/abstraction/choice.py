"""Compiled input choice of the refined controller (numba, cached on disk).

``C_a(q)`` picks, among the inputs allowed at cell ``q``, one whose post has
the smallest worst value, ties broken by the smallest sum over the post, then
by input index (see :mod:`controllers.abstraction.controller`). Computed with
numpy this gathers every post in full (``U x M`` values, ~100 us at 341
inputs); the loop here stops reading a post as soon as one of its values exceeds the
cell's value minus one (no input does better: that is what the value of a
minimal-time problem is), and it is what a robot's first visit of a cell costs
on the REG path.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from controllers.compiling import compiling


@njit(cache=True)
def choose_input(values, base, t, y, x, nyp, nxp, once, allowed, bound):  # pragma: no cover
    """Index of the chosen input at one cell, and its worst post value.

    Args:
        values: flat padded value array ``(n_theta, nyp, nxp)`` raveled (int32,
            a huge value where losing or outside).
        base: flat index of the cell's ``(x, y)`` in ``values`` (theta is in ``t``).
        t, y, x: ``(U, M)`` int32 post cells of each input: absolute theta index,
            ``y`` and ``x`` relative to the cell (padded by repetition).
        nyp, nxp: the padded grid's y and x sizes.
        once: ``(U, M)`` bool, which offsets count each post cell once (for the sum).
        allowed: ``(U,)`` bool, inputs allowed at this orientation.
        bound: only inputs whose worst value is ``<= bound`` are considered; with the
            cell's value ``V``, ``V - 1`` (the least worst value of a minimal-time value
            function), which prunes every other post at its first larger value.

    Returns:
        ``(index, worst)``; ``index`` is -1 when no input meets ``bound``.
    """
    n_u, m = t.shape
    best, best_total, choice = bound, 0, -1
    for u in range(n_u):
        if not allowed[u]:
            continue
        worst = 0
        pruned = False
        for c in range(m):
            v = values[base + (t[u, c] * nyp + y[u, c]) * nxp + x[u, c]]
            if v > worst:
                worst = v
                if worst > best:
                    pruned = True
                    break
        if pruned:
            continue
        tie = choice >= 0 and worst == best
        total = 0
        for c in range(m):
            if once[u, c]:
                total += values[base + (t[u, c] * nyp + y[u, c]) * nxp + x[u, c]]
                if tie and total >= best_total:
                    pruned = True  # no better than the earlier input (ties keep the index)
                    break
        if pruned:
            continue
        best, best_total, choice = worst, total, u
    return choice, best


_WARM = [False]


def warm_up() -> None:
    """Compile (or load from numba's disk cache) :func:`choose_input` once per process,
    with the argument types :meth:`StaticController.input_index` passes."""
    if not _WARM[0]:
        idx = np.zeros((1, 1), np.int32)
        once = np.ones((1, 1), np.bool_)
        with compiling():
            choose_input(np.zeros(1, np.int32), 0, idx, idx, idx, 1, 1, once, once[0], 0)
        _WARM[0] = True

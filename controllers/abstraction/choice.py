"""Compiled input choice of the refined controller (numba, cached on disk).

``C_a(q)`` picks, among the inputs allowed at cell ``q``, one whose post has
the smallest worst value, ties broken by the smallest sum over the post, then
by input index (see :mod:`controllers.abstraction.controller`). Computed with
numpy this gathers every post in full (``U x M`` values, ~100 us at 341
inputs); the loop here stops reading a post as soon as its worst value exceeds
the best found so far, and it is what a robot's first visit of a cell costs on
the REG path.
"""

from __future__ import annotations

from numba import njit


@njit(cache=True)
def choose_input(values, base, flat, once, allowed, big):  # pragma: no cover - compiled
    """Index of the chosen input at one cell, and its worst post value.

    Args:
        values: flat padded value array (int32, ``big`` where losing or outside).
        base: flat index of the cell's ``(x, y)`` in ``values`` (theta is in ``flat``).
        flat: ``(U, M)`` int32 offsets of each input's post cells (padded by repetition).
        once: ``(U, M)`` bool, which offsets count each post cell once (for the sum).
        allowed: ``(U,)`` bool, inputs allowed at this orientation.
        big: the "not allowed / losing" value.

    Returns:
        ``(index, worst)``; ``index`` is -1 when no input has a post with every
        value below ``big``.
    """
    n_u, m = flat.shape
    best, best_total, choice = big, 0, -1
    for u in range(n_u):
        if not allowed[u]:
            continue
        worst = 0
        pruned = False
        for c in range(m):
            v = values[base + flat[u, c]]
            if v > worst:
                worst = v
                if worst > best:
                    pruned = True
                    break
        if pruned or worst >= big:
            continue
        total = 0
        for c in range(m):
            if once[u, c]:
                total += values[base + flat[u, c]]
        if worst < best or total < best_total:
            best, best_total, choice = worst, total, u
    return choice, best

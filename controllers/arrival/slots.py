"""Shared goal regions split into slots, one robot each.

Robots whose goal regions meet (or come closer than two radii) would park in one
another's way: the env ends a robot where its centre first enters its region, and the
next one then finds the region held. At reset each group of such robots gets *slots*:
for every robot, candidate sub-boxes of side ``SLOT`` of its own region (its corners,
the middles of its sides and its centre); the choice, one per robot, whose least
distance between two slots is largest (at least the two radii plus ``GAP``, else the
group keeps its regions), ties to the one nearest to where each robot's route comes
in. Exhaustive for up to ``EXHAUSTIVE`` robots (``9 ** k`` choices), greedy beyond.
A slot lies in its robot's region, so a robot that reaches it has reached its goal.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence

import numpy as np
import shapely
from numpy.typing import NDArray

from zonoenv.scenario import Region

SLOT = 0.2  # [m] side of a slot (a route's goal overlap must be at least three grid steps)
GAP = 0.02  # [m] least room between two robots parked in their slots
EXHAUSTIVE = 4  # groups up to this size are solved exhaustively


def shared_groups(goals: Sequence[Region], radii: Sequence[float]) -> list[list[int]]:
    """Groups (indices, sorted) of two or more robots whose goal regions lie closer than
    the sum of their radii plus ``GAP`` (connected components of that relation)."""
    polys = np.asarray([g.polygon for g in goals], dtype=object)
    n = len(polys)
    if n < 2:
        return []
    parent = list(range(n))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    tree = shapely.STRtree(polys)
    reach = 2 * max(radii, default=0.0) + GAP
    a, b = tree.query(polys, predicate="dwithin", distance=reach)
    for i, j in zip(a.tolist(), b.tolist(), strict=True):
        if i < j and polys[i].distance(polys[j]) < radii[i] + radii[j] + GAP:
            parent[find(i)] = find(j)
    groups: dict[int, list[int]] = {}
    for i in range(n):
        groups.setdefault(find(i), []).append(i)
    return [sorted(g) for g in groups.values() if len(g) > 1]


def _candidates(region: Region, side: float) -> list[Region]:
    """Boxes of side ``side`` in ``region``: corners, side middles, centre."""
    x0, x1, y0, y1 = region.bounds
    h = side / 2
    xs = sorted({x0 + h, (x0 + x1) / 2, x1 - h})
    ys = sorted({y0 + h, (y0 + y1) / 2, y1 - h})
    out = []
    for cx, cy in itertools.product(xs, ys):
        box = Region.box(cx - h, cx + h, cy - h, cy + h)
        if region.polygon.covers(box.polygon):
            out.append(box)
    return out


def assign_slots(
    group: Sequence[int],
    goals: Sequence[Region],
    radii: Sequence[float],
    approach: Mapping[int, NDArray[np.float64]],
) -> dict[int, Region]:
    """Slots for one group (robot index -> slot), or ``{}`` if none keeps them apart.

    Args:
        group: the robots' indices.
        goals: every robot's goal region.
        radii: every robot's radius [m].
        approach: robot index -> ``(2,)`` where its route comes into its goal [m].
    """
    cands = []
    for i in group:
        x0, x1, y0, y1 = goals[i].bounds
        side = min(SLOT, x1 - x0, y1 - y0)
        cands.append(_candidates(goals[i], side) or [goals[i]])
    need = [[radii[i] + radii[j] + GAP for j in group] for i in group]

    def score(choice: tuple[Region, ...]) -> tuple[float, float]:
        sep = np.inf
        for a, b in itertools.combinations(range(len(group)), 2):
            d = choice[a].polygon.distance(choice[b].polygon) - need[a][b]
            sep = min(sep, d)
        cost = sum(
            float(np.hypot(*(np.asarray(c.polygon.centroid.coords[0]) - approach[i])))
            for i, c in zip(group, choice, strict=True)
        )
        return (sep, -cost)

    if len(group) <= EXHAUSTIVE:
        best = max(itertools.product(*cands), key=score)
    else:  # greedy: each robot in turn takes the slot farthest from those taken
        taken: list[Region] = []
        for k, i in enumerate(group):

            def far(c: Region, i: int = i, k: int = k) -> float:
                if not taken:
                    return -float(
                        np.hypot(*(np.asarray(c.polygon.centroid.coords[0]) - approach[i]))
                    )
                return min(c.polygon.distance(t.polygon) - need[k][m] for m, t in enumerate(taken))

            taken.append(max(cands[k], key=far))
        best = tuple(taken)
    if score(best)[0] < 0:
        return {}
    return dict(zip(group, best, strict=True))


__all__ = ["EXHAUSTIVE", "GAP", "SLOT", "assign_slots", "shared_groups"]

"""The arms of a junction: the parts of its zone that only routes to or from one mouth use.

A junction (:mod:`.passages`, three or more mouths) is one resource of the arrival layer,
used by each robot from its entry mouth to its exit mouth (:mod:`.board`); two robots
conflict where they would use one *arm* both ways. The arm of mouth ``k`` is where a
robot coming in at ``k`` is still between ``k`` and the rest of the junction: the cells of
the zone that lie on no near-shortest path between two other mouths, and are nearer to
``k`` than to any other mouth. The rest is the *hub*, where the arms meet (the crossing
square of an X). Once a robot that came in at ``k`` is in the zone outside arm ``k``, it no
longer uses that arm: robots may be granted to come out there (:mod:`.board`).

Computed once per junction at reset, on a grid of side ``GRID`` over the zone:

* ``d_k``: the geodesic distance inside the zone from mouth ``k`` in 4-neighbour steps of
  ``GRID`` (relaxed to a fixed point: exact on the grid's graph). In this metric a point
  off a shortest path by ``r`` across it costs ``2 r`` more, however long the path; in
  the Euclidean or the 8-neighbour one a detour costs far less (quadratic in ``r`` for
  a long straight path), and the hub ran metres down the arms;
* a cell is on a near-shortest path between mouths ``j`` and ``l`` when
  ``d_j + d_l <= D_jl + slack``, ``D_jl`` the distance between the two mouths and
  ``slack`` the passage width (robots do not hug the inner corner: their routes run
  through the covering's cells);
* the cell's label is ``k`` for arm ``k``, ``HUB`` where it is on such a path of two
  other mouths (or on none), ``OUTSIDE`` for a cell outside the zone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from itertools import combinations

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry.base import BaseGeometry

GRID = 0.1  # [m] side of the grid cells the arms are labelled on
HUB = -1  # label of a cell where arms meet
OUTSIDE = -2  # label of a cell outside the zone

_STEPS = ((0, 1), (0, -1), (1, 0), (-1, 0))


@dataclass(frozen=True, eq=False)
class Arms:
    """The arm labels of one junction on a grid.

    Attributes:
        origin: ``(2,)`` the lower left corner of the grid [m].
        step: the side of a grid cell [m].
        labels: ``(H, W)`` per cell: the mouth whose arm it is, ``HUB`` or ``OUTSIDE``.
    """

    origin: NDArray[np.float64]
    step: float
    labels: NDArray[np.int8]

    def of(self, x: float, y: float) -> int:
        """The label of the grid cell at ``(x, y)`` [m] (``OUTSIDE`` off the grid)."""
        i = math.floor((y - self.origin[1]) / self.step)
        j = math.floor((x - self.origin[0]) / self.step)
        h, w = self.labels.shape
        if not (0 <= i < h and 0 <= j < w):
            return OUTSIDE
        return int(self.labels[i, j])


def geodesic(inside: NDArray[np.bool_], source: tuple[int, int]) -> NDArray[np.float64]:
    """``(H, W)`` distances in cells from ``source`` over the ``inside`` cells (inf
    elsewhere): 4-neighbour steps, relaxed to a fixed point."""
    h, w = inside.shape
    d = np.full((h, w), np.inf)
    d[source] = 0.0
    while True:
        pad = np.pad(d, 1, constant_values=np.inf)
        new = d.copy()
        for di, dj in _STEPS:
            np.minimum(new, pad[1 + di : 1 + di + h, 1 + dj : 1 + dj + w] + 1.0, out=new)
        new[~inside] = np.inf
        if np.array_equal(new, d):
            return d
        d = new


def find_arms(
    zone: BaseGeometry, mouths: NDArray[np.float64], slack: float, step: float = GRID
) -> Arms:
    """The arms of a junction (see the module docstring).

    Args:
        zone: the junction's zone.
        mouths: ``(K, 2)`` its mouths [m], ``K >= 3``.
        slack: [m] how much longer than the shortest a path between two mouths may be
            and still pass through the hub (the passage width).
        step: [m] the grid's cell side.
    """
    if len(mouths) < 3:
        raise ValueError(f"find_arms: a junction has at least 3 mouths, got {len(mouths)}")
    if not step > 0:
        raise ValueError(f"find_arms: step must be > 0, got {step!r}")
    x0, y0, x1, y1 = zone.bounds
    w, h = max(1, math.ceil((x1 - x0) / step)), max(1, math.ceil((y1 - y0) / step))
    xs = x0 + (np.arange(w) + 0.5) * step
    ys = y0 + (np.arange(h) + 0.5) * step
    gx, gy = np.meshgrid(xs, ys)
    inside = shapely.contains_xy(zone, gx, gy)
    ii, jj = np.nonzero(inside)
    cells = []
    for m in mouths:  # the cell inside the zone nearest to the mouth (on its edge)
        k = int(np.argmin(np.hypot(gx[ii, jj] - m[0], gy[ii, jj] - m[1])))
        cells.append((int(ii[k]), int(jj[k])))
    d = np.stack([geodesic(inside, c) for c in cells]) * step  # (K, H, W) [m]
    n = len(mouths)
    between = np.zeros((n, n, *inside.shape), dtype=bool)
    for a, b in combinations(range(n), 2):
        between[a, b] = between[b, a] = d[a] + d[b] <= d[a][cells[b]] + slack
    nearest = np.argmin(d, axis=0)
    reached = np.isfinite(d).all(axis=0)  # a cell the raster cuts off stays the hub's
    labels = np.full(inside.shape, HUB, dtype=np.int8)
    for k in range(n):
        others = [(a, b) for a, b in combinations(range(n), 2) if k not in (a, b)]
        on_other = np.any([between[a, b] for a, b in others], axis=0)
        labels[inside & reached & ~on_other & (nearest == k)] = k
    labels[~inside] = OUTSIDE
    return Arms(np.array([x0, y0], dtype=np.float64), float(step), labels)


__all__ = ["GRID", "HUB", "OUTSIDE", "Arms", "find_arms", "geodesic"]

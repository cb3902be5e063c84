"""Point in polygonal area, compiled, with the answers of shapely's ``contains_xy``.

:func:`~zonoenv.scenarios.generators.random_scenario` asks, for batches of random
candidates, "which is the first that passes the distance tests and lies inside the
free space (or the goal area)?". Asking shapely costs a call per chunk of points
(about 0.4 us a point plus the call); :func:`first_inside` answers the whole
question in one compiled pass over the area's rings, and it answers exactly what
shapely would:

* a point is inside a valid polygonal area (polygons, holes, islands in holes,
  several parts) iff a ray from it crosses the rings an odd number of times; GEOS
  counts crossings of a rightward ray with the half-open rule ``(y1 > py) != (y2 >
  py)`` and the exact sign of the orientation ``orient(a, b, p)``, and a point on a
  ring (orientation zero) is on the boundary, which ``contains_xy`` does not count;
* here the orientation is the floating-point determinant with Shewchuk's error
  bound (``ccwerrboundA``): when ``|det|`` exceeds the bound its sign is the exact
  sign, so the parity is GEOS's; when it does not (a point within rounding of a
  ring, or on it), the point is *uncertain* and the caller asks shapely about that
  one point. So the first candidate found is the one ``contains_xy`` gives, bit for
  bit, whatever the rounding.

Areas are given as their rings' vertices (:func:`area_rings`); an area that is not
made of polygons only (a collection holding a line or a point: lines have an
interior of their own) gets ``None`` and the caller uses shapely throughout.
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from numba import njit
from numpy.typing import NDArray
from shapely.geometry.base import BaseGeometry

# Shewchuk's ccwerrboundA, (3 + 16 eps) eps with eps = 2^-53: |det| above this times the
# sum of the two products' magnitudes has the sign of the exact determinant.
_ERR = (3.0 + 16.0 * 2.0**-53) * 2.0**-53

INSIDE, OUTSIDE, UNSURE = 1, 0, -1


def area_rings(geom: BaseGeometry) -> tuple[NDArray[np.float64], NDArray[np.int64]] | None:
    """The rings of a polygonal area: ``(v, 2)`` closed-ring vertices and ``(k + 1,)``
    offsets (ring ``r`` is ``xy[off[r]:off[r + 1]]``, first vertex repeated last).

    Returns None for an area with a part that is not a polygon.
    """
    parts = shapely.get_parts(geom)
    if len(parts) and not (shapely.get_type_id(parts) == 3).all():  # 3: Polygon
        return None
    rings = shapely.get_rings(parts)
    counts = shapely.get_num_coordinates(rings)
    off = np.zeros(len(rings) + 1, dtype=np.int64)
    np.cumsum(counts, out=off[1:])
    xy = shapely.get_coordinates(rings) if len(rings) else np.zeros((0, 2))
    return np.ascontiguousarray(xy, dtype=np.float64), off


@njit(cache=True, error_model="numpy")
def locate(xy, off, px, py):  # pragma: no cover - compiled
    """:data:`INSIDE`, :data:`OUTSIDE` or :data:`UNSURE` (within rounding of a ring)."""
    crossings = 0
    for r in range(off.shape[0] - 1):
        for v in range(off[r], off[r + 1] - 1):
            x1, y1 = xy[v, 0], xy[v, 1]
            x2, y2 = xy[v + 1, 0], xy[v + 1, 1]
            if x1 < px and x2 < px:
                continue  # strictly left of the point: never crossed by the ray
            if (y1 > py) == (y2 > py):
                if y1 == py and y2 == py and min(x1, x2) <= px <= max(x1, x2):
                    return UNSURE  # on a horizontal edge (boundary)
                if x1 == px and y1 == py:
                    return UNSURE  # a vertex
                continue
            left = (x1 - px) * (y2 - py)
            right = (y1 - py) * (x2 - px)
            det = left - right
            if not abs(det) > _ERR * (abs(left) + abs(right)):
                return UNSURE
            if (det > 0.0) == (y2 > y1):  # the ray crosses this edge to the right of p
                crossings += 1
    return INSIDE if crossings % 2 == 1 else OUTSIDE


@njit(cache=True, error_model="numpy")
def first_inside(xy, off, pts, ok, start):  # pragma: no cover - compiled
    """The first index ``>= start`` of ``pts`` ``(m, 2)`` where ``ok`` holds and the point
    is inside the area, and :data:`INSIDE`; or the first uncertain one and
    :data:`UNSURE`; or ``(-1, OUTSIDE)``."""
    for a in range(start, pts.shape[0]):
        if not ok[a]:
            continue
        where = locate(xy, off, pts[a, 0], pts[a, 1])
        if where != OUTSIDE:
            return a, where
    return -1, OUTSIDE


def first_contained(
    geom: BaseGeometry,
    rings: tuple[NDArray[np.float64], NDArray[np.int64]] | None,
    pts: NDArray[np.float64],
    ok: NDArray[np.bool_],
) -> int:
    """The first index of ``pts`` ``(m, 2)`` where ``ok`` holds and
    ``shapely.contains_xy(geom, *pts[i])`` is True; -1 if none.

    Args:
        geom: the area; rings: its :func:`area_rings` (None: ask shapely for all).
    """
    if rings is None:
        idx = np.flatnonzero(ok)
        if not len(idx):
            return -1
        inside = shapely.contains_xy(geom, pts[idx, 0], pts[idx, 1])
        return int(idx[int(np.argmax(inside))]) if inside.any() else -1
    xy, off = rings
    start = 0
    while True:
        i, where = first_inside(xy, off, pts, ok, start)
        if where != UNSURE:
            return int(i)
        if shapely.contains_xy(geom, float(pts[i, 0]), float(pts[i, 1])):
            return int(i)
        start = i + 1


__all__ = ["INSIDE", "OUTSIDE", "UNSURE", "area_rings", "first_contained", "first_inside", "locate"]
_ = math  # (kept for the compiled helpers' namespace)

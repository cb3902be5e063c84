"""Shapely helpers: validation, boxes, convex pieces, free space, edges.

Coordinates are metres. Boxes are ``(xmin, xmax, ymin, ymax)`` throughout the
project (the scenario file's order), which is *not* shapely's
``box(xmin, ymin, xmax, ymax)`` order: always go through :func:`box_polygon`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray
from shapely.geometry import MultiPolygon, Polygon
from shapely.geometry.base import BaseGeometry

Box = tuple[float, float, float, float]  # (xmin, xmax, ymin, ymax) [m]


def box_polygon(box: Sequence[float]) -> Polygon:
    """The polygon of a box ``(xmin, xmax, ymin, ymax)``."""
    xmin, xmax, ymin, ymax = (float(b) for b in box)
    return shapely.box(xmin, ymin, xmax, ymax)


def polygon_problem(vertices: ArrayLike) -> str | None:
    """Why a vertex list is not a usable simple polygon, or ``None`` if it is.

    Args:
        vertices: ``(n, 2)`` vertices in order, not closed (first != last).
    """
    pts = np.asarray(vertices, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2:
        return "must be a list of [x, y] pairs"
    if len(pts) < 3:
        return "needs at least 3 vertices"
    if not np.all(np.isfinite(pts)):
        return "vertices must be finite numbers"
    centred = pts - pts.mean(axis=0)
    if not _clearly_full_rank(centred) and np.linalg.matrix_rank(centred, tol=1e-9) < 2:
        return "is degenerate (all vertices on one line)"
    ring = shapely.LinearRing(pts)
    if not ring.is_simple:
        return "is self-intersecting"
    poly = Polygon(pts)
    if not poly.is_valid or poly.area <= 1e-12:
        return "is degenerate (zero area or repeated vertices)"
    return None


def _clearly_full_rank(m: NDArray[np.float64]) -> bool:
    """Whether the ``(n, 2)`` matrix ``m`` has its smaller singular value so far above the
    ``1e-9`` of :func:`polygon_problem`'s rank test that the SVD's answer is rank 2.

    ``s1^2 s2^2 = det(m^T m) = sxx syy - sxy^2`` and ``s1^2 <= sxx + syy``, so
    ``s2^2 >= det / (sxx + syy)``. The determinant is computed with an absolute error
    below ``(2 n + 4) eps (sxx syy + sxy^2)``; what is left after that bound must give
    ``s2 >= 1e-6`` (a thousand times the tolerance) and ``s2 >= 1000 n eps s1`` (far
    beyond the SVD's own rounding). Otherwise the caller asks the SVD.
    """
    n = m.shape[0]
    x, y = m[:, 0], m[:, 1]
    sxx, syy, sxy = float(x @ x), float(y @ y), float(x @ y)
    frob = sxx + syy
    if not (np.isfinite(frob) and frob > 0.0):
        return False
    eps = 2.0**-52
    det = sxx * syy - sxy * sxy - (2 * n + 4) * eps * (sxx * syy + sxy * sxy)
    s2_sq = det / frob  # a lower bound of s2^2
    return s2_sq > 1e-12 and s2_sq > (1000.0 * n * eps) ** 2 * frob


def convex_pieces(geom: BaseGeometry) -> list[NDArray[np.float64]]:
    """Split a (possibly concave, possibly multi-part) polygon into convex pieces.

    pymunk's ``Poly`` takes the convex hull of what it is given, so concave
    obstacles must be split first. Convex inputs come back whole.

    Returns:
        A list of ``(k, 2)`` vertex arrays, each a convex polygon (counter-clockwise).
    """
    polys = list(geom.geoms) if isinstance(geom, MultiPolygon) else [geom]
    out: list[NDArray[np.float64]] = []
    for poly in polys:
        if poly.is_empty:
            continue
        hull = poly.convex_hull
        if abs(hull.area - poly.area) <= 1e-9 * max(1.0, poly.area):
            out.append(_ccw_coords(shapely.simplify(hull, 0.0)))
            continue
        tris = shapely.constrained_delaunay_triangles(poly)
        for tri in tris.geoms:
            if tri.area > 1e-12:
                out.append(_ccw_coords(tri))
    return out


def _ccw_coords(poly: Polygon) -> NDArray[np.float64]:
    poly = shapely.geometry.polygon.orient(poly, sign=1.0)
    return np.asarray(poly.exterior.coords, dtype=np.float64)[:-1]


def free_space(workspace: Polygon, obstacles: BaseGeometry, margin: float) -> BaseGeometry:
    """The set of disk centres of radius ``margin`` that touch neither obstacles nor the boundary.

    Args:
        workspace: the workspace polygon.
        obstacles: the union of the obstacles.
        margin: clearance [m] (the robot radius, possibly plus a safety margin).
    """
    inner = workspace.buffer(-margin, join_style="mitre") if margin > 0 else workspace
    if obstacles.is_empty:
        return inner
    return inner.difference(obstacles.buffer(margin, quad_segs=16))


def polygon_edges(geom: BaseGeometry) -> NDArray[np.float64]:
    """All boundary edges of a polygonal geometry, for ray casting.

    Returns:
        ``(e, 2, 2)`` array of segments ``[[x0, y0], [x1, y1]]``.
    """
    rings = shapely.get_rings(shapely.get_parts(geom))
    coords, ring = shapely.get_coordinates(rings, return_index=True)
    if not len(coords):
        return np.zeros((0, 2, 2))
    same = ring[1:] == ring[:-1]  # consecutive vertices of one (closed) ring: an edge
    return np.stack([coords[:-1][same], coords[1:][same]], axis=1)

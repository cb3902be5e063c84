"""Sets of cells from shapely regions, rounded the sound way (Dionysos's INNER / OUTER).

Targets are rounded INNER: a cell counts only if its whole extent (centre
``+- eta/2`` in x and y) lies inside the region. Obstacles are rounded OUTER:
a cell is avoided if its extent touches the obstacle grown by a margin (the
robot's radius plus the precision eps), or leaves the workspace shrunk by
that margin. Local state spaces (a zonotope cell ``X_k``) take the cells whose
centre lies in the region, the partition ``A(X_k, lambda)`` of eq. (7).

All functions work on the (x, y) plane of a grid and return ``(n_x, n_y)``
bool arrays, vectorised with shapely 2. Only the cells a region's bounding boxes
leave in doubt get a shapely box and a predicate (one call over all of them): a
cell that does not meet the bounding box of any part of a grown obstacle does not
touch it, and a cell that leaves a region's bounding box does not lie in it. On a
large map most cells of a window are far from every obstacle, and making boxes
was most of a local problem's time.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import Polygon
from shapely.geometry.base import BaseGeometry

from controllers.abstraction.grid import UniformGrid

BOX_GRIDS = 512
"""How many grids' cell boxes :func:`cell_boxes` keeps (least recently used first out).
A local problem asks three times for its window's boxes, and re-planning online asks
again for the same windows; making them was a third of a re-plan's time
(``corridor:n_robots=20``)."""

GROWN_REGIONS = 64
"""How many grown (or shrunk) regions :func:`outer` and :func:`outside` keep, keyed by
the region and the margin (least recently used first out). Every local problem grows
the same obstacle union by the same margin: once per map, not once per problem (a
buffer of the whole union per problem made the offline stage grow with area times
route length)."""

_boxes: OrderedDict[UniformGrid, NDArray[np.object_]] = OrderedDict()
_grown: OrderedDict[tuple[BaseGeometry, float, str], _Grown] = OrderedDict()


def cell_boxes(grid: UniformGrid) -> NDArray[np.object_]:
    """``(n_x, n_y)`` shapely boxes of the cells' (x, y) extents (read-only: shared)."""
    got = _boxes.get(grid)
    if got is not None:
        _boxes.move_to_end(grid)
        return got
    xs, ys = grid.axis(0), grid.axis(1)
    hx, hy = grid.step[0] / 2, grid.step[1] / 2
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    got = shapely.box(gx - hx, gy - hy, gx + hx, gy + hy)
    got.flags.writeable = False
    _boxes[grid] = got
    if len(_boxes) > BOX_GRIDS:
        _boxes.popitem(last=False)
    return got


def _buffered(region: BaseGeometry, distance: float, join_style: str) -> _Grown:
    """``region.buffer(distance, quad_segs=16, join_style=join_style)``, prepared, with the
    bounds of its parts; cached by equal region, distance and join style (shapely hashes and
    compares geometries by their exact coordinates, so an equal region gives the very
    geometry a fresh buffer would)."""
    key = (region, float(distance), join_style)
    got = _grown.get(key)
    if got is not None:
        _grown.move_to_end(key)
        return got
    geom = region.buffer(distance, quad_segs=16, join_style=join_style) if distance else region
    got = _grown[key] = _Grown.of(geom)
    if len(_grown) > GROWN_REGIONS:
        _grown.popitem(last=False)
    return got


@dataclass(frozen=True, eq=False)
class _Grown:
    """A prepared region and what the candidate tests need of it.

    Attributes:
        geom: the region (prepared).
        parts: ``(K, 4)`` bounds ``(xmin, ymin, xmax, ymax)`` of its parts [m].
        rectangle: whether it is one axis-aligned rectangle (then covering a box is a
            comparison of bounds, which is what GEOS computes for a rectangle).
    """

    geom: BaseGeometry
    parts: NDArray[np.float64]
    rectangle: bool

    @classmethod
    def of(cls, geom: BaseGeometry) -> _Grown:
        shapely.prepare(geom)
        parts = shapely.bounds(shapely.get_parts(geom)).reshape(-1, 4)
        rectangle = False
        if geom.geom_type == "Polygon" and not geom.is_empty and not geom.interiors:
            xy = np.asarray(geom.exterior.coords)
            x0, y0, x1, y1 = geom.bounds
            rectangle = bool(
                len(xy) == 5
                and np.isin(xy[:, 0], (x0, x1)).all()
                and np.isin(xy[:, 1], (y0, y1)).all()
            )
        return cls(geom, parts, rectangle)


def _extents(grid: UniformGrid) -> tuple[NDArray[np.float64], ...]:
    """``(x0, x1, y0, y1)``: the cells' extents along x ``(n_x,)`` and y ``(n_y,)``, the same
    floating-point values as :func:`cell_boxes`' corners."""
    xs, ys = grid.axis(0), grid.axis(1)
    hx, hy = grid.step[0] / 2, grid.step[1] / 2
    return xs - hx, xs + hx, ys - hy, ys + hy


def _on_candidates(
    grid: UniformGrid, candidates: NDArray[np.bool_], test: object, region: BaseGeometry
) -> NDArray[np.bool_]:
    """``test(region, box)`` for the boxes of the ``(n_x, n_y)`` candidate cells, False for
    the others: only the candidates' boxes are made."""
    out = np.zeros(grid.shape[:2], dtype=bool)
    i, j = np.nonzero(candidates)
    if len(i):
        x0, x1, y0, y1 = _extents(grid)
        out[i, j] = test(region, shapely.box(x0[i], y0[j], x1[i], y1[j]))
    return out


def _touching(grid: UniformGrid, bounds: NDArray[np.float64]) -> NDArray[np.bool_]:
    """``(n_x, n_y)`` cells whose extent meets one of the boxes ``bounds`` ``(K, 4)`` (closed)."""
    x0, x1, y0, y1 = _extents(grid)
    near = (bounds[:, 0] <= x1[-1]) & (bounds[:, 2] >= x0[0])
    near &= (bounds[:, 1] <= y1[-1]) & (bounds[:, 3] >= y0[0])
    out = np.zeros(grid.shape[:2], dtype=bool)
    for a, b, c, d in bounds[near]:
        out |= ((x0 <= c) & (x1 >= a))[:, None] & ((y0 <= d) & (y1 >= b))[None, :]
    return out


def _within(grid: UniformGrid, bounds: tuple[float, float, float, float]) -> NDArray[np.bool_]:
    """``(n_x, n_y)`` cells whose extent lies in the box ``(xmin, ymin, xmax, ymax)`` (closed)."""
    x0, x1, y0, y1 = _extents(grid)
    a, b, c, d = bounds
    return ((x0 >= a) & (x1 <= c))[:, None] & ((y0 >= b) & (y1 <= d))[None, :]


def inner(grid: UniformGrid, region: BaseGeometry) -> NDArray[np.bool_]:
    """Cells whose extent lies inside ``region`` (closed): INNER rounding of targets.

    Only cells inside the region's bounding box can be; only their boxes are tested.
    """
    if region.is_empty:
        return np.zeros(grid.shape[:2], dtype=bool)
    shapely.prepare(region)
    return _on_candidates(grid, _within(grid, region.bounds), shapely.covers, region)


def outer(grid: UniformGrid, region: BaseGeometry, margin: float = 0.0) -> NDArray[np.bool_]:
    """Cells whose extent touches ``region`` grown by ``margin`` [m] (OUTER rounding).

    Only cells that meet the bounding box of one of the grown region's parts can; only
    their boxes are tested.
    """
    if region.is_empty:
        return np.zeros(grid.shape[:2], dtype=bool)
    grown = _buffered(region, margin if margin > 0 else 0.0, "round")
    return _on_candidates(grid, _touching(grid, grown.parts), shapely.intersects, grown.geom)


def outside(grid: UniformGrid, workspace: Polygon, margin: float = 0.0) -> NDArray[np.bool_]:
    """Cells whose extent leaves ``workspace`` shrunk by ``margin`` [m] (the boundary, OUTER).

    A rectangular workspace is a comparison of bounds; otherwise only the cells inside
    its bounding box have their boxes tested.
    """
    inner_ws = _buffered(workspace, -margin if margin > 0 else 0.0, "mitre")
    if inner_ws.geom.is_empty:
        return np.ones(grid.shape[:2], dtype=bool)
    candidates = _within(grid, inner_ws.geom.bounds)
    if inner_ws.rectangle:
        return ~candidates
    return ~_on_candidates(grid, candidates, shapely.covers, inner_ws.geom)


def centres_in(grid: UniformGrid, region: BaseGeometry) -> NDArray[np.bool_]:
    """Cells whose centre lies in ``region`` (closed): the partition of a local state space."""
    gx, gy = np.meshgrid(grid.axis(0), grid.axis(1), indexing="ij")
    if region.is_empty:
        return np.zeros(gx.shape, dtype=bool)
    shapely.prepare(region)
    return shapely.intersects_xy(region, gx, gy)


def avoid_mask(
    grid: UniformGrid, obstacles: BaseGeometry, workspace: Polygon, margin: float
) -> NDArray[np.bool_]:
    """``(n_x, n_y)`` cells the robot must avoid: near an obstacle or the boundary (OUTER)."""
    return outer(grid, obstacles, margin) | outside(grid, workspace, margin)


def lift(mask2d: NDArray[np.bool_], n_theta: int) -> NDArray[np.bool_]:
    """Repeat an ``(n_x, n_y)`` mask over theta: ``(n_x, n_y, n_theta)``."""
    return np.repeat(mask2d[:, :, None], n_theta, axis=2)

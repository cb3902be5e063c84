"""Sets of cells from shapely regions, rounded the sound way (Dionysos's INNER / OUTER).

Targets are rounded INNER: a cell counts only if its whole extent (centre
``+- eta/2`` in x and y) lies inside the region. Obstacles are rounded OUTER:
a cell is avoided if its extent touches the obstacle grown by a margin (the
robot's radius plus the precision eps), or leaves the workspace shrunk by
that margin. Local state spaces (a zonotope cell ``X_k``) take the cells whose
centre lies in the region, the partition ``A(X_k, lambda)`` of eq. (7).

All functions work on the (x, y) plane of a grid and return ``(n_x, n_y)``
bool arrays, vectorised with shapely 2 (one call over all cell boxes).
"""

from __future__ import annotations

from collections import OrderedDict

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
_grown: OrderedDict[tuple[BaseGeometry, float, str], BaseGeometry] = OrderedDict()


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


def _buffered(region: BaseGeometry, distance: float, join_style: str) -> BaseGeometry:
    """``region.buffer(distance, quad_segs=16, join_style=join_style)``, prepared, cached by
    equal region, distance and join style (shapely hashes and compares geometries by their
    exact coordinates, so an equal region gives the very geometry a fresh buffer would)."""
    key = (region, float(distance), join_style)
    got = _grown.get(key)
    if got is not None:
        _grown.move_to_end(key)
        return got
    got = region.buffer(distance, quad_segs=16, join_style=join_style) if distance else region
    shapely.prepare(got)
    _grown[key] = got
    if len(_grown) > GROWN_REGIONS:
        _grown.popitem(last=False)
    return got


def inner(grid: UniformGrid, region: BaseGeometry) -> NDArray[np.bool_]:
    """Cells whose extent lies inside ``region`` (closed): INNER rounding of targets."""
    if region.is_empty:
        return np.zeros(grid.shape[:2], dtype=bool)
    shapely.prepare(region)
    return shapely.covers(region, cell_boxes(grid))


def outer(grid: UniformGrid, region: BaseGeometry, margin: float = 0.0) -> NDArray[np.bool_]:
    """Cells whose extent touches ``region`` grown by ``margin`` [m] (OUTER rounding)."""
    if region.is_empty:
        return np.zeros(grid.shape[:2], dtype=bool)
    return shapely.intersects(
        _buffered(region, margin if margin > 0 else 0.0, "round"), cell_boxes(grid)
    )


def outside(grid: UniformGrid, workspace: Polygon, margin: float = 0.0) -> NDArray[np.bool_]:
    """Cells whose extent leaves ``workspace`` shrunk by ``margin`` [m] (the boundary, OUTER)."""
    inner_ws = _buffered(workspace, -margin if margin > 0 else 0.0, "mitre")
    if inner_ws.is_empty:
        return np.ones(grid.shape[:2], dtype=bool)
    return ~shapely.covers(inner_ws, cell_boxes(grid))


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

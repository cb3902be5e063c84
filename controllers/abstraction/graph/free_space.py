"""The free space of the robot's centre and its pieces in each cell.

All geometry is in the plane of the robot's *centre* [m]: the obstacles and the
workspace boundary are grown by a clearance (default: the robot's radius plus
the precision eps, what the abstraction avoids), with mitre joins cut at
``MITRE_LIMIT`` clearances from a vertex: that contains the Euclidean growth by
the same distance, and the L-infinity growth along axis-parallel edges and at
their right-angle corners (kept exact), so every free part here is free for the
Euclidean reading. ``blocked`` is everything that
is not free (grown obstacles, and the band along and outside the boundary).

The free part of a cell is ``Zbar_i minus blocked``, with everything thinner
than ``min_width`` (default two grid steps of the abstraction, ``2 * state_eta``)
removed by a morphological opening with a square of side ``min_width``: what is
left is the union of the squares of that side inside it, each of which holds a
whole grid cell. Its connected pieces are the cell's *components*: a thin wall
splits a cell into several, which is Lemma 1 (ii). A cell with no component is
*swallowed* and is not a node (Alg. 2 line 1, ``Zbar_i ∩ O = Zbar_i``, read with
the clearance).

The helpers below are the shapely array operations the other modules of the
package share: the opening, "holds a square of side ``2 r``", and piece counts.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import Point
from shapely.geometry.base import BaseGeometry

if TYPE_CHECKING:
    from zonoenv.scenario import Scenario

MIN_AREA = 1e-9  # [m^2] pieces smaller than this are numerical dust
SLACK = 1e-9  # [m] erosions stop this short, so an overlap exactly min_width wide survives
_POLYGON = 3  # shapely's type id of a Polygon
# mitre corners are cut at this many clearances from the vertex: a right angle keeps its
# exact corner (mitre ratio sqrt 2), while an acute vertex (a sliver triangle of ``random``)
# no longer grows a spike of up to 5 clearances (shapely's default), which swallowed a
# start the generator had placed 0.61 m from the triangle; any limit >= 1 still contains
# the Euclidean growth
MITRE_LIMIT = 1.5


def free_space(
    scenario: Scenario, cells: NDArray[np.object_], clearance: float
) -> tuple[BaseGeometry, NDArray[np.object_]]:
    """What a robot centre kept ``clearance`` [m] off obstacles and boundary may not enter.

    Args:
        scenario: the map (workspace and obstacles).
        cells: ``(M,)`` the expanded cells ``Zbar_i`` (shapely polygons).
        clearance: [m] growth of the obstacles and the boundary.

    Returns:
        ``(blocked, cell_free)``: the blocked set (grown obstacles and a band along
        and outside the boundary, over the cells' bounding box plus 1 m), and
        ``(M,)`` each cell minus it (``Zbar_i minus blocked``, not yet opened).
    """
    free = (
        scenario.workspace.buffer(-clearance, join_style="mitre")
        if clearance > 0
        else scenario.workspace
    )
    if not scenario.obstacle_union.is_empty:
        grown = scenario.obstacle_union.buffer(
            clearance, join_style="mitre", mitre_limit=MITRE_LIMIT
        )
        free = free.difference(grown)
    x0, y0, x1, y1 = shapely.total_bounds(cells)
    blocked = shapely.box(x0 - 1, y0 - 1, x1 + 1, y1 + 1).difference(free)
    return blocked, shapely.intersection(cells, free)


def split_components(
    opened: NDArray[np.object_],
) -> tuple[NDArray[np.object_], NDArray[np.int64], tuple[tuple[int, ...], ...]]:
    """The connected pieces of each cell's opened free part.

    Args:
        opened: ``(M,)`` each cell's free part after the opening.

    Returns:
        ``(components, component_cell, cell_components)``: ``(K,)`` the polygons of
        positive area, ``(K,)`` the cell of each, and per cell its component ids
        (empty for a swallowed cell).
    """
    parts, idx = shapely.get_parts(opened, return_index=True)
    keep = (shapely.get_type_id(parts) == _POLYGON) & (shapely.area(parts) > MIN_AREA)
    components, component_cell = parts[keep], idx[keep].astype(np.int64)
    per_cell: list[list[int]] = [[] for _ in range(len(opened))]
    for k, cell in enumerate(component_cell):
        per_cell[cell].append(k)
    return components, component_cell, tuple(tuple(ids) for ids in per_cell)


def components_at(components: NDArray[np.object_], point: NDArray[np.float64]) -> list[int]:
    """Ids of the components that contain ``point`` ``(2,)`` [m] (touching counts)."""
    hit = shapely.intersects(components, Point(point)) if len(components) else []
    return [int(k) for k in np.flatnonzero(hit)]


def opening(geoms: NDArray[np.object_], r: float) -> NDArray[np.object_]:
    """Morphological opening by a square of half-side ``r`` (mitre buffers), within ``geoms``."""
    if r <= SLACK:
        return geoms
    d = r - SLACK
    opened = shapely.buffer(shapely.buffer(geoms, -d, join_style="mitre"), d, join_style="mitre")
    try:
        return shapely.intersection(opened, geoms)
    except shapely.errors.GEOSException:
        # GEOS's floating overlay can fail on nearly coincident edges ("unable to
        # determine overlay result geometry dimension"): redo it element by element
        # on the polygonal parts only (an opening's collapsed slivers are lines and
        # points), snapped to a 1e-9 m grid, far below any length that matters here.
        out = np.empty(len(geoms), dtype=object)
        for k, (a, b) in enumerate(zip(opened, geoms, strict=True)):
            try:
                out[k] = shapely.intersection(a, b)
            except shapely.errors.GEOSException:
                out[k] = shapely.intersection(_polygonal(a), _polygonal(b), grid_size=1e-9)
        return out


def _polygonal(geom: BaseGeometry) -> BaseGeometry:
    """The union of the polygons of a geometry (lines and points dropped)."""
    parts = [g for g in shapely.get_parts(geom) if g.geom_type in ("Polygon", "MultiPolygon")]
    return shapely.union_all(parts) if parts else shapely.Polygon()


def holds_squares(geoms: NDArray[np.object_], r: float) -> NDArray[np.bool_]:
    """Whether each geometry holds a square of side ``2 r`` (and has positive area)."""
    ok = shapely.area(geoms) > MIN_AREA
    if r > SLACK:
        ok &= ~shapely.is_empty(shapely.buffer(geoms, -(r - SLACK), join_style="mitre"))
    return ok


def holds_square(geom: BaseGeometry, r: float) -> bool:
    """:func:`holds_squares` for one geometry."""
    return bool(holds_squares(np.array([geom], dtype=object), r)[0])


def count_pieces(geoms: NDArray[np.object_]) -> NDArray[np.int64]:
    """Number of polygon pieces of positive area in each geometry."""
    parts, idx = shapely.get_parts(geoms, return_index=True)
    keep = (shapely.get_type_id(parts) == _POLYGON) & (shapely.area(parts) > MIN_AREA)
    return np.bincount(idx[keep], minlength=len(geoms))

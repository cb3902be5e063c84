"""Lemma 1: whether a sequence of cells, and the regions chosen in them, make a route.

Lemma 1 (2), as checked (:func:`check_route`, on the route's own regions). Each
cell of the route has one *connected* free subregion inside its free part
(condition (ii); (i) is the special case of a connected free part); the first
contains the start; as the paper states (ii), each region meets the overlaps
with the previous and the next cell, and the last meets the goal region (the
paper's ``Z^{|p|+1} = R(pi)``); "meets" always means in a piece at least
``min_width`` wide. We add that consecutive regions meet each other, which (ii)
read cell by cell does not imply and a chain of reach-avoid problems needs.
Failures name the first cell that breaks a condition.

:func:`chain_components` is the constructive side: along given cells it picks
one component per cell so that the chain passes, or names the first cell where
no choice does.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from itertools import pairwise

import numpy as np
from numpy.typing import ArrayLike, NDArray
from shapely.geometry import Point, Polygon
from shapely.geometry.base import BaseGeometry

from controllers.abstraction.errors import RealisabilityError
from controllers.abstraction.graph.crossings import Goal, crossing_key
from controllers.abstraction.graph.free_space import MIN_AREA, holds_square
from controllers.abstraction.graph.layer import Layer
from controllers.abstraction.graph.route import Route


def check_adjacent(robot: int, layer: Layer, cells: Sequence[int]) -> None:
    """Raise :class:`RealisabilityError` at the first pair of consecutive cells not joined."""
    for a, b in pairwise(cells):
        if not layer.graph.has_edge(a, b):
            raise RealisabilityError(
                robot,
                a,
                f"cells {a} and {b} are not joined in the graph (no admissible "
                "intersection with a free overlap, or one is swallowed); Lemma 1 (1)",
            )


def chain_components(
    robot: int,
    layer: Layer,
    cells: Sequence[int],
    point: NDArray[np.float64],
    start_components: Sequence[int],
    min_width: float,
    goals: Mapping[int, Goal] | None = None,
) -> list[int]:
    """One component per cell of ``cells``, each crossing into the next, the last at the goal.

    Forward, the components of each cell reachable from the start's; backward,
    the first reachable one that meets the goal and then, cell by cell, the
    first that crosses into the one chosen after it.

    Args:
        robot: robot index (its layer's goal components).
        layer: the robot's layer.
        cells: the cells in order, consecutive ones joined in ``layer.graph``.
        point: ``(2,)`` [m] the start point.
        start_components: the components holding ``point``.
        min_width: [m] named in the messages.
        goals: the goal's components when it is not the robot's own goal region.

    Raises:
        RealisabilityError: naming the first cell where no choice works.
    """
    reach = [[u for u in start_components if layer.component_cell[u] == cells[0]]]
    if not reach[0]:
        raise RealisabilityError(robot, cells[0], start_reason(point, None, cells[0]))
    for k in range(1, len(cells)):
        nxt = [
            v
            for v in layer.cell_components[cells[k]]
            if any(crossing_key(u, v) in layer.crossings for u in reach[-1])
        ]
        if not nxt:
            raise RealisabilityError(robot, cells[k - 1], chain_reason(cells, k - 1, min_width))
        reach.append(nxt)
    last = [v for v in reach[-1] if v in (layer.goals[robot] if goals is None else goals)]
    if not last:
        raise RealisabilityError(
            robot,
            cells[-1],
            "its free subregion reachable along the route does not meet "
            f"the goal region in an overlap at least {min_width:g} m wide",
        )
    chosen = [last[0]]
    for k in range(len(cells) - 2, -1, -1):
        chosen.append(next(u for u in reach[k] if crossing_key(u, chosen[-1]) in layer.crossings))
    return chosen[::-1]


def check_route(
    route: Route,
    layer: Layer,
    polygons: Sequence[Polygon],
    goal: BaseGeometry,
    min_width: float,
) -> None:
    """Lemma 1 for ``route``, on the route's own regions (see the module docstring).

    Args:
        route: the route (its cells already checked to be cell ids).
        layer: the robot's layer.
        polygons: the covering's expanded cells.
        goal: the robot's goal region.
        min_width: [m] the narrowest overlap that counts as meeting.

    Raises:
        RealisabilityError: naming the robot and the first cell that fails.
    """
    robot, cells = route.robot, list(route.cells)
    check_adjacent(robot, layer, cells)
    r, n = min_width / 2, len(cells)
    for k, (cell, region) in enumerate(zip(cells, route.regions, strict=True)):
        if not isinstance(region, Polygon) or region.area <= MIN_AREA:
            raise RealisabilityError(
                robot,
                cell,
                f"its region is not one connected free subregion "
                f"(got {region.geom_type}); Lemma 1 (ii)",
            )
        if region.difference(layer.cell_free[cell].buffer(1e-7)).area > MIN_AREA:
            raise RealisabilityError(robot, cell, "its region leaves the cell's free part")
        if k == 0 and region.distance(Point(route.start)) > 1e-9:
            raise RealisabilityError(
                robot, cell, f"its region does not contain the start {tuple(route.start)}"
            )
        for other in (k - 1, k + 1):  # Lemma 1 (ii) as the paper states it, cell by cell
            if 0 <= other < n and not holds_square(region.intersection(polygons[cells[other]]), r):
                raise RealisabilityError(robot, cell, side_reason(cells, k, other, min_width))
    for k in range(n - 1):  # and chained: consecutive regions overlap
        if not holds_square(route.regions[k].intersection(route.regions[k + 1]), r):
            raise RealisabilityError(robot, cells[k], chain_reason(cells, k, min_width))
    if not holds_square(route.regions[-1].intersection(goal), r):
        raise RealisabilityError(
            robot,
            cells[-1],
            f"its region does not meet the goal region in an overlap at least {min_width:g} m wide",
        )


# -- messages --------------------------------------------------------------------------------


def start_reason(point: ArrayLike, clearance: float | None, cell: int | None = None) -> str:
    """Why the start ``point`` is in no free part (of ``cell``, or of any cell)."""
    p = tuple(float(x) for x in np.asarray(point))
    if cell is not None:
        return f"the start {p} is not in a free part of this cell"
    return (
        f"the start {p} is in no cell's free part: it is closer than the clearance "
        f"{clearance:g} m to an obstacle or the boundary"
    )


def side_reason(cells: Sequence[int], k: int, other: int, min_width: float) -> str:
    """Why the region of ``cells[k]`` fails Lemma 1 (ii) toward ``cells[other]``."""
    side = "previous" if other < k else "next"
    return (
        f"its region does not meet the overlap with the {side} cell {cells[other]} "
        f"in a part at least {min_width:g} m wide (a wall splits the cell?); "
        "Lemma 1 (ii)"
    )


def chain_reason(cells: Sequence[int], k: int, min_width: float) -> str:
    """Why the region of ``cells[k]`` does not chain into the next cell's."""
    came = f"entered from cell {cells[k - 1]}" if k else "holding the start"
    return (
        f"its free subregion {came} does not meet a free subregion of the next cell "
        f"{cells[k + 1]} in an overlap at least {min_width:g} m wide (a wall "
        "splits it?); Lemma 1 (ii)"
    )

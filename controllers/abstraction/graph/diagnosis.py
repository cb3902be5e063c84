"""Why a robot has no route: the error that names the regions or the failing cell.

Called only once the route search has found nothing. In order: the start lies
in no free cell, or only in excluded ones; no free cell part meets the goal (or
all are excluded); no path of G-bar joins the start's cells to the goal's; else
the shortest path of G-bar is walked with :func:`.lemma1.chain_components`,
which names the first cell where it fails Lemma 1.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence, Set

import networkx as nx
import numpy as np
from numpy.typing import NDArray

from controllers.abstraction.errors import RealisabilityError
from controllers.abstraction.graph.crossings import Goal
from controllers.abstraction.graph.layer import Layer
from controllers.abstraction.graph.lemma1 import chain_components, check_adjacent, start_reason


def no_route_error(
    robot: int,
    layer: Layer,
    point: NDArray[np.float64],
    start_components: Sequence[int],
    excluded: Set[int],
    min_width: float,
    goals: Mapping[int, Goal] | None = None,
) -> RealisabilityError:
    """The :class:`RealisabilityError` that explains why ``robot`` has no route.

    Args:
        robot: robot index.
        layer: the robot's layer.
        point: ``(2,)`` [m] the start point.
        start_components: the components holding ``point``.
        excluded: cells the route was not to use.
        min_width: [m] the narrowest overlap kept (named in the messages).
        goals: the goal's components when it is not the robot's own goal region.
    """
    all_goals = layer.goals[robot] if goals is None else goals
    note = f" (excluding cells {sorted(excluded)})" if excluded else ""
    cell_of = layer.component_cell
    live_starts = [u for u in start_components if cell_of[u] not in excluded]
    if not start_components:
        return RealisabilityError(robot, None, start_reason(point, layer.clearance))
    if not live_starts:
        cells = sorted({int(cell_of[u]) for u in start_components})
        return RealisabilityError(
            robot, None, f"every cell holding the start, {cells}, is excluded{note}"
        )
    live_goals = [v for v in all_goals if cell_of[v] not in excluded]
    if not live_goals:
        what = "is excluded" if all_goals else "does not exist"
        return RealisabilityError(
            robot,
            None,
            "every free cell part meeting the goal region "
            f"in an overlap at least {min_width:g} m wide {what}"
            f"{note}",
        )
    graph = nx.restricted_view(layer.graph, excluded, [])
    sources = sorted({int(cell_of[u]) for u in live_starts})
    targets = sorted({int(cell_of[v]) for v in live_goals})
    dist, paths = nx.multi_source_dijkstra(graph, set(sources), weight="weight")
    reached = sorted((dist[c], c) for c in targets if c in paths)
    if not reached:
        return RealisabilityError(
            robot,
            None,
            f"no path in G-bar from the start cells {sources} to the goal cells "
            f"{targets}{note}; Lemma 1 (1)",
        )
    path = paths[reached[0][1]]
    try:
        check_adjacent(robot, layer, path)
        chain_components(robot, layer, path, point, start_components, min_width, goals)
    except RealisabilityError as err:
        return err  # the first cell of G-bar's shortest path that fails Lemma 1
    return RealisabilityError(robot, path[-1], "no route passes Lemma 1" + note)

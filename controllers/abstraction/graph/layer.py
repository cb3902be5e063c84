"""One clearance's free geometry, Alg. 2 graph and crossing digraph, built in one call.

Robots of equal clearance (radius plus eps, unless given) share a layer;
:func:`build_layer` makes it whole, terminals of its robots included, and
nothing changes it afterwards.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import networkx as nx
import numpy as np
from numpy.typing import NDArray
from shapely.geometry.base import BaseGeometry

from controllers.abstraction.covering import Covering
from controllers.abstraction.graph.alg2 import intersection_graph
from controllers.abstraction.graph.crossings import (
    Crossing,
    Goal,
    add_terminals,
    crossing_digraph,
    crossing_neighbours,
    find_crossings,
    goal_overlaps,
)
from controllers.abstraction.graph.free_space import (
    components_at,
    free_space,
    opening,
    split_components,
)

if TYPE_CHECKING:
    from zonoenv.scenario import Scenario


@dataclass(frozen=True, eq=False)
class Layer:
    """Free geometry, cell graph and crossing graph at one clearance.

    The graphs and mappings are shared by every route query: read them, never change them
    (hide nodes with ``networkx.restricted_view``, or copy).

    Attributes:
        clearance: [m] growth of obstacles and boundary.
        blocked: what the robot centre may not enter.
        cell_free: ``(M,)`` each cell minus ``blocked`` (before the opening).
        components: ``(K,)`` the connected pieces of the opened free parts.
        component_cell: ``(K,)`` the cell of each component.
        cell_components: per cell, its component ids (empty: swallowed).
        graph: Alg. 2's graph over the cells.
        crossings: the crossings, keyed ``(u, v)`` with ``u < v``.
        neighbours: per component, the components it crosses into.
        digraph: crossing nodes ``(u, v)`` (from component u into v) and the terminals of
            :attr:`robots`.
        start_components: per robot of this layer, the components holding its start.
        goals: per robot of this layer, ``{component: (overlap with the goal, point)}``.
    """

    clearance: float
    blocked: BaseGeometry
    cell_free: NDArray[np.object_]
    components: NDArray[np.object_]
    component_cell: NDArray[np.int64]
    cell_components: tuple[tuple[int, ...], ...]
    graph: nx.Graph
    crossings: Mapping[tuple[int, int], Crossing]
    neighbours: tuple[tuple[int, ...], ...]
    digraph: nx.DiGraph
    start_components: Mapping[int, list[int]]
    goals: Mapping[int, Mapping[int, Goal]]


def build_layer(
    scenario: Scenario,
    covering: Covering,
    cells: NDArray[np.object_],
    clearance: float,
    robots: Iterable[int],
    *,
    min_width: float,
    hop_cost: float,
) -> Layer:
    """Everything the route queries of ``robots`` need at ``clearance`` [m].

    Args:
        scenario: the map and the robots' starts and goals.
        covering: the covering (Alg. 1).
        cells: ``(M,)`` its expanded cells as a shapely array.
        clearance: [m] growth of obstacles and boundary.
        robots: the robots with this clearance, in index order (their terminals join
            the digraph in that order, which fixes Dijkstra's tie breaks).
        min_width: [m] the narrowest free part or overlap kept.
        hop_cost: [m] cost of a crossing (twice for a corner one).
    """
    r = min_width / 2
    blocked, cell_free = free_space(scenario, cells, clearance)
    opened = opening(cell_free, r)
    components, component_cell, cell_components = split_components(opened)
    live = np.array([bool(ids) for ids in cell_components])
    graph = intersection_graph(covering, cells, blocked, opened, live, r)
    crossings = find_crossings(graph, components, component_cell, r, hop_cost)
    neighbours = crossing_neighbours(crossings, len(components))
    digraph = crossing_digraph(crossings, neighbours)
    start_components: dict[int, list[int]] = {}
    goals: dict[int, dict[int, Goal]] = {}
    for robot in robots:
        spec = scenario.robots[robot]
        point = np.asarray(spec.start[:2], dtype=np.float64)
        start_components[robot] = components_at(components, point)
        goals[robot] = goal_overlaps(components, spec.goal.polygon, r)
        start = (start_components[robot], point)
        add_terminals(digraph, robot, crossings, neighbours, start, goals[robot])
    return Layer(
        clearance=clearance,
        blocked=blocked,
        cell_free=cell_free,
        components=components,
        component_cell=component_cell,
        cell_components=cell_components,
        graph=graph,
        crossings=crossings,
        neighbours=neighbours,
        digraph=digraph,
        start_components=start_components,
        goals=goals,
    )

"""The crossing digraph: where a route may pass from one cell's component into the next.

Routes are searched in the graph of *crossings* (a directed free overlap from
one component into a neighbouring cell's), not in the cell graph, so every
route found passes Lemma 1 by construction and no enumeration of
next-shortest cell paths is needed, even in a maze where the shortest cell
path is cut by walls again and again.

A crossing node ``(u, v)`` goes from component ``u`` into ``v``; an edge
``(u, v) -> (v, w)`` walks through ``v`` and costs the distance between the two
crossings' representative points plus the hop cost of the second. The
terminals ``("start", r)`` and ``("goal", r)`` join the crossings out of the
components holding robot ``r``'s start and into those meeting its goal region
in an overlap at least ``min_width`` wide.

The hop cost is ``hop_cost`` per crossing, twice for a corner crossing (cells
whose unexpanded zonotopes share no edge). Pure hop count (the paper's
"shortest") ties between paths of very different lengths; pure length zigzags
along a cell border through the small corner patches wherever a lattice line
lies on the way (it did on ``paper`` and ``crossing``). The hop term (a quarter
cell side by default) removes those zigzags and makes a diagonal cost the same
as the two face crossings it replaces, so routes use the big face overlaps as
targets.

The representative point of an overlap is the centroid of its largest piece,
or the nearest point at least ``max(min_width / 2, half its inscribed
radius)`` inside it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import NamedTuple

import networkx as nx
import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry.base import BaseGeometry
from shapely.ops import nearest_points

from controllers.abstraction.graph.free_space import SLACK, holds_squares, opening

Goal = tuple[BaseGeometry, NDArray[np.float64]]
"""A component's overlap with the goal region and its representative point ``(2,)`` [m]."""


class Crossing(NamedTuple):
    """A free overlap between components of two neighbouring cells."""

    overlap: BaseGeometry
    inner: BaseGeometry  # its largest piece, eroded: where its waypoint may go
    point: NDArray[np.float64]  # (2,) [m] representative point, in ``inner``
    cost: float  # [m] hop cost of crossing it


def crossing_key(u: int, v: int) -> tuple[int, int]:
    """The key of the crossing between components ``u`` and ``v`` (either way)."""
    return (u, v) if u < v else (v, u)


def waypoint_target(geom: BaseGeometry, r: float) -> tuple[BaseGeometry, NDArray[np.float64]]:
    """Where a waypoint in ``geom`` may go, and its representative point ``(2,)`` [m].

    The largest piece of ``geom``, eroded by ``r`` or by half its inscribed radius
    if that is more (so a waypoint keeps off the overlap's edges, which are often
    the grown obstacles' edges); the point is the piece's centroid, or the
    nearest point of that set.
    """
    piece = max((p for p in shapely.get_parts(geom) if p.area > 0), key=lambda p: p.area)
    margin = max(r, 0.5 * shapely.maximum_inscribed_circle(piece).length) - SLACK
    inner = piece.buffer(-margin, join_style="mitre") if margin > 0 else piece
    if inner.is_empty:
        inner = piece
    c = piece.centroid
    p = c if inner.covers(c) else nearest_points(inner, c)[0]
    return inner, np.array([p.x, p.y])


def find_crossings(
    graph: nx.Graph,
    components: NDArray[np.object_],
    component_cell: NDArray[np.int64],
    r: float,
    hop_cost: float,
) -> dict[tuple[int, int], Crossing]:
    """Every crossing between components of cells joined in ``graph``, keyed ``(u, v)``, u < v.

    Args:
        graph: Alg. 2's graph (its ``hops`` edge attribute prices a crossing).
        components: ``(K,)`` the free components.
        component_cell: ``(K,)`` the cell of each.
        r: [m] half the minimum width of an overlap.
        hop_cost: [m] cost of one hop.
    """
    a, b = shapely.STRtree(components).query(components, predicate="intersects")
    keep = a < b
    a, b = a[keep], b[keep]
    keep = np.array(
        [
            graph.has_edge(int(x), int(y))
            for x, y in zip(component_cell[a], component_cell[b], strict=True)
        ],
        dtype=bool,
    )
    a, b = a[keep], b[keep]
    overlaps = opening(shapely.intersection(components[a], components[b]), r)
    keep = holds_squares(overlaps, r)
    out = {}
    for u, v, overlap in zip(a[keep], b[keep], overlaps[keep], strict=True):
        hops = graph.edges[int(component_cell[u]), int(component_cell[v])]["hops"]
        inner, point = waypoint_target(overlap, r)
        out[int(u), int(v)] = Crossing(overlap, inner, point, hop_cost * hops)
    return out


def crossing_neighbours(
    crossings: Mapping[tuple[int, int], Crossing], n_components: int
) -> tuple[tuple[int, ...], ...]:
    """Per component, the components it crosses into (in the crossings' order)."""
    out: list[list[int]] = [[] for _ in range(n_components)]
    for u, v in crossings:
        out[u].append(v)
        out[v].append(u)
    return tuple(tuple(ws) for ws in out)


def crossing_digraph(
    crossings: Mapping[tuple[int, int], Crossing], neighbours: Sequence[Sequence[int]]
) -> nx.DiGraph:
    """The crossing digraph without terminals: ``(u, v) -> (v, w)`` for ``u != w``."""
    digraph = nx.DiGraph()
    for u, v in crossings:
        digraph.add_nodes_from([(u, v), (v, u)])
    for v, ws in enumerate(neighbours):
        xs = [crossings[crossing_key(v, w)] for w in ws]
        pts = np.array([x.point for x in xs]).reshape(-1, 2)
        dist = np.linalg.norm(pts[:, None] - pts[None], axis=2)
        for a, u in enumerate(ws):
            for b, w in enumerate(ws):
                if a != b:
                    digraph.add_edge((u, v), (v, w), weight=float(dist[a, b]) + xs[b].cost)
    return digraph


def goal_overlaps(components: NDArray[np.object_], goal: BaseGeometry, r: float) -> dict[int, Goal]:
    """``{component: (overlap, point)}`` for each component meeting ``goal`` in a ``2 r`` square."""
    overlaps = opening(shapely.intersection(components, goal), r)
    return {
        int(v): (overlaps[v], waypoint_target(overlaps[v], r)[1])
        for v in np.flatnonzero(holds_squares(overlaps, r))
    }


def start_edges(
    crossings: Mapping[tuple[int, int], Crossing],
    neighbours: Sequence[Sequence[int]],
    start_components: Sequence[int],
    point: NDArray[np.float64],
) -> list[tuple[tuple[int, int], float]]:
    """The crossings out of the start's components and their cost from ``point`` ``(2,)`` [m]."""
    out = []
    for u in start_components:
        for v in neighbours[u]:
            x = crossings[crossing_key(u, v)]
            out.append(((u, v), float(np.linalg.norm(x.point - point)) + x.cost))
    return out


def goal_edges(
    crossings: Mapping[tuple[int, int], Crossing],
    neighbours: Sequence[Sequence[int]],
    goals: Mapping[int, Goal],
) -> list[tuple[tuple[int, int], float]]:
    """The crossings into the goal's components and their cost to the goal's point [m]."""
    out = []
    for v, (_, g) in goals.items():
        for u in neighbours[v]:
            p = crossings[crossing_key(u, v)].point
            out.append(((u, v), float(np.linalg.norm(g - p))))
    return out


def add_terminals(
    digraph: nx.DiGraph,
    robot: int,
    crossings: Mapping[tuple[int, int], Crossing],
    neighbours: Sequence[Sequence[int]],
    start: tuple[Sequence[int], NDArray[np.float64]],
    goals: Mapping[int, Goal],
) -> None:
    """Join ``("start", robot)`` and ``("goal", robot)`` to the crossing digraph, in place.

    Args:
        start: the start's components and the start point ``(2,)`` [m].
        goals: :func:`goal_overlaps` of the robot's goal region.
    """
    s_node, t_node = ("start", robot), ("goal", robot)
    digraph.add_nodes_from([s_node, t_node])
    for node, w in start_edges(crossings, neighbours, *start):
        digraph.add_edge(s_node, node, weight=w)
    for node, w in goal_edges(crossings, neighbours, goals):
        digraph.add_edge(node, t_node, weight=w)

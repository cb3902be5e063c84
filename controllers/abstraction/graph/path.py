"""The shortest route in the crossing digraph, and its waypoints and path.

The cost of a route is the length of the waypoint polyline (start, the
representative point of each crossing, a point of the goal) plus the hop costs
of :mod:`.crossings`. Ties are broken by networkx's Dijkstra in our fixed node
order: routes are deterministic. A route may visit a cell twice (two different
components, e.g. two corridors of a maze that cross one cell), never twice in a
row. A route that stays in the start's component (it meets the goal) is no
path of the digraph and is compared separately.

The waypoints of the chosen route are then straightened: each moves, within
the inner part of its exit, onto the segment between its neighbours or as near
it as it can (coordinate descent on the polyline's length), so a route across
open space is a straight line rather than a walk through overlap centroids.
Waypoints alone can still cut a wall's end where a route turns around it inside
one cell, so :attr:`Route.path` inserts there the shortest polyline inside the
region (a visibility graph of its vertices); the path stays in the free space.
"""

from __future__ import annotations

import heapq
from collections.abc import Mapping, Sequence
from itertools import pairwise

import networkx as nx
import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import Point, Polygon
from shapely.geometry.base import BaseGeometry

from controllers.abstraction.graph.crossings import Goal, crossing_key, goal_edges, start_edges
from controllers.abstraction.graph.free_space import SLACK
from controllers.abstraction.graph.layer import Layer
from controllers.abstraction.graph.route import Route


def shortest_components(
    robot: int,
    layer: Layer,
    point: NDArray[np.float64],
    start_components: Sequence[int] | None,
    hidden_cells: NDArray[np.bool_],
    goals: Mapping[int, Goal] | None = None,
) -> list[int] | None:
    """The components of the cheapest route of ``robot``, or None if there is none.

    Args:
        robot: robot index.
        layer: the robot's layer.
        point: ``(2,)`` [m] the start point.
        start_components: the components holding ``point`` when it is not the robot's
            own start (its start edges then replace the robot's); None for the robot's
            start.
        hidden_cells: ``(M,)`` cells the route must not use.
        goals: :func:`.crossings.goal_overlaps` of another goal region than the robot's
            (its goal edges then replace the robot's); None for the robot's own.
    """
    s_node, t_node = ("start", robot), ("goal", robot)
    own_start = start_components is None
    starts = layer.start_components[robot] if own_start else start_components
    hidden_components = hidden_cells[layer.component_cell]
    hidden: set[tuple[int, int]] = set()
    if hidden_cells.any():
        for u, v in layer.crossings:
            if hidden_components[u] or hidden_components[v]:
                hidden.update([(u, v), (v, u)])
    # The digraph is searched as it stands, with the start's and the goal's edges
    # replaced on the fly (copying it for each re-route was a quarter of a re-plan's time
    # in ``corridor:n_robots=20``); the order of the edges is a copy's, so ties break as
    # networkx's Dijkstra on that copy would (test_path_search checks it against that).
    new_start = None
    if not own_start:
        new_start = dict(start_edges(layer.crossings, layer.neighbours, starts, point))
    new_goal = None
    if goals is not None:
        new_goal = {
            node: w
            for node, w in goal_edges(layer.crossings, layer.neighbours, goals)
            if node not in hidden
        }
    else:
        goals = layer.goals[robot]
    best: tuple[float, list[int]] | None = None
    found = _dijkstra(layer.digraph, s_node, t_node, hidden, new_start, new_goal)
    if found is not None:
        length, path = found
        best = (length, [path[1][0]] + [node[1] for node in path[1:-1]])
    for u in starts:  # one-cell routes: the start's component meets the goal
        if u in goals and not hidden_cells[layer.component_cell[u]]:
            d = float(np.linalg.norm(goals[u][1] - point))
            if best is None or d <= best[0]:
                best = (d, [u])
    return None if best is None else best[1]


def _dijkstra(
    digraph: nx.DiGraph,
    source: object,
    target: object,
    hidden: set,
    new_start: dict | None,
    new_goal: dict | None,
) -> tuple[float, list] | None:
    """networkx's ``single_source_dijkstra(view, source, target)`` on the view that
    :func:`shortest_components` means, without building it: ``digraph`` less the
    ``hidden`` nodes, ``source``'s out-edges replaced by ``new_start`` (if given) and the
    in-edges of ``target`` by ``new_goal`` (if given), each ``{node: weight}``; the
    same pushes in the same order, so the same path on ties. ``(length, path)`` or None."""
    adj = digraph._adj
    dist: dict = {}
    seen = {source: 0.0}
    paths = {source: [source]}
    count = 0
    fringe = [(0.0, count, source)]
    while fringe:
        d, _, v = heapq.heappop(fringe)
        if v in dist:
            continue
        dist[v] = d
        if v == target:
            return d, paths[v]
        if v == source and new_start is not None:
            edges = list(new_start.items())
        elif v in hidden:
            edges = []
        else:
            edges = [
                (u, data.get("weight", 1))
                for u, data in adj.get(v, {}).items()
                if u not in hidden and (new_goal is None or u != target)
            ]
            if new_goal is not None and v in new_goal:
                edges.append((target, new_goal[v]))
        for u, cost in edges:
            vu = d + cost
            if u in dist:
                continue
            if u not in seen or vu < seen[u]:
                seen[u] = vu
                count += 1
                heapq.heappush(fringe, (vu, count, u))
                paths[u] = paths[v] + [u]
    return None


def make_route(
    robot: int,
    layer: Layer,
    components: Sequence[int],
    start: NDArray[np.float64],
    eps: float,
    min_width: float,
    goals: Mapping[int, Goal] | None = None,
) -> Route:
    """The :class:`Route` through ``components`` from ``start`` ``(2,)`` [m].

    The first entry is the start's eps-box (L-infinity ball of radius ``eps`` [m])
    within its region; the waypoints are straightened and the path detours around
    walls inside a region, ``min_width / 2`` inside it where possible. ``goals``: as in
    :func:`shortest_components`.
    """
    regions = tuple(layer.components[u] for u in components)
    overlaps = [layer.crossings[crossing_key(u, v)] for u, v in pairwise(components)]
    goal_geom, goal_point = (layer.goals[robot] if goals is None else goals)[components[-1]]
    box = shapely.box(*(start - eps), *(start + eps)).intersection(regions[0])
    exits = (*(x.overlap for x in overlaps), goal_geom)
    points = np.array([start] + [x.point for x in overlaps] + [goal_point])
    r = min_width / 2
    points = straighten(points, [x.inner for x in overlaps])
    path = [points[:1]]
    for k, region in enumerate(regions):
        path.append(region_path(region, points[k], points[k + 1], r)[1:])
    return Route(
        robot,
        tuple(int(layer.component_cell[u]) for u in components),
        regions,
        (box, *exits[:-1]),
        exits,
        points,
        np.concatenate(path),
    )


def straighten(
    points: NDArray[np.float64], inner: list[BaseGeometry], sweeps: int = 100, tol: float = 1e-3
) -> NDArray[np.float64]:
    """Shorten the polyline ``points`` ``(n + 1, 2)`` by moving ``points[1:-1]`` within ``inner``.

    Coordinate descent on the length, odd then even points (each half at once):
    a point goes to the middle of the chord that the segment between its
    neighbours cuts from its set, or to the point of the set nearest that
    segment. The ends stay. ``tol`` [m] is the largest move of a converged sweep.
    """
    pts = points.copy()
    sets = np.array([None, *inner, None], dtype=object)
    for _ in range(sweeps):
        moved = 0.0
        for first in (1, 2):
            k = np.arange(first, len(pts) - 1, 2)
            if len(k) == 0:
                continue
            seg = shapely.linestrings(np.stack([pts[k - 1], pts[k + 1]], axis=1))
            chord = shapely.intersection(sets[k], seg)
            lineal = np.isin(shapely.get_type_id(chord), (1, 5)) & (shapely.length(chord) > 0)
            new = shapely.get_coordinates(shapely.get_point(shapely.shortest_line(sets[k], seg), 0))
            if lineal.any():
                mid = shapely.line_interpolate_point(chord[lineal], 0.5, normalized=True)
                new[lineal] = shapely.get_coordinates(mid)
            moved = max(moved, float(np.abs(new - pts[k]).max()))
            pts[k] = new
        if moved < tol:
            break
    return pts


def region_path(
    region: Polygon, a: NDArray[np.float64], b: NDArray[np.float64], r: float
) -> NDArray[np.float64]:
    """``(p, 2)``: a shortest polyline from ``a`` to ``b`` in ``region``, ``r`` inside if possible.

    A visibility graph over the vertices of the region eroded by ``r`` (then of
    the region itself); the straight segment if it already lies inside, or if no
    polyline is found.
    """
    straight = np.array([a, b])
    if region.buffer(1e-7).covers(shapely.LineString(straight)):
        return straight
    for shrink in (r - SLACK, 0.0):
        inner = region.buffer(-shrink, join_style="mitre") if shrink > 0 else region
        inner = inner.buffer(1e-7, join_style="mitre")
        if not (inner.covers(Point(a)) and inner.covers(Point(b))):
            continue
        rings = [np.asarray(ring.coords)[:-1] for ring in shapely.get_rings(inner)]
        nodes = np.concatenate([straight, *rings])
        i, j = np.triu_indices(len(nodes), k=1)
        lines = shapely.linestrings(np.stack([nodes[i], nodes[j]], axis=1))
        ok = shapely.covers(inner, lines)
        g = nx.Graph()
        for u, v in zip(i[ok], j[ok], strict=True):
            g.add_edge(int(u), int(v), weight=float(np.linalg.norm(nodes[u] - nodes[v])))
        try:
            return nodes[nx.shortest_path(g, 0, 1, weight="weight")]
        except (nx.NetworkXNoPath, nx.NodeNotFound):
            continue
    return straight

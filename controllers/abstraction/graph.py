"""Alg. 2 (intersection graph), G-bar, Lemma 1 and the shortest route of each robot.

All geometry is in the plane of the robot's *centre* [m]: the obstacles and the
workspace boundary are grown by a clearance (default: the robot's radius plus
the precision eps, what the abstraction avoids), with mitre joins, which
contains both the Euclidean and the L-infinity growth by the same distance, so
every free part here is free for either reading. ``blocked`` is everything that
is not free (grown obstacles, and the band along and outside the boundary).

What the paper leaves open, and our choices:

* **Free parts.** The free part of a cell is ``Zbar_i minus blocked``, with
  everything thinner than ``min_width`` (default two grid steps of the
  abstraction, ``2 * state_eta``) removed by a morphological opening with a
  square of side ``min_width``: what is left is the union of the squares of that
  side inside it, each of which holds a whole grid cell. Its connected pieces
  are the cell's *components*: a thin wall splits a cell into several, which is
  Lemma 1 (ii). A cell with no component is *swallowed* and is not a node
  (Alg. 2 line 1, ``Zbar_i ∩ O = Zbar_i``, read with the clearance).
* **Admissibility (Alg. 2).** Cells ``i != j`` are joined iff ``Psi = Zbar_i ∩
  Zbar_j`` has positive area, ``(Zbar_i ∪ Zbar_j) minus (Psi ∩ blocked)`` is one
  polygon (connected; touching at a point does not count), and the free overlap
  ``I_ij`` (free part of ``i`` ∩ free part of ``j``, opened as above) is not
  empty. Candidate pairs come from ``STRtree.query(..., predicate="intersects")``
  and the tests run on shapely arrays, not in a Python loop over pairs. Edge
  attributes: ``overlap`` (``I_ij``), ``weight`` (``|c_i - c_j|`` [m]) and
  ``hops`` (1 for a face neighbour, 2 for a corner one; see below).
* **G-bar.** ``("start", r)`` joins every cell with a component containing the
  start point; ``("goal", r)`` every cell with a component that meets the goal
  region in an overlap at least ``min_width`` wide.
* **Lemma 1 (2), as checked** (:meth:`RouteGraph.check_realisable`, on the
  route's own regions). Each cell of the route has one *connected* free
  subregion inside its free part (condition (ii); (i) is the special case of
  a connected free part); the first contains the start; as the paper states
  (ii), each region meets the overlaps with the previous and the next cell,
  and the last meets the goal region (the paper's ``Z^{|p|+1} = R(pi)``);
  "meets" always means in a piece at least ``min_width`` wide. We add that
  consecutive regions meet each other, which (ii) read cell by cell does not
  imply and a chain of reach-avoid problems needs. Failures name the first
  cell that breaks a condition.
* **Shortest.** Routes are searched in the graph of *crossings* (a directed
  free overlap from one component into a neighbouring cell's), not in the cell
  graph, so every route found passes Lemma 1 by construction and no
  enumeration of next-shortest cell paths is needed, even in a maze where the
  shortest cell path is cut by walls again and again. The cost is the length
  of the waypoint polyline (start, the representative point of each crossing,
  a point of the goal) plus ``hop_cost`` per crossing, twice for a corner
  crossing (cells whose unexpanded zonotopes share no edge). Pure hop count
  (the paper's "shortest") ties between paths of very different lengths;
  pure length zigzags along a cell border through the small corner patches
  wherever a lattice line lies on the way (it did on ``paper`` and
  ``crossing``). The hop term (a quarter cell side by default) removes those
  zigzags and makes a diagonal cost the same as the two face crossings it
  replaces, so routes use the big face overlaps as targets. Ties are
  broken by networkx's Dijkstra in our fixed node order: routes are
  deterministic. A route may visit a cell twice (two different components,
  e.g. two corridors of a maze that cross one cell), never twice in a row.
  The representative point of an overlap, used for the search, is the
  centroid of its largest piece, or the nearest point at least
  ``max(min_width / 2, half its inscribed radius)`` inside it.
* **Waypoints and path.** The waypoints of the chosen route are then
  straightened: each moves, within that inner part of its exit, onto the
  segment between its neighbours or as near it as it can (coordinate descent
  on the polyline's length), so a route across open space is a straight line
  rather than a walk through overlap centroids. Waypoints alone can still cut
  a wall's end where a route turns around it inside one cell, so
  :attr:`Route.path` inserts there the shortest polyline inside the region
  (a visibility graph of its vertices); the path stays in the free space.
* **Re-routing.** ``exclude`` hides cells with ``networkx.restricted_view``
  on the cached crossing graph; ``start`` routes from another point. When no
  route exists, the error names the cell where the shortest path of G-bar
  fails Lemma 1 (:meth:`RouteGraph.route_through`), or says that the start
  or the goal lies in no free cell, or that no path of G-bar joins them.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from itertools import pairwise
from typing import TYPE_CHECKING, NamedTuple

import networkx as nx
import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray
from shapely.geometry import Point, Polygon
from shapely.geometry.base import BaseGeometry
from shapely.ops import nearest_points

from controllers.abstraction.covering import Covering
from controllers.abstraction.errors import RealisabilityError

if TYPE_CHECKING:
    from zonoenv.scenario import Scenario

MIN_AREA = 1e-9  # [m^2] pieces smaller than this are numerical dust
_SLACK = 1e-9  # [m] erosions stop this short, so an overlap exactly min_width wide survives


@dataclass(frozen=True, eq=False)
class Route:
    """A robot's route through the covering, with what its local controllers need.

    Attributes:
        robot: index in ``scenario.robots``.
        cells: ``(n,)`` cell ids; the first contains the start, the last meets the goal.
        regions: ``n`` connected free subregions, one per cell (Lemma 1 (ii)).
        entries: ``n`` entry overlaps ``I^{k-1,k}``; for the first cell the start's
            eps-box (L-infinity ball of radius eps) within its region.
        exits: ``n`` exit overlaps ``I^{k,k+1}``; for the last cell goal ∩ region.
            ``exits[k] is entries[k + 1]``. Entries and exits may be multi-part.
        waypoints: ``(n + 1, 2)`` [m]: the start, then one point in each exit, at
            least ``max(min_width / 2, half the exit's inscribed radius)`` inside
            it and placed to keep the polyline short; the last is in the goal.
        path: ``(p, 2)`` [m]: the waypoints with detours inserted where the straight
            segment between two waypoints leaves the cell's region (a U-turn around a
            wall's end inside one cell): the shortest polyline in the region (kept
            ``min_width / 2`` inside it where possible). A baseline that follows
            points should follow this. Defaults to the waypoints.
    """

    robot: int
    cells: tuple[int, ...]
    regions: tuple[Polygon, ...]
    entries: tuple[BaseGeometry, ...]
    exits: tuple[BaseGeometry, ...]
    waypoints: NDArray[np.float64]
    path: NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        n = len(self.cells)
        if n == 0:
            raise ValueError("Route: cells must not be empty")
        for name in ("regions", "entries", "exits"):
            if len(getattr(self, name)) != n:
                got = len(getattr(self, name))
                raise ValueError(f"Route: {name} needs one entry per cell ({n}), got {got}")
        wp = np.array(self.waypoints, dtype=np.float64)
        if wp.shape != (n + 1, 2) or not np.all(np.isfinite(wp)):
            raise ValueError(f"Route: waypoints must be finite, shape ({n + 1}, 2), got {wp.shape}")
        path = wp.copy() if self.path is None else np.array(self.path, dtype=np.float64)
        if path.ndim != 2 or path.shape[1] != 2 or len(path) < 2 or not np.all(np.isfinite(path)):
            raise ValueError(f"Route: path must be finite, shape (p >= 2, 2), got {path.shape}")
        wp.flags.writeable = False
        path.flags.writeable = False
        object.__setattr__(self, "waypoints", wp)
        object.__setattr__(self, "path", path)
        object.__setattr__(self, "cells", tuple(int(c) for c in self.cells))

    @property
    def start(self) -> NDArray[np.float64]:
        """``(2,)`` the start point [m] (``waypoints[0]``)."""
        return self.waypoints[0]

    @property
    def length(self) -> float:
        """Length [m] of the waypoint polyline (the route's cost, less the hop costs)."""
        return float(np.linalg.norm(np.diff(self.waypoints, axis=0), axis=1).sum())


class _Crossing(NamedTuple):
    """A free overlap between components of two neighbouring cells."""

    overlap: BaseGeometry
    inner: BaseGeometry  # its largest piece, eroded: where its waypoint may go
    point: NDArray[np.float64]  # (2,) [m] representative point, in ``inner``
    cost: float  # [m] hop cost of crossing it


@dataclass(eq=False)
class _Layer:
    """Free geometry, cell graph and crossing graph at one clearance."""

    clearance: float
    blocked: BaseGeometry
    raw: NDArray[np.object_]  # (M,) Zbar_i minus blocked
    comps: NDArray[np.object_]  # (K,) components
    comp_cell: NDArray[np.int64]  # (K,) cell of each component
    cell_comps: list[list[int]]  # per cell, its component ids
    graph: nx.Graph  # Alg. 2
    crossings: dict[tuple[int, int], _Crossing]  # key (u, v) with u < v
    nbrs: list[list[int]]  # per component, the components it crosses into
    digraph: nx.DiGraph  # nodes (u, v): crossing from component u into v; terminals
    start_comps: dict[int, list[int]]
    goal_comps: dict[int, dict[int, tuple[BaseGeometry, NDArray[np.float64]]]]


class RouteGraph:
    """Alg. 2's graph over a covering, G-bar per robot, and Lemma-1 routes.

    Args:
        scenario: the scenario (obstacles, robots, abstraction parameters).
        covering: its covering (Alg. 1), over the scenario's bounds.
        clearance: [m] growth of obstacles and boundary: one value for all robots,
            a ``{robot: value}`` dict (others get the default), or ``None``; the
            default is the robot's radius plus eps. Free geometry is computed once
            per distinct clearance.
        min_width: [m] overlaps and free parts thinner than this are ignored;
            default ``2 * max(state_eta_x, state_eta_y)``.
        hop_cost: [m] added to a route's length per crossing into the next cell
            (twice for a corner crossing); default a quarter of the mean cell side
            ``sqrt(mean area of Z_i)``.

    Raises:
        ValueError: for bad arguments (the message names which).
    """

    def __init__(
        self,
        scenario: Scenario,
        covering: Covering,
        clearance: float | Mapping[int, float] | None = None,
        *,
        min_width: float | None = None,
        hop_cost: float | None = None,
    ):
        from zonoenv.scenario import AbstractionParams

        params = scenario.abstraction or AbstractionParams()
        if not np.allclose(np.asarray(covering.bounds), np.asarray(scenario.bounds)):
            raise ValueError(
                f"RouteGraph: covering.bounds {covering.bounds} differ from "
                f"scenario.bounds {scenario.bounds}"
            )
        self.scenario = scenario
        self.covering = covering
        self.eps = float(params.eps)
        if min_width is None:
            min_width = 2.0 * max(params.state_eta[0], params.state_eta[1])
        self.min_width = _check_length("min_width", min_width)
        if hop_cost is None:
            hop_cost = 0.25 * math.sqrt(float(np.mean(shapely.area(covering.unexpanded))))
        self.hop_cost = _check_length("hop_cost", hop_cost)
        self._clearance = _resolve_clearance(scenario, clearance, self.eps)
        self._cells = np.array(covering.polygons, dtype=object)
        self._layers: dict[float, _Layer] = {}
        self._extended: dict[int, nx.Graph] = {}

    # -- public --------------------------------------------------------------------------

    def clearance_of(self, robot: int) -> float:
        """The clearance [m] used for ``robot``."""
        return self._clearance[self._check_robot(robot)]

    @property
    def graph(self) -> nx.Graph:
        """Alg. 2's graph at the smallest clearance in use (the only one if radii agree).

        Cached and shared: do not modify it (use ``networkx.restricted_view``).
        """
        return self._layer(min(self._clearance)).graph

    def graph_for(self, robot: int) -> nx.Graph:
        """Alg. 2's graph at ``robot``'s clearance."""
        return self._layer(self.clearance_of(robot)).graph

    def free_parts(self, cell: int, robot: int = 0) -> list[Polygon]:
        """The components of ``cell``'s free part at ``robot``'s clearance (empty if swallowed)."""
        layer = self._layer(self.clearance_of(robot))
        return [layer.comps[k] for k in layer.cell_comps[self._check_cell(cell, "cell")]]

    def swallowed(self, robot: int = 0) -> tuple[int, ...]:
        """Cells with no free part at ``robot``'s clearance, which are not graph nodes."""
        layer = self._layer(self.clearance_of(robot))
        return tuple(i for i, c in enumerate(layer.cell_comps) if not c)

    def extended(self, robot: int) -> nx.Graph:
        """G-bar for ``robot``: its cell graph plus ``("start", robot)`` and ``("goal", robot)``.

        Start and goal edges carry ``overlap`` (the start's eps-box, resp. the goal,
        within the component) and ``weight`` (distance to the cell centre [m]).
        Cached: do not modify it.
        """
        robot = self._check_robot(robot)
        if robot not in self._extended:
            layer = self._layer(self._clearance[robot])
            g = layer.graph.copy()
            s, t = ("start", robot), ("goal", robot)
            g.add_nodes_from([s, t])
            start = np.asarray(self.scenario.robots[robot].start[:2])
            for u in layer.start_comps[robot]:
                i = int(layer.comp_cell[u])
                box = shapely.box(*(start - self.eps), *(start + self.eps))
                w = float(np.linalg.norm(self.covering.centers[i] - start))
                g.add_edge(s, i, overlap=box.intersection(layer.comps[u]), weight=w)
            for v, (geom, point) in layer.goal_comps[robot].items():
                i = int(layer.comp_cell[v])
                w = float(np.linalg.norm(self.covering.centers[i] - point))
                g.add_edge(i, t, overlap=geom, weight=w)
            self._extended[robot] = g
        return self._extended[robot]

    def route(
        self, robot: int, exclude: Iterable[int] = (), *, start: ArrayLike | None = None
    ) -> Route:
        """The shortest route of ``robot`` to its goal that passes Lemma 1.

        Args:
            robot: index in ``scenario.robots``.
            exclude: cell ids the route must not use (hidden with
                ``networkx.restricted_view``, no copy).
            start: ``(2,)`` [m] start point instead of the robot's (e.g. its position
                when re-routing); this costs one copy of the crossing graph.

        Raises:
            RealisabilityError: if no route exists; it names the robot and the cell
                where the shortest path of G-bar fails Lemma 1, or the regions if the
                start or goal lies in no free cell or no path of G-bar joins them.
        """
        robot = self._check_robot(robot)
        excl = {self._check_cell(c, "exclude") for c in exclude}
        layer = self._layer(self._clearance[robot])
        s_node, t_node = ("start", robot), ("goal", robot)
        if start is None:
            point = np.asarray(self.scenario.robots[robot].start[:2], dtype=np.float64)
            s_comps = layer.start_comps[robot]
        else:
            point = _check_point(start)
            s_comps = self._start_comps(layer, point)
        hidden_cells = np.zeros(self.covering.m, dtype=bool)
        hidden_cells[list(excl)] = True
        hidden_comps = hidden_cells[layer.comp_cell]
        hidden: set[tuple[int, int]] = set()
        if excl:
            for u, v in layer.crossings:
                if hidden_comps[u] or hidden_comps[v]:
                    hidden.update([(u, v), (v, u)])
        view = nx.restricted_view(layer.digraph, hidden, [])
        if start is not None:
            view = nx.DiGraph(view)
            view.remove_edges_from(list(view.out_edges(s_node)))
            for u in s_comps:
                for v in layer.nbrs[u]:
                    x = layer.crossings[_key(u, v)]
                    w = float(np.linalg.norm(x.point - point)) + x.cost
                    view.add_edge(s_node, (u, v), weight=w)
        best: tuple[float, list[int]] | None = None
        try:
            length, path = nx.single_source_dijkstra(view, s_node, t_node, weight="weight")
            best = (length, [path[1][0]] + [node[1] for node in path[1:-1]])
        except nx.NetworkXNoPath:
            pass
        for u in s_comps:  # one-cell routes: the start's component meets the goal
            if u in layer.goal_comps[robot] and not hidden_cells[layer.comp_cell[u]]:
                d = float(np.linalg.norm(layer.goal_comps[robot][u][1] - point))
                if best is None or d <= best[0]:
                    best = (d, [u])
        if best is None:
            self._explain_failure(robot, layer, point, s_comps, excl)
        route = self._make_route(robot, layer, best[1], point)  # type: ignore[index]
        self.check_realisable(route)
        return route

    def route_through(
        self, robot: int, cells: Sequence[int], *, start: ArrayLike | None = None
    ) -> Route:
        """The route along the given cells, with subregions chosen to pass Lemma 1.

        Args:
            robot: index in ``scenario.robots``.
            cells: the cell ids in order.
            start: ``(2,)`` [m] start point instead of the robot's.

        Raises:
            RealisabilityError: naming the first cell where no choice works.
        """
        robot = self._check_robot(robot)
        cells = [self._check_cell(c, "cells") for c in cells]
        if not cells:
            raise ValueError("RouteGraph.route_through: cells must not be empty")
        layer = self._layer(self._clearance[robot])
        self._check_adjacent(robot, layer, cells)
        if start is None:
            point = np.asarray(self.scenario.robots[robot].start[:2], dtype=np.float64)
            s_comps = layer.start_comps[robot]
        else:
            point = _check_point(start)
            s_comps = self._start_comps(layer, point)
        reach = [[u for u in s_comps if layer.comp_cell[u] == cells[0]]]
        if not reach[0]:
            raise RealisabilityError(robot, cells[0], self._start_reason(robot, point, cells[0]))
        for k in range(1, len(cells)):
            nxt = [
                v
                for v in layer.cell_comps[cells[k]]
                if any(_key(u, v) in layer.crossings for u in reach[-1])
            ]
            if not nxt:
                raise RealisabilityError(robot, cells[k - 1], self._chain_reason(cells, k - 1))
            reach.append(nxt)
        last = [v for v in reach[-1] if v in layer.goal_comps[robot]]
        if not last:
            raise RealisabilityError(
                robot,
                cells[-1],
                "its free subregion reachable along the route does not meet "
                f"the goal region in an overlap at least {self.min_width:g} m wide",
            )
        chosen = [last[0]]
        for k in range(len(cells) - 2, -1, -1):
            chosen.append(next(u for u in reach[k] if _key(u, chosen[-1]) in layer.crossings))
        return self._make_route(robot, layer, chosen[::-1], point)

    def check_realisable(self, route: Route) -> None:
        """Lemma 1 for ``route``, on the route's own regions (see the module docstring).

        Raises:
            RealisabilityError: naming the robot and the first cell that fails.
        """
        robot = self._check_robot(route.robot)
        cells = [self._check_cell(c, "route.cells") for c in route.cells]
        layer = self._layer(self._clearance[robot])
        self._check_adjacent(robot, layer, cells)
        r, n, polys = self.min_width / 2, len(cells), self.covering.polygons
        for k, (cell, region) in enumerate(zip(cells, route.regions, strict=True)):
            if not isinstance(region, Polygon) or region.area <= MIN_AREA:
                raise RealisabilityError(
                    robot,
                    cell,
                    f"its region is not one connected free subregion "
                    f"(got {region.geom_type}); Lemma 1 (ii)",
                )
            if region.difference(layer.raw[cell].buffer(1e-7)).area > MIN_AREA:
                raise RealisabilityError(robot, cell, "its region leaves the cell's free part")
            if k == 0 and region.distance(Point(route.start)) > 1e-9:
                raise RealisabilityError(
                    robot, cell, f"its region does not contain the start {tuple(route.start)}"
                )
            for other in (k - 1, k + 1):  # Lemma 1 (ii) as the paper states it, cell by cell
                if 0 <= other < n and not _thick(region.intersection(polys[cells[other]]), r):
                    raise RealisabilityError(robot, cell, self._side_reason(cells, k, other))
        for k in range(n - 1):  # and chained: consecutive regions overlap
            if not _thick(route.regions[k].intersection(route.regions[k + 1]), r):
                raise RealisabilityError(robot, cells[k], self._chain_reason(cells, k))
        goal = self.scenario.robots[robot].goal.polygon
        if not _thick(route.regions[-1].intersection(goal), r):
            raise RealisabilityError(
                robot,
                cells[-1],
                f"its region does not meet the goal region in an overlap at "
                f"least {self.min_width:g} m wide",
            )

    @staticmethod
    def shared_cells(routes: Iterable[Route] | Mapping[int, Route]) -> dict[int, tuple[int, ...]]:
        """The joint vertices: ``{cell: robots}`` for each cell on two or more robots' routes."""
        items = routes.values() if isinstance(routes, Mapping) else routes
        users: dict[int, set[int]] = {}
        for route in items:
            for cell in route.cells:
                users.setdefault(cell, set()).add(route.robot)
        return {c: tuple(sorted(rs)) for c, rs in sorted(users.items()) if len(rs) > 1}

    # -- building --------------------------------------------------------------------------

    def _layer(self, clearance: float) -> _Layer:
        if clearance not in self._layers:
            self._layers[clearance] = self._build(clearance)
        return self._layers[clearance]

    def _build(self, c: float) -> _Layer:
        s, cells, r = self.scenario, self._cells, self.min_width / 2
        free = s.workspace.buffer(-c, join_style="mitre") if c > 0 else s.workspace
        if not s.obstacle_union.is_empty:
            free = free.difference(s.obstacle_union.buffer(c, join_style="mitre"))
        x0, y0, x1, y1 = shapely.total_bounds(cells)
        blocked = shapely.box(x0 - 1, y0 - 1, x1 + 1, y1 + 1).difference(free)
        raw = shapely.intersection(cells, free)
        opened = _open(raw, r)
        parts, idx = shapely.get_parts(opened, return_index=True)
        keep = (shapely.get_type_id(parts) == 3) & (shapely.area(parts) > MIN_AREA)
        comps, comp_cell = parts[keep], idx[keep].astype(np.int64)
        cell_comps: list[list[int]] = [[] for _ in range(len(cells))]
        for k, i in enumerate(comp_cell):
            cell_comps[i].append(k)
        graph = self._alg2(cells, blocked, opened, np.array([bool(x) for x in cell_comps]), r)
        crossings = self._crossings(graph, comps, comp_cell, r)
        nbrs: list[list[int]] = [[] for _ in range(len(comps))]
        for u, v in crossings:
            nbrs[u].append(v)
            nbrs[v].append(u)
        layer = _Layer(
            clearance=c,
            blocked=blocked,
            raw=raw,
            comps=comps,
            comp_cell=comp_cell,
            cell_comps=cell_comps,
            graph=graph,
            crossings=crossings,
            nbrs=nbrs,
            digraph=nx.DiGraph(),
            start_comps={},
            goal_comps={},
        )
        self._crossing_graph(layer)
        for robot in (i for i, ci in enumerate(self._clearance) if ci == c):
            self._add_terminals(layer, robot)
        return layer

    def _alg2(
        self,
        cells: NDArray[np.object_],
        blocked: BaseGeometry,
        opened: NDArray[np.object_],
        live: NDArray[np.bool_],
        r: float,
    ) -> nx.Graph:
        a, b = shapely.STRtree(cells).query(cells, predicate="intersects")
        m = (a < b) & live[a] & live[b]
        i, j = a[m], b[m]
        psi = shapely.intersection(cells[i], cells[j])
        m = shapely.area(psi) > MIN_AREA
        rest = shapely.difference(
            shapely.union(cells[i], cells[j]), shapely.intersection(psi, blocked)
        )
        m &= _n_parts(rest) == 1
        overlap = _open(shapely.intersection(opened[i], opened[j]), r)
        m &= _thick_array(overlap, r)
        i, j, overlap = i[m], j[m], overlap[m]
        unexpanded = np.array(self.covering.unexpanded, dtype=object)
        face = shapely.length(shapely.intersection(unexpanded[i], unexpanded[j])) > 1e-9
        graph = nx.Graph()
        graph.add_nodes_from(int(k) for k in np.flatnonzero(live))
        centers = self.covering.centers
        for ii, jj, ov, f in zip(i, j, overlap, face, strict=True):
            w = float(np.linalg.norm(centers[ii] - centers[jj]))
            graph.add_edge(int(ii), int(jj), overlap=ov, weight=w, hops=1 if f else 2)
        return graph

    def _crossings(
        self, graph: nx.Graph, comps: NDArray[np.object_], comp_cell: NDArray[np.int64], r: float
    ) -> dict[tuple[int, int], _Crossing]:
        a, b = shapely.STRtree(comps).query(comps, predicate="intersects")
        m = a < b
        a, b = a[m], b[m]
        m = np.array(
            [
                graph.has_edge(int(x), int(y))
                for x, y in zip(comp_cell[a], comp_cell[b], strict=True)
            ],
            dtype=bool,
        )
        a, b = a[m], b[m]
        inter = _open(shapely.intersection(comps[a], comps[b]), r)
        m = _thick_array(inter, r)
        out = {}
        for u, v, g in zip(a[m], b[m], inter[m], strict=True):
            hops = graph.edges[int(comp_cell[u]), int(comp_cell[v])]["hops"]
            inner, point = _target(g, r)
            out[int(u), int(v)] = _Crossing(g, inner, point, self.hop_cost * hops)
        return out

    def _crossing_graph(self, layer: _Layer) -> None:
        d = layer.digraph
        for u, v in layer.crossings:
            d.add_nodes_from([(u, v), (v, u)])
        for v, ws in enumerate(layer.nbrs):
            xs = [layer.crossings[_key(v, w)] for w in ws]
            pts = np.array([x.point for x in xs]).reshape(-1, 2)
            dist = np.linalg.norm(pts[:, None] - pts[None], axis=2)
            for a, u in enumerate(ws):
                for b, w in enumerate(ws):
                    if a != b:
                        d.add_edge((u, v), (v, w), weight=float(dist[a, b]) + xs[b].cost)

    def _add_terminals(self, layer: _Layer, robot: int) -> None:
        spec, r = self.scenario.robots[robot], self.min_width / 2
        point = np.asarray(spec.start[:2], dtype=np.float64)
        s_node, t_node = ("start", robot), ("goal", robot)
        layer.digraph.add_nodes_from([s_node, t_node])
        layer.start_comps[robot] = self._start_comps(layer, point)
        for u in layer.start_comps[robot]:
            for v in layer.nbrs[u]:
                x = layer.crossings[_key(u, v)]
                w = float(np.linalg.norm(x.point - point)) + x.cost
                layer.digraph.add_edge(s_node, (u, v), weight=w)
        inter = _open(shapely.intersection(layer.comps, spec.goal.polygon), r)
        goals = {
            int(v): (inter[v], _target(inter[v], r)[1])
            for v in np.flatnonzero(_thick_array(inter, r))
        }
        layer.goal_comps[robot] = goals
        for v, (_, g) in goals.items():
            for u in layer.nbrs[v]:
                p = layer.crossings[_key(u, v)].point
                layer.digraph.add_edge((u, v), t_node, weight=float(np.linalg.norm(g - p)))

    @staticmethod
    def _start_comps(layer: _Layer, point: NDArray[np.float64]) -> list[int]:
        hit = shapely.intersects(layer.comps, Point(point)) if len(layer.comps) else []
        return [int(k) for k in np.flatnonzero(hit)]

    def _make_route(
        self, robot: int, layer: _Layer, comps: list[int], start: NDArray[np.float64]
    ) -> Route:
        regions = tuple(layer.comps[u] for u in comps)
        overlaps = [layer.crossings[_key(u, v)] for u, v in pairwise(comps)]
        goal_geom, goal_point = layer.goal_comps[robot][comps[-1]]
        box = shapely.box(*(start - self.eps), *(start + self.eps)).intersection(regions[0])
        exits = (*(x.overlap for x in overlaps), goal_geom)
        points = np.array([start] + [x.point for x in overlaps] + [goal_point])
        r = self.min_width / 2
        points = _straighten(points, [x.inner for x in overlaps])
        path = [points[:1]]
        for k, region in enumerate(regions):
            path.append(_region_path(region, points[k], points[k + 1], r)[1:])
        return Route(
            robot,
            tuple(int(layer.comp_cell[u]) for u in comps),
            regions,
            (box, *exits[:-1]),
            exits,
            points,
            np.concatenate(path),
        )

    # -- checks and messages -----------------------------------------------------------------

    def _check_adjacent(self, robot: int, layer: _Layer, cells: list[int]) -> None:
        for a, b in pairwise(cells):
            if not layer.graph.has_edge(a, b):
                raise RealisabilityError(
                    robot,
                    a,
                    f"cells {a} and {b} are not joined in the graph (no admissible "
                    "intersection with a free overlap, or one is swallowed); Lemma 1 (1)",
                )

    def _explain_failure(
        self,
        robot: int,
        layer: _Layer,
        point: NDArray[np.float64],
        s_comps: list[int],
        excl: set[int],
    ) -> None:
        note = f" (excluding cells {sorted(excl)})" if excl else ""
        live_s = [u for u in s_comps if layer.comp_cell[u] not in excl]
        if not s_comps:
            raise RealisabilityError(robot, None, self._start_reason(robot, point))
        if not live_s:
            cells = sorted({int(layer.comp_cell[u]) for u in s_comps})
            raise RealisabilityError(
                robot, None, f"every cell holding the start, {cells}, is excluded{note}"
            )
        goals = [v for v in layer.goal_comps[robot] if layer.comp_cell[v] not in excl]
        if not goals:
            what = "is excluded" if layer.goal_comps[robot] else "does not exist"
            raise RealisabilityError(
                robot,
                None,
                "every free cell part meeting the goal region "
                f"in an overlap at least {self.min_width:g} m wide {what}"
                f"{note}",
            )
        g = nx.restricted_view(layer.graph, excl, [])
        src = sorted({int(layer.comp_cell[u]) for u in live_s})
        dst = sorted({int(layer.comp_cell[v]) for v in goals})
        dist, paths = nx.multi_source_dijkstra(g, set(src), weight="weight")
        reached = sorted((dist[c], c) for c in dst if c in paths)
        if not reached:
            raise RealisabilityError(
                robot,
                None,
                f"no path in G-bar from the start cells {src} to the goal cells "
                f"{dst}{note}; Lemma 1 (1)",
            )
        path = paths[reached[0][1]]
        self.route_through(robot, path, start=point)  # raises at the failing cell
        raise RealisabilityError(robot, path[-1], "no route passes Lemma 1" + note)

    def _start_reason(self, robot: int, point: ArrayLike, cell: int | None = None) -> str:
        p = tuple(float(x) for x in np.asarray(point))
        if cell is not None:
            return f"the start {p} is not in a free part of this cell"
        return (
            f"the start {p} is in no cell's free part: it is closer than the clearance "
            f"{self._clearance[robot]:g} m to an obstacle or the boundary"
        )

    def _side_reason(self, cells: list[int], k: int, other: int) -> str:
        side = "previous" if other < k else "next"
        return (
            f"its region does not meet the overlap with the {side} cell {cells[other]} "
            f"in a part at least {self.min_width:g} m wide (a wall splits the cell?); "
            "Lemma 1 (ii)"
        )

    def _chain_reason(self, cells: list[int], k: int) -> str:
        came = f"entered from cell {cells[k - 1]}" if k else "holding the start"
        return (
            f"its free subregion {came} does not meet a free subregion of the next cell "
            f"{cells[k + 1]} in an overlap at least {self.min_width:g} m wide (a wall "
            "splits it?); Lemma 1 (ii)"
        )

    def _check_robot(self, robot: object) -> int:
        n = self.scenario.n_robots
        if (
            isinstance(robot, bool)
            or not isinstance(robot, (int, np.integer))
            or not 0 <= robot < n
        ):
            raise ValueError(f"RouteGraph: robot must be an index in [0, {n}), got {robot!r}")
        return int(robot)

    def _check_cell(self, cell: object, name: str) -> int:
        m = self.covering.m
        if isinstance(cell, bool) or not isinstance(cell, (int, np.integer)) or not 0 <= cell < m:
            raise ValueError(f"RouteGraph: {name} must hold cell ids in [0, {m}), got {cell!r}")
        return int(cell)


# -- geometry helpers --------------------------------------------------------------------------


def _key(u: int, v: int) -> tuple[int, int]:
    return (u, v) if u < v else (v, u)


def _open(geoms: NDArray[np.object_], r: float) -> NDArray[np.object_]:
    """Morphological opening by a square of half-side ``r`` (mitre buffers), within ``geoms``."""
    if r <= _SLACK:
        return geoms
    d = r - _SLACK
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


def _thick_array(geoms: NDArray[np.object_], r: float) -> NDArray[np.bool_]:
    """Whether each geometry holds a square of side ``2 r`` (and has positive area)."""
    ok = shapely.area(geoms) > MIN_AREA
    if r > _SLACK:
        ok &= ~shapely.is_empty(shapely.buffer(geoms, -(r - _SLACK), join_style="mitre"))
    return ok


def _thick(geom: BaseGeometry, r: float) -> bool:
    return bool(_thick_array(np.array([geom], dtype=object), r)[0])


def _n_parts(geoms: NDArray[np.object_]) -> NDArray[np.int64]:
    """Number of polygon pieces of positive area in each geometry."""
    parts, idx = shapely.get_parts(geoms, return_index=True)
    keep = (shapely.get_type_id(parts) == 3) & (shapely.area(parts) > MIN_AREA)
    return np.bincount(idx[keep], minlength=len(geoms))


def _target(geom: BaseGeometry, r: float) -> tuple[BaseGeometry, NDArray[np.float64]]:
    """Where a waypoint in ``geom`` may go, and its representative point ``(2,)`` [m].

    The largest piece of ``geom``, eroded by ``r`` or by half its inscribed radius
    if that is more (so a waypoint keeps off the overlap's edges, which are often
    the grown obstacles' edges); the point is the piece's centroid, or the
    nearest point of that set.
    """
    piece = max((p for p in shapely.get_parts(geom) if p.area > 0), key=lambda p: p.area)
    margin = max(r, 0.5 * shapely.maximum_inscribed_circle(piece).length) - _SLACK
    inner = piece.buffer(-margin, join_style="mitre") if margin > 0 else piece
    if inner.is_empty:
        inner = piece
    c = piece.centroid
    p = c if inner.covers(c) else nearest_points(inner, c)[0]
    return inner, np.array([p.x, p.y])


def _straighten(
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


def _region_path(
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
    for shrink in (r - _SLACK, 0.0):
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


def _check_length(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)):
        raise ValueError(f"RouteGraph: {name} must be a number [m], got {value!r}")
    if not (math.isfinite(value) and value >= 0):
        raise ValueError(f"RouteGraph: {name} must be finite and >= 0 [m], got {value!r}")
    return float(value)


def _check_point(point: ArrayLike) -> NDArray[np.float64]:
    p = np.asarray(point, dtype=np.float64)
    if p.shape != (2,) or not np.all(np.isfinite(p)):
        raise ValueError(f"RouteGraph.route: start must be a finite (x, y), got {point!r}")
    return p


def _resolve_clearance(
    scenario: Scenario, clearance: float | Mapping[int, float] | None, eps: float
) -> list[float]:
    out = [float(r.radius) + eps for r in scenario.robots]
    if clearance is None:
        return out
    if isinstance(clearance, Mapping):
        for robot, value in clearance.items():
            ok = isinstance(robot, (int, np.integer)) and not isinstance(robot, bool)
            if not ok or not 0 <= robot < len(out):
                raise ValueError(
                    f"RouteGraph: clearance keys must be robot indices in [0, {len(out)}), "
                    f"got {robot!r}"
                )
            out[int(robot)] = _check_length(f"clearance[{robot}]", value)
        return out
    return [_check_length("clearance", clearance)] * len(out)

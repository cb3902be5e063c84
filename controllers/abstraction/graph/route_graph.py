"""Alg. 2's graph over a covering, G-bar per robot, and the Lemma 1 routes: the one entry point.

:class:`RouteGraph` validates its arguments, builds one :class:`.layer.Layer` per
distinct clearance on first use and answers the route queries from it:

* :meth:`RouteGraph.route`: the shortest route that passes Lemma 1
  (:mod:`.path`, in the crossing digraph of :mod:`.crossings`);
* :meth:`RouteGraph.route_through`: the route along given cells
  (:func:`.lemma1.chain_components`);
* :meth:`RouteGraph.check_realisable`: Lemma 1 for a route (:func:`.lemma1.check_route`).

Re-routing: ``exclude`` hides cells with ``networkx.restricted_view`` on the
cached crossing graph; ``start`` routes from another point. When no route
exists, the error (:mod:`.diagnosis`) names the cell where the shortest path of
G-bar fails Lemma 1, or says that the start or the goal lies in no free cell,
or that no path of G-bar joins them.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Iterable, Mapping, Sequence
from typing import TYPE_CHECKING

import networkx as nx
import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray
from shapely.geometry import Polygon
from shapely.geometry.base import BaseGeometry

from controllers.abstraction.covering import Covering
from controllers.abstraction.graph.crossings import goal_overlaps
from controllers.abstraction.graph.diagnosis import no_route_error
from controllers.abstraction.graph.free_space import components_at
from controllers.abstraction.graph.layer import Layer, build_layer
from controllers.abstraction.graph.lemma1 import (
    chain_components,
    check_adjacent,
    check_route,
)
from controllers.abstraction.graph.path import make_route, shortest_components
from controllers.abstraction.graph.route import Route
from controllers.errors import RealisabilityError

if TYPE_CHECKING:
    from zonoenv.scenario import Scenario

ROUTE_CACHE = 64
"""How many :meth:`RouteGraph.route` answers are kept (least recently used first out).
A route depends only on the query (robot, excluded cells, exact start point, exact goal
geometry) and on the layers, which never change once built; a robot that turns in place
in a refuge asks for the same way back every step (:mod:`controllers.arrival`)."""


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
        self._layers: dict[float, Layer] = {}
        self._extended: dict[int, nx.Graph] = {}
        self._routes: OrderedDict[tuple, Route | RealisabilityError] = OrderedDict()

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
        return [layer.components[k] for k in layer.cell_components[self._check_cell(cell, "cell")]]

    def swallowed(self, robot: int = 0) -> tuple[int, ...]:
        """Cells with no free part at ``robot``'s clearance, which are not graph nodes."""
        layer = self._layer(self.clearance_of(robot))
        return tuple(i for i, ids in enumerate(layer.cell_components) if not ids)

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
            for u in layer.start_components[robot]:
                i = int(layer.component_cell[u])
                box = shapely.box(*(start - self.eps), *(start + self.eps))
                w = float(np.linalg.norm(self.covering.centers[i] - start))
                g.add_edge(s, i, overlap=box.intersection(layer.components[u]), weight=w)
            for v, (geom, point) in layer.goals[robot].items():
                i = int(layer.component_cell[v])
                w = float(np.linalg.norm(self.covering.centers[i] - point))
                g.add_edge(i, t, overlap=geom, weight=w)
            self._extended[robot] = g
        return self._extended[robot]

    def route(
        self,
        robot: int,
        exclude: Iterable[int] = (),
        *,
        start: ArrayLike | None = None,
        goal: BaseGeometry | None = None,
    ) -> Route:
        """The shortest route of ``robot`` to its goal that passes Lemma 1.

        Args:
            robot: index in ``scenario.robots``.
            exclude: cell ids the route must not use (hidden with
                ``networkx.restricted_view``, no copy).
            start: ``(2,)`` [m] start point instead of the robot's (e.g. its position
                when re-routing); this costs one copy of the crossing graph.
            goal: a region (shapely polygon) to go to instead of the robot's goal
                region (e.g. a refuge); the free geometry is reused, only the goal's
                overlaps are computed, and the crossing graph is copied once.

        Raises:
            RealisabilityError: if no route exists; it names the robot and the cell
                where the shortest path of G-bar fails Lemma 1, or the regions if the
                start or goal lies in no free cell or no path of G-bar joins them.
        """
        robot = self._check_robot(robot)
        excluded = {self._check_cell(c, "exclude") for c in exclude}
        # the answer depends only on these (the layers are built once and never change):
        # the exact start coordinates and the goal's exact geometry (WKB)
        key = (
            robot,
            tuple(sorted(excluded)),
            None if start is None else _check_point(start).tobytes(),
            None if goal is None else shapely.to_wkb(goal),
        )
        got = self._routes.get(key)
        if got is not None:
            self._routes.move_to_end(key)
            if isinstance(got, Route):
                return got
            raise got.with_traceback(None)  # the same error as before
        try:
            got = self._route(robot, excluded, start, goal)
        except RealisabilityError as err:
            got = err
        self._routes[key] = got
        if len(self._routes) > ROUTE_CACHE:
            self._routes.popitem(last=False)
        if isinstance(got, Route):
            return got
        raise got

    def _route(
        self,
        robot: int,
        excluded: set[int],
        start: ArrayLike | None,
        goal: BaseGeometry | None,
    ) -> Route:
        """:meth:`route` without its cache (arguments checked)."""
        layer = self._layer(self._clearance[robot])
        point, start_components = self._start(robot, layer, start)
        hidden_cells = np.zeros(self.covering.m, dtype=bool)
        hidden_cells[list(excluded)] = True
        goals = None if goal is None else goal_overlaps(layer.components, goal, self.min_width / 2)
        components = shortest_components(
            robot, layer, point, None if start is None else start_components, hidden_cells, goals
        )
        if components is None:
            raise no_route_error(
                robot, layer, point, start_components, excluded, self.min_width, goals
            )
        route = make_route(robot, layer, components, point, self.eps, self.min_width, goals)
        if goal is None:
            self.check_realisable(route)
        else:
            check_route(route, layer, self.covering.polygons, goal, self.min_width)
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
        check_adjacent(robot, layer, cells)
        point, start_components = self._start(robot, layer, start)
        components = chain_components(robot, layer, cells, point, start_components, self.min_width)
        return make_route(robot, layer, components, point, self.eps, self.min_width)

    def check_realisable(self, route: Route) -> None:
        """Lemma 1 for ``route``, on the route's own regions (:func:`.lemma1.check_route`).

        Raises:
            RealisabilityError: naming the robot and the first cell that fails.
        """
        robot = self._check_robot(route.robot)
        for c in route.cells:
            self._check_cell(c, "route.cells")
        goal = self.scenario.robots[robot].goal.polygon
        layer = self._layer(self._clearance[robot])
        check_route(route, layer, self.covering.polygons, goal, self.min_width)

    @staticmethod
    def shared_cells(routes: Iterable[Route] | Mapping[int, Route]) -> dict[int, tuple[int, ...]]:
        """The joint vertices: ``{cell: robots}`` for each cell on two or more robots' routes."""
        items = routes.values() if isinstance(routes, Mapping) else routes
        users: dict[int, set[int]] = {}
        for route in items:
            for cell in route.cells:
                users.setdefault(cell, set()).add(route.robot)
        return {c: tuple(sorted(rs)) for c, rs in sorted(users.items()) if len(rs) > 1}

    # -- internals -------------------------------------------------------------------------

    def _layer(self, clearance: float) -> Layer:
        """The layer at ``clearance`` [m], built on first use for every robot that has it."""
        if clearance not in self._layers:
            robots = [i for i, ci in enumerate(self._clearance) if ci == clearance]
            self._layers[clearance] = build_layer(
                self.scenario,
                self.covering,
                self._cells,
                clearance,
                robots,
                min_width=self.min_width,
                hop_cost=self.hop_cost,
            )
        return self._layers[clearance]

    def _start(
        self, robot: int, layer: Layer, start: ArrayLike | None
    ) -> tuple[NDArray[np.float64], list[int]]:
        """The start point ``(2,)`` [m] (the robot's, or ``start``) and its components."""
        if start is None:
            point = np.asarray(self.scenario.robots[robot].start[:2], dtype=np.float64)
            return point, layer.start_components[robot]
        point = _check_point(start)
        return point, components_at(layer.components, point)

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

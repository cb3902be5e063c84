"""Scenarios and independent checks shared by the route-graph tests.

The checks rebuild the geometry here with shapely (grown obstacles, a band
around the workspace), not with the package's own helpers.
"""

from __future__ import annotations

import numpy as np
import shapely
from shapely.geometry import Point

from controllers.abstraction.covering import cover_scenario
from controllers.abstraction.graph import Route, RouteGraph
from zonoenv.scenario import AbstractionParams, Region, RobotSpec, Scenario, load
from zonoenv.scenarios import random_scenario

NAMES = ["paper", "scots_vehicle", "corridor_swap", "crossing", "circle_swap"]
RANDOM_SEEDS = [0, 1, 2]
CUSTOM = ["wall", "wall_along"]
KEYS = NAMES + RANDOM_SEEDS + CUSTOM
_CACHE: dict[object, tuple[Scenario, RouteGraph]] = {}


def graph_of(key: object) -> tuple[Scenario, RouteGraph]:
    if key not in _CACHE:
        if key == "wall":
            scenario = wall_scenario()
        elif key == "wall_along":
            scenario = wall_along_scenario()
        elif isinstance(key, str):
            scenario = load(key)
        else:
            scenario = random_scenario(10, 8, seed=key)
        _CACHE[key] = scenario, RouteGraph(scenario, cover_scenario(scenario))
    return _CACHE[key]


def blocked_set(scenario: Scenario, clearance: float):
    """Everything a robot centre must avoid: the obstacles grown by ``clearance`` (Euclidean:
    points closer than it) and a band around the workspace. The code grows obstacles with
    cut mitre corners, which contain this growth; so what it calls free is free here."""
    (x0, x1), (y0, y1) = scenario.bounds
    outside = shapely.box(x0 - 5, y0 - 5, x1 + 5, y1 + 5).difference(
        scenario.workspace.buffer(-clearance, join_style="mitre")
    )
    if scenario.obstacle_union.is_empty:
        return outside
    return outside.union(scenario.obstacle_union.buffer(clearance, quad_segs=64))


def pieces(geom) -> int:
    return sum(1 for p in shapely.get_parts(geom) if p.geom_type == "Polygon" and p.area > 1e-9)


def wall_scenario() -> Scenario:
    """6 x 4 m, a 3 x 2 lattice of 2 m cells; a wall cuts the bottom middle cell (id 1) in two."""
    return Scenario(
        name="wall",
        tau=0.3,
        max_time=60.0,
        sensing_radius=1.0,
        bounds=((0.0, 6.0), (0.0, 4.0)),
        obstacles=(Region.box(2.9, 3.1, 0.0, 3.0),),
        robots=(RobotSpec(start=(1.0, 1.0, 0.0), goal=Region.box(4.6, 5.4, 0.6, 1.4)),),
        abstraction=AbstractionParams(zonotopes=6),
    )


def wall_along_scenario() -> Scenario:
    """8 x 4 m, 2 x 2 cells of 4 x 2 m, eps 0.5: a wall runs along the 2 m wide x-overlap."""
    return Scenario(
        name="wall_along",
        tau=0.3,
        max_time=60.0,
        sensing_radius=1.0,
        bounds=((0.0, 8.0), (0.0, 4.0)),
        obstacles=(Region.box(3.95, 4.05, 0.0, 4.0),),
        robots=(
            RobotSpec(start=(1.0, 1.0, 0.0), goal=Region.box(1.5, 2.5, 2.5, 3.5)),
            RobotSpec(start=(6.0, 1.0, 0.0), goal=Region.box(6.5, 7.5, 2.5, 3.5)),
        ),
        abstraction=AbstractionParams(eps=0.5, zonotopes=4),
    )


def check_route(scenario: Scenario, rg: RouteGraph, route: Route) -> None:
    robot = route.robot
    g = rg.graph_for(robot)
    assert all(g.has_edge(a, b) for a, b in zip(route.cells, route.cells[1:], strict=False))
    assert all(a != b for a, b in zip(route.cells, route.cells[1:], strict=False))
    spec = scenario.robots[robot]
    assert route.regions[0].buffer(1e-9).covers(Point(spec.start[:2]))
    np.testing.assert_allclose(route.waypoints[0], spec.start[:2])
    goal = spec.goal.polygon
    assert route.exits[-1].area > 0
    assert route.exits[-1].difference(goal.buffer(1e-9)).area < 1e-9
    assert goal.covers(Point(route.waypoints[-1]))
    free = scenario.free_space(rg.clearance_of(robot))  # round growth, a superset of ours
    for k, region in enumerate(route.regions):
        assert region.geom_type == "Polygon"  # connected
        assert region.difference(rg.covering.polygons[route.cells[k]].buffer(1e-9)).area < 1e-9
        assert region.difference(free.buffer(1e-7)).area < 1e-9
        assert region.buffer(1e-7).covers(route.exits[k])
        assert route.exits[k].buffer(1e-7).covers(Point(route.waypoints[k + 1]))
        if k:
            assert route.entries[k] is route.exits[k - 1]
    assert shapely.LineString(route.path).difference(free.buffer(1e-6)).length < 1e-6
    rg.check_realisable(route)

"""Alg. 2, G-bar, Lemma 1 and the routes, rechecked with geometry built independently here."""

from __future__ import annotations

import time

import numpy as np
import pytest
import shapely
from shapely.geometry import MultiPolygon, Point

import controllers.errors
from controllers.abstraction.covering import cover, cover_scenario
from controllers.abstraction.errors import ControllerError, RealisabilityError
from controllers.abstraction.graph import Route, RouteGraph
from zonoenv.scenario import AbstractionParams, Region, RobotSpec, Scenario, load
from zonoenv.scenarios import random_scenario

NAMES = ["paper", "scots_vehicle", "corridor_swap", "crossing", "circle_swap"]
RANDOM_SEEDS = [0, 1, 2]
CUSTOM = ["wall", "wall_along"]
_CACHE: dict[object, tuple[Scenario, RouteGraph]] = {}


def _graph(key: object) -> tuple[Scenario, RouteGraph]:
    if key not in _CACHE:
        if key == "wall":
            scenario = _wall_scenario()
        elif key == "wall_along":
            scenario = _wall_along_scenario()
        elif isinstance(key, str):
            scenario = load(key)
        else:
            scenario = random_scenario(10, 8, seed=key)
        _CACHE[key] = scenario, RouteGraph(scenario, cover_scenario(scenario))
    return _CACHE[key]


def _blocked(scenario: Scenario, clearance: float):
    """Everything a robot centre must avoid: grown obstacles and a band around the workspace."""
    (x0, x1), (y0, y1) = scenario.bounds
    outside = shapely.box(x0 - 5, y0 - 5, x1 + 5, y1 + 5).difference(
        scenario.workspace.buffer(-clearance, join_style="mitre")
    )
    if scenario.obstacle_union.is_empty:
        return outside
    return outside.union(scenario.obstacle_union.buffer(clearance, join_style="mitre"))


def _pieces(geom) -> int:
    return sum(1 for p in shapely.get_parts(geom) if p.geom_type == "Polygon" and p.area > 1e-9)


def _wall_scenario() -> Scenario:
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


def _wall_along_scenario() -> Scenario:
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


# -- Alg. 2 -------------------------------------------------------------------------------


@pytest.mark.parametrize("key", NAMES + RANDOM_SEEDS + CUSTOM)
def test_every_edge_is_admissible_with_a_free_overlap(key):
    scenario, rg = _graph(key)
    clearance = rg.clearance_of(0)
    blocked = _blocked(scenario, clearance)
    cells = rg.covering.polygons
    assert rg.graph.number_of_edges() > 0
    for i, j, data in rg.graph.edges(data=True):
        psi = cells[i].intersection(cells[j])
        assert psi.area > 0
        rest = cells[i].union(cells[j]).difference(psi.intersection(blocked))
        assert _pieces(rest) == 1, (i, j)  # (Zbar_i ∪ Zbar_j) \ (Psi ∩ O) is connected
        free = psi.difference(blocked)
        overlap = data["overlap"]
        assert free.area > 0 and overlap.area > 0
        assert overlap.difference(free.buffer(1e-7)).area < 1e-9  # I_ij ⊂ Psi \ O
        assert not overlap.buffer(-rg.min_width / 2 + 1e-6, join_style="mitre").is_empty
        assert data["weight"] > 0


@pytest.mark.parametrize("key", NAMES + RANDOM_SEEDS + CUSTOM)
def test_swallowed_cells_are_not_nodes(key):
    scenario, rg = _graph(key)
    blocked = _blocked(scenario, rg.clearance_of(0))
    swallowed = set(rg.swallowed())
    for i, cell in enumerate(rg.covering.polygons):
        if blocked.covers(cell):
            assert i in swallowed
    assert swallowed.isdisjoint(rg.graph.nodes)
    assert set(rg.graph.nodes) | swallowed == set(range(rg.covering.m))
    for i, j in rg.graph.edges:
        assert i not in swallowed and j not in swallowed
    for i in rg.graph.nodes:
        assert cell_free_area(rg, blocked, i) > 0


def cell_free_area(rg: RouteGraph, blocked, i: int) -> float:
    return rg.covering.polygons[i].difference(blocked).area


def test_paper_graph_has_the_gaps():
    _, rg = _graph("paper")
    swallowed = set(rg.swallowed())
    assert {18, 42} <= swallowed  # inside O1 and O2: x in [4, 6], y in [2.5, 3.75] / [6.25, 7.5]
    assert rg.graph.has_edge(25, 26) and rg.graph.has_edge(26, 27)  # through the middle gap


def test_a_wall_along_the_overlap_makes_it_inadmissible():
    scenario, rg = _graph("wall_along")
    assert rg.covering.lattice == (2, 2)
    cells = rg.covering.polygons
    psi = cells[0].intersection(cells[1])  # x in [3, 5]
    free = psi.difference(_blocked(scenario, rg.clearance_of(0)))
    assert _pieces(free) == 2 and free.area > 0.5  # thick free strips on both sides of the wall
    assert not rg.graph.has_edge(0, 1) and not rg.graph.has_edge(2, 3)
    assert rg.graph.has_edge(0, 2) and rg.graph.has_edge(1, 3)
    for robot in (0, 1):
        side = rg.route(robot)
        assert all(p[0] < 4 for p in side.path) if robot == 0 else all(p[0] > 4 for p in side.path)


def test_extended_graph_joins_start_and_goal():
    scenario, rg = _graph("paper")
    blocked = _blocked(scenario, rg.clearance_of(1))
    g = rg.extended(1)
    s, t = ("start", 1), ("goal", 1)
    start = Point(scenario.robots[1].start[:2])
    goal = scenario.robots[1].goal.polygon
    starts = set(g.neighbors(s))
    goals = set(g.neighbors(t))
    assert starts and goals
    for i in starts:
        assert rg.covering.polygons[i].difference(blocked).covers(start)
    for i in goals:
        assert rg.covering.polygons[i].difference(blocked).intersection(goal).area > 0
    assert set(rg.graph.nodes) < set(g.nodes)  # the graph itself is unchanged
    assert s not in rg.graph


# -- routes ------------------------------------------------------------------------------


def _check_route(scenario: Scenario, rg: RouteGraph, route: Route) -> None:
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


@pytest.mark.parametrize("key", NAMES + RANDOM_SEEDS + CUSTOM)
def test_every_robot_gets_a_route_that_passes_lemma_1(key):
    scenario, rg = _graph(key)
    for robot in range(scenario.n_robots):
        _check_route(scenario, rg, rg.route(robot))


def test_routes_are_deterministic():
    scenario = load("crossing")
    a = RouteGraph(scenario, cover_scenario(scenario))
    b = RouteGraph(scenario, cover_scenario(scenario))
    for robot in range(scenario.n_robots):
        ra, rb = a.route(robot), b.route(robot)
        assert ra.cells == rb.cells
        np.testing.assert_array_equal(ra.waypoints, rb.waypoints)


def test_paper_routes_share_the_middle_gap():
    _, rg = _graph("paper")
    routes = [rg.route(r) for r in range(3)]
    gap = shapely.box(4.0, 4.0, 6.0, 6.0)
    for route in routes:
        assert shapely.LineString(route.path).intersects(gap)
    shared = rg.shared_cells(routes)
    assert shared
    assert any(
        robots == (0, 1, 2) and gap.intersects(rg.covering.polygons[c])
        for c, robots in shared.items()
    )


def test_scots_vehicle_routes_through_the_maze():
    scenario, rg = _graph("scots_vehicle")
    route = rg.route(0)
    _check_route(scenario, rg, route)
    assert len(route.cells) > 40
    # thin walls split cells; the route uses one part of such a cell, and some cell twice
    assert any(len(rg.free_parts(c)) > 1 for c in route.cells)
    assert len(set(route.cells)) < len(route.cells)


def test_paper_offline_graph_and_routes_are_fast():
    scenario = load("paper")
    t0 = time.perf_counter()
    rg = RouteGraph(scenario, cover_scenario(scenario))
    for robot in range(3):
        rg.route(robot)
    assert time.perf_counter() - t0 < 1.0


# -- Lemma 1 -----------------------------------------------------------------------------


def test_a_route_through_a_cell_cut_by_a_wall_fails_lemma_1():
    scenario = _wall_scenario()
    rg = RouteGraph(scenario, cover_scenario(scenario))
    assert rg.covering.lattice == (3, 2)
    parts = rg.free_parts(1)
    assert len(parts) == 2  # left and right of the wall
    assert rg.graph.has_edge(0, 1) and rg.graph.has_edge(1, 2)  # Alg. 2 alone allows 0-1-2
    with pytest.raises(RealisabilityError) as info:
        rg.route_through(0, [0, 1, 2])
    assert info.value.robot == 0 and info.value.cell == 1
    assert "robot 0" in str(info.value) and "cell 1" in str(info.value)
    good = rg.route(0)  # over the wall's top, through cell 4
    _check_route(scenario, rg, good)
    assert 4 in good.cells
    # the same cells by hand: the whole free part of cell 1 is not connected ...
    legs = [rg.free_parts(0)[0], MultiPolygon(parts), rg.free_parts(2)[0]]
    fake = Route(0, (0, 1, 2), tuple(legs), tuple(legs), tuple(legs), np.zeros((4, 2)) + 1.0)
    with pytest.raises(RealisabilityError, match="not one connected") as info:
        rg.check_realisable(fake)
    assert info.value.cell == 1
    # ... and either half of it misses one neighbour
    for half in parts:
        legs[1] = half
        fake = Route(0, (0, 1, 2), tuple(legs), tuple(legs), tuple(legs), np.ones((4, 2)))
        with pytest.raises(RealisabilityError) as info:
            rg.check_realisable(fake)
        assert info.value.cell == 1


def test_non_adjacent_cells_fail_lemma_1():
    _, rg = _graph("paper")
    route = rg.route(0)
    with pytest.raises(RealisabilityError, match="not joined") as info:
        rg.route_through(0, [route.cells[0], route.cells[0] + 3])
    assert info.value.cell == route.cells[0]


def test_exclude_forces_a_different_route():
    scenario, rg = _graph("paper")
    nodes, edges = rg.graph.number_of_nodes(), rg.graph.number_of_edges()
    route = rg.route(0)
    banned = route.cells[len(route.cells) // 2]
    detour = rg.route(0, exclude=[banned])
    assert banned not in detour.cells
    _check_route(scenario, rg, detour)
    assert rg.route(0).cells == route.cells  # nothing was removed for good
    assert (rg.graph.number_of_nodes(), rg.graph.number_of_edges()) == (nodes, edges)


def test_excluding_every_way_raises():
    _, rg = _graph("paper")
    wall_column = [i for i in range(64) if i % 8 == 2]  # x in [4, 6]: the only gap is here
    with pytest.raises(RealisabilityError, match="no path in G-bar") as info:
        rg.route(0, exclude=wall_column)
    assert info.value.robot == 0
    start_cells = list(rg.extended(0).neighbors(("start", 0)))
    with pytest.raises(RealisabilityError, match="excluded"):
        rg.route(0, exclude=start_cells)


def test_excluding_the_way_over_the_wall_names_the_cut_cell():
    scenario = _wall_scenario()
    rg = RouteGraph(scenario, cover_scenario(scenario))
    with pytest.raises(RealisabilityError) as info:
        rg.route(0, exclude=[4])  # G-bar's shortest path is then 0-1-2, cut at cell 1
    assert (info.value.robot, info.value.cell) == (0, 1)


def test_start_too_close_to_a_wall_is_not_realisable():
    scenario = load("paper")
    rg = RouteGraph(scenario, cover_scenario(scenario), clearance=1.5)
    with pytest.raises(RealisabilityError, match="start") as info:
        rg.route(0)  # (1, 2) is 1 m from the boundary
    assert info.value.robot == 0 and info.value.cell is None
    assert isinstance(info.value, ControllerError) and isinstance(info.value, ValueError)
    assert isinstance(info.value, controllers.errors.ControllerError)  # one base class


def test_route_from_another_start():
    _, rg = _graph("paper")
    route = rg.route(0)
    here = route.waypoints[4]
    rerouted = rg.route(0, start=here)
    np.testing.assert_allclose(rerouted.waypoints[0], here)
    assert rerouted.regions[0].buffer(1e-9).covers(Point(here))
    rg.check_realisable(rerouted)
    assert rerouted.length < route.length


# -- clearance, joint vertices, bad input ------------------------------------------------------


def test_clearance_per_robot():
    scenario = load("paper")
    rg = RouteGraph(scenario, cover_scenario(scenario), clearance={0: 0.6})
    assert rg.clearance_of(0) == 0.6 and rg.clearance_of(1) == pytest.approx(0.3)
    assert rg.graph_for(1) is rg.graph_for(2) is rg.graph  # one computation per clearance
    assert rg.graph_for(0) is not rg.graph
    area = [sum(p.area for c in range(64) for p in rg.free_parts(c, robot)) for robot in (0, 1)]
    assert area[0] < area[1] - 5.0  # [m^2] obstacles grown by 0.6 m instead of 0.3 m
    for robot in range(3):
        _check_route(scenario, rg, rg.route(robot))
    wide = rg.route(0)
    free = scenario.free_space(0.6)
    assert shapely.LineString(wide.path).difference(free.buffer(1e-6)).length < 1e-6


def test_mixed_radii():
    base = load("paper")
    robots = tuple(
        RobotSpec(r.start, r.goal, r.start_time, radius=rad)
        for r, rad in zip(base.robots, (0.1, 0.25, 0.1), strict=True)
    )
    scenario = base.replace(robots=robots)
    rg = RouteGraph(scenario, cover_scenario(scenario))
    assert rg.clearance_of(1) == pytest.approx(0.45)
    for robot in range(3):
        _check_route(scenario, rg, rg.route(robot))


def test_shared_cells_are_the_joint_vertices():
    wp = np.zeros((3, 2))
    poly = shapely.box(0, 0, 1, 1)
    two = (poly, poly)
    a = Route(0, (1, 2), two, two, two, wp)
    b = Route(1, (2, 3), two, two, two, wp)
    c = Route(2, (5, 2), two, two, two, wp)
    assert RouteGraph.shared_cells([a, b, c]) == {2: (0, 1, 2)}
    assert RouteGraph.shared_cells({0: a, 1: b}) == {2: (0, 1)}
    assert RouteGraph.shared_cells([a]) == {}


@pytest.mark.parametrize(
    ("call", "word"),
    [
        (lambda rg: rg.route(3), "robot"),
        (lambda rg: rg.route(-1), "robot"),
        (lambda rg: rg.route(0, exclude=[64]), "exclude"),
        (lambda rg: rg.route(0, start=(1.0, float("nan"))), "start"),
        (lambda rg: rg.route_through(0, []), "cells"),
        (lambda rg: rg.extended(True), "robot"),
    ],
)
def test_bad_input_names_the_argument(call, word):
    _, rg = _graph("paper")
    with pytest.raises(ValueError, match=word):
        call(rg)


def test_bad_constructor_arguments():
    scenario = load("paper")
    covering = cover_scenario(scenario)
    with pytest.raises(ValueError, match="clearance"):
        RouteGraph(scenario, covering, clearance=-0.1)
    with pytest.raises(ValueError, match="clearance keys"):
        RouteGraph(scenario, covering, clearance={7: 0.2})
    with pytest.raises(ValueError, match="min_width"):
        RouteGraph(scenario, covering, min_width=float("inf"))
    with pytest.raises(ValueError, match=r"covering\.bounds"):
        RouteGraph(scenario, cover(((0.0, 10.0), (0.0, 10.0)), 64, 0.2))
    with pytest.raises(ValueError, match="waypoints"):
        Route(0, (1,), (shapely.box(0, 0, 1, 1),) * 1, (None,), (None,), np.zeros((3, 2)))

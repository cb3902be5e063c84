"""The shortest routes: Lemma 1 passed, deterministic, through the gaps; waypoints and path."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import shapely
from shapely.geometry import Point

from controllers.abstraction.covering import cover_scenario
from controllers.abstraction.graph import RouteGraph
from controllers.abstraction.graph.path import region_path, straighten
from zonoenv.scenario import Region, load

from .scenes import KEYS, check_route, graph_of


@pytest.mark.parametrize("key", KEYS)
def test_every_robot_gets_a_route_that_passes_lemma_1(key):
    scenario, rg = graph_of(key)
    for robot in range(scenario.n_robots):
        check_route(scenario, rg, rg.route(robot))


def test_routes_are_deterministic():
    scenario = load("crossing")
    a = RouteGraph(scenario, cover_scenario(scenario))
    b = RouteGraph(scenario, cover_scenario(scenario))
    for robot in range(scenario.n_robots):
        ra, rb = a.route(robot), b.route(robot)
        assert ra.cells == rb.cells
        np.testing.assert_array_equal(ra.waypoints, rb.waypoints)


def test_paper_routes_share_the_middle_gap():
    _, rg = graph_of("paper")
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
    scenario, rg = graph_of("scots_vehicle")
    route = rg.route(0)
    check_route(scenario, rg, route)
    assert len(route.cells) > 40
    # thin walls split cells; the route uses one part of such a cell, and some cell twice
    assert any(len(rg.free_parts(c)) > 1 for c in route.cells)
    assert len(set(route.cells)) < len(route.cells)


def test_exclude_forces_a_different_route():
    scenario, rg = graph_of("paper")
    nodes, edges = rg.graph.number_of_nodes(), rg.graph.number_of_edges()
    route = rg.route(0)
    banned = route.cells[len(route.cells) // 2]
    detour = rg.route(0, exclude=[banned])
    assert banned not in detour.cells
    check_route(scenario, rg, detour)
    assert rg.route(0).cells == route.cells  # nothing was removed for good
    assert (rg.graph.number_of_nodes(), rg.graph.number_of_edges()) == (nodes, edges)


def test_route_from_another_start():
    _, rg = graph_of("paper")
    route = rg.route(0)
    here = route.waypoints[4]
    rerouted = rg.route(0, start=here)
    np.testing.assert_allclose(rerouted.waypoints[0], here)
    assert rerouted.regions[0].buffer(1e-9).covers(Point(here))
    rg.check_realisable(rerouted)
    assert rerouted.length < route.length


def test_straighten_puts_a_waypoint_on_the_chord_or_nearest_it():
    points = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 0.0]])
    wide = shapely.box(0.5, -1.0, 1.5, 2.0)  # the chord y = 0 crosses it: its middle
    np.testing.assert_allclose(straighten(points, [wide])[1], [1.0, 0.0], atol=1e-9)
    high = shapely.box(0.8, 0.5, 1.2, 1.5)  # above the chord: onto its bottom edge
    moved = straighten(points, [high])
    assert moved[1, 1] == pytest.approx(0.5) and 0.8 <= moved[1, 0] <= 1.2
    np.testing.assert_array_equal(moved[[0, 2]], points[[0, 2]])


def test_region_path_goes_around_a_wall_inside_the_region():
    u_shape = shapely.box(0, 0, 3, 3).difference(shapely.box(1, 0, 2, 2))
    a, b, r = np.array([0.5, 0.5]), np.array([2.5, 0.5]), 0.1
    path = region_path(u_shape, a, b, r)
    np.testing.assert_allclose(path[[0, -1]], [a, b])
    assert u_shape.buffer(1e-6).covers(shapely.LineString(path))
    # the shortest way r inside: over the inner corners (0.9, 2.1) and (2.1, 2.1)
    expect = np.linalg.norm(a - [0.9, 2.1]) + 1.2 + np.linalg.norm([2.1, 2.1] - b)
    assert shapely.LineString(path).length == pytest.approx(expect, abs=1e-5)
    straight = region_path(u_shape, a, np.array([0.5, 2.5]), r)
    np.testing.assert_array_equal(straight, [[0.5, 0.5], [0.5, 2.5]])


def test_a_route_to_another_goal_is_the_route_of_the_scenario_with_that_goal():
    scenario, rg = graph_of("paper")
    goal = Region.box(8.6, 9.4, 4.6, 5.4)  # between the obstacle pairs, off its own goal
    robots = list(scenario.robots)
    robots[0] = replace(robots[0], goal=goal)
    moved = scenario.replace(robots=tuple(robots))
    fresh = RouteGraph(moved, rg.covering)
    start = rg.route(0).waypoints[2]
    for exclude in ((), rg.route(0).cells[2:3]):
        a = fresh.route(0, exclude=exclude, start=start)
        b = rg.route(0, exclude=exclude, start=start, goal=goal.polygon)
        assert a.cells == b.cells
        np.testing.assert_array_equal(a.path, b.path)
        assert goal.polygon.covers(Point(b.waypoints[-1]))
    assert rg.route(0).cells != b.cells  # the robot's own route is unchanged

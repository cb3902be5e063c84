"""RouteGraph's arguments: clearance per robot, mixed radii, joint vertices, bad input."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from controllers.abstraction.covering import cover, cover_scenario
from controllers.abstraction.graph import Route, RouteGraph
from zonoenv.scenario import RobotSpec, load

from .scenes import check_route, graph_of


def test_clearance_per_robot():
    scenario = load("paper")
    rg = RouteGraph(scenario, cover_scenario(scenario), clearance={0: 0.6})
    assert rg.clearance_of(0) == 0.6 and rg.clearance_of(1) == pytest.approx(0.3)
    assert rg.graph_for(1) is rg.graph_for(2) is rg.graph  # one computation per clearance
    assert rg.graph_for(0) is not rg.graph
    area = [sum(p.area for c in range(64) for p in rg.free_parts(c, robot)) for robot in (0, 1)]
    assert area[0] < area[1] - 5.0  # [m^2] obstacles grown by 0.6 m instead of 0.3 m
    for robot in range(3):
        check_route(scenario, rg, rg.route(robot))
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
        check_route(scenario, rg, rg.route(robot))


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
    _, rg = graph_of("paper")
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

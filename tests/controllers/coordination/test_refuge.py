"""Refuges: the nearest free cell off the other robot's way, and an offline plan to it."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from shapely.geometry import Point

import zonoenv
from controllers.abstraction.planner import OfflinePlanner
from controllers.abstraction.store import ControllerCache
from controllers.coordination.refuge import REFUGE_HALF_SIDE, free_point, plan_refuge
from controllers.errors import RealisabilityError


@pytest.fixture(scope="module")
def planner(tmp_path_factory):
    cache = ControllerCache(tmp_path_factory.mktemp("controllers"))
    return OfflinePlanner(zonoenv.load("paper"), cache=cache, progress=False)


def test_the_refuge_is_the_nearest_free_cell_off_the_avoided_ones(planner):
    start = np.asarray(planner.scenario.robots[0].start, dtype=np.float64)
    route = planner.plan(0).route
    avoid = set(route.cells)
    plan = plan_refuge(planner, 0, start, avoid_cells=avoid)
    refuge = plan.route.cells[-1]
    assert refuge not in avoid
    # no cell off the avoided ones that holds a free square is nearer (by centre)
    centres = planner.covering.centers
    d = np.linalg.norm(centres - start[:2], axis=1)
    for c in planner.graph.graph.nodes:
        if c in avoid or d[c] >= d[refuge]:
            continue
        parts = planner.graph.free_parts(c, 0)
        core = max(parts, key=lambda g: g.area).buffer(-REFUGE_HALF_SIDE) if parts else None
        assert core is None or core.is_empty, c  # such a cell could not take the square
    # the goal square lies in the refuge cell's free part, and the plan ends in it
    goal = plan.route.exits[-1]
    side = 2 * REFUGE_HALF_SIDE
    assert goal.area <= side * side + 1e-9
    free = shapely.union_all(planner.graph.free_parts(refuge, 0))
    assert goal.difference(free.buffer(1e-7)).area < 1e-9
    assert plan.stage_of(start, 0, lookahead=len(plan.stages)) is not None  # start is won
    assert Point(plan.route.waypoints[-1]).within(goal.buffer(1e-9))


def test_no_refuge_when_every_cell_is_avoided(planner):
    start = np.asarray(planner.scenario.robots[0].start, dtype=np.float64)
    with pytest.raises(RealisabilityError, match="no refuge cell reachable"):
        plan_refuge(planner, 0, start, avoid_cells=range(planner.covering.m))


def test_a_robot_squeezed_against_a_wall_still_finds_a_refuge(planner):
    """A start closer than the clearance to the boundary lies in no cell's free part: the
    route of a refuge then starts from the nearest free point (``check_start=False``, the
    online search steers the robot there). Before, the robot could not leave at all
    (corridor:n_robots=10, seed 832335423: a waiting robot in the corner of a mouth)."""
    start = np.array([0.15, 2.0, 0.0])  # 0.15 m from the left boundary; clearance 0.3 m
    with pytest.raises(RealisabilityError, match="no cell's free part"):
        plan_refuge(planner, 0, start, avoid_cells=(), check_start=True)
    q = free_point(planner, 0, start[:2])
    free = shapely.union_all(
        [p for c in range(planner.covering.m) for p in planner.graph.free_parts(c, 0)]
    )
    assert free.covers(Point(*q)) and 0.1 < np.hypot(*(q - start[:2])) < 0.3
    plan = plan_refuge(planner, 0, start, avoid_cells=(), check_start=False)
    assert len(plan.route.cells) >= 1
    assert np.allclose(free_point(planner, 0, q), q)  # a free point stays where it is


def test_the_way_home_from_a_refuge_no_plan_wins_from_may_start_off_the_domains(tmp_path):
    """``corridor:n_robots=20`` layout 1124186719: robot_12 reached its refuge by the
    corridor's mouth facing the wall; no plan home won from that pose (the planner's
    retries then excluded its start cell) and it stood there for the rest of the
    episode. The way home that may start outside the winning domains, as the way to a
    refuge may, exists and ends in its goal. (Since the planner also tries the routes
    that start in another cell holding the pose, ``OfflinePlanner._plan_prefixed``, a
    strict plan home exists from this pose too, and wins from it.)"""
    from controllers.coordination.refuge import plan_home_loose
    from controllers.evaluation.episodes import resolve_scenario

    sc = resolve_scenario("corridor:n_robots=20", 1124186719)
    planner = OfflinePlanner(sc, cache=ControllerCache(tmp_path), progress=False)
    pose = np.array([5.38, 1.02, -2.07])
    strict = planner.plan(12, start=pose)
    assert strict.stage_of(pose, 0, lookahead=len(strict.stages)) is not None
    plan = plan_home_loose(planner, 12, pose)
    goal = sc.robots[12].goal.polygon
    assert plan.route.cells[0] in {
        c for c, p in enumerate(planner.covering.polygons) if p.covers(shapely.Point(pose[:2]))
    }
    assert planner.covering.polygons[plan.route.cells[-1]].intersects(goal)

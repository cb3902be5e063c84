"""New plans of the arrival layer (:mod:`controllers.arrival.replan`): refuges off other
robots' ways, free points for squeezed robots, and the way home that may start off the
winning domains."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from shapely.geometry import Point

import zonoenv
from controllers.abstraction.planner import OfflinePlanner
from controllers.abstraction.store import ControllerCache
from controllers.arrival.replan import REFUGE_HALF, Replanner
from controllers.errors import RealisabilityError


@pytest.fixture(scope="module")
def planner(tmp_path_factory):
    cache = ControllerCache(tmp_path_factory.mktemp("controllers"))
    return OfflinePlanner(zonoenv.load("paper"), cache=cache, progress=False)


def _holds_square(planner, c: int) -> bool:
    parts = planner.graph.free_parts(c, 0)
    core = max(parts, key=lambda g: g.area).buffer(-REFUGE_HALF) if parts else None
    return core is not None and not core.is_empty


def test_the_refuge_is_the_nearest_free_cell_off_the_avoided_ones(planner):
    start = np.asarray(planner.scenario.robots[0].start, dtype=np.float64)
    avoid = set(planner.plan(0).route.cells)
    region, plan = Replanner(planner).refuge(0, start, avoid_cells=avoid)
    refuge = plan.route.cells[-1]
    assert refuge not in avoid
    # no cell off the avoided ones that can take the square is nearer (by centre)
    d = np.linalg.norm(planner.covering.centers - start[:2], axis=1)
    nearer = [
        c
        for c in planner.graph.graph.nodes
        if c not in avoid and d[c] < d[refuge] and _holds_square(planner, c)
    ]
    assert nearer == []
    # the goal square lies in the refuge cell's free part, and the plan ends in it
    side = 2 * REFUGE_HALF
    assert region.polygon.area == pytest.approx(side * side)
    free = shapely.union_all(planner.graph.free_parts(refuge, 0))
    assert region.polygon.difference(free.buffer(1e-7)).area < 1e-9
    assert Point(plan.route.waypoints[-1]).within(region.polygon.buffer(1e-9))


def test_a_refuge_behind_the_robot_comes_before_a_nearer_one_in_front(planner):
    """Of the cells off the avoided ones, those on the far side of the robot from the
    robots it gives way to come first (a refuge in front of them is no way out)."""
    start = np.asarray(planner.scenario.robots[0].start, dtype=np.float64)
    avoid = set(planner.plan(0).route.cells)
    centres = planner.covering.centers
    nearest = Replanner(planner).refuge(0, start, avoid_cells=avoid)[1].route.cells[-1]
    ahead = centres[nearest, :2]  # a robot standing in that refuge's cell
    _, plan = Replanner(planner).refuge(0, start, avoid_cells=avoid, away_from=[ahead])
    c = plan.route.cells[-1]
    assert (centres[c, :2] - start[:2]) @ (ahead - start[:2]) <= 0.0


def test_a_refuge_square_lies_off_the_bodies_it_keeps_off(planner):
    """``keep_off`` (discs around the robots given way to, where their cells are not
    avoided) removes centres from every cell's core: the nearest refuge moves off it."""
    start = np.asarray(planner.scenario.robots[0].start, dtype=np.float64)
    avoid = set(planner.plan(0).route.cells)
    rp = Replanner(planner)
    first, _ = rp.refuge(0, start, avoid_cells=avoid)
    c = first.polygon.centroid
    disc = Point(c.x, c.y).buffer(0.8)
    region, plan = rp.refuge(0, start, avoid_cells=avoid, keep_off=disc)
    assert region.polygon.centroid.distance(Point(c.x, c.y)) >= 0.8 - 1e-9
    assert Point(plan.route.waypoints[-1]).within(region.polygon.buffer(1e-9))


def test_no_refuge_when_every_cell_is_avoided(planner):
    start = np.asarray(planner.scenario.robots[0].start, dtype=np.float64)
    with pytest.raises(RealisabilityError, match="no refuge cell reachable"):
        Replanner(planner).refuge(0, start, avoid_cells=range(planner.covering.m))


def test_a_refuge_whose_way_is_refused_is_not_taken(planner):
    start = np.asarray(planner.scenario.robots[0].start, dtype=np.float64)
    with pytest.raises(RealisabilityError, match="refused"):
        Replanner(planner).refuge(0, start, avoid_cells=(), accept=lambda plan: False)


def test_a_robot_squeezed_against_a_wall_routes_from_the_nearest_free_point(planner):
    """A start closer than the clearance to the boundary lies in no cell's free part: a
    refuge's route then starts from the nearest free point (the online search steers
    the robot there)."""
    start = np.array([0.15, 2.0, 0.0])  # 0.15 m from the left boundary; clearance 0.3 m
    rp = Replanner(planner)
    q = rp.free_point(0, start[:2])
    free = shapely.union_all(
        [p for c in range(planner.covering.m) for p in planner.graph.free_parts(c, 0)]
    )
    assert free.covers(Point(*q)) and 0.1 < np.hypot(*(q - start[:2])) < 0.3
    _, plan = rp.refuge(0, start, avoid_cells=())
    assert len(plan.route.cells) >= 1
    assert np.allclose(rp.free_point(0, q), q)  # a free point stays where it is


def test_the_way_home_that_may_start_off_the_domains_ends_in_the_goal(planner):
    """0.12 m from the boundary (closer than radius + eps_f = 0.13 m) no plan home wins
    from the start on either layer; ``home(loose=True)`` gives one that starts where the
    robot stands and ends in its goal."""
    pose = np.array([0.12, 2.0, 0.0])
    rp = Replanner(planner)
    goal = planner.scenario.robots[0].goal
    assert planner.margin(0, fine=True) > 0.12
    assert rp.home(0, goal, pose) is None
    plan = rp.home(0, goal, pose, loose=True)
    assert plan is not None
    assert planner.covering.polygons[plan.route.cells[-1]].intersects(goal.polygon)
    assert Point(plan.route.waypoints[-1]).within(goal.polygon.buffer(1e-9))


def test_a_route_graph_with_the_parked_square_finds_the_way_the_planner_misses(tmp_path):
    """``doorways:n_robots=10`` layout 53535937: robot_4 parked at its goal in the corner
    of four cells, next to robot_5's way from one door to the next. The planner's routes
    (its graph does not know the parked square) all fail; a route found with the square
    in the graph goes around it, and its controllers win from where robot_5 stood."""
    from controllers.arrival.parking import Body
    from controllers.errors import ControllerError
    from controllers.evaluation.episodes import resolve_scenario

    sc = resolve_scenario("doorways:n_robots=10", 53535937)
    planner = OfflinePlanner(sc, cache=ControllerCache(tmp_path), progress=False)
    rp = Replanner(planner)
    body = Body(5.764, 1.799, sc.robots[4].radius)  # robot_4 where it parked
    square = rp.square(5, body)
    pose = np.array([4.621, 1.354, 0.315])  # robot_5 when it met it
    with pytest.raises(ControllerError):
        planner.plan(5, start=pose, obstacles=(square,))
    plan = rp.home(5, sc.robots[5].goal, pose, [body])
    assert plan is not None
    assert plan.stage_of(pose, 0, lookahead=len(plan.stages)) is not None
    x, y, h = square
    grown = shapely.box(x - h, y - h, x + h, y + h).buffer(planner.margin(5) - 1e-3)
    assert all(region.intersection(grown).area < 1e-9 for region in plan.route.regions)
    assert rp.around(5, sc.robots[5].goal, pose, ()) is None  # nothing parked: no graph


def test_a_way_home_from_a_squeezed_pose_starts_in_a_fine_winning_domain(planner):
    """0.15 m from the boundary no coarse controller wins (radius + eps = 0.3 m), the
    fine layer's does (0.13 m): ``home`` gives a plan whose first winning domain holds
    the pose, without ``loose``."""
    pose = np.array([0.15, 2.0, 0.0])
    rp = Replanner(planner)
    goal = planner.scenario.robots[0].goal
    with pytest.raises(RealisabilityError):
        rp.to_region(0, goal, pose)
    plan = rp.home(0, goal, pose)
    assert plan is not None and plan.stages[0].layer == 1
    assert plan.stage_of(pose, 0, lookahead=len(plan.stages)) is not None


def test_a_robot_beside_a_parked_one_gets_a_way_home_that_starts_where_it_stands(tmp_path):
    """``maze:n_robots=10`` layout of bench seed 5261, episode 15: robot_0 met robot_9
    parked 0.44 m away. Around the parked body no coarse controller wins from its pose
    (they keep radius + eps from it), and the loose plan it got started outside its
    first winning domain: the local search found no way in beside robot_9, and robot_0
    re-planned (``recover``) every step until the time limit. The fine layer's first
    controller (radius + eps_f) holds the pose: the way home starts where it stands."""
    from controllers.arrival.parking import Body
    from controllers.evaluation.episodes import resolve_scenario

    sc = resolve_scenario("maze:n_robots=10", 1518078153)
    planner = OfflinePlanner(sc, cache=ControllerCache(tmp_path), progress=False)
    rp = Replanner(planner)
    body = Body(10.70402559, 5.286997, sc.robots[9].radius)  # robot_9 where it parked
    pose = np.array([10.44804999, 5.64940279, -1.32196126])  # robot_0 where it stood
    goal = sc.robots[0].goal
    for obstacles in ((rp.square(0, body),), ((10.704, 5.287, body.radius),)):
        with pytest.raises(RealisabilityError):  # the coarse layer: no way from the pose
            rp.to_region(0, goal, pose, obstacles)
    plan = rp.home(0, goal, pose, [body], loose=True)
    assert plan is not None
    assert plan.stage_of(pose, 0, lookahead=len(plan.stages)) is not None
    assert plan.stages[0].layer == 1  # its first controller is the fine layer's
    assert Point(plan.route.waypoints[-1]).within(goal.polygon.buffer(1e-9))

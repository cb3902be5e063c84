"""Robots parked at their goal must not close the way of the robots still to come:
routes around parked robots (``parked_routes``) and the parking order (``parking``)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from controllers.abstraction.planner import OfflinePlanner
from controllers.abstraction.store import ControllerCache
from controllers.coordination.parked_routes import ParkedRoutes
from controllers.errors import ControllerError
from zonoenv.scenarios.layout import Layout, box, to_scenario


def dead_end(starts, goals, max_time: float = 40.0):
    """A 4 x 3 m room and, east of it, a dead-end corridor 1 m wide and 4 m long."""
    walls = [box(4.0, 8.0, 0.0, 1.0), box(4.0, 8.0, 2.0, 3.0)]
    lay = Layout((8.0, 3.0), walls, np.array(starts, float), np.array(goals, float))
    return to_scenario(
        lay,
        name="dead_end",
        description="a room and a dead-end corridor",
        goal_size=0.6,
        sensing_radius=1.5,
        max_time=max_time,
    )


# robot_0 starts nearer the corridor and parks at its mouth; robot_1's goal is at its end
DEAD_END = ([(3.0, 1.5, 0.0), (1.0, 1.5, 0.0)], [(5.0, 1.5), (7.3, 1.5)])


def test_a_route_graph_with_the_parked_square_finds_the_way_the_planner_misses(tmp_path):
    """``doorways:n_robots=10`` layout 53535937: robot_4 parked at its goal in the corner
    of four cells, next to robot_5's way from one door to the next. The planner's routes
    (its graph does not know the parked square) all fail, the robot's ``parked`` re-plan
    was ``unresolved`` and it timed out; a route found with the square in the graph goes
    around it, and its controllers win from where robot_5 stood."""
    from controllers.evaluation.episodes import resolve_scenario

    sc = resolve_scenario("doorways:n_robots=10", 53535937)
    planner = OfflinePlanner(sc, cache=ControllerCache(tmp_path), progress=False)
    p = planner.params
    half = max(2 * p.eps + max(p.state_eta[:2]) - planner.margin(5) / math.sqrt(2), 0.1)
    square = ((5.764, 1.799, round(half, 4)),)  # robot_4 where it parked
    pose = np.array([4.621, 1.354, 0.315])  # robot_5 when it met it
    with pytest.raises(ControllerError):
        planner.plan(5, start=pose, obstacles=square)
    plan = ParkedRoutes(planner).plan(5, pose, square)
    assert plan is not None
    assert plan.stage_of(pose, 0, lookahead=len(plan.stages)) is not None
    x, y, h = square[0]
    grown = shapely.box(x - h, y - h, x + h, y + h).buffer(planner.margin(5) - 1e-3)
    assert all(region.intersection(grown).area < 1e-9 for region in plan.route.regions)
    assert ParkedRoutes(planner).plan(5, pose, ()) is None  # nothing parked: not its job


def test_the_parking_board_names_the_robot_a_goal_would_shut_in(tmp_path):
    """robot_0's goal in the corridor closes robot_1's only way; robot_1's goal at the
    corridor's end closes no one's."""
    import zonoenv
    from controllers import AbstractionController

    sc = dead_end(*DEAD_END)
    env = zonoenv.parallel_env(sc)
    obs, infos = env.reset(seed=0)
    policy = AbstractionController(cache=ControllerCache(tmp_path), progress=False)
    policy.reset(env, seed=0)
    policy.act(obs, infos)
    board = policy._resolver.parking
    live = set(policy.agents)
    board.start_step()
    assert board.blocked("robot_0", live, {}) == (["robot_1"], False)
    assert board.blocked("robot_1", live, {}) == ([], False)
    off = AbstractionController(cache=ControllerCache(tmp_path), progress=False, park_order=False)
    off.reset(env, seed=0)
    assert off._resolver.parking is None


@pytest.mark.slow
def test_a_robot_whose_goal_shuts_a_dead_end_holds_until_the_robot_behind_has_parked(
    tmp_path,
):
    """Without the parking order robot_0 parks at the corridor's mouth and robot_1, behind
    it, never arrives (no route around it, not even around its body); with it robot_0
    waits in a refuge (``park_hold``), robot_1 goes by and parks at the end, robot_0
    goes home (``park_release``): both arrive, without contact (the independent oracle)."""
    import zonoenv
    from controllers import AbstractionController, run_episode

    from .oracle import find_contacts

    sc = dead_end(*DEAD_END)
    cache = ControllerCache(tmp_path)
    arrived = {}
    for order in (True, False):
        env = zonoenv.parallel_env(sc)
        policy = AbstractionController(cache=cache, progress=False, park_order=order)
        rec = run_episode(env, policy, seed=0)
        arrived[order] = {a: bool(i["reached"]) for a, i in rec["final"].items()}
        report = find_contacts(sc, rec["poses"], rec["actions"], env.start_times)
        assert not report.contacts and rec["collisions"] == []
        if order:
            holds = [e for e in policy.log.events if e["kind"] == "park_hold"]
            assert holds and holds[0]["robot"] == "robot_0"
            assert holds[0]["neighbour"] == "robot_1"
            assert policy.log.count("park_release") >= 1
    assert all(arrived[True].values()), arrived
    assert arrived[False] == {"robot_0": True, "robot_1": False}, arrived


@pytest.mark.parametrize("option", ["parked_routes", "park_order", "loose_home"])
def test_the_parking_options_take_only_booleans(option):
    from controllers import AbstractionController

    with pytest.raises(ControllerError, match=option):
        AbstractionController(**{option: 1})
    assert getattr(AbstractionController(**{option: False}), option) is False

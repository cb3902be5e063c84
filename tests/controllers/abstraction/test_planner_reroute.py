"""The offline planner's retries around extra obstacles never give up the goal's own cell."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import shapely

from controllers.abstraction.planner import OfflinePlanner
from controllers.abstraction.store import ControllerCache
from controllers.evaluation.episodes import resolve_scenario
from zonoenv.scenario import load

LAYOUT = Path(__file__).parents[2] / "data" / "scenarios" / "random_10r_reroute_regression.toml"


@pytest.mark.slow
def test_a_robot_parked_beside_the_goal_leaves_a_way_into_the_goal_cell(tmp_path):
    """Regression (random:n_robots=10, episode seed 1464979108): robot 6 parked next to
    robot 5's goal. The route through cell 37 failed there (empty winning domain), and
    the retry excluded the next cell too, which was the goal's own: no route was left, and
    robot 5 waited in a refuge until the time limit. Excluding only the failing cell finds
    the way in through cell 38. (The layout is the one random_scenario drew before its
    grid generator, written to a file: ``random:`` layouts changed with issue 21.)"""
    scenario = load(LAYOUT)
    planner = OfflinePlanner(scenario, cache=ControllerCache(tmp_path), progress=False)
    parked = ((9.4771, 7.955, 0.23786796564403573),)
    start = np.array([8.93116012, 5.47882359, -1.98825591])
    plan = planner.plan(5, start=start, obstacles=parked)
    goal = scenario.robots[5].goal.polygon
    last = planner.covering.polygons[plan.route.cells[-1]]
    assert last.intersects(goal)
    assert plan.stage_of(start, 0, lookahead=len(plan.stages)) is not None
    x, y, h = parked[0]
    box = shapely.box(x - h, y - h, x + h, y + h)
    assert not any(shapely.Point(p).within(box) for p in plan.route.waypoints)


def test_a_pose_in_two_cells_gets_a_route_from_the_cell_whose_controller_wins(tmp_path):
    """Regression (corridor:n_robots=20, episode seed 500081039): robot 1 stood for 200 s
    in the overlap of a room's corner cell (7) and the cell the graph started its route in
    (17), heading out of 17 near its edge: 17's controller did not win from the pose, the
    retries excluded 17 and its successor, and no route was left from cell 7. The route
    that puts cell 7 first wins from the pose."""
    scenario = resolve_scenario("corridor:n_robots=20", 500081039)
    planner = OfflinePlanner(scenario, cache=ControllerCache(tmp_path), progress=False)
    start = np.array([16.61416555, 1.02441209, -1.60600935])
    plan = planner.plan(1, start=start)
    assert plan.stage_of(start, 0, lookahead=len(plan.stages)) is not None
    assert plan.route.cells[0] != planner.graph.route(1, start=start[:2]).cells[0]
    last = planner.covering.polygons[plan.route.cells[-1]]
    assert last.intersects(scenario.robots[1].goal.polygon)

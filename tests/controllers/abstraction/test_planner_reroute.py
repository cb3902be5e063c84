"""The offline planner's retries around extra obstacles never give up the goal's own cell."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from controllers.abstraction.planner import OfflinePlanner
from controllers.abstraction.store import ControllerCache
from controllers.evaluation.episodes import resolve_scenario


@pytest.mark.slow
def test_a_robot_parked_beside_the_goal_leaves_a_way_into_the_goal_cell(tmp_path):
    """Regression (random:n_robots=10, episode seed 1464979108): robot 6 parked next to
    robot 5's goal. The route through cell 37 failed there (empty winning domain), and
    the retry excluded the next cell too, which was the goal's own: no route was left, and
    robot 5 waited in a refuge until the time limit. Excluding only the failing cell finds
    the way in through cell 38."""
    scenario = resolve_scenario("random:n_robots=10", 1464979108)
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

"""The validator's obstacle tests of all robots at once equal the per-robot tests."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import shapely

from zonoenv.errors import ScenarioError
from zonoenv.scenario import Region, RobotSpec, Scenario
from zonoenv.scenario.obstacle_hits import obstacle_hits, robot_hits
from zonoenv.scenarios.generators import random_scenario


def _tree(obstacles):
    polys = np.array([o.polygon for o in obstacles], dtype=object)
    return polys, shapely.STRtree(polys)


def _random_robots(rng, n, obstacles):
    """Robots placed anywhere (starts in, on and off obstacles; goals overlapping them,
    touching them, or a task), with radii of several sizes."""
    robots = []
    corners = [(x, y) for o in obstacles for x, y in o.polygon.exterior.coords]
    for _ in range(n):
        if corners and rng.random() < 0.3:  # on or next to an obstacle's corner or edge
            x, y = corners[rng.integers(len(corners))]
            x, y = x + rng.choice([0.0, 0.1, -0.1, 0.05]), y + rng.choice([0.0, 0.1, -0.05])
        else:
            x, y = rng.uniform(0, 10, 2)
        r = float(rng.choice([0.05, 0.1, 0.3]))
        if rng.random() < 0.15:
            robots.append(RobotSpec(start=(x, y, 0.0), radius=r, task="F a"))
            continue
        gx, gy = rng.uniform(0, 9, 2)
        w = float(rng.choice([0.2, 0.8, 2.0]))
        robots.append(
            RobotSpec(start=(x, y, 0.0), radius=r, goal=Region.box(gx, gx + w, gy, gy + w))
        )
    return tuple(robots)


@pytest.mark.parametrize("seed", range(12))
def test_all_robots_at_once_equal_each_robot_alone(seed):
    rng = np.random.default_rng(seed)
    obstacles = random_scenario(10, 8 + seed % 5, seed=seed).obstacles
    polys, tree = _tree(obstacles)
    robots = _random_robots(rng, 40, obstacles)
    hits = obstacle_hits(robots, polys, tree)
    assert hits is not None
    inside, overlap = hits
    alone = [robot_hits(r, polys, tree) for r in robots]
    assert inside.tolist() == [a for a, _ in alone]
    assert overlap.tolist() == [b for _, b in alone]
    assert inside.any() and (overlap >= 0).any() and not inside.all()  # both answers occur


def test_no_obstacles_and_malformed_robots():
    polys, tree = _tree(())
    robots = (RobotSpec(start=(1.0, 1.0, 0.0), goal=Region.box(2, 3, 2, 3)),)
    inside, overlap = obstacle_hits(robots, polys, tree)
    assert inside.tolist() == [False] and overlap.tolist() == [-1]
    for bad in ((1.0,), "ab", None, (float("nan"), 1.0, 0.0)):
        robot = RobotSpec(start=bad, goal=Region.box(2, 3, 2, 3))
        assert obstacle_hits((*robots, robot), polys, tree) is None  # the per-robot path


def test_the_first_failing_robot_is_named_as_before():
    """Robot 1's goal overlaps an obstacle and robot 2 starts inside one: robot 1 is named;
    with robot 1 fixed, robot 2; a malformed robot 0 is named before either."""
    box = Region.box(4.0, 6.0, 4.0, 6.0)
    ok = RobotSpec(start=(1.0, 1.0, 0.0), goal=Region.box(1.5, 2.0, 8.0, 8.5))
    bad_goal = RobotSpec(start=(1.0, 3.0, 0.0), goal=Region.box(5.5, 7.0, 1.0, 4.5))
    bad_start = RobotSpec(start=(5.0, 5.0, 0.0), goal=Region.box(8.0, 9.0, 8.0, 9.0))

    def make(*robots):
        return Scenario("t", 0.3, 30.0, 1.5, ((0.0, 10.0), (0.0, 10.0)), robots, (box,))

    with pytest.raises(ScenarioError, match=r"robots\[1\]\.goal.*overlaps obstacles\[0\]"):
        make(ok, bad_goal, bad_start)
    with pytest.raises(ScenarioError, match=r"robots\[2\]\.start.*inside an obstacle"):
        make(ok, dataclasses.replace(ok, start=(1.0, 3.0, 0.0)), bad_start)
    with pytest.raises(ScenarioError, match=r"robots\[0\]\.start"):
        make(RobotSpec(start=(1.0,), goal=ok.goal), bad_goal, bad_start)

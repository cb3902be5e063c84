"""Goal cells held once a robot parks (controllers/arrival/parking.py): which robots a
parked goal would cut from their own goals, on the grid's safe cells, against the free
space computed with shapely."""

from __future__ import annotations

import numpy as np
import shapely

from controllers.abstraction.grid import state_grid
from controllers.abstraction.regions import avoid_mask
from controllers.arrival.parking import Body, ParkingMap
from zonoenv.scenarios.layout import Layout, box, to_scenario


def dead_end(starts, goals):
    """A 4 x 3 m room and, east of it, a dead-end corridor 1 m wide and 4 m long."""
    walls = [box(4.0, 8.0, 0.0, 1.0), box(4.0, 8.0, 2.0, 3.0)]
    lay = Layout((8.0, 3.0), walls, np.array(starts, float), np.array(goals, float))
    return to_scenario(
        lay, name="dead_end", description="dead end", goal_size=0.6, sensing_radius=1.5,
        max_time=40.0,
    )  # fmt: skip


# robot_0 parks at the corridor's mouth; robot_1's goal is at its end
DEAD_END = ([(3.0, 1.5, 0.0), (1.0, 1.5, 0.0)], [(5.0, 1.5), (7.3, 1.5)])
MARGIN = 0.3  # radius + eps


def parking_map(sc) -> ParkingMap:
    (x0, x1), (y0, y1) = sc.bounds
    grid = state_grid((x0, y0, -np.pi), (x1, y1, np.pi), (0.05, 0.05, 0.05), periodic_theta=True)
    safe = ~avoid_mask(grid, sc.obstacle_union, sc.workspace, MARGIN)
    return ParkingMap(grid, {MARGIN: safe})


def test_a_goal_at_the_mouth_of_a_dead_end_cuts_the_robot_bound_deeper_and_not_back():
    sc = dead_end(*DEAD_END)
    pm = parking_map(sc)
    g0, g1 = sc.robots[0].goal, sc.robots[1].goal
    robot_1 = ("robot_1", 1.0, 1.5, g1, MARGIN)
    robot_0 = ("robot_0", 3.0, 1.5, g0, MARGIN)
    assert pm.cuts(g0.bounds, 0.1, [], [robot_1]) == ["robot_1"]
    assert pm.cuts(g1.bounds, 0.1, [], [robot_0]) == []
    # once robot_1 is past robot_0's goal it is no longer cut; nor is a robot cut
    # already by a parked body (robot_0's parking changes nothing for it then)
    assert pm.cuts(g0.bounds, 0.1, [], [("robot_1", 6.5, 1.5, g1, MARGIN)]) == []
    wall = Body(4.5, 1.5, 0.1)
    assert pm.cuts(g0.bounds, 0.1, [wall], [robot_1]) == []


def test_the_cut_agrees_with_the_free_space_of_shapely():
    """Random spots in the corridor: cut on the grid iff the shapely free space (the
    workspace minus obstacles and the parked box grown by radius, eroded by the margin)
    leaves robot_1's start and goal in different components."""
    sc = dead_end(*DEAD_END)
    pm = parking_map(sc)
    g1 = sc.robots[1].goal
    rng = np.random.default_rng(0)
    seen = set()
    for x in rng.uniform(1.8, 6.6, size=12):
        spot = (x - 0.3, x + 0.3, 1.2, 1.8)
        blocked = shapely.union(sc.obstacle_union, shapely.box(*spot[::2], *spot[1::2]).buffer(0.1))
        free = shapely.box(0, 0, 8, 3).difference(blocked).buffer(-MARGIN)
        start = shapely.Point(1.0, 1.5)
        comp = [c for c in shapely.get_parts(free) if c.covers(start)]
        want = not comp or comp[0].intersection(g1.polygon).area <= 0
        got = pm.cuts(spot, 0.1, [], [("robot_1", 1.0, 1.5, g1, MARGIN)]) == ["robot_1"]
        assert got is want, x
        seen.add(want)
    assert seen == {True, False}  # both in the room (no cut) and in the corridor


def test_the_policy_imports_without_scipy_ndimage_until_a_labelling():
    """``scipy.ndimage`` (~0.3 s of import) is not on a cold process's path to its first
    action: the arrival layer imports it at the first labelling (or the compile thread
    beside the first steps)."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    code = (
        "import sys\n"
        "import controllers.policies.abstraction\n"
        "assert 'scipy.ndimage' not in sys.modules, 'imported with the policy'\n"
        "from controllers.arrival.parking import _label\n"
        "import numpy as np\n"
        "lab = _label(np.array([[1, 0, 1], [1, 0, 1]], bool))\n"
        "assert 'scipy.ndimage' in sys.modules\n"
        "assert lab[0, 0] == lab[1, 0] != lab[0, 2] == lab[1, 2] and lab[0, 1] == 0\n"
    )
    root = str(Path(__file__).resolve().parents[3])
    done = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": root},
        check=False,
    )
    assert done.returncode == 0, done.stderr

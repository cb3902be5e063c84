"""The shipped scenario files: each loads, validates and says what the issue asks of it."""

from __future__ import annotations

import math

import pytest
from shapely.geometry import LineString, Point

from zonoenv.scenario import SCENARIO_DIR, AbstractionParams, Region, available, load, loads

FILES = sorted(SCENARIO_DIR.glob("*.toml"))


def test_the_issues_scenarios_are_shipped():
    assert {p.stem for p in FILES} >= {"paper", "scots_vehicle", "corridor_swap", "crossing"}


@pytest.mark.parametrize("path", FILES, ids=[p.stem for p in FILES])
def test_every_file_loads_by_name_and_by_path(path):
    by_name = load(path.stem)
    assert by_name == load(path) == loads(path.read_text(encoding="utf-8"))
    assert by_name.name == path.stem  # the name a user types is the name inside
    assert path.stem in available()
    assert by_name.description  # every shipped file says what it is
    assert by_name.abstraction is not None  # and what the controller was designed with


@pytest.mark.parametrize("path", FILES, ids=[p.stem for p in FILES])
def test_every_robot_has_the_room_to_start(path):
    """Validation guarantees this; check it independently of the validator's code."""
    s = load(path)
    for r in s.robots:
        x, y, theta = r.start
        assert s.workspace.buffer(-r.radius + 1e-9).covers(Point(x, y))
        assert s.obstacle_union.is_empty or s.obstacle_union.distance(Point(x, y)) >= r.radius
        assert -math.pi <= theta <= math.pi
        # nobody starts at the goal (a task robot has none: its regions are checked by
        # the task tests)
        assert r.goal is None or not r.goal.contains(x, y)
        assert r.goal is not None or r.task is not None


def test_paper():
    s = load("paper")
    assert s.bounds == ((0.0, 16.0), (0.0, 10.0))
    assert s.obstacles == (
        Region.box(4, 6, 0, 4),
        Region.box(4, 6, 6, 10),
        Region.box(10, 12, 2, 5),
        Region.box(10, 12, 7, 10),
    )
    assert [r.start_time for r in s.robots] == [0.0, 2.1, 6.3]
    assert all(r.v_range == (0.0, 1.0) and r.omega_range == (-1.5, 1.5) for r in s.robots)
    assert (s.tau, s.sensing_radius) == (0.3, 1.0)
    assert s.abstraction == AbstractionParams(
        eps=0.2, state_eta=(0.05, 0.05, 0.05), input_eta=(0.1, 0.1), horizon=3, zonotopes=64
    )
    assert "reconstruct" in s.description.lower()


def test_paper_routes_pass_the_gaps():
    """Every robot must cross at least one column of obstacles (x in [4, 6] or [10, 12])."""
    s = load("paper")
    for r in s.robots:
        x0, x1 = sorted((r.start[0], r.goal.polygon.centroid.x))
        assert (x0 < 4 and x1 > 6) or (x0 < 10 and x1 > 12), r


SCOTS_BOXES = [
    (1, 1.2, 0, 9),
    (2.2, 2.4, 0, 5),
    (2.2, 2.4, 6, 10),
    (3.4, 3.6, 0, 9),
    (4.6, 4.8, 1, 10),
    (5.8, 6, 0, 6),
    (5.8, 6, 7, 10),
    (7, 7.2, 1, 10),
    (8.2, 8.4, 0, 8.5),
    (8.4, 9.3, 8.3, 8.5),
    (9.3, 10, 7.1, 7.3),
    (8.4, 9.3, 5.9, 6.1),
    (9.3, 10, 4.7, 4.9),
    (8.4, 9.3, 3.5, 3.7),
    (9.3, 10, 2.3, 2.5),
]


def test_scots_vehicle():
    s = load("scots_vehicle")
    assert s.bounds == ((0.0, 10.0), (0.0, 10.0))
    assert s.obstacles == tuple(Region.box(*b) for b in SCOTS_BOXES)
    (r,) = s.robots
    assert r.start == (0.6, 0.6, 0.0)
    assert r.goal == Region.box(9, 9.5, 0, 0.5)


def test_corridor_swap():
    s = load("corridor_swap")
    a, b = s.robots
    assert a.goal.contains(*b.start[:2]) and b.goal.contains(*a.start[:2])  # they swap ends
    # One passing bay, off the middle (so that the robots meet in the corridor),
    # and none elsewhere: above the corridor is wall.
    free = s.free_space(a.radius)
    (x0, x1), (_, _) = s.bounds
    mid = (x0 + x1) / 2
    assert free.covers(Point(4.5, 2.0))
    assert not free.covers(Point(mid, 2.0))
    assert not free.covers(Point(x0 + 2, 2.0)) and not free.covers(Point(x1 - 2, 2.0))
    # The corridor is one lane for a controller keeping radius + eps from the walls:
    # its free band is narrower than two eps-boxes (2 * 2 * eps).
    eps = s.abstraction.eps
    (_, _), (y0, y1) = s.bounds
    section = s.free_space(a.radius + eps).intersection(LineString([(mid, y0), (mid, y1)]))
    assert 0 < section.length < 2 * (2 * eps)


def test_crossing():
    s = load("crossing")
    assert s.n_robots == 4
    (x0, x1), (y0, y1) = s.bounds
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    assert s.free_space(0.1).covers(Point(cx, cy))
    for r in s.robots:
        gx, gy = r.goal.polygon.centroid.coords[0]
        # Start and goal on opposite arms of the intersection: the route crosses the centre.
        assert (r.start[0] - cx) * (gx - cx) + (r.start[1] - cy) * (gy - cy) < 0

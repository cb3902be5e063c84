"""The scenario families (maze, doorways, corridor, junction, packed, staggered).

What every family promises, checked from the scenario alone with shapely
(not with the generators' own check): a valid scenario, the same one for the
same arguments, start disks disjoint and clear of obstacles and walls, goal
boxes clear of obstacles, of each other and of the starts, and every goal
reachable from its start at the abstraction controller's margin (radius + eps).
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers.abstraction.planner import check_precision
from zonoenv.cli import main as cli_main
from zonoenv.errors import ScenarioError
from zonoenv.scenario import Scenario, available, dumps, load
from zonoenv.scenarios import FAMILIES, corridor, doorways, junction, maze, packed, staggered
from zonoenv.scenarios.families import MAZE_GROWTH

TOL = 2e-4  # [m] coordinates are written with 4 decimals


def assert_family_layout(s: Scenario) -> None:
    """The promises of every family (see the module docstring)."""
    assert isinstance(s, Scenario)  # built, hence validated
    r = np.array([robot.radius for robot in s.robots])
    starts = np.array([robot.start[:2] for robot in s.robots])
    pts = shapely.points(starts)
    union = s.obstacle_union
    # start disks inside the workspace, disjoint, clear of every obstacle
    (x0, x1), (y0, y1) = s.bounds
    assert (starts[:, 0] - r >= x0 - 1e-9).all() and (starts[:, 0] + r <= x1 + 1e-9).all()
    assert (starts[:, 1] - r >= y0 - 1e-9).all() and (starts[:, 1] + r <= y1 + 1e-9).all()
    if s.n_robots > 1:
        d = np.linalg.norm(starts[:, None] - starts[None], axis=2)
        gap = d - r[:, None] - r[None]
        assert gap[np.triu_indices(s.n_robots, 1)].min() >= -1e-9, "two start disks overlap"
    if not union.is_empty:
        assert (shapely.distance(union, pts) >= r - 1e-9).all(), "a start meets an obstacle"
    # goals: clear of obstacles, of each other and of the start disks
    goals = [robot.goal.polygon for robot in s.robots]
    if not union.is_empty:
        assert not any(union.intersection(g).area > 0 for g in goals), "a goal meets an obstacle"
    for i, g in enumerate(goals):
        assert s.workspace.covers(g)
        assert all(not g.intersects(h) for h in goals[i + 1 :]), "two goals meet"
        assert not shapely.intersects(g, shapely.buffer(pts, r)).any(), "a goal meets a start"
    # reachable at the controller's margin: start and part of its goal in one component
    margin = r.max() + s.abstraction.eps
    free = s.workspace.buffer(-margin, join_style="mitre")
    if not union.is_empty:
        free = free.difference(union.buffer(margin, quad_segs=32))
    parts = list(shapely.get_parts(free))
    for i, (p, g) in enumerate(zip(pts, goals, strict=True)):
        comp = [c for c in parts if c.covers(p)]
        assert comp, f"robot {i} starts outside the free space at {margin} m"
        assert comp[0].intersection(g).area > 0, f"robot {i}'s goal is not reachable"
    # the controller's own preconditions on eps hold for every robot
    for robot in s.robots:
        assert check_precision(s.abstraction, robot, s.tau) == []


def build(family: str, **kwargs) -> Scenario | None:
    """The family's scenario, or None where it says (ValueError) that the robots do not fit."""
    try:
        return FAMILIES[family](**kwargs)
    except ScenarioError:  # pragma: no cover - an invalid scenario is the failure itself
        raise
    except ValueError as err:
        assert re.search(r"could not place|do not fit|at most", str(err)), str(err)
        return None


@settings(max_examples=30)
@given(
    family=st.sampled_from(sorted(FAMILIES)),
    n_robots=st.integers(2, 12),
    seed=st.integers(0, 2**16),
    extra=st.none() | st.floats(0.0, 6.0),
)
def test_every_family_is_valid_and_deterministic(family, n_robots, seed, extra):
    kwargs = {"n_robots": n_robots, "seed": seed}
    if extra is not None:  # a larger workspace than the default must work as well
        default = FAMILIES[family](n_robots=n_robots, seed=seed)
        kwargs["size"] = round(default.bounds[0][1] + extra, 2)
    s = build(family, **kwargs)
    assert s is not None, f"{family}{kwargs}: the default-sized map must fit"
    assert s.n_robots == n_robots
    assert_family_layout(s)
    again = FAMILIES[family](**kwargs)
    assert again == s and dumps(again) == dumps(s)
    label = ",".join(f"{k}={v}" for k, v in kwargs.items())
    assert load(f"{family}:{label}") == s


@pytest.mark.slow
@settings(max_examples=150)
@given(
    family=st.sampled_from(sorted(FAMILIES)),
    n_robots=st.integers(1, 30),
    seed=st.integers(0, 2**31 - 2),
    size=st.none() | st.floats(4.0, 30.0),
)
def test_any_arguments_give_a_valid_family_map_or_say_it_cannot(family, n_robots, seed, size):
    try:
        s = FAMILIES[family](n_robots=n_robots, seed=seed, size=size)
    except ScenarioError:  # pragma: no cover
        raise
    except ValueError as err:
        assert f"{family}: " in str(err)
        return
    assert_family_layout(s)


def test_seeds_give_different_maps():
    for family, fn in FAMILIES.items():
        assert fn(n_robots=4, seed=1) != fn(n_robots=4, seed=2), family


def test_families_are_listed_and_load_by_name(capsys):
    assert set(FAMILIES) <= set(available())
    assert cli_main(["scenarios"]) == 0
    listed = {line.split()[0] for line in capsys.readouterr().out.splitlines() if line.strip()}
    assert set(FAMILIES) <= listed
    assert load("maze:n_robots=5,seed=0") == maze(5, seed=0)
    assert load("junction:kind=t,n_robots=4") == junction(4, kind="t")


def test_zonoenv_show_draws_a_family(tmp_path, capsys):
    out = tmp_path / "maze.png"
    assert cli_main(["show", "maze:n_robots=5,seed=0", "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 5000


def test_maze_walls_lie_on_the_covering_lattice():
    s = maze(6, size=12.0, seed=4)
    assert s.abstraction.zonotopes == 36  # 6 x 6 cells of 2 m
    cells = {(int(r.start[0] // 2), int(r.start[1] // 2)) for r in s.robots}
    assert len(cells) == 6  # one robot per cell
    for o in s.obstacles:
        x0, x1, y0, y1 = o.coords
        thin_x = x1 - x0 == pytest.approx(0.2)
        line = (x0 + x1) / 2 if thin_x else (y0 + y1) / 2
        assert line / 2 == pytest.approx(round(line / 2), abs=1e-6)


def test_a_perfect_maze_keeps_exactly_the_walls_of_a_spanning_tree():
    """With no loops the k x k cells are joined by k^2 - 1 passages (connected, as checked
    above, hence a tree), so 2 k (k - 1) - (k^2 - 1) of the cell walls stay closed."""
    s = maze(2, size=12.0, seed=7, loops=0.0)
    k = 6
    # a run of m closed 2 m walls is a box 2 m + 0.2 m long (0.1 m less at the boundary)
    closed = sum(
        round(max(o.coords[1] - o.coords[0], o.coords[3] - o.coords[2]) / 2) for o in s.obstacles
    )
    assert closed == 2 * k * (k - 1) - (k * k - 1)
    assert maze(2, size=12.0, seed=7, loops=0.5).obstacles != s.obstacles


def test_corridor_robots_swap_ends_through_one_lane():
    s = corridor(6, seed=3)
    (_, length), _ = s.bounds
    room = min(o.coords[0] for o in s.obstacles)
    for r in s.robots:
        left = r.start[0] < room
        gx = r.goal.polygon.centroid.x
        assert (gx > length - room) if left else (gx < room)
    lows = sorted(s.obstacles, key=lambda o: o.coords[2])
    assert lows[1].coords[2] - lows[0].coords[3] == pytest.approx(1.0)  # the lane is 1 m wide


@pytest.mark.parametrize("kind, rooms", [("x", 4), ("t", 3)])
def test_junction_robots_change_rooms(kind, rooms):
    s = junction(8, kind=kind, seed=5)
    size = s.bounds[0][1]
    c = size / 2

    def room_of(x: float, y: float) -> int:
        return int(np.argmin([x, size - x, y, size - y]))  # the nearest wall's room

    assert len({room_of(*r.start[:2]) for r in s.robots}) == rooms
    for r in s.robots:
        g = r.goal.polygon.centroid
        assert room_of(*r.start[:2]) != room_of(g.x, g.y)
        assert math.hypot(r.start[0] - c, r.start[1] - c) > 1.5  # starts in a room


def test_packed_robots_are_closer_than_the_abstraction_resolves():
    s = packed(6, seed=3, spacing=0.21)
    starts = np.array([r.start[:2] for r in s.robots])
    d = np.linalg.norm(starts[:, None] - starts[None], axis=2) + np.eye(6) * 9
    assert d.min(axis=1) == pytest.approx([0.21] * 6, abs=TOL)
    assert 2 * s.abstraction.eps > 0.21  # closer than two eps-boxes
    assert s.obstacles == ()


def test_staggered_pairs_meet_head_on_at_offset_start_times():
    s = staggered(7, seed=2, stagger=0.9)
    times = sorted(r.start_time for r in s.robots)
    assert times == pytest.approx([0.9 * k for k in range(7)])
    for a, b in zip(s.robots[0:6:2], s.robots[1:6:2], strict=True):
        assert math.cos(a.start[2] - b.start[2]) < -0.99  # facing each other
        ga, gb = a.goal.polygon.centroid, b.goal.polygon.centroid
        # each goes past the other's start
        assert math.dist((ga.x, ga.y), b.start[:2]) < math.dist((ga.x, ga.y), a.start[:2])
        assert math.dist((gb.x, gb.y), a.start[:2]) < math.dist((gb.x, gb.y), b.start[:2])


@pytest.mark.parametrize(
    "fn, kwargs, argument",
    [
        (maze, {"n_robots": 0}, "n_robots"),
        (maze, {"cell": 1.0}, "cell"),
        (maze, {"loops": 1.5}, "loops"),
        (maze, {"goal_size": 0.9}, "goal_size"),
        (doorways, {"door": 0.5}, "door"),
        (doorways, {"seed": -1}, "seed"),
        (corridor, {"n_robots": 1}, "n_robots"),
        (corridor, {"width": 0.3}, "width"),
        (junction, {"kind": "y"}, "kind"),
        (junction, {"size": float("nan")}, "size"),
        (packed, {"spacing": 0.15}, "spacing"),
        (staggered, {"stagger": -1.0}, "stagger"),
        (staggered, {"sensing_radius": 0.0}, "sensing_radius"),
    ],
)
def test_bad_arguments_are_value_errors_that_name_them(fn, kwargs, argument):
    with pytest.raises(ValueError) as info:
        fn(**kwargs)
    assert not isinstance(info.value, ScenarioError)
    assert re.match(rf"{fn.__name__}: {argument} must be .*, got ", str(info.value))


def test_too_many_robots_say_so():
    with pytest.raises(ValueError, match="n_robots must be at most 8"):
        maze(9, size=8.0)
    with pytest.raises(ScenarioError) as info:
        load("doorways:n_robots=40,size=8")
    assert info.value.field == "<params>" and "could not place" in str(info.value)


def test_a_default_sized_maze_grows_by_cells_where_no_layout_passes():
    """40 robots in the default 20 m maze (100 cells, 80 of them starts or goals): at seed
    1 none of the draws passes the placement checks, so the default size grows by a cell
    at a time; a given size never changes, and where the default fits nothing moves."""
    with pytest.raises(ValueError, match="could not place the robots"):
        maze(40, size=20.0, seed=1)
    grown = maze(40, seed=1)
    side = grown.workspace.bounds[2]
    assert 20.0 < side <= 2.0 * (10 + MAZE_GROWTH) and side % 2.0 == 0.0
    assert grown == maze(40, size=side, seed=1)
    assert maze(40, seed=0) == maze(40, size=20.0, seed=0)


def test_the_layout_check_rejects_what_the_families_promise_to_avoid():
    """The check every family's draws pass through (and are redrawn on)."""
    from zonoenv.scenarios.layout import Layout, box, layout_problem

    def lay(starts, goals, obstacles=()):
        return Layout((6.0, 6.0), list(obstacles), np.array(starts, float), np.array(goals, float))

    ok = lay([(1, 1, 0), (1, 3, 0)], [(5, 1), (5, 3)])
    assert layout_problem(ok, 0.6) is None
    assert layout_problem(lay([(1, 1, 0), (1.15, 1, 0)], [(5, 1), (5, 3)]), 0.6) == (
        "two start disks overlap"
    )
    wall = box(2.0, 2.2, 0.0, 6.0)  # splits the workspace in two
    assert "not reachable" in layout_problem(lay([(1, 1, 0)], [(5, 1)], [wall]), 0.6)
    door = [box(2.0, 2.2, 0.0, 2.5), box(2.0, 2.2, 3.5, 6.0)]  # a 1 m door at y = 3
    assert layout_problem(lay([(1, 1, 0), (1, 5, 0)], [(5, 1), (5, 5)], door), 0.6) is None
    # a robot parked in its goal right in the doorway walls the other one in
    blocked = lay([(1, 1, 0), (1, 5, 0)], [(5, 1), (2.1, 3.0)], door)
    assert "parked" in layout_problem(blocked, 0.6)
    assert layout_problem(lay([(1, 1, 0)], [(2.0, 1.0)], [wall]), 0.6) == (
        "a goal meets an obstacle"
    )
    assert layout_problem(lay([(0.05, 1, 0)], [(5, 1)]), 0.6) == (
        "a start disk leaves the workspace"
    )


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_corridor_goals_lie_deeper_in_their_room_than_the_starts(seed):
    """A robot parked next to the corridor's mouth would close it (the controller plans
    around a parked robot as a box of about 1.1 m): goals take the slots farthest
    from the mouth, starts the others."""
    s = corridor(4, seed=seed)
    (_, length), _ = s.bounds
    lows = sorted(s.obstacles, key=lambda o: o.coords[2])
    room, yc = lows[0].coords[0], (lows[0].coords[3] + lows[1].coords[2]) / 2
    for side, mouth in ((True, (room, yc)), (False, (length - room, yc))):

        def far(x, y, m=mouth):
            return math.hypot(x - m[0], y - m[1])

        here = [r for r in s.robots if (r.start[0] < room) == side]
        centres = [r.goal.polygon.centroid for r in s.robots]
        goals = [g for g in centres if (g.x < room) == side]
        starts = [far(*r.start[:2]) for r in here]
        assert min(far(g.x, g.y) for g in goals) >= max(starts) - 1e-9

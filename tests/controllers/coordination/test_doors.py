"""Door claims (controllers/coordination/doors.py): doors found in thin walls, crossings
read off route cells, grants only at the door, and a two-room map where robots that
meet at the door from both sides arrive with claims and not without."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import shapely

from controllers.abstraction.covering import cover_scenario
from controllers.coordination.doors import (
    DOOR_DEPTH,
    DOOR_REACH,
    DoorBoard,
    find_doors,
    is_door,
    passage_board,
)
from controllers.coordination.messages import EventLog
from controllers.coordination.passages import PROPAGATE, PassageBoard
from controllers.coordination.reservations import narrow_passages
from zonoenv.scenario import load
from zonoenv.scenarios.layout import Layout, box, to_scenario


def _gaps(sc) -> list[shapely.Polygon]:
    """The door gaps of a doorways map, from its wall lines (the generator's geometry)."""
    (x0, x1), _ = sc.bounds
    free = shapely.box(x0, x0, x1, x1).difference(sc.obstacle_union)
    k = round(x1 / 4.0)
    out = []
    for i in range(1, k):
        c = i * x1 / k
        for strip in (shapely.box(c - 0.1, 0, c + 0.1, x1), shapely.box(0, c - 0.1, x1, c + 0.1)):
            out += [p for p in shapely.get_parts(free.intersection(strip)) if p.area > 0.05]
    return out


def test_every_door_of_a_doorways_map_is_found_and_nothing_else():
    sc = load("doorways:n_robots=6,seed=3")
    doors = find_doors(sc.bounds, sc.obstacle_union)
    gaps = _gaps(sc)
    assert len(doors) == len(gaps) >= 4
    for gap in gaps:
        (door,) = [d for d in doors if d.gap.symmetric_difference(gap).area < 1e-6]
        # the axis crosses the wall, the zone reaches DOOR_DEPTH past the wall's centre
        # line on both sides, and the mouths are the zone's two ends
        b = gap.bounds
        across = np.array([1.0, 0.0]) if b[2] - b[0] < b[3] - b[1] else np.array([0.0, 1.0])
        assert abs(abs(door.axis @ across) - 1.0) < 1e-9
        assert door.zone.buffer(1e-6).contains(gap)
        depth = abs((door.mouths[1] - door.mouths[0]) @ door.axis) / 2
        assert depth == pytest.approx(0.1 + DOOR_DEPTH)
        assert list(door.side(door.mouths)) == [0, 1]
    assert narrow_passages(sc.bounds, sc.obstacle_union) == []  # still no corridor
    for label in ("corridor:seed=0", "junction:n_robots=10,seed=0", "maze:n_robots=10,seed=0"):
        s = load(label)
        assert find_doors(s.bounds, s.obstacle_union) == []
    assert find_doors(((0.0, 5.0), (0.0, 5.0)), None) == []


def two_rooms(starts, goals, max_time: float = 40.0):
    """Two 4 m rooms joined by one door (a 0.8 m gap at y = 2 in the wall x = 4)."""
    walls = [box(3.9, 4.1, 0.0, 1.6), box(3.9, 4.1, 2.4, 4.0)]
    lay = Layout((8.0, 4.0), walls, np.array(starts, float), np.array(goals, float))
    return to_scenario(
        lay,
        name="two_rooms",
        description="two rooms joined by one door",
        goal_size=0.6,
        sensing_radius=1.5,
        max_time=max_time,
        zonotopes=8,
    )


@pytest.fixture(scope="module")
def rooms():
    sc = two_rooms([(1.0, 2.0, 0.0), (7.0, 2.0, 3.1)], [(7.0, 2.6), (1.0, 1.4)])
    polys = cover_scenario(sc).polygons
    doors = find_doors(sc.bounds, sc.obstacle_union)
    board = passage_board([], doors, sc, polys, EventLog(), reach=sc.sensing_radius)
    return sc, polys, board


def _cell(polys, x, y):
    return next(i for i, p in enumerate(polys) if p.contains(shapely.Point(x, y)))


def _agent(index, x, cells, y=2.0):
    plan = SimpleNamespace(stages=[SimpleNamespace(cell=c) for c in cells])
    return SimpleNamespace(index=index, plan=plan, stage=0, pose=np.array([x, y, 0.0]), stop_rank=0)


def test_a_route_crosses_a_door_where_two_cells_on_its_two_sides_follow(rooms):
    _, polys, board = rooms
    assert isinstance(board, DoorBoard) and len(board.doors) == 1 and is_door(board, 0)
    west, east = _cell(polys, 3.0, 2.0), _cell(polys, 5.0, 2.0)
    far_west = _cell(polys, 0.5, 0.5)
    assert board.traversal(SimpleNamespace(stages=[]), 0) is None
    plan = SimpleNamespace(stages=[SimpleNamespace(cell=c) for c in (west, east)])
    k, entry, exit_, ahead = board.traversal(plan, 0)
    assert (k, ahead) == (0, 0)
    assert board.mouths[0][entry][0] < 4.0 < board.mouths[0][exit_][0]
    back = SimpleNamespace(stages=[SimpleNamespace(cell=c) for c in (east, west)])
    assert board.traversal(back, 0)[1:3] == (exit_, entry)
    if far_west != west:  # one cell before the crossing: still requested (DOOR_AHEAD = 1)
        plan = SimpleNamespace(stages=[SimpleNamespace(cell=c) for c in (far_west, west, east)])
        assert board.traversal(plan, 0)[3] == 1
    same_side = SimpleNamespace(stages=[SimpleNamespace(cell=c) for c in (west, west)])
    assert board.traversal(same_side, 0) is None
    assert not board.cell_inside(0).any()  # no cell lies in a door: doors are crossed


def test_the_door_is_granted_first_come_first_served_and_only_near_it(rooms):
    """Two robots at the two sides of the door: the first to ask is granted, the other
    holds (its hold names the first); a robot farther than DOOR_REACH makes no claim while
    it is away, even with nobody else around, and is granted once it has asked there."""
    sc, polys, _ = rooms
    doors = find_doors(sc.bounds, sc.obstacle_union)
    board = passage_board([], doors, sc, polys, EventLog(), reach=sc.sensing_radius)
    west, east = _cell(polys, 3.0, 2.0), _cell(polys, 5.0, 2.0)
    a = _agent(0, 2.6, [west, east])
    b = _agent(1, 5.4, [east, west])
    board.update(0, 0.0, {"a": a}, ["a"], {"a": {}})  # a asks first
    agents, deaf = {"a": a, "b": b}, {"a": {}, "b": {}}  # they do not hear each other
    for step in range(1, PROPAGATE + 2):
        board.update(step, step * 0.3, agents, ["a", "b"], deaf)
    assert board.own("a").state == "granted" and board.own("b").state == "request"
    view = board.view("b", board.zones)
    entering = np.array([[5.4, 2.0, 3.1], [5.1, 2.0, 3.1], [4.8, 2.0, 3.1], [4.5, 2.0, 3.1]])
    assert view.holder(entering) == "a"
    # far from the door (beyond DOOR_REACH of its zone), alone: asks, is not granted
    board = passage_board([], doors, sc, polys, EventLog(), reach=sc.sensing_radius)
    x = 4.0 - 0.1 - DOOR_DEPTH - DOOR_REACH - 0.3
    c = _agent(0, x, [west, east], y=2.0)
    for step in range(PROPAGATE + 2):
        board.update(step, step * 0.3, {"c": c}, ["c"], {"c": {}})
    assert board.own("c").passage == -1  # out of the door's reach: no claim (nor key) yet
    c.pose = np.array([3.0, 2.0, 0.0])
    first = PROPAGATE + 2
    board.update(first, first * 0.3, {"c": c}, ["c"], {"c": {}})
    assert board.own("c").state == "request"  # asks once at the door's manager
    for step in range(first + 1, first + PROPAGATE + 1):
        board.update(step, step * 0.3, {"c": c}, ["c"], {"c": {}})
    assert board.own("c").state == "granted"


def test_a_map_without_doors_gets_the_plain_board():
    sc = load("corridor:seed=0")
    zones = narrow_passages(sc.bounds, sc.obstacle_union)
    polys = cover_scenario(sc).polygons
    doors = find_doors(sc.bounds, sc.obstacle_union)
    board = passage_board(zones, doors, sc, polys, EventLog(), reach=1.5)
    assert type(board) is PassageBoard and not is_door(board, 0)


# -- a head-on meeting at a door ------------------------------------------------------------

WEST = [(1.0, 2.0, 0.0), (1.0, 3.2, 0.0), (2.4, 1.0, 0.0)]
EAST = [(7.0, 2.0, 3.14), (7.0, 0.8, 3.14), (5.6, 3.0, 3.14)]
THREE_A_SIDE = (
    [*WEST, *EAST],
    [(7.0, 2.6), (6.8, 3.3), (5.6, 1.2), (1.0, 1.4), (1.2, 0.8), (2.4, 3.0)],
)


@pytest.mark.slow
def test_three_robots_a_side_through_one_door_arrive_with_door_claims(tmp_path):
    """Three robots each side of the door, every one to the other room: without door
    claims they meet in the door and some are still out when time runs out (40 s: three
    on the doors branch, one since the parked-body fallback and the passage merge); with
    them every robot arrives, without contact (the independent oracle)."""
    import zonoenv
    from controllers import AbstractionController, run_episode
    from controllers.abstraction.store import ControllerCache

    from .oracle import find_contacts

    sc = two_rooms(*THREE_A_SIDE)
    cache = ControllerCache(tmp_path)
    arrived = {}
    for claims in (True, False):
        env = zonoenv.parallel_env(sc)
        policy = AbstractionController(cache=cache, progress=False, door_claims=claims)
        rec = run_episode(env, policy, seed=0)
        arrived[claims] = sum(bool(i["reached"]) for i in rec["final"].values())
        report = find_contacts(sc, rec["poses"], rec["actions"], env.start_times)
        assert not report.contacts and rec["collisions"] == []
        if claims:
            assert policy.log.count("grant") >= 6 and policy.log.count("hold") >= 1
    assert arrived[True] == 6 and arrived[False] < 6, arrived


def test_a_refuge_through_a_door_another_robot_holds_is_refused():
    """``doorways:n_robots=10`` layout 53535937: robot_2 waited in a door's exit for
    robot_9 coming out, and each one's refuge lay behind the other, through the door:
    they took refuges in turn until the time limit. A way that crosses a door another
    robot holds (granted or inside) is now refused; one that stays in the room, or a
    door held by no one else, is not."""
    from controllers.coordination.doors import crosses_held_door
    from controllers.coordination.passages import Claim

    sc = two_rooms([(1.0, 2.0, 0.0), (7.0, 2.0, 3.1)], [(7.0, 2.6), (1.0, 1.4)])
    polys = cover_scenario(sc).polygons
    doors = find_doors(sc.bounds, sc.obstacle_union)
    board = passage_board([], doors, sc, polys, EventLog(), reach=sc.sensing_radius)
    west, east = _cell(polys, 3.0, 2.0), _cell(polys, 5.0, 2.0)
    far_west = _cell(polys, 0.5, 0.5)
    through = SimpleNamespace(stages=[SimpleNamespace(cell=c) for c in (west, east)])
    stays = SimpleNamespace(stages=[SimpleNamespace(cell=c) for c in (west, far_west)])
    assert not crosses_held_door(board, through, "robot_0")  # nobody holds it
    board.tables["robot_0"] = {"robot_1": Claim("robot_1", 1, 0, 0, 1, 0, 0, "granted")}
    assert crosses_held_door(board, through, "robot_0")
    assert not crosses_held_door(board, stays, "robot_0")
    board.tables["robot_0"] = {"robot_0": Claim("robot_0", 0, 0, 0, 0, 1, 0, "granted")}
    assert not crosses_held_door(board, through, "robot_0")  # its own grant
    assert not crosses_held_door(None, through, "robot_0")

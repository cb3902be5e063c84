"""Passage claims (controllers/coordination/passages.py): mouths, conflicts, first come
first served grants, one-hop relaying over the sensing graph, holds."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import shapely

from controllers.coordination.agent import CoordinationAgent
from controllers.coordination.messages import EventLog
from controllers.coordination.passages import (
    FORGET_STEPS,
    PATIENCE,
    PROPAGATE,
    Claim,
    PassageBoard,
    passage_mouths,
)
from controllers.coordination.reservations import HOLD_STEPS, narrow_passages, passage_holder
from zonoenv.scenario import load


def test_mouths_of_the_junction_and_the_corridor():
    """An X junction's one cross-shaped passage has its four arm ends as mouths; a
    corridor has its two ends (checked against the generator's geometry)."""
    sc = load("junction:n_robots=10,seed=0")
    zones = narrow_passages(sc.bounds, sc.obstacle_union)
    (m,) = passage_mouths(zones, sc.bounds, sc.obstacle_union)
    size = sc.bounds[0][1]
    c, room = size / 2, 4.11
    want = np.array([(c, room), (room, c), (c, size - room), (size - room, c)])
    got = sorted(map(tuple, np.round(m, 1)))
    assert got == sorted(map(tuple, np.round(want, 1)))
    sc = load("corridor:seed=0")
    zones = narrow_passages(sc.bounds, sc.obstacle_union)
    (m,) = passage_mouths(zones, sc.bounds, sc.obstacle_union)
    assert len(m) == 2 and abs(m[0, 1] - m[1, 1]) < 1e-6


@pytest.mark.parametrize(
    ("a", "b", "conflict"),
    [
        ((0, 1), (1, 0), True),  # head-on through a corridor
        ((0, 1), (0, 1), False),  # in file
        ((0, 2), (0, 3), False),  # same entry, different exits: they follow each other
        ((0, 2), (1, 2), False),  # merge into one exit arm
        ((0, 2), (1, 3), False),  # cross at the centre, every arm one way
        ((0, 2), (2, 3), True),  # one arm both ways
        ((0, -1), (1, 0), True),  # ends inside, the other comes out where it enters
        ((0, -1), (1, 2), True),  # ends inside: only robots from its own mouth follow
        ((0, -1), (0, 2), False),
    ],
)
def test_conflicts_are_arms_used_both_ways(a, b, conflict):
    x = Claim("a", 0, 0, 0, *a)
    y = Claim("b", 1, 0, 0, *b)
    assert x.conflicts(y) is conflict
    assert y.conflicts(x) is conflict
    assert not x.conflicts(Claim("c", 2, 0, 1, *b))  # another passage
    assert not x.conflicts(Claim("d", 3, 0))  # a release


def _corridor_board():
    zone = shapely.box(0.0, -0.5, 4.0, 0.5)
    shapely.prepare(zone)
    mouths = [np.array([[0.0, 0.0], [4.0, 0.0]])]
    # covering cells: a row of 1 m cells from x = -2 to 6 (centres)
    centres = np.column_stack([np.arange(-2.0, 6.5, 1.0), np.zeros(9)])
    return PassageBoard([zone], mouths, centres, EventLog())


def _agent(index, x, cells):
    stages = [SimpleNamespace(cell=c) for c in cells]
    plan = SimpleNamespace(stages=stages)
    return SimpleNamespace(
        index=index, plan=plan, stage=0, pose=np.array([x, 0.0, 0.0]), stop_rank=0
    )


def test_older_request_wins_and_the_other_waits_until_release():
    """Two robots at opposite mouths, within R of each other: the first to request is
    granted after PROPAGATE steps, the other waits (and its hold names the first)
    until the first has left the passage and its apron."""
    board = _corridor_board()
    east = _agent(0, -1.5, [0, 1, 2, 3, 4, 5, 6, 7])  # from x=-2 .. to 5: mouth 0 -> 1
    west = _agent(1, 5.5, [8, 7, 6, 5, 4, 3, 2, 1])  # the other way
    agents = {"east": east, "west": west}
    infos = {"east": {"neighbors": ("west",)}, "west": {"neighbors": ("east",)}}
    board.update(0, 0.0, {"east": east}, ["east"], {"east": {}})  # east asks first
    for step in range(1, PROPAGATE + 2):
        board.update(step, step * 0.3, agents, ["east", "west"], infos)
    assert board.own("east").state == "granted" and east.stop_rank == -1
    assert board.own("west").state == "request" and west.stop_rank == 0
    view = board.view("west", board.zones)
    entering = np.array([[5.5, 0.0, 0.0], [4.9, 0.0, 0.0], [4.3, 0.0, 0.0], [3.8, 0.0, 0.0]])
    assert view.holder(entering) == "east"
    assert passage_holder(entering, view, []) == "east"  # reservations delegates
    east.pose = np.array([2.0, 0.0, 0.0])
    board.update(10, 3.0, agents, ["east", "west"], infos)
    assert board.own("east").state == "inside"
    east.pose = np.array([4.8, 0.0, 0.0])  # out, but still in the apron
    board.update(11, 3.3, agents, ["east", "west"], infos)
    assert board.own("east").state == "inside"
    east.pose, east.stage = np.array([6.5, 0.0, 0.0]), 7
    board.update(12, 3.6, agents, ["east", "west"], infos)
    assert board.own("east").passage == -1  # released
    board.update(13, 3.9, agents, ["east", "west"], infos)
    assert board.own("west").state == "granted"
    kinds = [e["kind"] for e in board.log.events]
    assert {"claim", "grant", "release"} <= set(kinds)


def test_claims_travel_one_hop_per_step_and_are_forgotten():
    """A claim reaches a robot two hops away after two steps (not before), and an
    entry not refreshed for FORGET_STEPS steps is dropped."""
    board = _corridor_board()
    a = _agent(0, 2.0, [4, 5, 6])  # inside the passage
    b = _agent(1, 6.0, [8])  # relays
    c = _agent(2, 8.0, [8])
    agents = {"a": a, "b": b, "c": c}
    chain = {"a": {"neighbors": ("b",)}, "b": {"neighbors": ("a", "c")}, "c": {"neighbors": ("b",)}}
    board.update(0, 0.0, agents, ["a", "b", "c"], chain)
    assert board.own("a").state == "inside"
    assert "a" not in board.tables["c"]
    board.update(1, 0.3, agents, ["a", "b", "c"], chain)
    assert "a" in board.tables["b"] and "a" not in board.tables["c"]
    board.update(2, 0.6, agents, ["a", "b", "c"], chain)
    assert board.tables["c"]["a"].state == "inside"
    alone = {n: {} for n in agents}
    for step in range(3, FORGET_STEPS + 4):
        board.update(step, step * 0.3, agents, ["a", "b", "c"], alone)
    assert "a" not in board.tables["c"]


def test_a_robot_alone_without_a_grant_holds():
    """With nobody heard, a robot still holds before the passage until it is granted."""
    board = _corridor_board()
    r = _agent(0, -1.5, [0, 1, 2, 3])
    board.update(0, 0.0, {"r": r}, ["r"], {"r": {}})
    view = board.view("r", board.zones)
    entering = np.array([[-1.5, 0.0, 0.0], [-1.0, 0.0, 0.0], [-0.5, 0.0, 0.0], [0.1, 0.0, 0.0]])
    assert view.holder(entering) == "passage"
    for step in range(1, PROPAGATE + 1):
        board.update(step, step * 0.3, {"r": r}, ["r"], {"r": {}})
    assert board.own("r").state == "granted"
    assert view.holder(entering) is None


def test_the_passage_manager_serialises_robots_that_do_not_hear_each_other():
    """With a reach (the passage's manager), two robots at opposite mouths that hear
    nobody are not both granted: the older request goes first. Without it (relay only)
    both are granted, which is the race the manager removes."""
    for reach, both in ((1.5, False), (None, True)):
        board = _corridor_board()
        board.reach = reach
        east = _agent(0, -0.5, [1, 2, 3, 4, 5, 6, 7])
        west = _agent(1, 4.5, [7, 6, 5, 4, 3, 2, 1])
        agents = {"east": east, "west": west}
        deaf = {"east": {}, "west": {}}
        for step in range(PROPAGATE + 2):
            board.update(step, step * 0.3, agents, ["east", "west"], deaf)
        states = {board.own("east").state, board.own("west").state}
        assert (states == {"granted"}) is both
        if not both:
            assert board.own("east").state == "granted"  # index breaks the tie
            assert board.own("west").state == "request"


def test_with_a_manager_only_robots_at_the_passage_claim_and_are_granted():
    """With a reach, a robot farther than it from the passage makes no claim (so it
    is neither granted on what it alone knows nor keeps an old key that blocks the
    robots at the passage); it requests when it reaches the manager, keyed from then.
    (Before, both robots were granted at once, east on its own and west at the
    manager, and met head on: corridor:n_robots=10, seed 2099915057.)"""
    board = _corridor_board()
    board.reach = 1.5
    east = _agent(0, -3.0, [0, 1, 2, 3, 4, 5, 6, 7])  # 3 m from the passage: out of reach
    west = _agent(1, 4.5, [7, 6, 5, 4, 3, 2, 1])
    agents = {"east": east, "west": west}
    deaf = {"east": {}, "west": {}}
    for step in range(PROPAGATE + 2):
        board.update(step, step * 0.3, agents, ["east", "west"], deaf)
    assert board.own("east").passage == -1 and east.stop_rank == 0
    assert board.own("west").state == "granted"
    east.pose = np.array([-1.0, 0.0, 0.0])  # now at the manager: asks, and waits
    board.update(10, 3.0, agents, ["east", "west"], deaf)
    mine = board.own("east")
    assert (mine.state, mine.since) == ("request", 10)
    for step in range(11, 11 + PROPAGATE + 1):
        board.update(step, step * 0.3, agents, ["east", "west"], deaf)
    assert board.own("east").state == "request"
    assert board.blocker("east", board.own("east")) == "west"


def test_granted_robots_at_one_mouth_go_in_one_at_a_time():
    """Two robots granted at the same mouth: the later one holds before the passage
    until the earlier one is inside (two granted side by side at a mouth jammed for good
    on corridor:n_robots=10, seed 97166070), then goes."""
    board = _corridor_board()
    first = _agent(0, -0.8, [1, 2, 3, 4, 5, 6, 7])
    second = _agent(1, -0.6, [1, 2, 3, 4, 5, 6, 7])
    agents = {"first": first, "second": second}
    near = {"first": {"neighbors": ("second",)}, "second": {"neighbors": ("first",)}}
    for step in range(PROPAGATE + 2):
        board.update(step, step * 0.3, agents, ["first", "second"], near)
    assert board.own("first").state == board.own("second").state == "granted"
    view = board.view("second", board.zones)
    entering = np.array([[-0.6, 0.0, 0.0], [-0.3, 0.0, 0.0], [0.0, 0.0, 0.0], [0.3, 0.0, 0.0]])
    assert view.holder(entering) == "first"
    assert board.view("first", board.zones).holder(entering) is None
    first.pose = np.array([0.5, 0.0, 0.0])  # in
    board.update(10, 3.0, agents, ["first", "second"], near)
    assert board.own("first").state == "inside"
    board.update(11, 3.3, agents, ["first", "second"], near)  # heard one hop later
    assert view.holder(entering) is None


def test_with_claims_a_robot_never_enters_without_a_grant():
    """The HOLD_STEPS cap of the neighbour rule does not apply to the claims of a
    corridor: a robot that has waited longer still holds (before, it stepped into the
    mouth after 100 steps, claimed 'inside' and met the robots coming the other way)."""
    board = _corridor_board()
    east = _agent(0, 5.5, [8, 7, 6, 5, 4, 3, 2, 1])
    west = _agent(1, -1.5, [0, 1, 2, 3, 4, 5, 6, 7])
    agents = {"east": east, "west": west}
    near = {"east": {"neighbors": ("west",)}, "west": {"neighbors": ("east",)}}
    board.update(0, 0.0, {"east": east}, ["east"], {"east": {}})
    for step in range(1, PROPAGATE + 2):
        board.update(step, step * 0.3, agents, ["east", "west"], near)
    entering = np.array([[-1.5, 0.0, 0.0], [-1.0, 0.0, 0.0], [-0.5, 0.0, 0.0], [0.1, 0.0, 0.0]])
    view = board.view("west", board.zones)
    assert view.holder(entering) == "east"  # it has been holding before the corridor
    me = SimpleNamespace(zones=view, held=HOLD_STEPS + 5)
    pred = SimpleNamespace(states=entering)
    assert CoordinationAgent._passage_holder(me, pred, []) == "east"
    # before a junction (a third mouth) the cap stays: it enters after HOLD_STEPS
    board.mouths = [np.array([[0.0, 0.0], [4.0, 0.0], [2.0, 5.0]])]
    assert CoordinationAgent._passage_holder(me, pred, []) is None


def test_with_a_manager_a_request_held_by_a_grant_is_overtaken_for_patience_steps():
    """With a manager, at a junction (a third mouth, 2, on the corridor's side): ``old``
    (2 -> 0) waits for ``inside`` (0 -> 1); ``new`` (0 -> 1, requested later) conflicts
    only with ``old``, which could not go anyway, and does not come out where ``old``
    waits, so it is granted; once ``old`` has waited PATIENCE steps, later robots wait
    for it. Granted claims never conflict. A corridor stays strict."""
    corridor = _corridor_board()
    corridor.reach = 1.5
    assert not _overtakes(corridor, _agent(1, 4.5, [7, 6, 5, 4, 3, 2, 1]))
    zone = corridor.zones[0]
    mouths = [np.array([[0.0, 0.0], [4.0, 0.0], [2.0, 0.5]])]
    centres = np.vstack([corridor.centres, [[2.0, 1.5]]])  # cell 9: above mouth 2
    board = PassageBoard([zone], mouths, centres, EventLog(), reach=1.5)
    old = _agent(1, 2.0, [9, 4, 3, 2, 1, 0])
    old.pose = np.array([2.0, 1.5, 0.0])
    assert _overtakes(board, old)


def _overtakes(board, old) -> bool:
    """Run the overtaking case on ``board``; whether ``new`` overtook ``old``."""
    inside = _agent(0, 0.5, [3, 4, 5, 6, 7])
    agents = {"inside": inside, "old": old}
    deaf = {n: {} for n in ("inside", "old", "new", "late")}
    for step in range(PROPAGATE + 1):
        board.update(step, step * 0.3, agents, list(agents), deaf)
    assert board.own("inside").state == "inside" and board.own("old").state == "request"
    agents["new"] = _agent(2, -0.5, [1, 2, 3, 4, 5, 6, 7])
    for step in range(PROPAGATE + 1, 2 * PROPAGATE + 2):
        board.update(step, step * 0.3, agents, list(agents), deaf)
    if board.own("new").state != "granted":
        assert board.blocker("new", board.own("new"), 2 * PROPAGATE + 2) == "old"
        return False
    assert board.own("old").state == "request"  # new overtook the held request
    start = board.own("old").since
    for step in range(2 * PROPAGATE + 2, start + PATIENCE):
        board.update(step, step * 0.3, agents, list(agents), deaf)
    agents["late"] = _agent(3, -0.8, [1, 2, 3, 4, 5, 6, 7])  # asks after PATIENCE
    for step in range(start + PATIENCE, start + PATIENCE + PROPAGATE + 3):
        board.update(step, step * 0.3, agents, list(agents), deaf)
    assert board.own("late").state == "request"  # old has waited PATIENCE: it goes next
    assert board.blocker("late", board.own("late"), start + PATIENCE + 9) == "old"
    granted = [board.own(n) for n in agents if board.own(n).state in ("granted", "inside")]
    assert not any(a.conflicts(b) for a in granted for b in granted)
    return True


def test_the_apron_is_around_the_mouths_and_outside_the_passage():
    board = _corridor_board()
    assert board.in_apron(0, np.array([-0.5, 0.0, 0.0]))  # 0.5 m before mouth 0
    assert board.in_apron(0, np.array([4.9, 0.3, 0.0]))
    assert not board.in_apron(0, np.array([2.0, 0.0, 0.0]))  # inside the passage
    assert not board.in_apron(0, np.array([-1.5, 0.0, 0.0]))  # farther than APRON


def test_a_traversal_is_never_served_from_another_plans_cache_entry():
    """The traversal cache is keyed by the plan's id: a plan freed and a new one given the
    same id (CPython reuses them) must not get the old plan's answer."""
    board = _corridor_board()
    through = SimpleNamespace(stages=[SimpleNamespace(cell=c) for c in (0, 1, 2, 3, 4, 5, 6)])
    away = SimpleNamespace(stages=[SimpleNamespace(cell=c) for c in (1, 0)])
    assert board.traversal(through, 0)[0] == 0
    # the entry a freed plan of the same id would have left behind
    board._trav[(id(away), 0)] = (through, board.traversal(through, 0))
    assert board.traversal(away, 0) is None

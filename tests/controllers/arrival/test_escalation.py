"""The escalation's ways out of a deadlock at a passage (controllers/arrival/escalation.py)
and the rank of a robot on its way to a refuge (controllers/arrival/layer.py).

* **Release.** A member that holds a passage from outside it gives its claim up.
  ``doorways:n_robots=10`` at bench seed 5261, episodes 6, 12 and 19: a robot came out of
  a door with its goal beside the mouth, kept its inside claim (within ``OUT`` apron radii
  of the mouth it leaves by), and the robots waiting to go in the other way stood,
  outside the apron, on its goal. Each waited for the other; no re-route or refuge
  existed (the room is a few covering cells, all on someone's route), and every one of
  ~350 deadlocks was logged ``unresolved`` until the time limit.
* **A refuge in a cell that holds someone**, clear of their bodies, where every other
  refuge lies behind a door: episode 9, two robots face to face at a door's mouth.
* **A way that changes nothing is no way**: the refuge the robot is bound for already.
* **A robot on its way to a refuge decides before those it gave way to.** Ranked below
  the robot that held the door, it planned around it and stood: ``doorways:n_robots=10``
  episode 7 and ``junction:n_robots=10`` episode 11 at bench seed 8191 (6 and 3 of 10
  home, one refuge per deadlock, the same robot to the same refuge 68 and 70 times).
* **A refugee goes back once it is in its refuge, or once the robots it gave way to no
  longer need its place** (:func:`~controllers.arrival.escalation.leave_refuges`). Sent
  back as soon as it stood, held up on its way there, it stood where it gave way and
  the same deadlock came back the next step (the refuge ping-pong):
  ``maze:n_robots=10`` at bench seed 5261, episode 15, robot_6 and robot_8 (262
  refuge / resume each with the DET ranking of plans, 27 refuges and 9 of 10 home on
  main ``ed27fc2`` without it).
"""

from __future__ import annotations

import numpy as np
import pytest
import shapely

import zonoenv
from controllers.abstraction.planner import OfflinePlanner
from controllers.abstraction.store import ControllerCache
from controllers.arrival.board import BoardRobot, ClaimState, step_board
from controllers.arrival.directives import WaitReason
from controllers.arrival.escalation import (
    _refuge,
    _same_refuge,
    leave_refuges,
    releasable,
    still_needs,
    yields_to,
)
from controllers.arrival.fleet import RobotView, Shelter
from controllers.arrival.layer import ArrivalLayer, goal_target, on_way_to_refuge
from controllers.arrival.parking import ParkingMap
from controllers.arrival.passages import Passage, PassageKind, _passage
from controllers.arrival.target import Target, TargetKind
from controllers.arrival.traversal import Traversal
from controllers.arrival.waitfor import Wait, deadlocks
from zonoenv.scenario import Region

from .test_episodes import NOISE, episode
from .test_liveness import _shared_cache


def door() -> Passage:
    """A 0.8 m door in a wall along y = 0, its zone 0.6 m deep; mouths S (0) and N (1)."""
    zone = shapely.box(-0.4, -0.6, 0.4, 0.6)
    return _passage(0, PassageKind.DOOR, zone, np.array([[0.0, -0.6], [0.0, 0.6]]), 0.6)


def _claims_out_of_the_door():
    """robot_0 came through northwards and stands 0.6 m past the north mouth (inside
    claim kept); robot_1 north of it requests the door southwards."""
    p = [door()]
    first = [BoardRobot("robot_0", 0, np.array([0.0, 0.0]), Traversal(0, -1, 1, 0))]
    claims = step_board(p, {}, first, 0).claims
    out = BoardRobot("robot_0", 0, np.array([0.0, 1.2]), None)
    waiting = BoardRobot("robot_1", 1, np.array([0.1, 2.0]), Traversal(0, 1, 0, 0))
    step = step_board(p, claims, [out, waiting], 1)
    return p, step, {"robot_0": out.pose, "robot_1": waiting.pose}, [out, waiting]


def test_a_holder_standing_outside_its_door_that_a_member_waits_for_may_release():
    p, step, poses, _ = _claims_out_of_the_door()
    assert step.claims["robot_0"].state is ClaimState.INSIDE  # kept on its way out
    assert step.claims["robot_1"].state is ClaimState.REQUEST  # waits for it
    assert releasable(p, ("robot_0", "robot_1"), poses, step.claims) == ["robot_0"]
    # not when the one waiting for it is no member of the cycle
    assert releasable(p, ("robot_0",), poses, step.claims) == []
    # not from inside the zone: there it clears the door first
    inside = {**poses, "robot_0": np.array([0.0, 0.3])}
    assert releasable(p, ("robot_0", "robot_1"), inside, step.claims) == []


def test_a_released_claim_lets_the_robot_waiting_at_the_mouth_in():
    p, step, _, robots = _claims_out_of_the_door()
    claims = dict(step.claims)
    claims.pop("robot_0")  # the escalation's release
    nxt = step_board(p, claims, robots, 2)
    assert "robot_0" not in nxt.claims  # no passage ahead: it does not claim again
    assert nxt.claims["robot_1"].state is ClaimState.GRANTED


def _target(kind: TargetKind, x0: float, y0: float) -> Target:
    """A target of ``kind`` into the 0.6 m box at ``(x0, y0)`` (its plan is not read)."""
    box = Region.box(x0, x0 + 0.6, y0, y0 + 0.6)
    return Target(kind, box, None, Region.box(5.0, 5.6, 5.0, 5.6))


def test_the_refuge_a_robot_is_bound_for_already_is_no_way():
    cur = _target(TargetKind.REFUGE, 1.0, 1.0)
    assert _same_refuge(cur, _target(TargetKind.REFUGE, 1.0, 1.0))
    assert not _same_refuge(cur, _target(TargetKind.REFUGE, 2.0, 1.0))
    # from its goal, a refuge there is a change of target (it frees what it waits for)
    goal = _target(TargetKind.GOAL, 1.0, 1.0)
    assert not _same_refuge(goal, _target(TargetKind.REFUGE, 1.0, 1.0))


def test_a_robot_ranks_as_a_holder_only_on_its_way_to_a_refuge():
    refuge = _target(TargetKind.REFUGE, 1.0, 1.0)
    assert on_way_to_refuge(refuge, np.array([0.0, 0.0, 0.3]))
    assert not on_way_to_refuge(refuge, np.array([1.3, 1.3, 0.3]))  # in it: it waits there
    assert not on_way_to_refuge(_target(TargetKind.GOAL, 1.0, 1.0), np.array([0.0, 0.0]))


@pytest.fixture(scope="module")
def planner(tmp_path_factory):
    cache = ControllerCache(tmp_path_factory.mktemp("controllers"))
    return OfflinePlanner(zonoenv.load("paper"), cache=cache, progress=False)


def _view(planner, name: str, index: int, pose, plan, stage=0, blockers=(), yields=0):
    """A live robot standing at ``pose`` ``(3,)`` on ``plan`` (its decided step keeps it
    there), with the robots in the way of its wanted path ``blockers``."""
    pose = np.asarray(pose, dtype=np.float64)
    return RobotView(name, index, pose, plan, stage, np.stack([pose, pose]), True, True,
                     True, None, tuple(blockers), (), False, 0.1, planner.margin(index),
                     (-1, -yields, index))  # fmt: skip


def _refugee(planner):
    """On ``paper``: robot_0 gave way to robot_1 and was sent to a refuge; it stands at
    (3.0, 3.1), on its way there. robot_1 stands at its goal, its remaining route its
    goal cell only, so robot_0's way home meets neither robot_1's route nor the cells
    that hold it: only robot_1's blockers say it needs robot_0 out of its way."""
    sc = planner.scenario
    layer = ArrivalLayer(planner, {n: goal_target(planner.plan(i), sc.robots[i].goal)
                                   for i, n in enumerate(("robot_0", "robot_1"))},
                         [], ParkingMap(planner.grid, {}))  # fmt: skip
    pose = np.array([3.0, 3.1, 0.0])
    region, plan = layer.replanner.refuge(0, pose, avoid_cells=[17])  # not where it stands
    layer.targets["robot_0"] = layer.targets["robot_0"].refuge(region, plan)
    assert on_way_to_refuge(layer.targets["robot_0"], pose)
    p1 = planner.plan(1)
    goal1 = np.array([*sc.robots[1].goal.polygon.centroid.coords[0], 0.0])
    return layer, pose, plan, p1, goal1


def _leave(layer, robots, shelters=None):
    shelters = dict(shelters or {"robot_0": Shelter(("robot_1",))})
    targets, waits, events = {}, [], []
    leave_refuges(layer, robots, {}, {}, shelters, targets, waits, events)
    return shelters, targets, waits, [e.kind for e in events]


def test_a_refugee_held_up_on_its_way_waits_while_the_robot_it_gave_way_to_stands_for_it(
    planner,
):
    """The ping-pong: sent back as soon as it stood, it stood where it had given way,
    robot_1 stood for it again, and the same deadlock came back the next step."""
    layer, pose, plan, p1, goal1 = _refugee(planner)
    last = len(p1.stages) - 1
    robots = {"robot_0": _view(planner, "robot_0", 0, pose, plan),
              "robot_1": _view(planner, "robot_1", 1, goal1, p1, last, ("robot_0",))}  # fmt: skip
    shelters, targets, waits, kinds = _leave(layer, robots)
    assert kinds == [] and targets == {} and "robot_0" in shelters
    assert waits == [Wait("robot_0", "robot_1", WaitReason.REFUGE)]
    # the wait-for graph sees it: with robot_1 standing for it, a deadlock the escalation
    # breaks again (by another way: the refuge it is bound for is no way)
    blocked = Wait("robot_1", "robot_0", WaitReason.BLOCKED)
    assert deadlocks([*waits, blocked], {"robot_0", "robot_1"}) == [("robot_0", "robot_1")]


def test_a_refugee_goes_back_from_its_refuge_or_once_the_robots_it_gave_way_to_are_gone(
    planner,
):
    layer, pose, plan, p1, goal1 = _refugee(planner)
    last = len(p1.stages) - 1
    blocked = _view(planner, "robot_1", 1, goal1, p1, last, ("robot_0",))
    # in its refuge, only its way back counts (the refuge lies off robot_1's route)
    inside = np.array([*layer.targets["robot_0"].region.polygon.centroid.coords[0], 0.0])
    shelters, targets, waits, kinds = _leave(
        layer, {"robot_0": _view(planner, "robot_0", 0, inside, plan), "robot_1": blocked}
    )
    assert kinds == ["resume"] and "robot_0" not in shelters and waits == []
    assert targets["robot_0"].kind is TargetKind.GOAL
    # held up on its way, once robot_1 is gone (parked for good): nobody needs its place
    shelters, targets, waits, kinds = _leave(
        layer, {"robot_0": _view(planner, "robot_0", 0, pose, plan)}
    )
    assert kinds == ["resume"] and waits == []
    # and once robot_1 neither stands for it nor has its place on its remaining route
    free = _view(planner, "robot_1", 1, goal1, p1, last)
    shelters, targets, waits, kinds = _leave(
        layer, {"robot_0": _view(planner, "robot_0", 0, pose, plan), "robot_1": free}
    )
    assert kinds == ["resume"] and waits == []


def test_of_two_refugees_held_up_on_their_ways_neither_goes_back_before_the_other_is_out(
    planner,
):
    """Each gave way to the other and stands short of its refuge. Sent back first (it
    has the higher priority), robot_0 stood where it had given way with robot_1 still in
    its way: ``junction:n_robots=10`` episode 18 at bench seed 5261 (50 refuges and 50
    ``resume``). It goes first only once robot_1 is in its refuge, or from its own."""
    layer, pose, plan, _, _ = _refugee(planner)
    sc = planner.scenario
    start1 = np.asarray(sc.robots[1].start, dtype=np.float64)
    region1, plan1 = layer.replanner.refuge(1, start1, avoid_cells=[15])
    layer.targets["robot_1"] = layer.targets["robot_1"].refuge(region1, plan1)
    both = {"robot_0": Shelter(("robot_1",)), "robot_1": Shelter(("robot_0",))}
    # each stands in the other's way; robot_0 has the higher priority
    r0 = _view(planner, "robot_0", 0, pose, plan, 0, ("robot_1",), yields=2)
    short = _view(planner, "robot_1", 1, start1, plan1, 0, ("robot_0",), yields=1)
    assert not yields_to(r0, False, short, both, layer.targets)
    _, targets, waits, kinds = _leave(layer, {"robot_0": r0, "robot_1": short}, both)
    assert kinds == [] and targets == {}
    assert Wait("robot_0", "robot_1", WaitReason.REFUGE) in waits
    assert Wait("robot_1", "robot_0", WaitReason.REFUGE) in waits  # a cycle: a deadlock
    # robot_1 in its refuge: robot_0, the higher, goes back first (as before)
    there = np.array([*region1.polygon.centroid.coords[0], 0.0])
    sheltered = _view(planner, "robot_1", 1, there, plan1, 0, ("robot_0",), yields=1)
    assert yields_to(r0, False, sheltered, both, layer.targets)
    assert yields_to(r0, True, short, both, layer.targets)  # from its own refuge, too
    # the lower one never goes first
    assert not yields_to(_view(planner, "robot_0", 0, pose, plan), True, short, both,
                         layer.targets)  # fmt: skip


def test_a_refugee_held_up_on_its_way_can_be_sent_to_another_refuge(planner):
    """Where no way of a deadlock is left, a member that stands short of its refuge
    (found again: no way) gets a refuge in another cell."""
    layer, pose, plan, p1, goal1 = _refugee(planner)
    other = _view(planner, "robot_1", 1, goal1, p1, len(p1.stages) - 1)
    first = _refuge(layer, _view(planner, "robot_0", 0, pose, plan), [other], {})
    assert first is not None
    layer.targets["robot_0"] = first
    m = _view(planner, "robot_0", 0, pose, first.plan)
    again = _refuge(layer, m, [other], {})
    assert again is not None and _same_refuge(first, again)
    elsewhere = _refuge(layer, m, [other], {}, elsewhere=True)
    assert elsewhere is not None and not _same_refuge(first, elsewhere)
    assert elsewhere.plan.route.cells[-1] != first.plan.route.cells[-1]
    assert elsewhere.back is first.back  # it still comes back to its goal


def test_a_robot_given_way_to_needs_a_refugee_held_up_on_its_way_where_it_stands(planner):
    """``still_needs``: the way back counts always; the refugee's place (the cells that
    hold it) and being in the other's way count until it is in its refuge."""
    p1 = planner.plan(1)
    b = _view(planner, "robot_1", 1, planner.scenario.robots[1].start, p1)
    route = {st.cell for st in p1.stages}
    off = set(range(planner.covering.m)) - route
    c = next(iter(route))
    assert still_needs("robot_0", True, frozenset(), {c}, b, set())  # its way back
    assert still_needs("robot_0", False, frozenset(), set(), b, {c}) is False
    assert still_needs("robot_0", False, frozenset({c}), set(off), b, set())  # its place
    assert not still_needs("robot_0", True, frozenset({c}), set(off), b, set())
    blocked = _view(planner, "robot_1", 1, planner.scenario.robots[1].start, p1, 0, ["robot_0"])
    assert still_needs("robot_0", False, frozenset(off), set(off), blocked, set())
    assert not still_needs("robot_0", True, frozenset(off), set(off), blocked, set())


@pytest.mark.slow
@pytest.mark.parametrize(
    "label, seed",
    [
        # bench seed 5261, episodes 6, 12 and 19: the robot out of the door stood for the
        # robots waiting on its goal (2, 7 and 6 of 10 home, ~350 `unresolved` each);
        # episode 8 stood the same way with the first form of the third refuge pass
        ("doorways:n_robots=10", 364252735),
        ("doorways:n_robots=10", 207807650),
        ("doorways:n_robots=10", 727739124),
        ("doorways:n_robots=10", 1572706808),
        # episode 9: face to face at a door's mouth, every refuge behind another door
        # (5 of 10 home, ~350 `unresolved`)
        ("doorways:n_robots=10", 2105702003),
        # bench seed 8191: the same robot to the same refuge, ranked below the holder
        ("doorways:n_robots=10", 943079388),  # episode 7, 6 of 10 home
        ("junction:n_robots=10", 429159855),  # episode 11, 3 of 10 home
    ],
)
def test_bench_episodes_that_stood_at_passages_all_arrive(label, seed):
    from controllers.evaluation.episodes import resolve_scenario

    sc = resolve_scenario(label, seed)
    rec, steps, policy = episode(sc, _shared_cache(), seed, **NOISE)
    assert all(s >= 0 for s in steps), (steps, policy.outcomes(rec["final"]))


def test_a_refuge_the_robot_was_sent_to_since_it_last_moved_is_no_way(planner):
    """The refuge hopping: a member held where it stands (it never moves) was sent every
    step to one of two refuges in turn, the ordinary pass giving the one it was not
    bound for and the pass ``elsewhere`` the other (``doorways:n_robots=10`` at bench
    seed 6043, episode 14: robot_8, cells 1 and 0, 320 refuges, 4 of 10 home). Each
    refuge a robot is handed without moving is remembered (``Shelter.since``), and none
    of them is handed again: the rotation moves on (to the other member, to giving the
    refuge up, or to ``unresolved``)."""
    from controllers.arrival.escalation import escalate

    layer, pose, _, _, goal1 = _refugee(planner)
    layer.targets["robot_0"] = layer.targets["robot_0"].back  # at its goal's plan again
    at = {"robot_0": pose, "robot_1": goal1}
    shelters, attempts, yields, sent = {}, {}, {}, []
    for _ in range(8):  # both stand where they are, whatever they are sent to
        robots = {
            n: _view(planner, n, i, at[n], layer.targets[n].plan, 0, (o,), yields.get(n, 0))
            for i, (n, o) in enumerate((("robot_0", "robot_1"), ("robot_1", "robot_0")))
        }
        targets, events = {}, []
        escalate(layer, ("robot_0", "robot_1"), robots, {}, {}, targets, shelters,
                 attempts, yields, events)  # fmt: skip
        for n, t in targets.items():
            layer.targets[n] = t
            if t.kind is TargetKind.REFUGE:
                sent.append((n, t.plan.route.cells[-1]))
    assert len(sent) >= 3, sent  # the map has more than one refuge for them
    assert len(set(sent)) == len(sent), sent  # never one a robot was sent to before
    for n in at:
        if n in shelters:
            assert shelters[n].since(at[n]) == {c for m, c in sent if m == n}
    # once it has moved in position, the memory is gone
    n = sent[0][0]
    assert shelters[n].since(at[n] + np.array([0.01, 0.0, 0.0])) == frozenset()


def test_a_route_a_member_was_re_routed_onto_from_where_it_stands_is_no_way(planner):
    """Re-routes that move no one: in a cycle of ~30 standing members of a packed fleet
    (``packed:n_robots=40`` at bench seed 3119, episode 15) each member was re-routed
    onto two routes in turn, one re-route a step, 410 in all, and none moved (8 of 40
    home). As with a refuge handed since it last moved, a re-route onto a route the
    member was re-routed onto from where it stands is no way (the rotation moves on);
    once it has moved in position it may take it again."""
    from controllers.arrival.escalation import escalate

    sc = planner.scenario
    names = ("robot_0", "robot_1")
    home = {n: goal_target(planner.plan(i), sc.robots[i].goal) for i, n in enumerate(names)}
    layer = ArrivalLayer(planner, dict(home), [], ParkingMap(planner.grid, {}))
    rerouted: dict = {}

    def ways(at) -> list[tuple[str, str, tuple]]:
        robots = {
            n: _view(planner, n, i, at[n], layer.targets[n].plan, 0, (o,))
            for i, (n, o) in enumerate((("robot_0", "robot_1"), ("robot_1", "robot_0")))
        }
        targets, events = {}, []
        escalate(layer, names, robots, {}, {}, targets, {}, {}, {}, events, None, rerouted)
        layer.targets.update(targets)
        return [(e.robot, e.kind, tuple(dict(e.detail).get("cells", ()))) for e in events]

    p0 = planner.plan(0)
    cell = p0.stages[len(p0.stages) // 2].cell  # robot_1 stands in the middle of its route
    start = np.asarray(sc.robots[0].start, float)
    at = {
        "robot_0": start,
        "robot_1": np.array([*planner.covering.polygons[cell].centroid.coords[0], 0.0]),
    }
    first = [w for w in ways(at) if w[1] == "reroute"]
    assert [w[0] for w in first] == ["robot_0"], first
    assert rerouted["robot_0"] == ((float(start[0]), float(start[1])), {first[0][2]})
    # back on its first plan, both where they were: the same re-route is no way now
    layer.targets["robot_0"] = home["robot_0"]
    assert ("robot_0", "reroute", first[0][2]) not in ways(at)
    # moved in position, it may be re-routed onto it again
    layer.targets["robot_0"] = home["robot_0"]
    at["robot_0"] = start + np.array([0.01, 0.0, 0.0])
    assert [w[:2] for w in ways(at) if w[1] == "reroute"] == [("robot_0", "reroute")]

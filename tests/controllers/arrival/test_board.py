"""Passage claims (controllers/arrival/board.py): conflicts, first come first served
grants, the bounded bypass at junctions, the file order at a mouth, inside and release,
and the holds the robots get."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from controllers.arrival.arms import find_arms
from controllers.arrival.board import (
    BYPASS,
    BoardRobot,
    ClaimState,
    step_board,
)
from controllers.arrival.directives import WaitReason
from controllers.arrival.passages import PASSAGE_WIDTH, Passage, PassageKind, _passage
from controllers.arrival.traversal import Traversal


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
        ((-1, 0), (0, -1), True),  # starts inside and leaves where the other goes in
    ],
)
def test_conflicts_are_arms_used_both_ways(a, b, conflict):
    x, y = Traversal(0, *a, 0), Traversal(0, *b, 0)
    assert x.conflicts(y) is conflict and y.conflicts(x) is conflict
    assert not x.conflicts(Traversal(1, *b, 0))  # another passage


def corridor() -> Passage:
    """A 1 m x 6 m corridor along y = 0 from x = 0 to 6, mouths at its two ends."""
    zone = shapely.box(0.0, -0.5, 6.0, 0.5)
    return _passage(0, PassageKind.CORRIDOR, zone, np.array([[0.0, 0.0], [6.0, 0.0]]), 1.0)


def junction() -> Passage:
    """A cross of two 1 m arms, 4 m long, centred at the origin; mouths E, N, W, S."""
    zone = shapely.union(shapely.box(-2, -0.5, 2, 0.5), shapely.box(-0.5, -2, 0.5, 2))
    mouths = np.array([[2.0, 0.0], [0.0, 2.0], [-2.0, 0.0], [0.0, -2.0]])
    arms = find_arms(zone, mouths, PASSAGE_WIDTH)
    return _passage(0, PassageKind.JUNCTION, zone, mouths, 1.0, arms)


def robot(name, x, y, entry, exit_, depth=np.inf, ahead=1):
    return BoardRobot(
        name, int(name[-1]), np.array([x, y]), Traversal(0, entry, exit_, ahead, depth)
    )


def test_the_older_request_wins_and_the_other_holds_until_release():
    p = [corridor()]
    west = robot("robot_2", -1.5, 0.0, 0, 1)
    step = step_board(p, {}, [west], 0)
    assert step.claims["robot_2"].state is ClaimState.GRANTED and step.holding("robot_2")
    east = robot("robot_1", 7.5, 0.0, 1, 0)  # a smaller index, but it asks later
    step = step_board(p, step.claims, [west, east], 1)
    assert step.claims["robot_1"].state is ClaimState.REQUEST
    (hold,) = step.holds["robot_1"]
    assert hold.waits_for == ("robot_2",) and hold.reason is WaitReason.PASSAGE
    # the hold closes the zone and the apron from outside, not the room beyond
    path = np.array([[7.5, 0.0, 0], [7.2, 0.0, 0], [6.9, 0.0, 0], [6.6, 0.0, 0]])
    assert hold.blocks(path) and not hold.blocks(path + np.array([0.0, 3.0, 0.0]))
    inside = robot("robot_2", 3.0, 0.0, 0, 1)
    step = step_board(p, step.claims, [inside, east], 2)
    assert step.claims["robot_2"].state is ClaimState.INSIDE
    assert step.claims["robot_1"].state is ClaimState.REQUEST
    out = robot("robot_2", 8.5, 2.0, 0, 1)
    out = BoardRobot(out.name, out.index, out.pose, None)  # out of the apron, route done
    step = step_board(p, step.claims, [out, east], 3)
    assert "robot_2" not in step.claims
    assert step.claims["robot_1"].state is ClaimState.GRANTED
    assert [e[1] for e in step.events] == ["release", "grant"]


def test_a_robot_found_inside_holds_the_passage_first():
    p = [corridor()]
    inside = BoardRobot("robot_0", 0, np.array([5.0, 0.0]), Traversal(0, -1, 0, 0))
    coming = robot("robot_1", -1.5, 0.0, 0, -1, depth=4.0)
    step = step_board(p, {}, [inside, coming], 0)
    assert step.claims["robot_0"].state is ClaimState.INSIDE
    assert step.holds["robot_1"][0].waits_for == ("robot_0",)


def test_a_file_goes_in_deepest_goal_first_then_by_key():
    p = [corridor()]
    shallow = robot("robot_0", -1.2, 0.3, 0, -1, depth=1.0)
    deep = robot("robot_1", -2.0, -0.3, 0, -1, depth=5.0)
    through = robot("robot_2", -2.4, 0.0, 0, 1)
    step = step_board(p, {}, [shallow, deep, through], 0)
    assert all(step.claims[n].state is ClaimState.GRANTED for n in step.claims)
    assert "robot_2" not in step.holds  # going through: first
    assert step.holds["robot_1"][0].waits_for == ("robot_2",)
    assert step.holds["robot_0"][0].waits_for == ("robot_1",)
    assert step.holds["robot_0"][0].reason is WaitReason.FILE
    assert step.holds["robot_0"][0].apron is None  # it waits at the zone, not the apron


def test_at_a_junction_a_request_held_by_a_grant_is_passed_a_bounded_number_of_times():
    """Mouths E=0, N=1, W=2, S=3. robot_0 holds E->W; robot_1 asks W->E (head-on: held by
    the grant). Newer requests E->N conflict with robot_1 (they come in where it goes out)
    but not with the grant, and do not come out where robot_1 waits: each is granted
    before robot_1, ``BYPASS`` times in all; the next one waits for robot_1."""
    p = [junction()]
    granted = robot("robot_0", 3.0, 0.3, 0, 2)
    step = step_board(p, {}, [granted], 0)
    old = robot("robot_1", -3.0, 0.0, 2, 0)
    step = step_board(p, step.claims, [granted, old], 1)
    claims = step.claims
    got = []
    for k in range(BYPASS + 1):
        newer = BoardRobot(f"new_{k}", 10 + k, np.array([3.0, -0.3]), Traversal(0, 0, 1, 1))
        step = step_board(p, claims, [granted, old, newer], 2 + k)
        got.append(step.claims[newer.name].state)
        claims = {n: c for n, c in step.claims.items() if n != newer.name}
    assert got == [ClaimState.GRANTED] * BYPASS + [ClaimState.REQUEST]
    assert claims["robot_1"].bypassed == BYPASS
    # one that would come out where robot_1 waits (W) never passes it
    west = BoardRobot("new_w", 30, np.array([3.0, -0.3]), Traversal(0, 1, 2, 1))
    fresh = {n: c for n, c in step_board(p, {}, [granted], 0).claims.items()}
    fresh = step_board(p, fresh, [granted, old], 1).claims
    assert step_board(p, fresh, [granted, old, west], 2).claims["new_w"].state is ClaimState.REQUEST


def test_at_a_junction_an_arm_a_robot_has_left_behind_is_free_for_robots_coming_out():
    """Mouths E=0, N=1, W=2, S=3. robot_0 goes E->W; robot_1 asks N->E, which would use
    the E arm the other way. While robot_0 is in the E arm it waits; once robot_0 is in
    the hub (or the W arm) it uses the E arm no more and robot_1 is granted, while a
    request W->S (into the arm robot_0 goes out by) still waits. (Held for the whole
    traversal, an arm was closed to the robots bound for its room until the last robot
    in had come out of the far arm: ``junction:n_robots=20`` at bench seed 2027, 5 of 6
    episodes all home, mean makespan 114 s of 135 s.)"""
    p = [junction()]
    claims = step_board(p, {}, [robot("robot_0", 2.5, 0.0, 0, 2)], 0).claims
    north = robot("robot_1", 0.0, 2.5, 1, 0)
    west = robot("robot_2", -2.5, 0.0, 2, 3)
    in_arm = robot("robot_0", 1.5, 0.0, 0, 2)
    step = step_board(p, claims, [in_arm, north, west], 1)
    assert step.claims["robot_0"].state is ClaimState.INSIDE
    assert step.claims["robot_1"].state is ClaimState.REQUEST
    in_hub = robot("robot_0", 0.2, 0.1, 0, 2)
    step = step_board(p, step.claims, [in_hub, north, west], 2)
    assert step.claims["robot_0"].traversal.entry == -1
    assert ("robot_0", "arm_free", 0, {"arm": 0}) in step.events
    assert step.claims["robot_1"].state is ClaimState.GRANTED
    assert step.claims["robot_2"].state is ClaimState.REQUEST
    assert step.holds["robot_2"][0].waits_for == ("robot_0",)
    # the arm once left stays free: back in the E arm's cells, the claim does not take it
    back = robot("robot_0", 1.5, 0.0, 0, 2)
    assert step_board(p, step.claims, [back], 3).claims["robot_0"].traversal.entry == -1


def test_a_robot_coming_out_keeps_its_claim_near_the_mouth_unless_it_goes_on_to_another():
    """Out of the zone, within ``OUT`` apron radii of a mouth, a robot keeps its inside
    claim (it passes the robots waiting outside the apron first); but a robot whose
    route goes on into another passage releases it there and requests that one
    (``corridor_swap``: kept, it could never request the next corridor, and the two
    robots stood in the bay between them for the rest of the episode)."""
    from controllers.arrival.board import OUT

    west = corridor()
    east = _passage(1, PassageKind.CORRIDOR, shapely.box(10.0, -0.5, 16.0, 0.5),
                    np.array([[10.0, 0.0], [16.0, 0.0]]), 1.0)  # fmt: skip
    p = [west, east]
    inside = BoardRobot("robot_0", 0, np.array([5.0, 0.0]), Traversal(0, -1, 1, 0))
    claims = step_board(p, {}, [inside], 0).claims
    assert claims["robot_0"].state is ClaimState.INSIDE
    x = 6.0 + 0.9 * OUT * west.apron_radius  # out of the zone, near its east mouth
    done = BoardRobot("robot_0", 0, np.array([x, 0.0]), None)  # no passage ahead
    assert step_board(p, claims, [done], 1).claims["robot_0"].state is ClaimState.INSIDE
    far = BoardRobot("robot_0", 0, np.array([6.0 + 1.1 * OUT, 0.0]), None)
    assert "robot_0" not in step_board(p, claims, [far], 1).claims
    onward = BoardRobot("robot_0", 0, np.array([x, 0.0]), Traversal(1, 0, 1, 1))
    step = step_board(p, claims, [onward], 1)
    assert step.claims["robot_0"].passage == 1
    assert step.claims["robot_0"].state is ClaimState.GRANTED  # nobody else holds it
    assert [e[1] for e in step.events] == ["release", "claim", "grant"]


def test_a_robot_that_turns_back_releases_its_claim_at_the_mouth_it_came_in_by():
    """An inside claim is kept out of the zone only near the mouth its traversal leaves
    by: a robot sent back the way it came (a refuge behind it) releases it at the other
    mouth. (Kept near any mouth, a robot that backed out of a corridor into a refuge
    within ``OUT`` apron radii of its entry held the corridor for the rest of the
    episode, and every robot waiting at the far mouth stood: ``corridor:n_robots=10``
    at bench seed 8191, episode 9.)"""
    from controllers.arrival.board import OUT

    p = [corridor()]
    east_bound = BoardRobot("robot_0", 0, np.array([-1.5, 0.0]), Traversal(0, 0, 1, 0))
    claims = step_board(p, {}, [east_bound], 0).claims
    assert claims["robot_0"].state is ClaimState.GRANTED
    inside = BoardRobot("robot_0", 0, np.array([3.0, 0.0]), Traversal(0, 0, 1, 0))
    claims = step_board(p, claims, [inside], 1).claims
    assert claims["robot_0"].state is ClaimState.INSIDE
    near = 0.5 * OUT * p[0].apron_radius
    west = BoardRobot("robot_0", 0, np.array([-near, 0.0]), None)  # out by its entry
    step = step_board(p, claims, [west], 2)
    assert "robot_0" not in step.claims
    assert [e[1] for e in step.events] == ["release"]
    east = BoardRobot("robot_0", 0, np.array([6.0 + near, 0.0]), None)  # out by its exit
    assert step_board(p, claims, [east], 2).claims["robot_0"].state is ClaimState.INSIDE

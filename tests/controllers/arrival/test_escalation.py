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
"""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from controllers.arrival.board import BoardRobot, ClaimState, step_board
from controllers.arrival.escalation import _same_refuge, releasable
from controllers.arrival.layer import on_way_to_refuge
from controllers.arrival.passages import Passage, PassageKind, _passage
from controllers.arrival.target import Target, TargetKind
from controllers.arrival.traversal import Traversal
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

"""The escalation's last way (controllers/arrival/escalation.py): a member of a deadlock
that holds a passage from outside it gives its claim up.

``doorways:n_robots=10`` at bench seed 5261, episodes 6, 12 and 19: a robot came out of a
door with its goal beside the mouth, kept its inside claim (within ``OUT`` apron radii of
the mouth it leaves by), and the robots waiting to go in the other way stood, outside the
apron, on its goal. Each waited for the other; no re-route or refuge existed (the room is
a few covering cells, all on someone's route), and every one of ~350 deadlocks was logged
``unresolved`` until the time limit.
"""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from controllers.arrival.board import BoardRobot, ClaimState, step_board
from controllers.arrival.escalation import releasable
from controllers.arrival.passages import Passage, PassageKind, _passage
from controllers.arrival.traversal import Traversal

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


@pytest.mark.slow
@pytest.mark.parametrize(
    "seed",
    # doorways:n_robots=10, bench seed 5261, episodes 6, 12 and 19 (2, 7 and 6 of 10 home,
    # ~350 `unresolved` each, before the release)
    [364252735, 207807650, 727739124],
)
def test_bench_doorways_episodes_with_no_way_out_all_arrive(seed):
    from controllers.evaluation.episodes import resolve_scenario

    sc = resolve_scenario("doorways:n_robots=10", seed)
    rec, steps, policy = episode(sc, _shared_cache(), seed, **NOISE)
    assert all(s >= 0 for s in steps), (steps, policy.outcomes(rec["final"]))
    assert any(e["kind"] == "release" and e.get("detail") == "deadlock" for e in policy.log.events)

"""Liveness cases of the arrival layer found by a bench at a fresh seed (8191).

* **Standing is read from the decided input.** A prediction reused from the last step
  starts at the env's pose and goes on from its own, and the two agree only to
  ~1e-15 m: a robot halted in its refuge read as moving, the standstill cycle through
  it was never in the wait-for graph, and both robots stood for the rest of the episode.
* **A refuge is a way out the robot can take.** Not in a cell it holds (a refuge where
  it stands gives way without moving: the same deadlock comes back every step), and,
  where one exists, on a plan whose first winning domain holds its pose (REG drives it
  there; a plan that starts outside needs the local search, which finds no way in with
  the others close by).
* **A way home starts where the robot stands** (bench seed 5261). Beside a robot parked
  for good no coarse controller may win from the pose; the fine layer's does, and a
  plan that starts outside its first winning domain left the robot re-planning
  (``recover``) every step until the time limit.

The episodes are checked as in :mod:`.test_episodes`: contacts and the flow by the
independent oracle, arrival from the recorded poses with shapely.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

from controllers.abstraction.store import ControllerCache
from controllers.arrival.wiring import _stays as view_stays
from controllers.coordination.agent import _stays as agent_stays
from controllers.coordination.prediction import Prediction

from .test_episodes import NOISE, episode


def _prediction(v: float, drift: float) -> Prediction:
    """A 2-step prediction from (1, 2, 0.5) with first input (v, 1.5) whose second state
    is off the first by ``drift`` [m] in x (what a reused prediction carries)."""
    states = np.array([[1.0, 2.0, 0.5], [1.0 + drift, 2.0, 0.95], [1.0 + drift, 2.0, 1.4]])
    inputs = np.array([[v, 1.5], [0.0, 1.5]])
    return Prediction(states, inputs, np.zeros(3, np.int64), np.zeros((3, 2), np.int64))


@pytest.mark.parametrize("stays", [agent_stays, lambda p: view_stays(p.states[0], p.states[1], p)])
def test_a_robot_whose_decided_speed_is_zero_stands_whatever_its_prediction_carries(stays):
    assert stays(_prediction(0.0, 1.8e-15))  # one ulp of a reused prediction
    assert stays(_prediction(-0.0, 0.0))
    assert not stays(_prediction(0.3, 0.09))


def test_a_view_without_a_pose_does_not_stand():
    assert not view_stays(None, np.zeros(3), None)
    assert view_stays(np.array([1.0, 2.0, 0.0]), np.array([1.0, 2.0, 0.3]), None)


def _shared_cache() -> ControllerCache:
    return ControllerCache(os.environ.get("ZONOENV_CACHE", os.path.expanduser("~/.cache/zonoenv")))


@pytest.mark.slow
@pytest.mark.parametrize(
    "label, seed",
    [
        # bench seed 8191, episodes 1 and 4: robot_3 in its refuge stood in robot_2's way,
        # halted on a reused prediction, and read as moving: 2 of 4 arrived
        ("crossing", 2103492587),
        ("crossing", 287537040),
        # episode 12: robot_1 and robot_4 face to face in the middle; robot_1's refuge
        # was the cell it stood in, then a plan it could not start on: 71 deadlocks, 6 of 8
        ("circle_swap:n=8", 147074814),
        # corridor:n_robots=10, episode 9: robot_0 backed out of the corridor into a
        # refuge near the mouth it came in by and kept its claim for good; the robots
        # waiting at the far mouth stood (0 of 10 before the standing rule, 8 of 10 after)
        ("corridor:n_robots=10", 1090750082),
        # bench seed 5261, maze:n_robots=10 episode 15 and doorways:n_robots=10 episode 1:
        # recover loops (497 and 329 re-plans, 9 and 6 of 10): a robot beside one parked
        # for good, where no coarse controller wins, got a plan that started outside its
        # first winning domain and no local plan into it, every step
        # (the maze episode then looped refuge / resume, robot_6 and robot_8, 262 each
        # with the DET ranking of plans and 27 refuges, 9 of 10 home, without it: the
        # refuge ping-pong, fixed by the leaving rules of test_escalation.py)
        ("maze:n_robots=10", 1518078153),
        ("doorways:n_robots=10", 1557749457),
    ],
)
def test_bench_episodes_that_stood_until_the_time_limit_all_arrive(label, seed):
    from controllers.evaluation.episodes import resolve_scenario

    sc = resolve_scenario(label, seed)
    rec, steps, policy = episode(sc, _shared_cache(), seed, **NOISE)
    assert all(s >= 0 for s in steps), (steps, policy.outcomes(rec["final"]))
    assert policy.log.count("unresolved") == 0


@pytest.mark.slow
def test_the_maze_episode_of_the_recover_loop_has_no_recover_loop():
    """Bench seed 5261, maze:n_robots=10 episode 15: 497 `recover`s before the recover
    rules (a robot beside one parked for good, re-planned from outside its winning
    domain every step). Its arrival is checked above; no recover is left."""
    from controllers.evaluation.episodes import resolve_scenario

    sc = resolve_scenario("maze:n_robots=10", 1518078153)
    _, _, policy = episode(sc, _shared_cache(), 1518078153, **NOISE)
    assert policy.log.count("recover") == 0

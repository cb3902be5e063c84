"""Whole episodes of the failure classes that are arrival's, on generated maps.

Each is checked by oracles that do not read the env's flags: contacts and the flow by
the independent oracle (:mod:`tests.controllers.coordination.oracle`: its own closed
form of the unicycle flow, shapely for the disks; no mismatch means the recorded poses
are that flow), and arrival from the recorded poses with shapely (the step at which a
robot's centre first lies in its goal region, the env's documented rule).

* **Dead-end fill order** (:func:`~tests.controllers.arrival.maps.pocket`): goals in a
  pocket handed out shallowest first, to robots that start shallowest first, and one
  robot starting at the pocket's bottom bound for the room. Parking in the order of
  arrival boxes in the robots bound deeper; every robot must arrive, the ones in the
  pocket deepest first.
* **Shared goal region** (:func:`~tests.controllers.arrival.maps.shared_goal`): two
  robots whose goal is one 0.5 m box; both must arrive, with an event of the layer
  that says how (a slot, or the re-plan around the one parked first), well before the
  time limit.
* **Doors**: robots from both rooms through one door, each to the other room.
"""

from __future__ import annotations

import numpy as np
import pytest
import shapely

import zonoenv
from controllers import AbstractionController, run_episode
from controllers.abstraction.store import ControllerCache

from ..coordination.oracle import find_contacts
from .maps import pocket, shared_goal

NOISE = {"start_noise": [0.02, 0.02, 0.02], "start_time_jitter": 0.5}


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return ControllerCache(tmp_path_factory.mktemp("controllers"))


def arrival_steps(scenario, poses: np.ndarray) -> list[int]:
    """Per robot, the first recorded step whose centre lies in its goal (-1: never)."""
    out = []
    for i, r in enumerate(scenario.robots):
        inside = shapely.contains_xy(r.goal.polygon, poses[:, i, 0], poses[:, i, 1])
        out.append(int(np.argmax(inside)) if inside.any() else -1)
    return out


def episode(scenario, cache, seed: int, **options) -> tuple[dict, list[int], AbstractionController]:
    """One episode: asserts no contact and no mismatch by the oracle; returns the record,
    the arrival steps and the policy."""
    env = zonoenv.parallel_env(scenario, **options)
    policy = AbstractionController(cache=cache, progress=False)
    rec = run_episode(env, policy, seed=seed)
    report = find_contacts(scenario, rec["poses"], rec["actions"], env.start_times)
    assert report.contacts == [], report.contacts[:5]
    assert report.mismatches == [], report.mismatches[:5]
    return rec, arrival_steps(scenario, np.asarray(rec["poses"])), policy


def _pocket_case(seed: int, cache, **options) -> None:
    sc = pocket(seed)
    rec, steps, policy = episode(sc, cache, seed, **options)
    assert all(s >= 0 for s in steps), (steps, policy.outcomes(rec["final"]))
    inner = steps[:-1]  # the robots bound into the pocket, shallowest goal first
    assert inner == sorted(inner, reverse=True), inner  # the deepest parks first


def test_a_pocket_filled_shallowest_first_is_filled_deepest_first(cache):
    _pocket_case(0, cache)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_pockets_with_start_noise_are_filled_deepest_first(seed, cache):
    _pocket_case(seed, cache, **NOISE)


@pytest.mark.parametrize("seed", [0, 1])
def test_two_robots_sharing_one_goal_box_both_arrive(seed, cache):
    sc = shared_goal(seed, n=2, side=0.5)
    _, steps, policy = episode(sc, cache, seed)
    assert all(s >= 0 for s in steps), steps
    limit = round(sc.max_time / sc.tau)
    assert max(steps) < limit / 3, steps  # no standing until the time limit
    kinds = {e["kind"] for e in policy.log.events}
    assert kinds & {"slot", "parked"}, sorted(kinds)  # the layer says what it did


@pytest.mark.slow
def test_three_robots_a_side_through_one_door_all_arrive(cache):
    """Two 4 m rooms and one 0.8 m door, three robots each side, every one bound for the
    other room: every robot arrives, by passage claims on the door (granted one
    direction at a time), without contact."""
    from zonoenv.scenarios.layout import Layout, box, to_scenario

    west = [(1.0, 2.0, 0.0), (1.0, 3.2, 0.0), (2.4, 1.0, 0.0)]
    east = [(7.0, 2.0, 3.14), (7.0, 0.8, 3.14), (5.6, 3.0, 3.14)]
    goals = [(7.0, 2.6), (6.8, 3.3), (5.6, 1.2), (1.0, 1.4), (1.2, 0.8), (2.4, 3.0)]
    walls = [box(3.9, 4.1, 0.0, 1.6), box(3.9, 4.1, 2.4, 4.0)]
    lay = Layout((8.0, 4.0), walls, np.array(west + east, float), np.array(goals, float))
    sc = to_scenario(
        lay,
        name="two_rooms",
        description="two rooms joined by one door",
        goal_size=0.6,
        sensing_radius=1.5,
        max_time=40.0,
        zonotopes=8,
    )
    _, steps, policy = episode(sc, cache, 0)
    assert all(s >= 0 for s in steps), steps
    assert policy.log.count("grant") >= 6


@pytest.mark.slow
def test_junction_of_20_whose_exits_jammed_all_arrive_without_contact():
    """``junction:n_robots=20``, layout 23827898 (bench seed 0, episode 4) with start
    noise and jitter: the robots waiting in the west room once stood in front of its
    mouth and the robots coming out stood in it for the rest of the episode (12 of 20
    arrived); every robot must arrive, with zero contacts by the oracle."""
    import os

    from controllers.evaluation.episodes import resolve_scenario

    sc = resolve_scenario("junction:n_robots=20", 23827898)
    root = os.environ.get("ZONOENV_CACHE", os.path.expanduser("~/.cache/zonoenv"))
    _, steps, _ = episode(
        sc, ControllerCache(root), 23827898, terminate_on_collision=False, **NOISE
    )
    assert all(s >= 0 for s in steps), steps


@pytest.mark.slow
def test_two_robots_through_the_least_door_both_arrive(cache):
    """Two robots through a 0.32 m door (the fine layer's least, ``realise_maps.door``),
    with start noise and jitter: the one inside the door once yielded to the one granted
    behind it (both held a grant of the same rank), they deadlocked in front of the door
    and took refuges in turn until the time limit. A robot in a door it holds now decides
    before the robots that hold a passage: both arrive, without contact."""
    from ..policies.realise_maps import door

    sc = door(0.32, n_robots=2)
    _, steps, _ = episode(sc, cache, 0, **NOISE)
    assert all(s >= 0 for s in steps), steps

"""Metrics on hand-made trajectories: exact values (see controllers/evaluation/metrics.py)."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.evaluation.metrics import (
    Contact,
    EpisodeTrace,
    episode_metrics,
    policy_stats,
    robot_metrics,
    timing_metrics,
)

NAN = np.nan


def _trace(xy, actions, reached, contacts=(), truncated=False, start_times=(0.0, 0.5), tau=0.5):
    xy = np.asarray(xy, dtype=float)  # (T + 1, n, 2)
    poses = np.concatenate([xy, np.zeros((*xy.shape[:2], 1))], axis=2)
    n = xy.shape[1]
    return EpisodeTrace(
        names=[f"robot_{i}" for i in range(n)],
        tau=tau,
        radii=np.full(n, 0.25),
        start_times=np.asarray(start_times, dtype=float),
        poses=poses,
        actions=np.asarray(actions, dtype=float),
        reached_step=np.asarray(reached),
        contacts=list(contacts),
        truncated=truncated,
    )


def _reach_and_crash() -> EpisodeTrace:
    """robot_0 drives 2 m and reaches its goal at step 2; robot_1 starts at step 2
    (start time 0.5 s) and hits an obstacle in step 3."""
    xy = [
        [[0, 0], [5, 0]],
        [[1, 0], [5, 0]],
        [[2, 0], [4, 0]],
        [[2, 0], [3.5, 0]],
    ]
    actions = [
        [[2, 0], [NAN, NAN]],
        [[2, 0.5], [2, 1]],
        [[NAN, NAN], [1, 0]],
    ]
    return _trace(xy, actions, reached=[2, -1], contacts=[Contact(3, 1, "obstacle", 1.4)])


def test_robot_metrics_of_a_reach_and_a_crash():
    r0, r1 = robot_metrics(_reach_and_crash())
    assert r0 == {
        "robot": "robot_0",
        "outcome": "reached",
        "success": True,
        "reached": True,
        "collided": False,
        "first_contact": None,
        "first_contact_time": None,
        "robot_contacts": 0,
        "obstacle_contacts": 0,
        "boundary_contacts": 0,
        "start_time": 0.0,
        "arrival_time": 1.0,  # end of step 2, tau 0.5 s
        "travel_time": 1.0,
        "path_length": 2.0,
        "effort": 4.125,  # (2^2 + 2^2) 0.5 + (0 + 0.5^2) 0.5
        "effort_v": 4.0,
        "effort_omega": 0.125,
        "min_separation": 1.0,  # |2 - 3.5| - 0.25 - 0.25 at the end
        "stalled": False,
    }
    assert r1["outcome"] == "collided"
    assert r1["success"] is False and r1["reached"] is False
    assert (r1["first_contact"], r1["first_contact_time"]) == ("obstacle", 1.4)
    assert (r1["obstacle_contacts"], r1["robot_contacts"]) == (1, 0)
    assert r1["arrival_time"] is None and r1["travel_time"] is None
    assert r1["start_time"] == 0.5
    assert r1["path_length"] == 1.5
    assert (r1["effort_v"], r1["effort_omega"], r1["effort"]) == (
        2.5,
        0.5,
        3.0,
    )  # step 1 not started
    assert r1["min_separation"] == 1.0
    assert r1["stalled"] is False  # collided, not timed out


def test_episode_metrics_of_a_reach_and_a_crash():
    trace = _reach_and_crash()
    e = episode_metrics(trace, robot_metrics(trace))
    assert e == {
        "n_robots": 2,
        "steps": 3,
        "duration": 1.5,
        "success": False,
        "robot_success": 0.5,
        "reached": 1,
        "collided": 1,
        "collisions": 1,
        "robot_collisions": 0,
        "obstacle_collisions": 1,
        "boundary_collisions": 0,
        "timeouts": 0,
        "truncated": False,
        "stalled": 0,
        "makespan": None,  # only for successful episodes
        "flowtime": None,
        "path_length": 3.5,
        "effort": 7.125,
        "effort_v": 6.5,
        "effort_omega": 0.625,
        "min_separation": 1.0,
    }


def test_makespan_and_flowtime_of_a_success():
    xy = [[[0, 0], [0, 3]]] * 5
    actions = [[[0, 0], [0, 0]]] * 4
    trace = _trace(xy, actions, reached=[2, 4], start_times=(0.0, 0.5))
    e = episode_metrics(trace, robot_metrics(trace))
    assert e["success"] is True and e["robot_success"] == 1.0
    assert e["makespan"] == 2.0  # last arrival: end of step 4
    assert e["flowtime"] == 2.5  # (1.0 - 0) + (2.0 - 0.5)
    assert e["min_separation"] == 2.5


def test_contacts_count_once_per_onset_and_pair():
    """Continuing robots: a contact lasting two steps is one collision; both robots
    reporting it is one pair; a later new contact is another."""
    xy = [[[0, 0], [1, 0]]] * 7
    actions = [[[0, 0], [0, 0]]] * 6
    contacts = [
        Contact(2, 0, "robot_1", 0.6),
        Contact(2, 1, "robot_0", 0.6),
        Contact(3, 0, "robot_1", 1.0),
        Contact(3, 1, "robot_0", 1.0),
        Contact(3, 0, "boundary", 1.2),
        Contact(4, 0, "boundary", 1.5),
        Contact(5, 0, "robot_1", 2.3),
        Contact(5, 1, "robot_0", 2.3),
    ]
    trace = _trace(xy, actions, reached=[-1, -1], contacts=contacts, truncated=True)
    r0, r1 = robot_metrics(trace)
    assert (r0["robot_contacts"], r0["obstacle_contacts"], r0["boundary_contacts"]) == (2, 1, 1)
    assert (r1["robot_contacts"], r1["obstacle_contacts"]) == (2, 0)
    assert (r0["first_contact"], r0["first_contact_time"]) == ("robot_1", 0.6)
    e = episode_metrics(trace, [r0, r1])
    assert (e["collisions"], e["robot_collisions"], e["obstacle_collisions"]) == (3, 2, 1)
    assert e["boundary_collisions"] == 1
    assert e["collided"] == 2 and e["timeouts"] == 0  # collided robots are not timeouts


def test_hitting_a_parked_robot_counts_for_the_mover_only():
    xy = [[[0, 0], [1, 0]]] * 3
    actions = [[[1, 0], [NAN, NAN]]] * 2
    trace = _trace(xy, actions, reached=[-1, 1], contacts=[Contact(2, 0, "robot_1", 0.7)])
    r0, r1 = robot_metrics(trace)
    assert r0["outcome"] == "collided" and r0["robot_contacts"] == 1
    assert r1["outcome"] == "reached" and r1["success"] is True and r1["robot_contacts"] == 0
    assert episode_metrics(trace, [r0, r1])["robot_collisions"] == 1


def test_stalled_robots_are_timeouts_that_stood_still():
    # robot_0 creeps 1 cm per step (moving), robot_1 stops after step 2 (stalled at 10 steps)
    steps = 14
    xy = [[[0.01 * k, 0], [min(k, 2) * 0.5, 3]] for k in range(steps + 1)]
    actions = [[[0.02, 0], [1, 0] if k < 2 else [0, 0]] for k in range(steps)]
    trace = _trace(xy, actions, reached=[-1, -1], truncated=True)
    r0, r1 = robot_metrics(trace, stall_steps=10)
    assert (r0["outcome"], r0["stalled"]) == ("timeout", False)
    assert (r1["outcome"], r1["stalled"]) == ("timeout", True)
    assert robot_metrics(trace, stall_steps=13)[1]["stalled"] is False  # window reaches the move
    e = episode_metrics(trace, [r0, r1])
    assert (e["timeouts"], e["stalled"], e["truncated"]) == (2, 1, True)


def test_one_robot_has_no_separation():
    trace = _trace([[[0, 0]], [[1, 0]]], [[[1, 0]]], reached=[1], start_times=(0.0,))
    (r,) = robot_metrics(trace)
    assert r["min_separation"] is None
    assert episode_metrics(trace, [r])["min_separation"] is None


def test_policy_stats_reads_logs_and_off_plan():
    from types import SimpleNamespace

    log = SimpleNamespace(
        events=[
            {"kind": "detect", "robot": "robot_0"},
            {"kind": "detect", "robot": "robot_1"},
            {"kind": "stop", "robot": "robot_1"},
            {"kind": "deadlock", "robot": "robot_1"},
        ],
        modes=[{"robot_0": "DET", "robot_1": "STOP"}, {"robot_0": "REG", "robot_1": "STOP"}],
    )

    class Policy:
        def __init__(self):
            self.log = log
            self.off_plan = [3, 0]

        def episode_stats(self):
            return {"qp_failures": 2}

    episode, robots = policy_stats(Policy(), ["robot_0", "robot_1"])
    assert episode["ev_detect"] == 2 and episode["ev_stop"] == 1 and episode["ev_deadlock"] == 1
    assert episode["ev_reroute"] == 0
    assert (episode["det_steps"], episode["stop_steps"]) == (1, 2)
    assert episode["off_plan_steps"] == 3 and episode["policy_qp_failures"] == 2.0
    assert robots == [
        {"ev_detect": 1, "ev_stop": 0, "off_plan_steps": 3},
        {"ev_detect": 1, "ev_stop": 1, "off_plan_steps": 0},
    ]
    assert policy_stats(object(), ["robot_0"]) == ({}, [{}])


def test_timing_metrics():
    t = timing_metrics(np.array([0.001, 0.002, 0.003]), 0.5, 2.0)
    assert t["act_ms_median"] == pytest.approx(2.0)
    assert t["act_ms_p99"] == pytest.approx(2.98)  # linear interpolation
    assert t["act_ms_mean"] == pytest.approx(2.0) and t["act_ms_max"] == pytest.approx(3.0)
    assert (t["reset_s"], t["episode_s"]) == (0.5, 2.0)
    assert timing_metrics(np.zeros(0), 0.0, 0.0)["act_ms_median"] is None

"""The safety oracle itself, on hand-made cases whose answer is known by geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import zonoenv
from zonoenv.scenario import Region, RobotSpec, Scenario

from .oracle import find_contacts, unicycle_flow


def scenario(starts, obstacles=(), size=(6.0, 4.0), tau=1.0) -> Scenario:
    robots = tuple(
        RobotSpec(
            start=s,
            goal=Region.box(5.0, 5.5, 3.0, 3.5) if s[0] < 3 else Region.box(0.2, 0.7, 3.0, 3.5),
            radius=0.1,
            v_range=(0.0, 1.0),
            omega_range=(-1.5, 1.5),
        )
        for s in starts
    )
    return Scenario(
        name="oracle",
        tau=tau,
        max_time=10.0,
        sensing_radius=1.0,
        bounds=((0.0, size[0]), (0.0, size[1])),
        robots=robots,
        obstacles=tuple(obstacles),
    )


def record(s: Scenario, actions: np.ndarray) -> np.ndarray:
    """Poses of the robots under ``actions`` ``(T, n, 2)``, by fine Euler integration."""
    poses = [np.array([r.start for r in s.robots], dtype=float)]
    for u in actions:
        p = poses[-1].copy()
        dt = s.tau / 20000
        for _ in range(20000):
            p[:, 0] += dt * u[:, 0] * np.cos(p[:, 2])
            p[:, 1] += dt * u[:, 0] * np.sin(p[:, 2])
            p[:, 2] += dt * u[:, 1]
        poses.append(p)
    return np.array(poses)


@settings(max_examples=60)
@given(
    th=st.floats(-math.pi, math.pi),
    v=st.floats(0.0, 1.0),
    w=st.one_of(st.floats(-1.5, 1.5), st.floats(-1e-5, 1e-5), st.just(0.0)),
    t=st.floats(0.0, 0.6),
)
def test_flow_matches_a_fine_numerical_integration(th, v, w, t):
    n = 4000
    x = y = 0.0
    h = t / n
    a = th
    for _ in range(n):  # midpoint rule on the exact heading
        mid = a + 0.5 * w * h
        x += h * v * math.cos(mid)
        y += h * v * math.sin(mid)
        a += w * h
    got = unicycle_flow(0.0, 0.0, th, v, w, t)
    assert float(got[0]) == pytest.approx(x, abs=1e-9)
    assert float(got[1]) == pytest.approx(y, abs=1e-9)
    assert float(got[2]) == pytest.approx(th + w * t, abs=1e-12)


def test_flow_on_known_arcs():
    x, y, th = unicycle_flow(0.0, 0.0, 0.0, 1.0, 1.0, math.pi / 2)  # quarter of a unit circle
    assert (float(x), float(y), float(th)) == pytest.approx((1.0, 1.0, math.pi / 2))
    x, y, _ = unicycle_flow(1.0, 2.0, 0.3, 0.5, 1.0, 2 * math.pi)  # a full turn comes back
    assert (float(x), float(y)) == pytest.approx((1.0, 2.0), abs=1e-12)
    x, y, _ = unicycle_flow(1.0, 2.0, math.pi / 2, 0.5, 0.0, 2.0)  # straight up
    assert (float(x), float(y)) == pytest.approx((1.0, 3.0))


def head_on(offset: float):
    s = scenario([(2.0, 2.0, 0.0), (3.0, 2.0 + offset, math.pi)])
    actions = np.array([[[1.0, 0.0], [1.0, 0.0]]])
    return s, record(s, actions), actions


def test_head_on_robots_that_swap_within_one_step_are_a_contact_mid_step():
    s, poses, actions = head_on(0.05)
    # the recorded poses (every step's ends) are 1 m apart: only the samples see it
    assert np.hypot(*(poses[:, 0, :2] - poses[:, 1, :2]).T).min() > 0.9
    report = find_contacts(s, poses, actions, np.zeros(2))
    assert [(c.kind, c.a, c.b) for c in report.contacts] == [("robot-robot", "robot_0", "robot_1")]
    # in contact while |1 - 2 t| < sqrt(0.2^2 - 0.05^2) = 0.1936: from t = 0.4032 s
    assert report.contacts[0].time == pytest.approx(0.45)
    assert report.contacts[0].depth == pytest.approx(0.2 - 0.05, abs=1e-6)
    assert report.mismatches == []


@pytest.mark.parametrize("offset", [0.2, 0.25])
def test_robots_that_pass_at_or_beyond_touching_are_no_contact(offset):
    s, poses, actions = head_on(offset)
    report = find_contacts(s, poses, actions, np.zeros(2))
    assert report.safe and report.contacts == []


def test_a_robot_that_has_not_started_stands_still_whatever_its_action():
    s, poses, actions = head_on(0.05)
    poses[1, 1] = poses[0, 1]  # robot_1 did not move: its start time had not come
    report = find_contacts(s, poses, actions, np.array([0.0, 5.0]))
    # robot_0 drives through robot_1 standing at x = 3 m: contact near the step's end
    assert [(c.a, c.b) for c in report.contacts] == [("robot_0", "robot_1")]
    assert report.contacts[0].time == pytest.approx(0.85)
    assert report.mismatches == []
    nan = actions.copy()
    nan[0, 1] = np.nan  # no action (not live): stands still as well
    assert find_contacts(s, poses, nan, np.zeros(2)).contacts == report.contacts


def test_an_arc_into_an_obstacle_is_a_robot_obstacle_contact():
    wall = Region.box(2.6, 3.5, 0.0, 1.5)
    s = scenario([(2.0, 2.0, 0.0)], obstacles=[wall])
    actions = np.array([[[1.0, -1.0]]])  # curves right, down into the box
    poses = record(s, actions)
    report = find_contacts(s, poses, actions, np.zeros(1))
    assert [(c.kind, c.b) for c in report.contacts] == [("robot-obstacle", "obstacles[0]")]
    ts = np.linspace(0, 1, 2001)
    x, y, _ = unicycle_flow(2.0, 2.0, 0.0, 1.0, -1.0, ts)
    d = np.hypot(np.maximum(2.6 - x, 0) + np.maximum(x - 3.5, 0), np.maximum(y - 1.5, 0))
    first = ts[np.argmax(d < 0.1)]  # the geometric first contact
    assert first <= report.contacts[0].time < first + 0.05 + 1e-9
    clear = np.array([[[1.0, -0.3]]])  # a gentler curve stays above the box
    assert find_contacts(s, record(s, clear), clear, np.zeros(1)).safe


def test_leaving_the_workspace_is_a_boundary_contact():
    s = scenario([(5.5, 2.0, 0.0)])
    actions = np.array([[[1.0, 0.0]]])
    report = find_contacts(s, record(s, actions), actions, np.zeros(1))
    assert [(c.kind, c.b) for c in report.contacts] == [("robot-boundary", "boundary")]
    # x + r = 6 (touching, no contact) at t = 0.4 s; beyond it from the next sample
    assert report.contacts[0].time == pytest.approx(0.45)
    assert report.contacts[0].depth == pytest.approx(0.6, abs=1e-9)


def test_a_pose_the_flow_does_not_explain_is_a_mismatch():
    s, poses, actions = head_on(0.25)
    poses[1, 0, 0] += 0.01
    report = find_contacts(s, poses, actions, np.zeros(2))
    assert [(k, a) for k, a, _ in report.mismatches] == [(0, "robot_0")]
    assert report.mismatches[0][2] == pytest.approx(0.01, abs=1e-6)


def test_the_oracle_agrees_with_the_env_on_a_real_episode():
    """The env's moves are the flow (no mismatch), and its collision is a contact here too."""
    s = scenario([(2.0, 2.0, 0.0), (3.0, 2.05, math.pi)], tau=0.3)
    env = zonoenv.parallel_env(s, terminate_on_collision=True)
    env.reset(seed=0)
    poses, actions, env_hit = [env.poses.copy()], [], None
    for k in range(6):
        live = list(env.agents)
        if not live:  # both stopped at the collision
            break
        act = {a: np.array([0.6, 0.2 * (-1) ** i]) for i, a in enumerate(live)}
        _, _, _, _, infos = env.step(act)
        row = np.full((2, 2), np.nan)
        for a, u in act.items():
            row[int(a[-1])] = u
        actions.append(row)
        poses.append(env.poses.copy())
        if env_hit is None and any(i.get("collided") for i in infos.values()):
            env_hit = k
    report = find_contacts(s, np.array(poses), np.array(actions), env.start_times)
    assert env_hit is not None
    robot = [c for c in report.contacts if c.kind == "robot-robot"]
    assert robot and robot[0].time <= (env_hit + 1) * s.tau
    # before the hit, the env moved the robots exactly along the flow
    assert all(k >= env_hit for k, _, _ in report.mismatches)

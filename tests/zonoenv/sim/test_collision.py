"""Swept collision checks against a dense-substep reference: no tunnelling, exact contact poses."""

from __future__ import annotations

import math

import numpy as np
import pymunk
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import zonoenv
from zonoenv import dynamics
from zonoenv.dynamics import flow_arrays, flow_complex
from zonoenv.errors import ScenarioError
from zonoenv.scenario import Region, RobotSpec
from zonoenv.sim.collision import CollisionWorld
from zonoenv.sim.contacts import TOL

from ..env_helpers import box_scenario, clearance_reference, dense_path
from .sweep_reference import _segment_first_hit

# numerical trouble (overflow, division by zero, invalid values) is a bug here
pytestmark = pytest.mark.filterwarnings("error::RuntimeWarning")

N_DENSE = 3000  # substeps of the reference over one step
GRAZE = 1e-6  # [m] reference clearances closer to 0 than this are not judged

# Thin walls (0.2 m), a triangle and a concave L: the obstacle course of the tests.
COURSE = [
    (4.0, 4.2, 1.0, 9.0),
    (6.0, 8.0, 6.0, 6.2),
    [(6.5, 1.0), (9.0, 1.0), (8.0, 3.5)],
    [(1.0, 6.5), (3.0, 6.5), (3.0, 7.0), (1.5, 7.0), (1.5, 9.0), (1.0, 9.0)],
]
BASE = box_scenario([{"start": (2.0, 2.0, 0.0), "goal": (8.5, 9.5, 8.5, 9.5)}], obstacles=COURSE)


def _single(start, v_max, w_max):
    robot = RobotSpec(
        start=start,
        goal=Region.box(8.5, 9.5, 8.5, 9.5),
        v_range=(0.0, v_max),
        omega_range=(-w_max, w_max),
    )
    return BASE.replace(robots=(robot,))


@settings(max_examples=120)
@given(
    x=st.floats(0.2, 9.8),
    y=st.floats(0.2, 9.8),
    th=st.floats(-math.pi, math.pi),
    v_frac=st.floats(0.0, 1.0),
    w_frac=st.floats(-1.0, 1.0),
    fast=st.sampled_from([(1.0, 1.5), (4.0, 1.5), (3.0, 8.0)]),
)
def test_no_tunnelling_through_thin_walls(x, y, th, v_frac, w_frac, fast):
    v_max, w_max = fast
    try:
        s = _single((x, y, th), v_max, w_max)
    except ScenarioError:
        assume(False)
    u = np.array([v_frac * v_max, w_frac * w_max])
    env = zonoenv.parallel_env(s)
    env.reset(seed=0)
    _, _, term, _, infos = env.step({"robot_0": u})
    path = dense_path((x, y, th), u, s.tau, N_DENSE)
    clear = clearance_reference(s, path[:, :2], 0.1)
    events = infos["robot_0"]["collisions"]
    if clear.min() < -GRAZE:  # the true motion meets something
        k = int(np.argmax(clear < 0.0))
        assert events, "contact missed (tunnelling)"
        t_contact = events[0]["time"]
        assert t_contact <= k * s.tau / N_DENSE + 1e-12
        assert term["robot_0"]
        # stopped at the first contact: not overlapping, and touching within TOL
        stop = clearance_reference(s, env.poses[:, :2], 0.1)[0]
        assert -1e-12 <= stop < TOL
        np.testing.assert_allclose(
            env.poses[0, :2], dense_path((x, y, th), u, t_contact, 1)[-1, :2], atol=1e-12
        )
    elif clear.min() > GRAZE:
        assert not events and not infos["robot_0"]["collided"]
        np.testing.assert_allclose(env.poses[0, :2], path[-1, :2], atol=1e-12)


def test_a_fast_robot_does_not_jump_a_thin_wall():
    """0.6 m per step: the end pose is past the 0.2 m wall, the swept check still stops it."""
    s = _single((3.75, 5.0, 0.0), 2.0, 1.5)
    env = zonoenv.parallel_env(s)
    env.reset(seed=0)
    _, _, term, _, infos = env.step({"robot_0": np.array([2.0, 0.0])})
    assert term["robot_0"]
    assert infos["robot_0"]["collisions"] == [{"other": "obstacle", "time": pytest.approx(0.075)}]
    assert env.poses[0, 0] == pytest.approx(3.9)


def test_robots_do_not_pass_through_each_other():
    """Head-on at 1 m/s each: 0.6 m closing per step, both end poses would be clear."""
    s = box_scenario(
        [
            {"start": (4.75, 5.0, 0.0), "goal": (8, 9, 8, 9)},
            {"start": (5.25, 5.0, math.pi), "goal": (1, 2, 1, 2)},
        ]
    )
    env = zonoenv.parallel_env(s)
    env.reset(seed=0)
    go = np.array([1.0, 0.0])
    _, _, term, _, infos = env.step({"robot_0": go, "robot_1": go})
    assert term == {"robot_0": True, "robot_1": True}
    assert infos["robot_0"]["collisions"][0]["time"] == pytest.approx(0.15)
    np.testing.assert_allclose(env.poses[:, 0], [4.9, 5.1], atol=1e-9)


@settings(max_examples=120)
@given(
    p0=st.tuples(st.floats(4.0, 6.0), st.floats(4.0, 6.0), st.floats(-math.pi, math.pi)),
    p1=st.tuples(st.floats(4.0, 6.0), st.floats(4.0, 6.0), st.floats(-math.pi, math.pi)),
    u0=st.tuples(st.floats(0.0, 1.0), st.floats(-1.5, 1.5)),
    u1=st.tuples(st.floats(0.0, 1.0), st.floats(-1.5, 1.5)),
    still=st.booleans(),
)
def test_robot_pairs_against_the_dense_reference(p0, p1, u0, u1, still):
    assume(math.hypot(p0[0] - p1[0], p0[1] - p1[1]) > 0.2 + 1e-6)
    s = box_scenario(
        [
            {"start": p0, "goal": (8.5, 9.5, 8.5, 9.5)},
            {"start": p1, "goal": (0.5, 1.5, 0.5, 1.5)},
        ]
    )
    u1 = (0.0, 0.0) if still else u1
    env = zonoenv.parallel_env(s)
    env.reset(seed=0)
    _, _, term, _, infos = env.step({"robot_0": np.array(u0), "robot_1": np.array(u1)})
    a = dense_path(p0, u0, s.tau, N_DENSE)
    b = dense_path(p1, u1, s.tau, N_DENSE)
    gap = np.hypot(*(a[:, :2] - b[:, :2]).T) - 0.2
    ev0 = [e for e in infos["robot_0"]["collisions"] if e["other"] == "robot_1"]
    ev1 = [e for e in infos["robot_1"]["collisions"] if e["other"] == "robot_0"]
    if gap.min() < -GRAZE:
        k = int(np.argmax(gap < 0.0))
        assert ev0 and ev1, "robot contact missed"
        assert ev0[0]["time"] == ev1[0]["time"] <= k * s.tau / N_DENSE + 1e-12
        assert term == {"robot_0": True, "robot_1": True}
        d = math.hypot(*(env.poses[0, :2] - env.poses[1, :2])) - 0.2
        assert -1e-12 <= d < TOL
    elif gap.min() > GRAZE:
        assert not ev0 and not ev1


@pytest.mark.parametrize("terminate", [True, False])
def test_crowd_never_tunnels(terminate):
    """Six fast robots in a small arena: every step against the dense reference, all pairs."""
    s = box_scenario(
        [
            {
                "start": (0.8 + 0.65 * i, 1.0 + 0.5 * (i % 2), 0.3 * i),
                "goal": (3.5, 4.5, 3.5, 4.5),
                "v_range": (0.0, 2.0),
                "omega_range": (-3.0, 3.0),
            }
            for i in range(6)
        ],
        bounds=((0.0, 5.0), (0.0, 5.0)),
        obstacles=[(2.0, 2.2, 2.0, 3.0)],
    )
    env = zonoenv.parallel_env(s, terminate_on_collision=terminate, max_cycles=25)
    rng = np.random.default_rng(3)
    env.reset(seed=0)
    checked = 0
    while env.agents:
        before = env.poses.copy()
        live = list(env.agents)
        acts = {a: rng.uniform([0.0, -3.0], [2.0, 3.0]) for a in live}
        _, _, _, _, infos = env.step(acts)
        idx = [env.agent_name_mapping[a] for a in live]
        paths = {}
        for i in range(6):
            u = acts.get(f"robot_{i}", np.zeros(2))
            if f"robot_{i}" in live and env.step_count - 1 < round(s.robots[i].start_time / s.tau):
                u = np.zeros(2)
            paths[i] = dense_path(before[i], u, s.tau, 600)
        for i in idx:
            reported = {e["other"] for e in infos[f"robot_{i}"]["collisions"]}
            for j in range(6):
                if j == i:
                    continue
                gap = np.hypot(*(paths[i][:, :2] - paths[j][:, :2]).T) - 0.2
                # only judge pairs whose motion is not cut short by another contact
                if gap.min() < -1e-3 and (not terminate or len(reported) <= 1):
                    assert f"robot_{j}" in reported or reported & {"obstacle", "boundary"}
                    checked += 1
        if terminate:
            d = np.hypot(*(env.poses[:, None, :2] - env.poses[None, :, :2]).transpose(2, 0, 1))
            np.fill_diagonal(d, np.inf)
            assert d.min() >= 0.2 - 1e-12
    assert env.world.stalls == 0
    del checked


def test_concave_obstacles_are_not_their_convex_hull():
    """A robot in the notch of the L (inside its hull, outside the L) is free."""
    s = _single((2.5, 8.0, 0.0), 1.0, 1.5)
    env = zonoenv.parallel_env(s)
    env.reset(seed=0)
    _, _, term, _, infos = env.step({"robot_0": np.array([0.5, 0.0])})
    assert not term["robot_0"] and infos["robot_0"]["collisions"] == []


def test_a_fresh_unthreaded_space_on_every_reset():
    env = zonoenv.parallel_env("paper")
    env.reset(seed=0)
    first = env.world.space
    env.reset(seed=0)
    assert env.world.space is not first
    assert isinstance(env.world.space, pymunk.Space) and env.world.space.threaded is False
    # obstacles are convex pieces: the union of the pieces is the obstacle union
    import shapely

    pieces = shapely.union_all([shapely.Polygon(p) for p in env.world.pieces])
    assert pieces.symmetric_difference(env.scenario.obstacle_union).area < 1e-9


def test_pymunk_short_segment_queries_are_worked_around():
    """pymunk misses hits of radius segments shorter than ~1e-4 m; the helper does not."""
    space = pymunk.Space(threaded=False)
    shape = pymunk.Poly(space.static_body, [(4, 0), (6, 0), (6, 4), (4, 4)])
    shape.filter = pymunk.ShapeFilter(categories=1)
    space.add(shape)
    for length in (1e-3, 1e-5, 1e-7):
        gap = 0.3 * length
        s = _segment_first_hit(space, 4.7, 4.1 + gap, 0.0, -1.0, 1.0, length, 0.1)
        assert s == pytest.approx(gap, rel=1e-6, abs=1e-12), length


def _flow_longdouble(x, y, th, v, w, t):
    """The closed form in 80-bit (x86) long double: a reference 2000x finer than float64."""
    x, y, th, v, w, t = (np.longdouble(q) for q in (x, y, th, v, w, t))
    half = w * t / 2
    ratio = np.sin(half) / half if half != 0 else np.longdouble(1)
    d = v * t * ratio
    return np.array([x + d * np.cos(th + half), y + d * np.sin(th + half), th + w * t], float)


@settings(max_examples=200)
@given(
    st.floats(-20, 20),
    st.floats(-20, 20),
    st.floats(-7, 7),
    st.floats(-3, 3),
    st.one_of(st.sampled_from([0.0, 1e-11, -1e-8, 7.5e-5]), st.floats(-3, 3)),
    st.floats(0.0, 1.0),
)
def test_fast_flows_are_the_exact_flow(x, y, th, v, w, t):
    ref = _flow_longdouble(x, y, th, v, w, t)
    a = np.array([x]), np.array([y]), np.array([th]), np.array([v]), np.array([w])
    np.testing.assert_allclose(np.concatenate(flow_arrays(*a, t)), ref, rtol=0, atol=1e-13)
    z1, th1, h1 = flow_complex(a[0] + 1j * a[1], a[2], a[3], a[4], t)
    np.testing.assert_allclose([z1[0].real, z1[0].imag, th1[0]], ref, rtol=0, atol=1e-13)
    np.testing.assert_allclose(h1[0], np.exp(1j * ref[2]), atol=1e-13)
    # the controllers' entry points are the same well-conditioned closed form
    np.testing.assert_allclose(dynamics.flow([x, y, th], [v, w], t), ref, rtol=0, atol=1e-13)
    np.testing.assert_allclose(dynamics.flow_one(x, y, th, v, w, t), ref, rtol=0, atol=1e-13)


def test_world_pickles_and_rebuilds_its_space():
    import pickle

    world = CollisionWorld(zonoenv.scenario.load("paper"))
    world.reset(np.array([r.start for r in world.scenario.robots]))  # with the robot disks
    clone = pickle.loads(pickle.dumps(world))
    assert clone.space is not None and clone.space is not world.space
    assert clone.obstacle_distance(1.0, 2.0) == world.obstacle_distance(1.0, 2.0) == 3.0
    x1, y1, _ = world.scenario.robots[1].start
    assert not clone.disk_is_free(x1 + 0.15, y1, 0.1)  # robot_1's disk is there
    assert clone.disk_is_free(x1 + 0.15, y1, 0.1, ignore_robot=1)
    assert clone.disk_is_free(8.0, 5.0, 0.1)

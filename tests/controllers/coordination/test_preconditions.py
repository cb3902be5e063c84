"""The sensing-radius precondition (P): checked at reset, and the speed cap that keeps it.

Contacts are judged by an oracle independent of the env's collision flags and of
``zonoenv.dynamics``: the textbook closed form of the unicycle, sub-sampled 20
times per step from the recorded poses and actions, and shapely distances
between the robots' centres.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import shapely
from hypothesis import given
from hypothesis import strategies as st

import zonoenv
from controllers import AbstractionController, OfflineController, run_episode
from controllers.abstraction.store import ControllerCache
from controllers.coordination.preconditions import (
    CappedPlan,
    least_sensing_radius,
    sensing_problem,
    speed_cap,
)
from controllers.errors import ControllerError
from zonoenv.scenario import RobotSpec, loads

SUB = 20


def unicycle(x, y, th, v, w, t):
    """Closed-form pose after time ``t``: ``x + v/w (sin(th + wt) - sin th)`` etc., with
    the straight-line case written out (arrays broadcast)."""
    straight = np.abs(w) < 1e-9
    ws = np.where(straight, 1.0, w)
    xs = np.where(straight, x + v * t * np.cos(th), x + v / ws * (np.sin(th + ws * t) - np.sin(th)))
    ys = np.where(straight, y + v * t * np.sin(th), y + v / ws * (np.cos(th) - np.cos(th + ws * t)))
    return xs, ys


def least_clearance(rec, radii, tau):
    """Least ``|p_i - p_j| - r_i - r_j`` over all pairs and sub-sampled times [m]
    (negative: contact), and a check that the closed form reproduces the recorded poses."""
    poses, actions = rec["poses"], np.nan_to_num(rec["actions"])
    # a robot the env did not move (not started yet, finished) applied no action
    still = np.all(poses[1:] == poses[:-1], axis=-1)
    actions = np.where(still[..., None], 0.0, actions)
    t = np.linspace(0.0, tau, SUB + 1)[:, None, None]  # (S, 1, 1)
    x, y, th = (poses[:-1, :, k][None] for k in range(3))  # (1, T, n)
    v, w = actions[None, :, :, 0], actions[None, :, :, 1]
    xs, ys = unicycle(x, y, th, v, w, t)  # (S, T, n)
    # the env stops a robot at its contact: that step ends early, every other one agrees
    agree = np.isclose(xs[-1], poses[1:, :, 0], atol=1e-6)
    agree &= np.isclose(ys[-1], poses[1:, :, 1], atol=1e-6)
    names = list(rec["final"])
    for c in rec["collisions"]:
        agree[int(c["time"] / tau - 1e-9), names.index(c["agent"])] = True
    assert agree.all(), np.argwhere(~agree)[:5]
    best = math.inf
    for i, j in itertools.combinations(range(poses.shape[1]), 2):
        pi = shapely.points(xs[..., i].ravel(), ys[..., i].ravel())
        pj = shapely.points(xs[..., j].ravel(), ys[..., j].ravel())
        best = min(best, float(shapely.distance(pi, pj).min()) - radii[i] - radii[j])
    return best


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return ControllerCache(tmp_path_factory.mktemp("controllers"))


def _robot(radius, v):
    return RobotSpec(
        start=(0.0, 0.0, 0.0),
        goal=zonoenv.load("paper").robots[0].goal,
        radius=radius,
        v_range=(0.0, v),
        omega_range=(-1.5, 1.5),
    )


def test_least_sensing_radius_is_the_worst_pair():
    robots = [_robot(0.1, 1.0), _robot(0.2, 0.5), _robot(0.05, 2.0)]
    # pairs: 0.3 + 1.5 tau, 0.15 + 3 tau, 0.25 + 2.5 tau; tau = 0.3 -> 0.75, 1.05, 1.0
    assert least_sensing_radius(robots, 0.3) == pytest.approx(1.05)
    assert least_sensing_radius(robots[:1], 0.3) == 0.0
    assert sensing_problem(robots, 0.3, 1.05) is None
    msg = sensing_problem(robots, 0.3, 1.0)
    assert "sensing_radius 1 m" in msg and "1.05" in msg and "robots 0 and 2" in msg


@given(
    st.lists(st.tuples(st.floats(0.01, 0.5), st.floats(0.1, 3.0)), min_size=2, max_size=6),
    st.floats(0.05, 1.0),
    st.floats(0.1, 3.0),
)
def test_speed_cap_restores_the_precondition(specs, tau, sensing_radius):
    robots = [_robot(r, v) for r, v in specs]
    cap = speed_cap(robots, tau, sensing_radius)
    if least_sensing_radius(robots, tau) <= sensing_radius:
        assert cap == math.inf
    elif cap is None:
        assert max(a.radius + b.radius for a, b in itertools.combinations(robots, 2)) >= (
            sensing_radius
        )
    else:
        capped = [_robot(r, min(v, cap)) for r, v in specs]
        assert least_sensing_radius(capped, tau) <= sensing_radius * (1 + 1e-12)


def test_paper_with_small_sensing_radius_is_refused_at_reset(cache):
    scenario = zonoenv.load("paper").replace(sensing_radius=0.5)
    env = zonoenv.parallel_env(scenario)
    env.reset(seed=0)
    policy = AbstractionController(cache=cache, progress=False)
    with pytest.raises(ControllerError, match=r"sensing_radius 0\.5 m .*least value .*0\.8 m"):
        policy.reset(env, seed=0)
    with pytest.raises(ControllerError, match="speed_cap"):
        AbstractionController(cache=cache, progress=False, speed_cap="yes")


def test_paper_with_small_sensing_radius_is_safe_with_the_speed_cap(cache):
    scenario = zonoenv.load("paper").replace(sensing_radius=0.5)
    policy = AbstractionController(
        offline=OfflineController(cache=cache, progress=False), speed_cap=True
    )
    rec = run_episode(zonoenv.parallel_env(scenario), policy, seed=0)
    (event,) = [e for e in policy.log.events if e["kind"] == "speed_cap"]
    assert event["v_cap"] == pytest.approx(0.5)  # (0.5 - 0.2) / (2 * 0.3)
    assert np.nanmax(np.abs(rec["actions"][..., 0])) <= event["v_cap"] + 1e-12
    assert isinstance(policy.agents["robot_0"].plan, CappedPlan)
    radii = [r.radius for r in scenario.robots]
    assert least_clearance(rec, radii, scenario.tau) >= 0.0
    assert all(i["reached"] for i in rec["final"].values()), policy.log.events[-5:]


L_CORNER = """
name = "l_corner"
description = "10 x 10 m, one L-shaped obstacle, radius 0.15, R = 1 (issue 9)"
tau = 0.3
max_time = 90.0
sensing_radius = 1.0

[workspace]
bounds = [[0.0, 10.0], [0.0, 10.0]]

[[obstacles]]
box = [3.0, 7.0, 3.0, 4.0]

[[obstacles]]
box = [3.0, 4.0, 4.0, 7.0]

[robot_defaults]
radius = 0.15
v_range = [0.0, 1.0]
omega_range = [-1.5, 1.5]

[[robots]]
start = [1.0, 5.0, -1.5707963267948966]
goal = { box = [8.0, 9.0, 1.0, 2.0] }

[[robots]]
start = [8.5, 1.5, 3.141592653589793]
goal = { box = [0.5, 1.5, 4.5, 5.5] }

[[robots]]
start = [5.0, 1.0, 3.141592653589793]
goal = { box = [1.5, 2.5, 8.0, 9.0] }

[[robots]]
start = [1.5, 1.5, 0.0]
goal = { box = [8.0, 9.0, 5.0, 6.0] }

[abstraction]
eps = 0.25
state_eta = [0.05, 0.05, 0.05]
input_eta = [0.1, 0.1]
horizon = 3
zonotopes = 64
"""


@pytest.mark.slow
def test_l_corner_map_is_refused_or_safe(cache):
    """Issue 9's second map: R = 1.0 is above R_min = 0.3 + 0.6 = 0.9, so it is accepted
    and must then be collision-free."""
    scenario = loads(L_CORNER)
    assert least_sensing_radius(scenario.robots, scenario.tau) == pytest.approx(0.9)
    policy = AbstractionController(cache=cache, progress=False)
    rec = run_episode(zonoenv.parallel_env(scenario), policy, seed=0)
    radii = [r.radius for r in scenario.robots]
    assert least_clearance(rec, radii, scenario.tau) >= 0.0


def test_oracle_sees_the_offline_controllers_collisions(cache):
    """The oracle can fail: the offline controllers alone collide on ``crossing`` (four
    robots on their roads' centre lines meet in the middle)."""
    scenario = zonoenv.load("crossing")
    rec = run_episode(zonoenv.parallel_env(scenario), OfflineController(cache=cache), seed=0)
    assert least_clearance(rec, [r.radius for r in scenario.robots], scenario.tau) < 0.0

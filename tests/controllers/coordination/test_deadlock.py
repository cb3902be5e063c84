"""Arrival: robots packed closer than the cells resolve move apart, and shipped
deadlock-prone scenarios complete, checked with an oracle independent of the env's
collision flags (closed-form flow sub-sampled along each step, shapely distances)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

import zonoenv
from controllers import AbstractionController, run_episode
from controllers.abstraction.store import ControllerCache
from controllers.coordination.search import Capsules, Constraints
from controllers.coordination.separate import separation_step, too_close
from zonoenv.dynamics import flow
from zonoenv.scenario import AbstractionParams, Region, RobotSpec, Scenario


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return ControllerCache(tmp_path_factory.mktemp("controllers"))


def packed_six(gap: float = 0.21, size: float = 8.0) -> Scenario:
    """Six robots of radius 0.1 in a 2 x 3 block, centres ``gap`` apart, in open space."""
    robots = []
    for k in range(6):
        r, c = divmod(k, 3)
        gx, gy = size - 1.2 - c * 1.5, size - 1.2 - r * 1.5
        robots.append(
            RobotSpec(
                start=(1.5 + c * gap, 1.5 + r * gap, 0.785),
                goal=Region.box(gx - 0.3, gx + 0.3, gy - 0.3, gy + 0.3),
                radius=0.1,
                v_range=(0.0, 1.0),
                omega_range=(-1.5, 1.5),
            )
        )
    return Scenario(
        name="packed_six",
        description="six robots packed 0.21 m apart",
        tau=0.3,
        max_time=90.0,
        sensing_radius=1.5,
        bounds=((0.0, size), (0.0, size)),
        robots=tuple(robots),
        abstraction=AbstractionParams(zonotopes=round(size * size / 2.5)),
    )


def contacts(rec: dict, radii: list[float], tau: float, sub: int = 20) -> list[tuple]:
    """Every ``(step, i, j)`` at which two robot disks touch, at the closed-form flow
    poses sub-sampled ``sub`` times along each step (shapely point distances)."""
    poses, actions = rec["poses"], rec["actions"]
    ts = np.linspace(0.0, tau, sub + 1)
    r = np.asarray(radii)
    out = []
    for k in range(len(actions)):
        u = np.nan_to_num(actions[k])  # robots that no longer act stand still
        pts = flow(poses[k][None], u[None], ts[:, None])  # (sub + 1, n, 3)
        for s in range(sub + 1):
            geo = shapely.points(pts[s, :, :2])
            d = shapely.distance(geo[:, None], geo[None, :])
            i, j = np.nonzero(np.triu(d <= r[:, None] + r[None, :], 1))
            out.extend((k, int(a), int(b)) for a, b in zip(i, j, strict=True))
    return out


# -- unit: one separating step ------------------------------------------------------------


def _cons(points: list[tuple[float, float]], radius: float, n: int = 3) -> Constraints:
    seg = np.zeros((n, len(points), 2, 2))
    for m, p in enumerate(points):
        seg[:, m] = p
    return Constraints(
        boxes=[np.zeros((0, 4))] * n,
        capsules=Capsules(segments=seg, radius=np.full(len(points), radius)),
        own_radius=0.1 + 0.017,
    )


INPUTS = np.array([(v, w) for v in np.arange(0, 1.01, 0.1) for w in np.arange(-1.5, 1.51, 0.1)])
SAFE = np.ones((200, 200), dtype=bool)
FIRST, STEP = np.zeros(2), np.full(2, 0.05)


def _step(pose, cons):
    return separation_step(
        np.asarray(pose, dtype=np.float64), 0.1, INPUTS, 0.3, cons, SAFE, FIRST, STEP, (4.0, 4.0)
    )


def test_facing_away_drives_apart_without_contact():
    cons = _cons([(4.79, 5.0)], 0.1 + 1e-6)  # a neighbour 0.21 m behind
    assert too_close(np.array([5.0, 5.0, 0.0]), cons).all()
    sep = _step((5.0, 5.0, 0.0), cons)
    assert sep is not None and sep.after > sep.before
    ts = np.linspace(0, 0.3, 41)
    path = flow(np.array([5.0, 5.0, 0.0]), sep.input, ts)
    assert np.linalg.norm(path[:, :2] - (4.79, 5.0), axis=1).min() > 0.2


def test_facing_the_neighbour_turns_in_place_first():
    cons = _cons([(5.21, 5.0)], 0.1 + 1e-6)  # straight ahead, 0.21 m
    sep = _step((5.0, 5.0, 0.0), cons)
    assert sep is not None
    if sep.input[0] == 0:  # a turn in place, away from it
        assert abs(sep.end[2]) > 0.0
    else:  # or an arc that already opens the distance without touching
        assert sep.after > sep.before


def test_boxed_in_without_a_safe_move_gives_none():
    cons = _cons([(5.21, 5.0), (4.79, 5.0), (5.0, 5.21), (5.0, 4.79)], 0.1 + 1e-6)
    safe = np.zeros_like(SAFE)  # and no safe cell to go to
    sep = separation_step(
        np.array([5.0, 5.0, 0.0]), 0.1, INPUTS, 0.3, cons, safe, FIRST, STEP, (4.0, 4.0)
    )
    assert sep is None or sep.input[0] == 0  # at most a turn in place


def test_nobody_too_close_gives_none():
    cons = _cons([(6.0, 5.0)], 0.1 + 1e-6)
    assert not too_close(np.array([5.0, 5.0, 0.0]), cons).any()
    assert _step((5.0, 5.0, 0.0), cons) is None


# -- end to end -----------------------------------------------------------------------------


def test_packed_six_with_start_noise_all_arrive_without_contact(cache):
    scenario = packed_six()
    env = zonoenv.parallel_env(scenario, start_noise=0.02)
    policy = AbstractionController(cache=cache, progress=False)
    rec = run_episode(env, policy, seed=3)
    assert all(i["reached"] for i in rec["final"].values()), policy.log.events[-6:]
    assert contacts(rec, [r.radius for r in scenario.robots], scenario.tau) == []
    assert policy.log.count("separate") >= 1  # they were too close to move otherwise


@pytest.mark.parametrize("name", ["corridor_swap", "crossing"])
def test_deadlock_prone_scenarios_arrive_without_contact(name, cache):
    env = zonoenv.parallel_env(name, start_noise=0.02, start_time_jitter=0.5)
    policy = AbstractionController(cache=cache, progress=False)
    rec = run_episode(env, policy, seed=1)
    sc = env.scenario
    assert all(i["reached"] for i in rec["final"].values()), policy.log.events[-6:]
    assert contacts(rec, [r.radius for r in sc.robots], sc.tau) == []
    assert math.isfinite(max(i["time"] for i in rec["final"].values()))


# -- robots parked for good are planned around ---------------------------------------------


def parked_in_the_way(
    size: float = 6.0, width: float = 1.6, first: float = 2.2, half: float = 0.2
) -> Scenario:
    """robot_0 (from x = ``first``) parks at once on robot_1's way along a ``width`` [m]
    wide road, in a goal ``2 half`` [m] long."""
    kw = {"radius": 0.1, "v_range": (0.0, 1.0), "omega_range": (-1.5, 1.5)}
    robots = (
        RobotSpec(start=(first, 3.0, 0.0), goal=Region.box(3 - half, 3 + half, 2.8, 3.2), **kw),
        RobotSpec(start=(0.8, 3.0, 0.0), goal=Region.box(4.8, 5.4, 2.7, 3.3), **kw),
    )
    lo, hi = 3.0 - width / 2, 3.0 + width / 2
    walls = (Region.box(0.0, size, 0.0, lo), Region.box(0.0, size, hi, size))
    return Scenario(
        name="parked_in_the_way",
        description="a robot parks on another's way",
        tau=0.3,
        max_time=60.0,
        sensing_radius=1.5,
        bounds=((0.0, size), (0.0, size)),
        robots=robots,
        obstacles=walls,
        abstraction=AbstractionParams(zonotopes=14),
    )


def test_planner_obstacles_leave_the_square_out_of_every_winning_domain(cache):
    from controllers.abstraction.planner import OfflinePlanner

    planner = OfflinePlanner(parked_in_the_way(), cache=cache, progress=False)
    start = (0.8, 3.0, 0.0)
    free = planner.plan(1)
    inside = np.array([3.0, 2.6, 0.0])
    assert free.stage_of(inside, 0, lookahead=len(free.stages)) is not None
    square = [(3.0, 2.6, 0.24)]  # leaves a lane at y > 3.14
    plan = planner.plan(1, start=start, obstacles=square)
    for theta in np.linspace(-3, 3, 7):
        for dx, dy in [(0, 0), (0.3, 0.3), (-0.3, 0.2), (0.5, 0.0)]:
            x = np.array([3.0 + dx, 2.6 + dy, theta])
            assert all(st.controller.value_at(x) < 0 for st in plan.stages), (dx, dy, theta)
    assert plan.stage_of(np.array([3.0, 3.3, 0.0]), 0, lookahead=len(plan.stages)) is not None
    assert plan is planner.plan(1, start=start, obstacles=square)  # cached


def test_a_robot_parked_on_the_way_is_planned_around_without_a_deadlock(cache):
    scenario = parked_in_the_way()
    policy = AbstractionController(cache=cache, progress=False)
    rec = run_episode(zonoenv.parallel_env(scenario), policy, seed=0)
    assert all(i["reached"] for i in rec["final"].values()), policy.log.events[-6:]
    assert contacts(rec, [0.1, 0.1], scenario.tau) == []
    assert policy.log.count("parked") >= 1
    assert policy.log.count("deadlock") == 0  # planned around before standing still


def test_a_robot_parked_where_its_box_closes_the_road_is_passed_by_its_body(cache):
    """Regression (random:n_robots=10 seed 1882780977, packed:n_robots=20 seed 1950937107):
    on a 1.5 m road robot_0 parks at (2.73, 2.86). Planned around its detection box (1.08 m
    with the margin) no lane is left and robot_1 waited in a refuge to the time limit; planned
    around its body (0.8 m) a lane is, and the local layer passes it without contact."""
    scenario = parked_in_the_way(width=1.5, first=2.0, half=0.3)
    policy = AbstractionController(cache=cache, progress=False)
    rec = run_episode(zonoenv.parallel_env(scenario), policy, seed=0)
    assert all(i["reached"] for i in rec["final"].values()), policy.log.events[-6:]
    assert contacts(rec, [0.1, 0.1], scenario.tau) == []
    parked = [e for e in policy.log.events if e["kind"] == "parked"]
    assert parked and not any(e.get("unresolved") for e in parked)

"""The compiled step kernels against the numpy reference implementations."""

from __future__ import annotations

import math

import numpy as np
import shapely
from hypothesis import example, given, settings
from hypothesis import strategies as st

import zonoenv
from zonoenv.dynamics import flow_arrays, wrap_angle
from zonoenv.sim import kernels
from zonoenv.sim.collision import CollisionWorld
from zonoenv.sim.contacts import TOL
from zonoenv.sim.sensing import Goals, Neighbours, StaticScene, disk_ray_ranges

SCENARIO = zonoenv.random_scenario(6, 8, seed=3)
WORLD = CollisionWorld(SCENARIO)
SCENE = StaticScene(WORLD.edges, SCENARIO.bounds)
EDGES = np.ascontiguousarray(
    np.stack([SCENE.conj_normal.real, SCENE.conj_normal.imag, SCENE.offset, SCENE.mid, SCENE.half])
)
GOALS = Goals(SCENARIO.robots)
N = SCENARIO.n_robots
RADII = WORLD.radii

poses_st = st.lists(
    st.tuples(st.floats(0.0, 10.0), st.floats(0.0, 10.0), st.floats(-math.pi, math.pi - 1e-9)),
    min_size=N,
    max_size=N,
)
inputs_st = st.lists(st.tuples(st.floats(-1.0, 1.0), st.floats(-4.0, 4.0)), min_size=N, max_size=N)


def _distances(p: np.ndarray) -> np.ndarray:
    d = np.hypot(p[:, None, 0] - p[None, :, 0], p[:, None, 1] - p[None, :, 1])
    np.fill_diagonal(d, np.inf)
    return d


def _run_advance(p0, u, live, t, check=True):
    n = len(p0)
    out = {
        "u": np.empty((n, 2)),
        "poses": np.empty((n, 3)),
        "dist": np.empty((n, n)),
        "free_obs": np.empty(n),
        "free_wall": np.empty(n),
        "goal": np.empty(n),
        "near_wall": np.empty(n, dtype=bool),
        "near_obs": np.empty(n, dtype=bool),
    }
    rows = np.flatnonzero(live)
    reward, reached = np.empty(len(rows)), np.empty(len(rows), dtype=bool)
    goal_box = np.ascontiguousarray(np.stack([GOALS.xlo, GOALS.xhi, GOALS.ylo, GOALS.yhi], 1))
    params = np.array([0.3, TOL, 1.0, 0.01, 10.0])
    flags = kernels.advance(
        p0, np.ascontiguousarray(u[rows]), rows, t, live, np.zeros(n, dtype=np.int64), 0,
        RADII, EDGES, SCENE.n_obstacle_edges, goal_box, np.zeros(n), np.full(n, np.inf),
        np.full(n, np.inf), _distances(p0), params, False, check, out["u"], out["poses"],
        out["dist"], out["free_obs"], out["free_wall"], out["goal"], out["near_wall"],
        out["near_obs"], reward, reached,
    )  # fmt: skip
    return flags, out, reward, reached


@settings(max_examples=80)
@given(poses_st, inputs_st, st.lists(st.booleans(), min_size=N, max_size=N))
def test_advance_matches_numpy(poses, inputs, live):
    p0 = np.array(poses)
    u = np.array(inputs)
    live = np.array(live)
    t = np.full(N, 0.3)
    flags, out, reward, reached = _run_advance(p0, u, live, t)
    gd = out["goal"][live]
    np.testing.assert_allclose(reward, -gd - 0.01 + 10.0 * (gd == 0.0), atol=1e-12)
    u_applied = np.where(live[:, None], u, 0.0)
    np.testing.assert_array_equal(out["u"], u_applied)
    x, y, th = flow_arrays(p0[:, 0], p0[:, 1], p0[:, 2], u_applied[:, 0], u_applied[:, 1], t)
    np.testing.assert_allclose(out["poses"][:, 0], x, atol=1e-12)
    np.testing.assert_allclose(out["poses"][:, 1], y, atol=1e-12)
    np.testing.assert_allclose(np.cos(out["poses"][:, 2] - wrap_angle(th)), 1.0, atol=1e-12)
    assert np.all((out["poses"][:, 2] >= -math.pi) & (out["poses"][:, 2] < math.pi))
    p1 = out["poses"]
    np.testing.assert_allclose(out["dist"], _distances(p1), atol=1e-12)
    z1 = p1[:, 0] + 1j * p1[:, 1]
    dl, du = SCENE.prelude(z1)
    c_obs, c_wall = SCENE.clearance(dl, du)
    np.testing.assert_allclose(out["free_obs"][live], (c_obs - RADII)[live], atol=1e-12)
    np.testing.assert_allclose(out["free_wall"][live], (c_wall - RADII)[live], atol=1e-12)
    assert np.all(np.isinf(out["free_obs"][~live]))  # copied from the inputs
    np.testing.assert_allclose(out["goal"], GOALS.distance(z1), atol=1e-12)
    np.testing.assert_array_equal(reached, out["goal"][live] == 0.0)
    # broad phase: with infinite clearances before the step, only the new ones count
    assert not np.any(out["near_wall"][~live]) and not np.any(out["near_obs"][~live])
    assert bool(flags & kernels.FLAG_NEAR) == bool(out["near_wall"].any() | out["near_obs"].any())


@settings(max_examples=80)
@given(poses_st, inputs_st)
def test_advance_broad_phase_never_misses_a_contact(poses, inputs):
    """If the narrow phase finds a contact, the broad phase must have asked for it."""
    p0 = np.array(poses)
    u = np.array(inputs)
    live = np.ones(N, dtype=bool)
    n = N
    dl, du = SCENE.prelude(p0[:, 0] + 1j * p0[:, 1])
    c_obs, c_wall = SCENE.clearance(dl, du)
    inside = shapely.distance(SCENARIO.obstacle_union, shapely.points(p0[:, :2])) < RADII
    if np.any(inside) or np.any(c_obs - RADII <= 0) or np.any(c_wall - RADII <= 0):
        return  # the robots must start free (the edge clearance is unsigned)
    if np.any(np.triu(_distances(p0) < RADII[:, None] + RADII[None, :], 1)):
        return
    rows = np.arange(n)
    res = [np.empty((n, 2)), np.empty((n, 3)), np.empty((n, n)), np.empty(n), np.empty(n),
           np.empty(n), np.empty(n, dtype=bool), np.empty(n, dtype=bool)]  # fmt: skip
    goal_box = np.ascontiguousarray(np.stack([GOALS.xlo, GOALS.xhi, GOALS.ylo, GOALS.yhi], 1))
    flags = kernels.advance(
        p0, u, rows, np.full(n, 0.3), live, np.zeros(n, dtype=np.int64), 0, RADII, EDGES,
        SCENE.n_obstacle_edges, goal_box, np.zeros(n), c_obs - RADII, c_wall - RADII,
        _distances(p0), np.array([0.3, TOL, 1.0, 0.01, 10.0]), False, True, *res,
        np.empty(n), np.empty(n, dtype=bool),
    )  # fmt: skip
    WORLD.reset()
    sweep = WORLD.sweep(
        p0,
        u,
        0.3,
        near_wall=np.ones(n, dtype=bool),
        near_obstacle=np.ones(n, dtype=bool),
        centre_distance=_distances(p0),
        check_mask=live,
        stop_on_contact=True,
    )
    for c in sweep.contacts:
        if c.other >= 0:
            assert flags & kernels.FLAG_PAIRS
        elif c.other == zonoenv.sim.contacts.BOUNDARY:
            assert res[6][c.robot]
        else:
            assert res[7][c.robot]


@settings(max_examples=80)
@given(poses_st, st.integers(0, 24), st.integers(0, 5), st.booleans())
@example([(0.0, 0.0, 0.0)] * (N - 1) + [(0.0, 0.0, -3.1415926535897927)], 0, 1, False)  # +-pi
def test_sense_matches_numpy(poses, n_rays, k_neighbors, inside_only):
    p = np.array(poses)
    rows = np.arange(N)
    dist = _distances(p)
    radius, cap = 2.5, 3.0
    angles = 2.0 * np.pi * np.arange(n_rays) / max(n_rays, 1)
    obs = np.zeros((N, 5 + 4 * k_neighbors + n_rays), dtype=np.float32)
    count, index = np.empty(N, dtype=np.intp), np.empty((N, N), dtype=np.intp)
    target = np.ascontiguousarray(np.stack([GOALS.target.real, GOALS.target.imag], 1))
    bounds = np.array(SCENARIO.bounds, dtype=float).reshape(4)
    total = kernels.sense(
        p, rows, dist, RADII, target, EDGES, SCENE.n_obstacle_edges, np.cos(angles),
        np.sin(angles), radius, cap,
        k_neighbors, inside_only, bounds, obs, count, index,
    )  # fmt: skip
    nb = Neighbours(dist, radius)
    assert total == len(nb.cols)
    z = p[:, 0] + 1j * p[:, 1]
    head = np.exp(1j * p[:, 2])
    for a in range(N):
        assert index[a, : count[a]].tolist() == nb.cols[nb.starts[a] : nb.starts[a + 1]].tolist()
    np.testing.assert_allclose(obs[:, :3], p.astype(np.float32), atol=1e-6)
    g = (GOALS.target - z) * np.conj(head)
    np.testing.assert_allclose(obs[:, 3], g.real, atol=1e-5)
    np.testing.assert_allclose(obs[:, 4], g.imag, atol=1e-5)
    for a in range(N):
        for k, j in enumerate(nb.cols[nb.starts[a] : nb.starts[a + 1]][:k_neighbors]):
            rel = (z[j] - z[a]) * np.conj(head[a])
            got = obs[a, 5 + 4 * k : 9 + 4 * k].astype(np.float64)
            np.testing.assert_allclose(got[[0, 1, 3]], [rel.real, rel.imag, 1.0], atol=1e-5)
            turn = got[2] - (p[j, 2] - p[a, 2])  # the same angle (+-pi at either end)
            assert abs(wrap_angle(turn)) < 1e-5
            assert np.float32(-math.pi) <= got[2] <= np.float32(math.pi)  # float32 rounding
        assert not obs[a, 5 + 4 * min(count[a], k_neighbors) : 5 + 4 * k_neighbors].any()
    if n_rays:
        dirs = head[:, None] * np.exp(1j * angles)[None, :]
        dl, du = SCENE.prelude(z)
        ref = SCENE.ray_ranges(dirs, dl, du, cap)
        mi, j = np.nonzero(dist <= cap + RADII[None, :])
        disk_ray_ranges(ref, z, dirs, mi, z[j], RADII[j])
        (x0, x1), (y0, y1) = SCENARIO.bounds
        if inside_only:
            ref[(z.real < x0) | (z.real > x1) | (z.imag < y0) | (z.imag > y1)] = 0.0
        np.testing.assert_allclose(obs[:, 5 + 4 * k_neighbors :], ref, rtol=1e-6, atol=1e-6)


def test_in_bounds_rejects_nan_and_out_of_range():
    lo, hi = np.zeros((2, 2)), np.ones((2, 2))
    assert kernels.in_bounds(np.full((2, 2), 0.5), lo, hi)
    assert kernels.in_bounds(np.ones((2, 2)), lo, hi)  # closed
    assert not kernels.in_bounds(np.array([[0.5, np.nan], [0.5, 0.5]]), lo, hi)
    assert not kernels.in_bounds(np.array([[0.5, 0.5], [1.0 + 1e-12, 0.5]]), lo, hi)


@settings(max_examples=60)
@given(poses_st, inputs_st, st.lists(st.booleans(), min_size=N, max_size=N))
def test_loose_pairs_matches_numpy(poses, inputs, live):
    p, u, mask = np.array(poses), np.array(inputs), np.array(live)
    dist = _distances(p)
    out = np.empty((N, N), dtype=bool)
    found = kernels.loose_pairs(dist, u, 0.3, RADII, mask, TOL, out)
    expected = WORLD.pairs.loose_pairs(dist, np.abs(u[:, 0]) * 0.3, mask)
    assert np.array_equal(out, expected) and found == bool(expected.any())
    # on the boundary of the test: a distance exactly at span_i + span_j + TOL is not loose
    span = np.abs(u[:, 0]) * 0.3 + RADII
    edge = dist.copy()
    edge[0, 1] = edge[1, 0] = span[0] + span[1] + TOL
    kernels.loose_pairs(edge, u, 0.3, RADII, np.ones(N, dtype=bool), TOL, out)
    assert not out[0, 1]


def _full_motion(x: float, y: float, th: float, ti: float) -> tuple[float, float, float]:
    """The flow of advance's motion loop for the input zero, operation by operation."""
    v = w = 0.0
    half = w * (0.5 * ti)
    s = 1.0 if half == 0.0 else math.sin(half) / half
    d = (v * ti) * s
    mid = th + half
    th1 = th + w * ti
    if abs(th1) >= math.pi:
        th1 = (th1 + math.pi) % (2 * math.pi) - math.pi
    return x + d * math.cos(mid), y + d * math.sin(mid), th1


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.sampled_from([0.0, -0.0, 1e-300, -2.5]) | st.floats(-50, 50),
            st.sampled_from([0.0, -0.0, 3.0]) | st.floats(-50, 50),
            st.sampled_from([0.0, -0.0, -math.pi, math.pi / 2]) | st.floats(-math.pi, 3.1),
        ),
        min_size=2,
        max_size=5,
    )
)
def test_a_finished_robot_skips_its_motion_with_the_same_bits(poses):
    """advance skips the motion of robots that are not live (kernels.still): their new
    poses and goal distances are those of the full flow, bit for bit, signed zeros too."""
    n = len(poses)
    p0 = np.array(poses, dtype=np.float64)
    live = np.zeros(n, dtype=bool)
    live[0] = True  # one live robot keeps the kernel's other paths busy
    rows = np.array([0], dtype=np.intp)
    u_rows = np.array([[0.5, 0.7]])
    t = np.full(n, 0.3)
    edges = np.zeros((5, 4))
    edges[2] = np.inf
    goal_box = np.tile([1.0, 2.0, -1.0, 1.0], (n, 1))
    out = [np.zeros((n, 2)), np.zeros((n, 3)), np.zeros((n, n))] + [np.zeros(n) for _ in range(3)]
    near = [np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)]
    kernels.advance(
        p0, u_rows, rows, t, live, np.zeros(n, dtype=np.int64), 0, np.full(n, 0.1), edges, 0,
        goal_box, np.zeros(n), np.full(n, np.inf), np.full(n, np.inf), np.full((n, n), np.inf),
        np.array([0.3, 1e-9, 1.0, 0.01, 10.0]), True, True, *out, *near, np.zeros(1),
        np.zeros(1, dtype=bool),
    )  # fmt: skip
    poses1, goal1 = out[1], out[5]
    for i in range(1, n):
        x1, y1, th1 = _full_motion(*poses[i], 0.3)
        assert poses1[i].tobytes() == np.array([x1, y1, th1]).tobytes()
        gx, gy = min(max(x1, 1.0), 2.0), min(max(y1, -1.0), 1.0)
        # libm's hypot, as the compiled kernel calls it (np.hypot); CPython's math.hypot
        # has its own algorithm and differs in the last bit for about 0.6 % of inputs
        assert goal1[i] == np.hypot(x1 - gx, y1 - gy)

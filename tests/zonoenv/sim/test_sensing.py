"""Lidar, neighbours, clearances and goal distances against brute-force shapely references."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

import zonoenv
from zonoenv.scenario import Region, RobotSpec
from zonoenv.sim.sensing import Goals, Neighbours, StaticScene, disk_ray_ranges

from ..env_helpers import box_scenario, random_actions

# numerical trouble (overflow, division by zero, invalid values) is a bug here
pytestmark = pytest.mark.filterwarnings("error::RuntimeWarning")


def lidar_reference(scenario, poses, i, n_rays, cap):
    """Ray distances of robot ``i`` by shapely: obstacles' and workspace boundary, other disks."""
    x, y, th = poses[i]
    boundary = shapely.union_all(
        [scenario.workspace.boundary] + [o.polygon.boundary for o in scenario.obstacles]
    )
    out = []
    for k in range(n_rays):
        a = th + 2 * math.pi * k / n_rays
        d = (math.cos(a), math.sin(a))
        ray = shapely.LineString([(x, y), (x + cap * d[0], y + cap * d[1])])
        best = cap
        hit = ray.intersection(boundary)
        if not hit.is_empty:
            best = min(best, shapely.Point(x, y).distance(hit))
        for j, (xj, yj, _) in enumerate(poses):
            if j == i:
                continue
            r = scenario.robots[j].radius
            qx, qy = xj - x, yj - y
            proj = qx * d[0] + qy * d[1]
            disc = r * r - (qx * qx + qy * qy - proj * proj)
            if disc > 0 and proj + math.sqrt(disc) > 0:
                best = min(best, max(proj - math.sqrt(disc), 0.0))
        out.append(best)
    return np.array(out)


@pytest.mark.parametrize("dense_limit", [10**9, 0])  # the dense and the pruned numpy lidar
def test_lidar_matches_shapely(dense_limit):
    """The env's (compiled) lidar and the numpy reference, both against shapely."""
    s = zonoenv.random_scenario(8, 10, seed=4)
    env = zonoenv.parallel_env(s, n_lidar=24, lidar_range=4.0, k_neighbors=0)
    scene = StaticScene(zonoenv.sim.collision.CollisionWorld(s).edges, s.bounds)
    radii = np.array([r.radius for r in s.robots])
    rays = np.exp(2j * np.pi * np.arange(24) / 24)
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=0)
    checked = 0
    for _ in range(12):
        p = env.poses
        z = p[:, 0] + 1j * p[:, 1]
        dirs = np.exp(1j * p[:, 2])[:, None] * rays
        numpy_ranges = scene.ray_ranges(dirs, *scene.prelude(z), 4.0, dense_limit)
        for i in range(len(z)):
            others = np.delete(np.arange(len(z)), i)
            row = slice(i, i + 1)
            zero = np.zeros(len(others), dtype=np.intp)
            disk_ray_ranges(numpy_ranges[row], z[row], dirs[row], zero, z[others], radii[others])
        for a, o in obs.items():
            i = env.agent_name_mapping[a]
            ref = lidar_reference(s, env.poses, i, 24, 4.0)
            np.testing.assert_allclose(o[5:], ref, rtol=1e-6, atol=1e-5)
            np.testing.assert_allclose(numpy_ranges[i], ref, rtol=1e-6, atol=1e-5)
            checked += 1
        if not env.agents:
            break
        obs, *_ = env.step(random_actions(env, rng))
    assert checked > 20


def test_lidar_sees_into_a_concave_notch():
    s = box_scenario(
        [{"start": (2.25, 7.5, math.pi), "goal": (8, 9, 8, 9)}],
        obstacles=[[(1.0, 6.5), (3.0, 6.5), (3.0, 7.0), (1.5, 7.0), (1.5, 9.0), (1.0, 9.0)]],
    )
    env = zonoenv.parallel_env(s, n_lidar=4, lidar_range=3.0, k_neighbors=0)
    obs, _ = env.reset(seed=0)
    # ray 0 points -x: the L's upright at x = 1.5; ray 1 (-y): its foot at y = 7;
    # ray 2 (+x): nothing within the cap; ray 3 (+y): the wall at y = 10
    np.testing.assert_allclose(obs["robot_0"][5:], [0.75, 0.5, 3.0, 2.5], atol=1e-6)


@settings(max_examples=60)
@given(st.lists(st.tuples(st.floats(0, 10), st.floats(0, 10)), min_size=1, max_size=20))
def test_clearance_matches_shapely(points):
    s = zonoenv.random_scenario(5, 8, seed=1)
    scene = StaticScene(zonoenv.sim.collision.CollisionWorld(s).edges, s.bounds)
    pts = np.array(points)
    z = pts[:, 0] + 1j * pts[:, 1]
    dl, du = scene.prelude(z)
    obstacles, walls = scene.clearance(dl, du)
    boundary = s.obstacle_union.boundary  # overlapping obstacles: only the outer boundary
    ref = shapely.distance(boundary, shapely.points(pts))
    np.testing.assert_allclose(obstacles, ref, atol=1e-9)
    (x0, x1), (y0, y1) = s.bounds
    ref_w = np.minimum.reduce([pts[:, 0] - x0, x1 - pts[:, 0], pts[:, 1] - y0, y1 - pts[:, 1]])
    np.testing.assert_allclose(walls, ref_w, atol=1e-9)


def test_walls_clearance_is_signed_outside():
    scene = StaticScene(np.zeros((0, 2, 2)), ((0.0, 4.0), (0.0, 2.0)))
    dl, du = scene.prelude(np.array([1 + 1j, -0.5 + 1j, 2 + 2.25j]))
    obstacles, walls = scene.clearance(dl, du)
    np.testing.assert_allclose(walls, [1.0, -0.5, -0.25])
    assert np.all(np.isinf(obstacles))


def test_neighbours_nearest_first_ties_by_index():
    dist = np.array(
        [
            [np.inf, 0.5, 0.5, 0.2, 2.0],
            [0.5, np.inf, 0.9, 1.0, 1.0],
        ]
    )
    nb = Neighbours(dist, 1.0)
    rows = [nb.cols[nb.starts[a] : nb.starts[a + 1]].tolist() for a in range(2)]
    assert rows == [[3, 1, 2], [0, 2, 3, 4]]
    assert nb.rank.tolist() == [0, 1, 2, 0, 1, 2, 3]


def test_goal_distances_boxes_and_polygons():
    robots = [
        RobotSpec(start=(0.5, 0.5, 0.0), goal=Region.box(2, 3, 2, 3)),
        RobotSpec(start=(0.5, 1.5, 0.0), goal=Region.from_polygon([(5, 5), (8, 5), (5, 8)])),
        RobotSpec(
            start=(0.5, 2.5, 0.0),
            goal=Region.from_polygon([(6, 1), (9, 1), (9, 4), (8, 4), (8, 2), (6, 2)]),
        ),
    ]
    goals = Goals(robots)
    rng = np.random.default_rng(0)
    for _ in range(20):
        p = rng.uniform(0, 10, size=(3, 2))
        d = goals.distance(p[:, 0] + 1j * p[:, 1])
        ref = [r.goal.polygon.distance(shapely.Point(*q)) for r, q in zip(robots, p, strict=True)]
        np.testing.assert_allclose(d, ref, atol=1e-12)
        for r, q, di in zip(robots, p, d, strict=True):
            assert (di == 0.0) == r.goal.contains(*q)
    # the target of a concave goal lies inside it
    t = goals.target[2]
    assert robots[2].goal.contains(t.real, t.imag)
    # subsets by index
    z = np.array([2.5 + 2.5j, 0 + 0j])
    np.testing.assert_allclose(goals.distance(z, np.array([0, 2])), [0.0, math.hypot(6, 1)])

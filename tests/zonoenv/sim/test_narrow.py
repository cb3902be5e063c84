"""The compiled narrow phase against the Python one it replaced (pymunk obstacles, numpy pairs)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from zonoenv.sim import narrow
from zonoenv.sim.collision import CollisionWorld

from ..env_helpers import box_scenario
from .sweep_reference import ReferenceWorld

pytestmark = pytest.mark.filterwarnings("error::RuntimeWarning")

# thin walls, a triangle, a concave L and a box with a hole-like notch: the course
COURSE = [
    (4.0, 4.2, 1.0, 9.0),
    (6.0, 8.0, 6.0, 6.2),
    [(6.5, 1.0), (9.0, 1.0), (8.0, 3.5)],
    [(1.0, 6.5), (3.0, 6.5), (3.0, 7.0), (1.5, 7.0), (1.5, 9.0), (1.0, 9.0)],
]
N = 8
FLEET = box_scenario(
    [{"start": (0.5 + i, 0.5, 0.0), "goal": (8.5, 9.5, 8.5, 9.5)} for i in range(N)],
    obstacles=COURSE,
)


def _worlds():
    fast, ref = CollisionWorld(FLEET), ReferenceWorld(FLEET)
    fast.reset()
    ref.reset()
    return fast, ref


FAST, REF = _worlds()


def _fleet(rng: np.random.Generator, spread: float):
    """Random poses in a ``spread`` m square around a random centre, inputs up to 3 m/s."""
    centre = rng.uniform(1.5, 8.5, 2)
    xy = np.clip(centre + rng.uniform(-spread, spread, (N, 2)), 0.05, 9.95)
    poses = np.column_stack([xy, rng.uniform(-math.pi, math.pi, N)])
    u = np.column_stack([rng.uniform(0.0, 3.0, N), rng.uniform(-4.0, 4.0, N)])
    u[rng.random(N) < 0.2] = 0.0  # some robots stand
    u[rng.random(N) < 0.2, 1] = 0.0  # some move straight
    dist = np.hypot(*(xy[:, None, :] - xy[None, :, :]).transpose(2, 0, 1))
    np.fill_diagonal(dist, np.inf)
    return poses, u, dist


@pytest.mark.parametrize("stop_on_contact", [True, False])
@pytest.mark.parametrize("seed", range(12))
def test_sweep_equals_the_python_reference(seed, stop_on_contact):
    """Same contacts (robot, other) in the same order, stop times and contact times to 1e-12."""
    rng = np.random.default_rng(seed)
    compared = 0
    for spread in (0.4, 0.8, 1.5) * 10:
        poses, u, dist = _fleet(rng, spread)
        kwargs = dict(
            near_wall=rng.random(N) < 0.9,
            near_obstacle=rng.random(N) < 0.9,
            centre_distance=dist,
            check_mask=rng.random(N) < 0.85,
            stop_on_contact=stop_on_contact,
            pairs_possible=bool(rng.random() < 0.7),
        )
        a = FAST.sweep(poses, u, 0.3, **kwargs)
        b = REF.sweep(poses, u, 0.3, **kwargs)
        assert [(c.robot, c.other) for c in a.contacts] == [(c.robot, c.other) for c in b.contacts]
        np.testing.assert_allclose([c.time for c in a.contacts], [c.time for c in b.contacts],
                                   rtol=0, atol=1e-12)  # fmt: skip
        np.testing.assert_allclose(a.stop_time, b.stop_time, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(a.obstacle_mask, b.obstacle_mask)
        np.testing.assert_array_equal(a.boundary_mask, b.boundary_mask)
        compared += len(a.contacts)
    assert compared > 0  # the draws do produce contacts
    assert FAST.stalls == REF.stalls == 0


@settings(max_examples=300, deadline=None)
@given(st.floats(-0.5, 10.5), st.floats(-0.5, 10.5))
def test_signed_distance_is_shapely_s(x, y):
    """The clearance from the boundary segments: shapely's distance, negative inside."""
    union = FLEET.obstacle_union
    d = narrow.signed_distance(x, y, FAST.segments)
    p = shapely.Point(x, y)
    expected = -union.boundary.distance(p) if union.contains(p) else union.distance(p)
    if abs(expected) > 1e-12:  # on the boundary the sign is either
        assert d == pytest.approx(expected, abs=1e-12)


@settings(max_examples=300, deadline=None)
@given(
    st.floats(0.0, 10.0),
    st.floats(0.0, 10.0),
    st.floats(-math.pi, math.pi),
    st.floats(0.01, 3.0),
    st.floats(0.05, 0.5),
)
def test_capsule_first_against_shapely(x, y, th, h, radius):
    """The first straight-motion contact: the capsule up to it is clear, a bit past it is not."""
    union = FLEET.obstacle_union
    if union.distance(shapely.Point(x, y)) <= radius + 1e-9:
        return  # the disk must start clear
    vx, vy = math.cos(th), math.sin(th)
    s = narrow.capsule_first(x, y, vx, vy, h, radius, FAST.segments)
    path = shapely.LineString([(x, y), (x + vx * h, y + vy * h)])
    if s == math.inf:
        assert union.distance(path) >= radius - 1e-9
    else:
        assert 0.0 <= s <= h
        upto = shapely.LineString([(x, y), (x + vx * s, y + vy * s)])
        assert union.distance(upto) == pytest.approx(radius, abs=1e-9)

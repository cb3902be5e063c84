"""The arms of a junction (controllers/arrival/arms.py): where a robot that came in at
one mouth still uses that mouth's arm, and where the arms meet."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from controllers.arrival.arms import HUB, OUTSIDE, find_arms, geodesic
from controllers.arrival.passages import PASSAGE_WIDTH, PassageKind, find_passages
from zonoenv.scenario import load

CROSS = shapely.union(shapely.box(-2, -0.5, 2, 0.5), shapely.box(-0.5, -2, 0.5, 2))
MOUTHS = np.array([[2.0, 0.0], [0.0, 2.0], [-2.0, 0.0], [0.0, -2.0]])  # E, N, W, S


def test_each_arm_is_labelled_by_its_mouth_and_the_crossing_is_the_hub():
    arms = find_arms(CROSS, MOUTHS, PASSAGE_WIDTH)
    for k, (x, y) in enumerate(MOUTHS):
        assert arms.of(0.7 * x, 0.7 * y) == k  # 1.4 m out along arm k
        assert arms.of(0.95 * x + 0.3 * y / 2, 0.95 * y + 0.3 * x / 2) == k  # off-centre
    assert arms.of(0.0, 0.0) == HUB and arms.of(0.4, 0.4) == HUB
    # the hub reaches half the slack from the crossing's centre lines, no farther
    assert arms.of(0.7, 0.0) == HUB and arms.of(0.9, 0.0) == 0
    assert arms.of(1.5, 1.5) == OUTSIDE and arms.of(9.0, 0.0) == OUTSIDE


def test_a_t_junction_has_three_arms_and_a_hub():
    t = shapely.union(shapely.box(-2, -0.5, 2, 0.5), shapely.box(-0.5, -2, 0.5, 0.0))
    mouths = np.array([[2.0, 0.0], [-2.0, 0.0], [0.0, -2.0]])
    arms = find_arms(t, mouths, PASSAGE_WIDTH)
    assert [arms.of(1.5, 0.0), arms.of(-1.5, 0.0), arms.of(0.0, -1.5)] == [0, 1, 2]
    assert arms.of(0.0, 0.0) == HUB


def test_geodesic_distances_go_round_walls():
    inside = np.ones((5, 5), dtype=bool)
    inside[1:4, 2] = False  # a wall in the middle column, open at both ends
    d = geodesic(inside, (2, 0))
    assert d[2, 1] == 1 and d[2, 3] == 7  # round the wall: up two, across three, down two
    assert np.isinf(d[2, 2])


def test_the_junction_family_map_has_arms_and_other_passages_none():
    (p,) = find_passages(*_map("junction:n_robots=10,seed=0"))
    assert p.kind is PassageKind.JUNCTION and p.arms is not None
    c = np.mean(p.mouths, axis=0)
    assert p.arm(*c) == HUB
    for k, m in enumerate(p.mouths):
        assert p.arm(*(m + 0.2 * (c - m))) == k
    (q,) = find_passages(*_map("corridor:n_robots=4,seed=0"))
    assert q.arms is None and q.arm(*q.mouths.mean(axis=0)) == OUTSIDE


def _map(label):
    sc = load(label)
    return sc.bounds, sc.obstacle_union


@pytest.mark.parametrize(
    ("mouths", "step", "field"), [(MOUTHS[:2], 0.1, "mouths"), (MOUTHS, 0.0, "step")]
)
def test_bad_input_is_refused_naming_the_field(mouths, step, field):
    with pytest.raises(ValueError, match=field):
        find_arms(CROSS, mouths, PASSAGE_WIDTH, step)

"""A plan's cache key: equal for requests that determine the same plan, distinct otherwise."""

from __future__ import annotations

import numpy as np

from controllers.abstraction.plan import PlanKey


def test_equivalent_requests_have_one_key():
    a = PlanKey.of(1, exclude=[5, 3, 5], start=None, obstacles=[(2, 1, 0.5), (1, 1, 0.5)])
    b = PlanKey.of(1, exclude=(3, 5), obstacles=[(1.0, 1.0, 0.5), (2.0, 1.0, 0.5)])
    assert a == b and hash(a) == hash(b)
    assert a.exclude == (3, 5) and a.obstacles == ((1.0, 1.0, 0.5), (2.0, 1.0, 0.5))
    pose = PlanKey.of(1, start=np.array([1, 2, 0.5]))
    assert pose.start == (1.0, 2.0, 0.5) and pose == PlanKey.of(1, start=[1.0, 2.0, 0.5])


def test_requests_that_differ_have_different_keys():
    base = PlanKey.of(0)
    others = [
        PlanKey.of(1),
        PlanKey.of(0, exclude=[3]),
        PlanKey.of(0, start=[0.0, 0.0, 0.0]),
        PlanKey.of(0, obstacles=[(1.0, 1.0, 0.5)]),
    ]
    assert len({base, *others}) == 5

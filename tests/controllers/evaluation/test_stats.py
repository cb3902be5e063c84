"""95 % intervals: the bootstrap stays inside the values (against the exact bootstrap
distribution, enumerated), Wilson against published values, and the edge cases."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from controllers.evaluation.stats import bootstrap_interval, wilson_interval


def test_bootstrap_interval_edge_cases():
    e = bootstrap_interval([1.0, 2.0, 3.0, None, math.nan])
    assert (e.mean, e.n) == (2.0, 3)
    one = bootstrap_interval([5.0])
    assert (one.mean, one.low, one.high, one.n) == (5.0, None, None, 1)
    assert bootstrap_interval([]).mean is None
    same = bootstrap_interval([0.25] * 4)
    assert (same.low, same.high) == (0.25, 0.25)
    with pytest.raises(ValueError, match="resamples must be an int >= 100, got 10"):
        bootstrap_interval([1.0, 2.0], resamples=10)


def test_counts_get_no_negative_bound():
    # Student's t gave [-0.48, 4.48] here, and 0.29 [-0.54, 1.11] m for a min separation
    e = bootstrap_interval([1.0, 2.0, 3.0])
    assert 1.0 <= e.low < 2.0 < e.high <= 3.0
    rare = bootstrap_interval([0.0] * 19 + [3.0])  # one episode with 3 contacts
    assert rare.low == 0.0 and 0.0 < rare.high <= 3.0


@given(
    st.lists(st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False), min_size=2, max_size=40)
)
def test_the_interval_holds_the_mean_and_stays_within_the_values(xs):
    e = bootstrap_interval(xs)
    assert min(xs) <= e.low <= e.mean <= e.high <= max(xs)
    assert bootstrap_interval(xs) == e  # seeded: the values alone decide it


@pytest.mark.parametrize("xs", [[0.0, 1.0, 5.0], [0.3, 0.1, 0.1, 0.9], [2.0, 2.5, 3.0, 7.0, 7.5]])
def test_the_interval_matches_the_exact_bootstrap_distribution(xs):
    # every one of the n^n resamples is equally likely: their means are the exact
    # bootstrap distribution, whose 2.5 and 97.5 % quantiles the resampling estimates
    means = np.sort([np.mean(r) for r in itertools.product(xs, repeat=len(xs))])

    def q(p: float) -> float:  # the exact (discrete) quantile
        return float(np.quantile(means, p, method="inverted_cdf"))

    e = bootstrap_interval(xs)
    assert q(0.005) - 1e-12 <= e.low <= q(0.06) + 1e-12
    assert q(0.94) - 1e-12 <= e.high <= q(0.995) + 1e-12


def test_wilson_interval():
    e = wilson_interval(0, 20)  # not degenerate at 0 successes
    assert e.mean == 0.0 and e.low == 0.0 and e.high == pytest.approx(0.1611, abs=1e-4)
    e = wilson_interval(10, 20)
    assert (e.low, e.high) == (pytest.approx(0.2993, abs=1e-4), pytest.approx(0.7007, abs=1e-4))
    assert wilson_interval(20, 20).high == 1.0
    assert wilson_interval(0, 0).mean is None

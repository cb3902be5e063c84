"""95 % intervals: t quantiles against published values, Wilson, and the edge cases."""

from __future__ import annotations

import math

import pytest

from controllers.evaluation.stats import mean_interval, t_quantile_975, wilson_interval


@pytest.mark.parametrize(
    ("df", "t"),
    [
        (1, 12.7062),
        (2, 4.3027),
        (10, 2.2281),
        (30, 2.0423),
        (40, 2.0211),
        (60, 2.0003),
        (120, 1.9799),
        (1000, 1.9623),
    ],
)
def test_t_quantile_matches_tables(df, t):
    assert t_quantile_975(df) == pytest.approx(t, abs=2e-4)


def test_t_quantile_rejects_zero_dof():
    with pytest.raises(ValueError, match="df must be >= 1, got 0"):
        t_quantile_975(0)


def test_mean_interval():
    e = mean_interval([1.0, 2.0, 3.0, None, math.nan])
    assert (e.mean, e.n) == (2.0, 3)
    half = 4.302652730 * 1.0 / math.sqrt(3)  # s = 1
    assert e.low == pytest.approx(2.0 - half) and e.high == pytest.approx(2.0 + half)
    one = mean_interval([5.0])
    assert (one.mean, one.low, one.high, one.n) == (5.0, None, None, 1)
    assert mean_interval([]).mean is None


def test_wilson_interval():
    e = wilson_interval(0, 20)  # not degenerate at 0 successes
    assert e.mean == 0.0 and e.low == 0.0 and e.high == pytest.approx(0.1611, abs=1e-4)
    e = wilson_interval(10, 20)
    assert (e.low, e.high) == (pytest.approx(0.2993, abs=1e-4), pytest.approx(0.7007, abs=1e-4))
    assert wilson_interval(20, 20).high == 1.0
    assert wilson_interval(0, 0).mean is None

"""95 % intervals: t quantiles against published values, Wilson, and the edge cases."""

from __future__ import annotations

import math

import pytest

from controllers.evaluation.stats import (
    T_QUANTILE_TOL,
    betainc,
    mean_interval,
    t_quantile,
    t_quantile_975,
    t_sf,
    wilson_interval,
)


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


QUANTILES = (0.6, 0.9, 0.95, 0.975, 0.99, 0.995, 0.9995, 1 - 1e-6)


@pytest.mark.parametrize("p", QUANTILES)
def test_t_quantile_matches_scipy_within_the_stated_accuracy(p):
    stats = pytest.importorskip("scipy.stats")
    dfs = [*range(1, 201), 31, 250, 1000, 9_999, 10_000, 10_001, 10**5, 10**9]
    for df in dfs:
        for q in (p, 1 - p):
            exact = float(stats.t.ppf(q, df))
            assert abs(t_quantile(q, df) - exact) <= T_QUANTILE_TOL * max(1.0, abs(exact)), (q, df)
    assert abs(t_quantile_975(31) - float(stats.t.ppf(0.975, 31))) < T_QUANTILE_TOL  # was 1.75e-6


def test_incomplete_beta_and_t_tail_against_closed_forms():
    # I_x(a, 1) = x^a; I_x(1, b) = 1 - (1 - x)^b; Cauchy (df = 1): P(T > t) = 1/2 - atan(t)/pi
    for x in (0.01, 0.3, 0.77, 0.999):
        assert betainc(2.5, 1.0, x) == pytest.approx(x**2.5, rel=1e-13)
        assert betainc(1.0, 3.5, x) == pytest.approx(1 - (1 - x) ** 3.5, rel=1e-13)
    for t in (0.0, 0.5, 3.0, 40.0):
        assert t_sf(t, 1) == pytest.approx(0.5 - math.atan(t) / math.pi, rel=1e-13)
        assert t_sf(-t, 1) == pytest.approx(0.5 + math.atan(t) / math.pi, rel=1e-13)
    # df = 2: P(T > t) = (1 - t / sqrt(2 + t^2)) / 2, so t_{0.975, 2} = 4.302652729911275...
    assert t_quantile(0.975, 2) == pytest.approx(2 * 0.95 / math.sqrt(2 * (1 - 0.95**2)), abs=1e-12)
    assert t_quantile(0.5, 7) == 0.0 and t_quantile(0.1, 7) == -t_quantile(0.9, 7)


@pytest.mark.parametrize(
    ("args", "message"),
    [((0.0, 3), "p must be in"), ((1.0, 3), "p must be in"), ((0.9, 0), "df must be")],
)
def test_t_quantile_rejects_bad_arguments(args, message):
    with pytest.raises(ValueError, match=message):
        t_quantile(*args)

"""95 % confidence intervals, without scipy.

* a mean: Student's t interval ``mean +- t_{0.975, n-1} s / sqrt(n)``;
* a proportion (success rates): the Wilson score interval, which stays inside
  ``[0, 1]`` and is not degenerate at 0 or 1 successes, unlike the normal one.

The t quantile is computed, not tabulated: Newton's method on the exact upper
tail of Student's t, ``Q(t) = I_x(df/2, 1/2) / 2`` with ``x = df / (df + t^2)``
and ``I`` the regularized incomplete beta function (its continued fraction,
evaluated by the modified Lentz method); above ``df = 10^4``, where the
incomplete beta loses digits, the Cornish-Fisher expansion to ``1/df^3``
(its error is below 1e-14 there). It agrees with ``scipy.stats.t.ppf``
within ``T_QUANTILE_TOL * max(1, |t|)`` (:data:`T_QUANTILE_TOL`: absolute up
to ``|t| = 1``, relative above) for every ``df >= 1`` and
``0.55 <= p <= 1 - 1e-6`` (and ``1 - p``): tested for df = 1 .. 200 and
larger ones at the quantiles 0.6 .. 0.999999.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

_Z = 1.959963984540054  # standard normal 0.975 quantile

T_QUANTILE_TOL = 1e-10
"""Accuracy of :func:`t_quantile` and :func:`t_quantile_975`: ``T_QUANTILE_TOL * max(1, |t|)``."""

_CF_EPS = 1e-16  # relative tolerance of the continued fraction
_CF_TINY = 1e-300  # keeps Lentz's denominators away from 0
_CF_MAX_TERMS = 100_000
_EXACT_DF_MAX = 10_000  # above: the expansion in 1/df


def _beta_cf(a: float, b: float, x: float) -> float:
    """The continued fraction of ``I_x(a, b)``; fast for ``x < (a + 1) / (a + b + 2)``."""
    c, d = 1.0, 1.0 - (a + b) * x / (a + 1.0)
    d = 1.0 / (d if abs(d) > _CF_TINY else _CF_TINY)
    h = d
    for m in range(1, _CF_MAX_TERMS):
        m2 = 2 * m
        for num in (
            m * (b - m) * x / ((a + m2 - 1.0) * (a + m2)),  # the even step
            -(a + m) * (a + b + m) * x / ((a + m2) * (a + m2 + 1.0)),  # the odd step
        ):
            d = 1.0 + num * d
            d = 1.0 / (d if abs(d) > _CF_TINY else _CF_TINY)
            c = 1.0 + num / c
            c = c if abs(c) > _CF_TINY else _CF_TINY
            h *= c * d
        if abs(c * d - 1.0) < _CF_EPS:
            return h
    raise ArithmeticError(f"incomplete beta: no convergence for a={a}, b={b}, x={x}")


def betainc(a: float, b: float, x: float) -> float:
    """The regularized incomplete beta function ``I_x(a, b)`` for ``a, b > 0``, ``0 <= x <= 1``."""
    if not (a > 0 and b > 0 and 0.0 <= x <= 1.0):
        raise ValueError(f"betainc: needs a, b > 0 and 0 <= x <= 1, got {a!r}, {b!r}, {x!r}")
    if x in (0.0, 1.0):
        return x
    log_front = (
        math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(x) + b * math.log1p(-x)
    )
    if x < (a + 1.0) / (a + b + 2.0):
        return math.exp(log_front) * _beta_cf(a, b, x) / a
    return 1.0 - math.exp(log_front) * _beta_cf(b, a, 1.0 - x) / b


def t_sf(t: float, df: float) -> float:
    """``P(T > t)`` for Student's t with ``df > 0`` degrees of freedom."""
    tail = 0.5 * betainc(df / 2.0, 0.5, df / (df + t * t))
    return tail if t >= 0 else 1.0 - tail


def t_pdf(t: float, df: float) -> float:
    """The density of Student's t with ``df > 0`` degrees of freedom at ``t``."""
    log_c = math.lgamma((df + 1) / 2) - math.lgamma(df / 2) - 0.5 * math.log(df * math.pi)
    return math.exp(log_c - (df + 1) / 2 * math.log1p(t * t / df))


def _cornish_fisher(z: float, df: float) -> float:
    """The t quantile's expansion in ``1/df`` around the normal quantile ``z`` (a start)."""
    g1 = (z**3 + z) / 4
    g2 = (5 * z**5 + 16 * z**3 + 3 * z) / 96
    g3 = (3 * z**7 + 19 * z**5 + 17 * z**3 - 15 * z) / 384
    return z + g1 / df + g2 / df**2 + g3 / df**3


def _normal_quantile(p: float) -> float:
    """The standard normal ``p`` quantile, ``0.5 <= p < 1`` (bisection on ``erfc``)."""
    lo, hi = 0.0, 40.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if 0.5 * math.erfc(mid / math.sqrt(2.0)) > 1.0 - p:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-15:
            break
    return 0.5 * (lo + hi)


def t_quantile(p: float, df: float) -> float:
    """The ``p`` quantile of Student's t with ``df > 0`` degrees of freedom, ``0 < p < 1``.

    Newton's method on the exact tail :func:`t_sf`, safeguarded by a bracket
    (the expansion in ``1/df`` above ``df = 10^4``); within
    ``T_QUANTILE_TOL * max(1, |t|)`` (see the module docstring). Symmetric:
    ``t_quantile(1 - p) = -t_quantile(p)``.

    Raises:
        ValueError: ``p`` outside ``(0, 1)`` or ``df <= 0`` (or not finite).
    """
    if not (isinstance(df, (int, float)) and math.isfinite(df) and df > 0):
        raise ValueError(f"t_quantile: df must be a finite number > 0, got {df!r}")
    if not (0.0 < p < 1.0):
        raise ValueError(f"t_quantile: p must be in (0, 1), got {p!r}")
    if p < 0.5:
        return -t_quantile(1.0 - p, df)
    if p == 0.5:
        return 0.0
    if df > _EXACT_DF_MAX:
        return _cornish_fisher(_normal_quantile(p), df)
    q = 1.0 - p  # the upper tail to hit
    lo, hi = 0.0, math.inf  # the bracket: t_sf(lo) > q > t_sf(hi)
    t = max(_cornish_fisher(_normal_quantile(p), df), 1e-3)
    for _ in range(200):
        err = t_sf(t, df) - q  # > 0: t is too small
        if err > 0:
            lo = t
        else:
            hi = t
        step = err / t_pdf(t, df)
        nxt = t + step
        if not (lo < nxt < hi):  # Newton left the bracket: bisect (or double)
            nxt = 0.5 * (lo + hi) if math.isfinite(hi) else 2.0 * lo
        if abs(nxt - t) <= 1e-14 * max(1.0, abs(t)):
            return nxt
        t = nxt
    return t


def t_quantile_975(df: int) -> float:
    """The 0.975 quantile of Student's t with ``df >= 1`` degrees of freedom (the 95 % interval).

    Within :data:`T_QUANTILE_TOL` of the exact value (see :func:`t_quantile`).
    """
    if isinstance(df, bool) or not isinstance(df, int) or df < 1:
        raise ValueError(f"t_quantile_975: df must be >= 1, got {df!r}")
    return t_quantile(0.975, df)


@dataclass(frozen=True)
class Estimate:
    """A mean and its 95 % interval over ``n`` values (``low``/``high`` None if n < 2)."""

    mean: float | None
    low: float | None
    high: float | None
    n: int


def mean_interval(values: Iterable[float | None]) -> Estimate:
    """Mean and t interval of the finite values (None and NaN are left out)."""
    xs = [float(v) for v in values if v is not None and math.isfinite(float(v))]
    n = len(xs)
    if n == 0:
        return Estimate(None, None, None, 0)
    mean = math.fsum(xs) / n
    if n == 1:
        return Estimate(mean, None, None, 1)
    var = math.fsum((x - mean) ** 2 for x in xs) / (n - 1)
    half = t_quantile_975(n - 1) * math.sqrt(var / n)
    return Estimate(mean, mean - half, mean + half, n)


def wilson_interval(successes: int, n: int) -> Estimate:
    """The proportion ``successes / n`` and its Wilson score interval."""
    if n == 0:
        return Estimate(None, None, None, 0)
    p = successes / n
    z2 = _Z * _Z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = _Z * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    return Estimate(p, min(p, max(0.0, centre - half)), max(p, min(1.0, centre + half)), n)


__all__ = [
    "T_QUANTILE_TOL",
    "Estimate",
    "betainc",
    "mean_interval",
    "t_pdf",
    "t_quantile",
    "t_quantile_975",
    "t_sf",
    "wilson_interval",
]

"""95 % intervals that stay inside what the quantity can be.

* a mean over episodes (makespan, collisions per episode, min separation, ...):
  the percentile bootstrap, :func:`bootstrap_interval`. Resampled means never
  leave ``[min, max]`` of the values, so an interval never claims what no
  episode could give (a negative count, a min separation below every one
  measured); Student's t interval did (``0.29 [-0.54, 1.11]`` m for a min
  separation, ``[-0.48, 4.48]`` for counts 1, 2, 3). The resampling is seeded
  (:data:`BOOTSTRAP_SEED`): the same values give the same interval on every run.
* a proportion (success rates): the Wilson score interval, which stays inside
  ``[0, 1]`` and is not degenerate at 0 or 1 successes, unlike the normal one.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

_Z = 1.959963984540054  # standard normal 0.975 quantile

BOOTSTRAP_RESAMPLES = 4000
"""Resamples of :func:`bootstrap_interval` (its quantiles move by about 0.01 s.d. at this B)."""
BOOTSTRAP_SEED = 0
"""Seed of the resampling: intervals are a function of the values alone."""


@dataclass(frozen=True)
class Estimate:
    """A mean and its 95 % interval over ``n`` values (``low``/``high`` None if n < 2)."""

    mean: float | None
    low: float | None
    high: float | None
    n: int


def bootstrap_interval(
    values: Iterable[float | None], resamples: int = BOOTSTRAP_RESAMPLES
) -> Estimate:
    """Mean of the finite values (None and NaN are left out) and its percentile bootstrap
    95 % interval: the 2.5 and 97.5 % quantiles of the means of ``resamples`` resamples
    with replacement, always within ``[min, max]`` of the values.

    Raises:
        ValueError: ``resamples`` below 100.
    """
    if isinstance(resamples, bool) or not isinstance(resamples, int) or resamples < 100:
        raise ValueError(f"bootstrap_interval: resamples must be an int >= 100, got {resamples!r}")
    xs = np.array(
        [float(v) for v in values if v is not None and math.isfinite(float(v))], dtype=np.float64
    )
    n = len(xs)
    if n == 0:
        return Estimate(None, None, None, 0)
    lo_x, hi_x = float(xs.min()), float(xs.max())
    mean = min(max(math.fsum(xs.tolist()) / n, lo_x), hi_x)  # (rounding may step outside)
    if n == 1:
        return Estimate(mean, None, None, 1)
    if lo_x == hi_x:
        return Estimate(lo_x, lo_x, lo_x, n)
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    means = xs[rng.integers(0, n, size=(resamples, n))].mean(axis=1)
    low, high = np.quantile(means, [0.025, 0.975])
    # the mean of a resample lies in [min, max]; rounding of .mean() cannot push it out
    low, high = max(float(low), lo_x), min(float(high), hi_x)
    return Estimate(mean, min(low, mean), max(high, mean), n)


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
    "BOOTSTRAP_RESAMPLES",
    "BOOTSTRAP_SEED",
    "Estimate",
    "bootstrap_interval",
    "wilson_interval",
]

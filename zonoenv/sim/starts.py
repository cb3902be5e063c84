"""Start poses and start steps of an episode, drawn from the env's one random stream.

See the Starting State section of the env's manual, :mod:`zonoenv`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from zonoenv.sim.collision import CollisionWorld
from zonoenv.sim.state import FleetLayout, wrap_headings

START_EPS = 1e-9  # [s] a robot starts at step k iff k tau >= start_time - START_EPS
MAX_START_TRIES = 100  # rounds of start-noise resampling before falling back to nominal starts


def noisy_starts(
    layout: FleetLayout, world: CollisionWorld, rng: np.random.Generator, noise: NDArray
) -> NDArray[np.float64]:
    """Nominal starts plus Gaussian noise of std ``noise`` ``(3,)``, redrawn where invalid.

    A start that overlaps an obstacle, the boundary or another robot is redrawn
    (the others keep theirs); after :data:`MAX_START_TRIES` rounds every robot
    gets its nominal start. Returns ``(n, 3)``.
    """
    nominal = layout.nominal_starts
    n = len(nominal)
    poses = nominal.copy()
    redraw = np.ones(n, dtype=bool)
    radii = layout.radii
    x0, x1, y0, y1 = layout.bounds.tolist()
    for _ in range(MAX_START_TRIES):
        k = np.flatnonzero(redraw)
        poses[k] = nominal[k] + rng.normal(size=(len(k), 3)) * noise
        poses[k, 2] = wrap_headings(poses[k, 2])
        x, y = poses[:, 0], poses[:, 1]
        bad = (x - radii < x0) | (x + radii > x1) | (y - radii < y0) | (y + radii > y1)
        for i in k.tolist():
            if not bad[i]:
                d = world.obstacle_distance(float(x[i]), float(y[i]), float(radii[i]))
                bad[i] = d < radii[i]
        dist = np.hypot(x[:, None] - x[None, :], y[:, None] - y[None, :])
        overlap = np.triu(dist < radii[:, None] + radii[None, :], 1)
        bad[np.nonzero(overlap)[1]] = True
        if not bad.any():
            return poses
        redraw = bad
    return nominal.copy()


def start_times(
    layout: FleetLayout, rng: np.random.Generator, jitter: float
) -> NDArray[np.float64]:
    """``(n,)`` the nominal start times moved by uniform draws in ``[-jitter, jitter]``, >= 0."""
    times = layout.nominal_start_times.copy()
    if jitter > 0.0:
        times = np.maximum(times + rng.uniform(-jitter, jitter, layout.n), 0.0)
    return times


def start_steps(layout: FleetLayout, times: NDArray[np.float64]) -> NDArray[np.int64]:
    """``(n,)`` the first step each robot moves in; ``max_steps + 1`` (never) past the end."""
    steps = np.ceil((times - START_EPS) / layout.tau)  # (np.clip costs more at small n)
    return np.minimum(np.maximum(steps, 0.0), layout.max_steps + 1.0).astype(np.int64)


def episode_starts(
    layout: FleetLayout,
    world: CollisionWorld,
    rng: np.random.Generator,
    noise: NDArray[np.float64],
    jitter: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """An episode's ``(n, 3)`` start poses and ``(n,)`` start times [s], as
    ``ZonoEnv.reset`` draws them: :func:`noisy_starts` (only if some of the ``(3,)``
    ``noise`` is nonzero; else the nominal starts), then :func:`start_times`."""
    poses = layout.nominal_starts.copy()
    if noise.any():
        poses = noisy_starts(layout, world, rng, noise)
    return poses, start_times(layout, rng, jitter)


__all__ = [
    "MAX_START_TRIES",
    "START_EPS",
    "episode_starts",
    "noisy_starts",
    "start_steps",
    "start_times",
]

"""Helpers shared by the environment tests: small scenarios, action sampling, references."""

from __future__ import annotations

import importlib
from collections.abc import Sequence
from typing import Any

import numpy as np
import shapely

from zonoenv.scenario import Region, RobotSpec, Scenario

env_module = importlib.import_module("zonoenv.environment")  # the module of ZonoEnv


def box_scenario(
    robots: Sequence[dict[str, Any]],
    obstacles: Sequence[Sequence] = (),
    bounds: tuple = ((0.0, 10.0), (0.0, 10.0)),
    tau: float = 0.3,
    max_time: float = 30.0,
    sensing_radius: float = 1.0,
    name: str = "test",
) -> Scenario:
    """A scenario from short robot dicts (``start``, ``goal`` box, optional overrides).

    Obstacles are ``(xmin, xmax, ymin, ymax)`` boxes or vertex lists.
    """
    specs = []
    for r in robots:
        specs.append(
            RobotSpec(
                start=tuple(float(v) for v in r["start"]),
                goal=Region.box(*r["goal"]),
                start_time=float(r.get("start_time", 0.0)),
                radius=float(r.get("radius", 0.1)),
                v_range=tuple(r.get("v_range", (0.0, 1.0))),
                omega_range=tuple(r.get("omega_range", (-1.5, 1.5))),
            )
        )
    obs = tuple(
        Region.box(*o) if len(o) == 4 and np.ndim(o) == 1 else Region.from_polygon(o)
        for o in obstacles
    )
    return Scenario(
        name=name,
        tau=tau,
        max_time=max_time,
        sensing_radius=sensing_radius,
        bounds=bounds,
        robots=tuple(specs),
        obstacles=obs,
    )


def random_actions(env: Any, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """Uniform in-bounds float32 actions for every live agent."""
    out = {}
    for a in env.agents:
        space = env.action_space(a)
        out[a] = rng.uniform(space.low, space.high).astype(np.float32)
    return out


def clearance_reference(scenario: Scenario, centres: np.ndarray, radius: float) -> np.ndarray:
    """Signed clearance [m] of disks at ``centres`` ``(k, 2)``: to obstacles and walls.

    Negative where the disk's interior meets an obstacle or leaves the workspace.
    """
    (x0, x1), (y0, y1) = scenario.bounds
    walls = np.minimum.reduce(
        [centres[:, 0] - x0, x1 - centres[:, 0], centres[:, 1] - y0, y1 - centres[:, 1]]
    )
    out = walls - radius
    if scenario.obstacles:
        union = scenario.obstacle_union
        pts = shapely.points(centres[:, 0], centres[:, 1])
        d = shapely.distance(union, pts)
        inside = shapely.contains_xy(union, centres[:, 0], centres[:, 1])
        d = np.where(inside, -d - 1.0, d)  # inside: clearly negative
        out = np.minimum(out, d - radius)
    return out


def dense_path(pose: Sequence[float], u: Sequence[float], t: float, n: int) -> np.ndarray:
    """``(n + 1, 3)`` poses of the exact flow at ``n + 1`` times in ``[0, t]``.

    Evaluated in long double, in the form ``v s sinc(w s / 2)`` that does not
    cancel for small ``w`` (``dynamics.sample_motion`` loses ~1e-16 |v / w| m there).
    """
    x, y, th = (np.longdouble(q) for q in pose)
    v, w = (np.longdouble(q) for q in u)
    s = np.linspace(np.longdouble(0), np.longdouble(t), n + 1)
    half = w * s / 2
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.where(half == 0, np.longdouble(1), np.sin(half) / half)
    d = v * s * ratio
    out = np.stack([x + d * np.cos(th + half), y + d * np.sin(th + half), th + w * s], axis=1)
    return out.astype(np.float64)


__all__ = ["box_scenario", "clearance_reference", "dense_path", "env_module", "random_actions"]

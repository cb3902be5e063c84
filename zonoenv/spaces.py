"""The env's observation, action and state spaces, built once per env.

The layouts are those of the Observation Space section of
:class:`zonoenv.environment.ZonoEnv`; every bound is finite. With contacts
that do not terminate, robots may pass the boundary, so the pose bounds grow by
each robot's ``v_max`` times the longest episode, ``max_time`` (or ``max_cycles
tau`` if shorter).
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces

from zonoenv.scenario import Scenario


def _pose_box(
    s: Scenario, i: int, terminate_on_collision: bool, max_cycles: int | None = None
) -> tuple[float, ...]:
    (x0, x1), (y0, y1) = s.bounds
    if not terminate_on_collision:
        r = s.robots[i]
        horizon = s.max_time if max_cycles is None else min(s.max_time, max_cycles * s.tau)
        m = max(abs(r.v_range[0]), abs(r.v_range[1])) * horizon
        x0, x1, y0, y1 = x0 - m, x1 + m, y0 - m, y1 + m
    return x0, x1, y0, y1


def action_space(s: Scenario, i: int) -> spaces.Box:
    """Robot ``i``'s ``Box(float32)`` of ``(v, omega)`` [m/s, rad/s]: its ``U``."""
    r = s.robots[i]
    low = np.array([r.v_range[0], r.omega_range[0]]).astype(np.float32)
    high = np.array([r.v_range[1], r.omega_range[1]]).astype(np.float32)
    return spaces.Box(low=low, high=high, dtype=np.float32)


def observation_space(
    s: Scenario, i: int, *, k_neighbors: int, n_lidar: int, lidar_range: float,
    terminate_on_collision: bool, max_cycles: int | None = None,
) -> spaces.Box:  # fmt: skip
    """Robot ``i``'s ``Box(float32)`` of size ``5 + 4 K + L``."""
    x0, x1, y0, y1 = _pose_box(s, i, terminate_on_collision, max_cycles)
    diag = math.hypot(x1 - x0, y1 - y0) * (1.0 + 1e-6) + 1e-6
    big_r = s.sensing_radius * (1.0 + 1e-6) + 1e-6
    low = [x0, y0, -math.pi, -diag, -diag]
    high = [x1, y1, math.pi, diag, diag]
    low += [-big_r, -big_r, -math.pi, 0.0] * k_neighbors
    high += [big_r, big_r, math.pi, 1.0] * k_neighbors
    low += [0.0] * n_lidar
    high += [lidar_range] * n_lidar
    return spaces.Box(np.array(low, np.float32), np.array(high, np.float32), dtype=np.float32)


def state_space(
    s: Scenario, terminate_on_collision: bool, max_cycles: int | None = None
) -> spaces.Box:
    """The global state's ``Box(float32)`` ``(8 n,)``."""
    low, high = [], []
    (gx0, gx1), (gy0, gy1) = s.bounds
    for i in range(s.n_robots):
        x0, x1, y0, y1 = _pose_box(s, i, terminate_on_collision, max_cycles)
        low += [x0, y0, -math.pi, gx0, gy0, 0.0, 0.0, 0.0]
        high += [x1, y1, math.pi, gx1, gy1, 1.0, 1.0, 1.0]
    return spaces.Box(np.array(low, np.float32), np.array(high, np.float32), dtype=np.float32)


def build(
    s: Scenario, agents: list[str], k_neighbors: int, n_lidar: int, lidar_range: float,
    terminate_on_collision: bool, max_cycles: int | None = None,
) -> tuple[dict[str, spaces.Box], dict[str, spaces.Box], spaces.Box]:  # fmt: skip
    """Every agent's action and observation space (by name) and the state space."""
    actions = {a: action_space(s, i) for i, a in enumerate(agents)}
    observations = {
        a: observation_space(
            s,
            i,
            k_neighbors=k_neighbors,
            n_lidar=n_lidar,
            lidar_range=lidar_range,
            terminate_on_collision=terminate_on_collision,
            max_cycles=max_cycles,
        )
        for i, a in enumerate(agents)
    }
    return actions, observations, state_space(s, terminate_on_collision, max_cycles)


__all__ = ["action_space", "build", "observation_space", "state_space"]

"""The env's observation, action and state spaces, built once per env, and its state.

The layouts are those of the Observation Space section of the manual (:mod:`zonoenv`);
every bound is finite. With contacts that do not terminate, robots may pass the
boundary, so the pose bounds grow by each robot's ``v_max`` times the longest episode,
``max_time`` (or ``max_cycles tau`` if shorter). :func:`global_state` writes the
vector that :func:`state_space` bounds; :func:`keeps` tells whether a generator's next
layout fits the spaces of its first one.
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from zonoenv.errors import UnknownAgentError
from zonoenv.scenario import Scenario
from zonoenv.tasks.runtime import observation_box

Spaces = tuple[dict[str, spaces.Box], dict[str, spaces.Box], spaces.Box]
"""Every agent's action space and observation space (by name), and the state space."""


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
    terminate_on_collision: bool, max_cycles: int | None = None, task_obs_states: int = 0,
) -> Spaces:  # fmt: skip
    """Every agent's action and observation space (by name) and the state space.

    In a scenario with LTLf tasks (and ``task_obs_states`` > 0) every observation space
    ends with ``task_obs_states`` entries in ``[0, 1]``: the automaton state one-hot.
    """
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
    if s.has_tasks and task_obs_states:  # LTLf tasks (zonoenv.tasks): the one-hot at the end
        observations = {a: observation_box(box, task_obs_states) for a, box in observations.items()}
    return actions, observations, state_space(s, terminate_on_collision, max_cycles)


def of_agent(by_agent: dict[str, spaces.Box], agent: object) -> spaces.Box:
    """``agent``'s space in ``by_agent`` (the spaces of agents ``robot_0 ... robot_{n-1}``).

    Raises:
        UnknownAgentError: ``agent`` is not one of them (a ``KeyError`` too).
    """
    try:
        return by_agent[agent]
    except (KeyError, TypeError):
        n = len(by_agent)
        raise UnknownAgentError(
            f"ZonoEnv: unknown agent {agent!r} (the agents are robot_0 ... robot_{n - 1})"
        ) from None


def within(inner: spaces.Box, outer: spaces.Box) -> bool:
    """Whether every point of ``inner`` lies in ``outer`` (same shape and dtype)."""
    return (
        inner.shape == outer.shape
        and inner.dtype == outer.dtype
        and bool(np.all(inner.low >= outer.low) and np.all(inner.high <= outer.high))
    )


def keeps(first: Spaces, new: Spaces) -> bool:
    """Whether the spaces ``new`` of a later layout fit an env made with ``first``: the
    same action spaces, and observation and state spaces within the first's."""
    act, obs, state = new
    inside = all(within(obs[a], first[1][a]) for a in obs)
    return act == first[0] and inside and within(state, first[2])


def global_state(
    poses: NDArray[np.float64],
    targets: NDArray[np.float64],
    active: NDArray[np.bool_],
    reached: NDArray[np.bool_],
    collided: NDArray[np.bool_],
) -> NDArray[np.float32]:
    """The global state ``(8 n,)`` float32 that :func:`state_space` bounds: per robot
    ``x, y, theta, goal_x, goal_y, active, reached, collided``.

    Args:
        poses: ``(n, 3)`` poses ``x, y`` [m], ``theta`` [rad].
        targets: ``(n, 2)`` goal (or next task) target points [m].
        active, reached, collided: ``(n,)`` flags of every robot.
    """
    out = np.empty((len(poses), 8), dtype=np.float32)
    out[:, :3] = poses
    out[:, 3:5] = targets
    out[:, 5] = active
    out[:, 6] = reached
    out[:, 7] = collided
    return out.reshape(-1)


__all__ = [
    "Spaces",
    "action_space",
    "build",
    "global_state",
    "keeps",
    "observation_space",
    "of_agent",
    "state_space",
    "within",
]

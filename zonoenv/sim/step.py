"""One step of a fleet: the wrappers that build the compiled calls from the fleet's objects.

:func:`advance` moves the fleet (:func:`zonoenv.sim.kernels.advance`: flow,
geometry, motion rewards, broad phase; then the exact distances to polygon
goals) and returns a :class:`Motion` holding the new :class:`FleetState`;
:func:`sense` makes the observation rows and the neighbour lists
(:func:`zonoenv.sim.kernels.sense`). Nothing here keeps state between calls.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from zonoenv.sim.kernels import FLAG_NEAR, FLAG_PAIRS, FLAG_REACHED
from zonoenv.sim.kernels import advance as _advance_kernel
from zonoenv.sim.kernels import sense as _sense_kernel
from zonoenv.sim.rewards import motion_rewards
from zonoenv.sim.state import FleetLayout, FleetState


@dataclass(slots=True, eq=False)  # made every step: slots, not frozen (cheaper)
class Schedule:
    """Who moves in a step: the live robots and the start times.

    Attributes:
        rows: ``(m,)`` the live robots, increasing (the order of actions and rewards).
        live_mask: ``(n,)`` bool, the same as a mask.
        start_step: ``(n,)`` the first step each robot moves in.
        step: this step's index ``k``.
    """

    rows: NDArray[np.intp]
    live_mask: NDArray[np.bool_]
    start_step: NDArray[np.int64]
    step: int


@dataclass(slots=True, eq=False)  # made every step: slots, not frozen (cheaper)
class Motion:
    """What :func:`advance` returns.

    Attributes:
        state: the fleet at the new poses.
        u: ``(n, 2)`` the inputs applied (zero for robots finished or not started).
        flags: ``FLAG_NEAR | FLAG_PAIRS`` (run the narrow phase), ``FLAG_REACHED``.
        near_wall, near_obstacle: ``(n,)`` which robots the narrow phase checks.
        reward: ``(m,)`` per row, the motion part of the reward
            (:func:`zonoenv.sim.rewards.motion_reward`; 0 before the start time).
        reached: ``(m,)`` per row, in its goal after the step.
    """

    state: FleetState
    u: NDArray[np.float64]
    flags: int
    near_wall: NDArray[np.bool_]
    near_obstacle: NDArray[np.bool_]
    reward: NDArray[np.float64]
    reached: NDArray[np.bool_]

    @property
    def needs_narrow_phase(self) -> bool:
        """Whether some robot may touch something during the step."""
        return bool(self.flags & (FLAG_NEAR | FLAG_PAIRS))

    @property
    def pairs_possible(self) -> bool:
        """Whether some pair of robots may meet during the step."""
        return bool(self.flags & FLAG_PAIRS)

    @property
    def any_reached(self) -> bool:
        """Whether some row is in its goal after the step."""
        return bool(self.flags & FLAG_REACHED)


def advance(
    layout: FleetLayout,
    state: FleetState,
    u_rows: NDArray[np.float64],
    t: NDArray[np.float64],
    schedule: Schedule,
    params: NDArray[np.float64],
    *,
    check: bool,
) -> Motion:
    """Move the live robots from ``state`` by ``u_rows`` for ``t``.

    Args:
        layout: the fleet's fixed arrays.
        state: the fleet before the move (not changed).
        u_rows: ``(m, 2)`` inputs of ``schedule.rows``; robots not started stand still.
        t: ``(n,)`` how long each robot moves [s] (``tau``, or its stop time).
        schedule: the live robots and start steps.
        params: ``(5,)`` step parameters (:func:`zonoenv.sim.rewards.step_params`).
        check: run the broad phase of the swept collision test.
    """
    n, m = layout.n, len(u_rows)
    new = FleetState(np.empty((n, 3)), np.empty((n, n)), np.empty(n), np.empty(n), np.empty(n))
    u_all = np.empty((n, 2))
    near_wall, near_obs = np.empty(n, dtype=bool), np.empty(n, dtype=bool)
    reward, reached = np.empty(m), np.empty(m, dtype=bool)
    flags = _advance_kernel(
        state.poses, u_rows, schedule.rows, t, schedule.live_mask, schedule.start_step,
        schedule.step, layout.radii, layout.edges, layout.n_obstacle_edges, layout.goal_box,
        state.goal_dist, state.free_obstacle, state.free_wall, state.dist, params,
        layout.small_turns, check,
        u_all, new.poses, new.dist, new.free_obstacle, new.free_wall, new.goal_dist,
        near_wall, near_obs, reward, reached,
    )  # fmt: skip
    if layout.has_polygon_goals:
        flags = _polygon_goals(layout, state, new, schedule, params, reward, reached, flags)
    return Motion(new, u_all, flags, near_wall, near_obs, reward, reached)


def _polygon_goals(
    layout: FleetLayout,
    before: FleetState,
    after: FleetState,
    schedule: Schedule,
    params: NDArray,
    reward: NDArray,
    reached: NDArray,
    flags: int,
) -> int:
    """Exact distances (shapely) and motion rewards of robots with polygon goals, in place."""
    goals = layout.goals
    idx = goals.poly_idx
    d_goal = after.goal_dist
    d_goal[idx] = goals.distance(after.poses[idx, :2].view(np.complex128)[:, 0], idx)
    rows = schedule.rows
    pos = np.flatnonzero(np.isin(rows, idx))
    if not len(pos):
        return flags
    i = rows[pos]
    started = schedule.start_step[i] <= schedule.step
    rew, hit = np.empty(len(pos)), np.empty(len(pos), dtype=bool)
    motion_rewards(params, before.goal_dist[i], d_goal[i], started, rew, hit)
    reward[pos], reached[pos] = rew, hit
    reached_any = bool(np.count_nonzero(reached))
    return (flags & ~FLAG_REACHED) | (FLAG_REACHED if reached_any else 0)


@dataclass(frozen=True, eq=False)
class SensorConfig:
    """The observation's make-up (see the Observation Space of the manual, :mod:`zonoenv`).

    Attributes:
        ray_cos, ray_sin: ``(L,)`` ray directions in the robot frame.
        lidar_range: range cap [m].
        k_neighbors: K, neighbour slots.
        inside_only: zero every ray of a robot whose centre is outside the workspace.
        obs_dim: ``5 + 4 K + L``.
    """

    ray_cos: NDArray[np.float64]
    ray_sin: NDArray[np.float64]
    lidar_range: float
    k_neighbors: int
    inside_only: bool

    @classmethod
    def build(
        cls, n_lidar: int, lidar_range: float, k_neighbors: int, inside_only: bool
    ) -> SensorConfig:
        """Rays evenly spaced from the heading, ``2 pi l / L``."""
        angles = 2.0 * np.pi * np.arange(n_lidar) / max(n_lidar, 1)
        return cls(np.cos(angles), np.sin(angles), lidar_range, k_neighbors, inside_only)

    @property
    def obs_dim(self) -> int:
        return 5 + 4 * self.k_neighbors + len(self.ray_cos)


def sense(
    layout: FleetLayout,
    state: FleetState,
    rows: NDArray[np.intp],
    sensors: SensorConfig,
    target: NDArray[np.float64] | None = None,
) -> tuple[NDArray[np.float32], tuple[list[int], NDArray[np.intp]] | None]:
    """Observations of ``rows`` at ``state``, and their neighbours within R.

    ``target``: ``(n, 2)`` the target points the observation shows [m] (default the
    layout's goal targets; robots with tasks pass their current targets).

    Returns:
        ``(obs, neighbours)``: ``(m, obs_dim)`` float32, and ``(counts, index)``
        (``index`` ``(m, n)``, each row's first ``counts[a]`` entries the neighbours
        nearest first), or None when no robot has a neighbour.
    """
    m, n = len(rows), layout.n
    obs = np.zeros((m, sensors.obs_dim), dtype=np.float32)
    count = np.empty(m, dtype=np.intp)
    index = np.empty((m, n), dtype=np.intp)
    total = _sense_kernel(
        state.poses, rows, state.dist, layout.radii,
        layout.target if target is None else target, layout.edges, layout.n_obstacle_edges,
        sensors.ray_cos, sensors.ray_sin, layout.sensing_radius, sensors.lidar_range,
        sensors.k_neighbors, sensors.inside_only, layout.bounds, obs, count, index,
    )  # fmt: skip
    return obs, ((count.tolist(), index) if total else None)


__all__ = ["Motion", "Schedule", "SensorConfig", "advance", "sense"]

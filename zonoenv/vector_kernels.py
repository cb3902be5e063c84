"""Compiled loops of the vector env (:mod:`zonoenv.vector`): every copy in one call.

Each kernel runs the per-copy kernels of :mod:`zonoenv.sim.kernels` (the very
functions the ParallelEnv calls, so the arithmetic is the same, bit for bit)
over a list of copies, on padded per-copy arrays:

* robots: ``(C, N, ...)`` with copy ``c``'s ``n[c] <= N`` robots first;
* centre distances: ``(C, N * N)``, copy ``c``'s ``(n, n)`` matrix in the
  first ``n * n`` entries (so that its view is contiguous);
* the live robots of copy ``c`` (the ParallelEnv's ``rows``, increasing):
  ``rows[c, :n_rows[c]]``;
* edges: ``(C, 5, E)`` in the normal form of :class:`zonoenv.sim.sensing.StaticScene`,
  obstacle edges first, then inert padding edges (line offset ``inf``: they
  never change a minimum and are never in lidar range), the four walls last.

Outputs indexed by robot (rewards, observations) are scattered from the
per-copy row order into ``(C, N, ...)`` arrays; entries of robots that are
not rows are left as they are (the caller zeroes them).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from zonoenv.sim.kernels import advance, sense
from zonoenv.sim.rewards import contact_reward


@njit(cache=True, error_model="numpy")
def first_bad_action(u, live, lo, hi):  # pragma: no cover - compiled
    """Flat index into ``u`` ``(C, N, 2)`` of the first live entry outside ``[lo, hi]``.

    NaN is outside; entries of robots that are not ``live`` ``(C, N)`` are not
    looked at. Returns -1 when every live entry is in bounds.
    """
    n_c, n_r = live.shape
    for c in range(n_c):
        for i in range(n_r):
            if live[c, i]:
                for k in range(2):
                    if not (lo[c, i, k] <= u[c, i, k] <= hi[c, i, k]):
                        return (c * n_r + i) * 2 + k
    return -1


@njit(cache=True, error_model="numpy")
def advance_copies(
    copies,
    poses0,
    actions,
    rows,
    n_rows,
    n_robots,
    t,
    live,
    start_step,
    k,
    radii,
    edges,
    n_obs_edges,
    goal_box,
    goal_dist0,
    free0_obs,
    free0_wall,
    dist0,
    params,
    small_turns,
    check,
    u,
    poses1,
    dist1,
    free1_obs,
    free1_wall,
    goal_dist1,
    near_wall,
    near_obs,
    reward,
    reached,
    flags,
):  # pragma: no cover - compiled
    """:func:`zonoenv.sim.kernels.advance` for every copy in ``copies``.

    Args:
        copies: ``(q,)`` the copies to advance.
        poses0: ``(C, N, 3)``; actions ``(C, N, 2)`` by robot (only rows are read).
        rows, n_rows, n_robots: the live robots per copy, and the robot counts.
        t: ``(C, N)`` how long each robot moves [s]; k: ``(C,)`` step index.
        live, start_step, radii, goal_box, goal_dist0, free0_obs, free0_wall:
            per robot, as for :func:`~zonoenv.sim.kernels.advance`.
        edges: ``(C, 5, E)``; n_obs_edges ``(C,)``; dist0 ``(C, N * N)``;
            params ``(C, 5)``; small_turns ``(C,)``; check: run the broad phase.
        u, poses1, dist1, free1_obs, free1_wall, goal_dist1, near_wall, near_obs:
            per-robot outputs (shapes as the inputs).
        reward, reached: ``(C, N)`` outputs by robot, written for the rows only.
        flags: ``(C,)`` output, the kernel's flags per copy.
    """
    n_max = poses0.shape[1]
    u_rows = np.empty((n_max, 2))
    rew = np.empty(n_max)
    rch = np.empty(n_max, dtype=np.bool_)
    for q in range(copies.shape[0]):
        c = copies[q]
        n = n_robots[c]
        m = n_rows[c]
        r = rows[c, :m]
        for a in range(m):
            u_rows[a, 0] = actions[c, r[a], 0]
            u_rows[a, 1] = actions[c, r[a], 1]
        flags[c] = advance(
            poses0[c, :n],
            u_rows[:m],
            r,
            t[c, :n],
            live[c, :n],
            start_step[c, :n],
            k[c],
            radii[c, :n],
            edges[c],
            n_obs_edges[c],
            goal_box[c, :n],
            goal_dist0[c, :n],
            free0_obs[c, :n],
            free0_wall[c, :n],
            dist0[c, : n * n].reshape((n, n)),
            params[c],
            small_turns[c],
            check,
            u[c, :n],
            poses1[c, :n],
            dist1[c, : n * n].reshape((n, n)),
            free1_obs[c, :n],
            free1_wall[c, :n],
            goal_dist1[c, :n],
            near_wall[c, :n],
            near_obs[c, :n],
            rew[:m],
            rch[:m],
        )
        for a in range(m):
            reward[c, r[a]] = rew[a]
            reached[c, r[a]] = rch[a]


@njit(cache=True, error_model="numpy")
def sense_copies(
    copies,
    poses,
    rows,
    n_rows,
    n_robots,
    dist,
    radii,
    target,
    edges,
    n_obs_edges,
    ray_c,
    ray_s,
    sensing_radius,
    lidar_range,
    k_neighbors,
    inside_only,
    bounds,
    obs,
    nb_count,
    nb_idx,
):  # pragma: no cover - compiled
    """:func:`zonoenv.sim.kernels.sense` for every copy in ``copies``, scattered by robot.

    Args:
        copies: ``(q,)``; poses ``(C, N, 3)``; rows, n_rows, n_robots as above.
        dist: ``(C, N * N)``; radii ``(C, N)``; target ``(C, N, 2)``; edges ``(C, 5, E)``;
            n_obs_edges ``(C,)``.
        ray_c, ray_s: ``(L,)``; sensing_radius ``(C,)``; lidar_range, k_neighbors,
            inside_only: as for :func:`~zonoenv.sim.kernels.sense`; bounds ``(C, 4)``.
        obs: ``(C, N, D)`` float32 output; the rows' entries are overwritten
            (the others are left as they are).
        nb_count: ``(C, N)`` output, neighbours within R of each row robot.
        nb_idx: ``(C, N, N)`` output, their indices nearest first (the first
            ``nb_count`` entries of each row robot are written).
    """
    n_max = poses.shape[1]
    dim = obs.shape[2]
    scratch = np.zeros((n_max, dim), dtype=np.float32)
    cnt = np.empty(n_max, dtype=np.intp)
    idx = np.empty(n_max * n_max, dtype=np.intp)
    for q in range(copies.shape[0]):
        c = copies[q]
        n = n_robots[c]
        m = n_rows[c]
        r = rows[c, :m]
        scratch[:m] = 0.0
        index = idx[: m * n].reshape((m, n))
        sense(
            poses[c, :n],
            r,
            dist[c, : n * n].reshape((n, n)),
            radii[c, :n],
            target[c, :n],
            edges[c],
            n_obs_edges[c],
            ray_c,
            ray_s,
            sensing_radius[c],
            lidar_range,
            k_neighbors,
            inside_only,
            bounds[c],
            scratch[:m],
            cnt[:m],
            index,
        )
        for a in range(m):
            i = r[a]
            obs[c, i] = scratch[a]
            nb_count[c, i] = cnt[a]
            for p in range(cnt[a]):
                nb_idx[c, i, p] = index[a, p]


@njit(cache=True, error_model="numpy")
def settle(
    copies,
    reward,
    reached,
    hit,
    live,
    n_robots,
    step_count,
    max_steps,
    max_cycles,
    terminate,
    penalty,
    goal,
    collided,
    reached_all,
    finished,
    terminated,
    truncated,
):  # pragma: no cover - compiled
    """The end of a step for ``copies`` (``ZonoEnv.step`` after the motion), in place.

    Per live robot: the contact part of the reward
    (:func:`zonoenv.sim.rewards.contact_reward`: ``reward -= penalty`` after a
    contact (``hit``), and with ``terminate`` no goal after a contact); it
    terminates when it reached its goal or (``terminate``) had a contact; every
    live robot of a copy is truncated when its step count reaches ``max_steps``
    or ``max_cycles`` (-1: none). Increments ``step_count``; sets ``collided``,
    ``reached_all`` and ``finished`` ``(C, N)``; writes ``terminated`` and
    ``truncated`` ``(C, N)`` for the live robots.
    """
    for q in range(copies.shape[0]):
        c = copies[q]
        step_count[c] += 1
        k = step_count[c]
        trunc = k >= max_steps[c] or (max_cycles > 0 and k >= max_cycles)
        for i in range(n_robots[c]):
            if not live[c, i]:
                continue
            h = hit[c, i]
            r, rc = contact_reward(reward[c, i], reached[c, i], h, terminate, penalty, goal)
            t = (rc or h) if terminate else rc
            reward[c, i] = r
            reached[c, i] = rc
            if h:
                collided[c, i] = True
            if rc:
                reached_all[c, i] = True
            if t:
                finished[c, i] = True
            terminated[c, i] = t
            truncated[c, i] = trunc


@njit(cache=True, error_model="numpy")
def update_live(copies, live, terminated, truncated, n_robots, rows, n_rows):  # pragma: no cover
    """Drop the robots of ``copies`` that terminated or were truncated; rebuild their rows."""
    for q in range(copies.shape[0]):
        c = copies[q]
        m = 0
        for i in range(n_robots[c]):
            keep = live[c, i] and not terminated[c, i] and not truncated[c, i]
            live[c, i] = keep
            if keep:
                rows[c, m] = i
                m += 1
        n_rows[c] = m


__all__ = ["advance_copies", "first_bad_action", "sense_copies", "settle", "update_live"]

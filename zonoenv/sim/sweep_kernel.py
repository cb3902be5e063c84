"""The whole swept check of one step in one compiled call (numba, cached on disk).

:func:`sweep_fleet` is :meth:`zonoenv.sim.collision.CollisionWorld.sweep`
without Python in the loop: the wall and obstacle contacts of the flagged
robots (:func:`zonoenv.sim.narrow.static_contacts`), then the robot pairs, in
time order when contacts stop robots (a robot that stops brings in its pairs,
since others may now run into it), then the contacts sorted by (time, robot)
(stable). The ParallelEnv calls it through ``CollisionWorld.sweep``; the vector
env calls :func:`sweep_copies` for every flagged copy at once, so the two agree
bit for bit by construction.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from zonoenv.sim.contacts import BOUNDARY, OBSTACLE, TOL
from zonoenv.sim.kernels import loose_pairs
from zonoenv.sim.narrow import pair_contacts, static_contacts


@njit(cache=True, error_model="numpy")
def _add(c_robot, c_other, c_time, m, i, j, t):  # pragma: no cover - compiled
    c_robot[m] = i
    c_other[m] = j
    c_time[m] = t
    return m + 1


@njit(cache=True, error_model="numpy")
def sweep_fleet(
    poses,
    u,
    tau,
    radii,
    near_wall,
    near_obs,
    dist,
    check_mask,
    stop_on_contact,
    pairs_possible,
    bounds,
    seg,
    stop,
    c_robot,
    c_other,
    c_time,
    obstacle_mask,
    boundary_mask,
):  # pragma: no cover - compiled
    """First contacts of a fleet over one step (see the module docstring).

    Args:
        poses, u: ``(n, 3)``, ``(n, 2)``; tau [s]; radii ``(n,)``.
        near_wall, near_obs, check_mask: ``(n,)`` bool (the broad phase, the live robots).
        dist: ``(n, n)`` centre distances at the start, inf on the diagonal.
        stop_on_contact, pairs_possible: as for ``CollisionWorld.sweep``.
        bounds: ``(4,)``; seg: ``(e, 4)`` obstacle boundary segments.
        stop: ``(n,)`` output, how long each robot moves [s].
        c_robot, c_other, c_time: ``(n * (n + 1),)`` outputs, the contacts.
        obstacle_mask, boundary_mask: ``(n,)`` outputs.

    Returns:
        ``(number of contacts, stalls)``.
    """
    n = poses.shape[0]
    t_wall = np.empty(n)
    t_obs = np.empty(n)
    cw = np.empty(n, dtype=np.bool_)
    co = np.empty(n, dtype=np.bool_)
    for i in range(n):
        cw[i] = near_wall[i] and check_mask[i]
        co[i] = near_obs[i] and check_mask[i]
        stop[i] = tau
        obstacle_mask[i] = False
        boundary_mask[i] = False
    stalls = static_contacts(poses, u, tau, radii, cw, co, bounds, seg, t_wall, t_obs)
    early = False
    for i in range(n):
        if t_wall[i] < np.inf or t_obs[i] < np.inf:
            early = True
            if stop_on_contact:
                stop[i] = min(stop[i], t_wall[i], t_obs[i])
    early = early and stop_on_contact
    m = 0
    if pairs_possible or early:
        loose = np.empty((n, n), dtype=np.bool_)
        if loose_pairs(dist, u, tau, radii, check_mask, TOL, loose):
            cap = n * (n - 1) // 2
            pi = np.empty(cap, dtype=np.int64)
            pj = np.empty(cap, dtype=np.int64)
            included = np.zeros((n, n), dtype=np.bool_)
            p = 0
            for i in range(n):
                for j in range(n):
                    if loose[i, j] and (
                        pairs_possible or not stop_on_contact or stop[i] < tau or stop[j] < tau
                    ):
                        included[i, j] = True
                        pi[p] = i
                        pj[p] = j
                        p += 1
            t_pair = np.empty(cap)
            stalls += pair_contacts(poses, u, stop, pi[:p], pj[:p], radii, t_pair[:p])
            if not stop_on_contact:
                for k in range(p):
                    if t_pair[k] < np.inf:
                        m = _add(c_robot, c_other, c_time, m, pi[k], pj[k], t_pair[k])
                        m = _add(c_robot, c_other, c_time, m, pj[k], pi[k], t_pair[k])
            else:
                done = np.zeros(cap, dtype=np.bool_)
                hit = np.zeros(n, dtype=np.bool_)
                redo = np.empty(cap, dtype=np.int64)
                t_redo = np.empty(cap)
                while p > 0:
                    k = -1
                    te = np.inf
                    for q in range(p):  # the first smallest pending time (as argmin)
                        if not done[q] and t_pair[q] < te:
                            te = t_pair[q]
                            k = q
                    if k < 0:
                        break
                    done[k] = True
                    i, j = pi[k], pj[k]
                    m = _add(c_robot, c_other, c_time, m, i, j, te)
                    m = _add(c_robot, c_other, c_time, m, j, i, te)
                    hit[:] = False
                    for r in (i, j):
                        if stop[r] > te:
                            stop[r] = te
                            hit[r] = True
                    if not (hit[i] or hit[j]):
                        continue
                    nr = 0
                    for q in range(p):
                        if not done[q] and (hit[pi[q]] or hit[pj[q]]):
                            redo[nr] = q
                            nr += 1
                    if nr:
                        stalls += pair_contacts(
                            poses, u, stop, pi[redo[:nr]], pj[redo[:nr]], radii, t_redo[:nr]
                        )
                        for q in range(nr):
                            t_pair[redo[q]] = t_redo[q]
                    p0 = p
                    for a in range(n):
                        for b in range(n):
                            if loose[a, b] and not included[a, b] and (hit[a] or hit[b]):
                                included[a, b] = True
                                pi[p] = a
                                pj[p] = b
                                done[p] = False
                                p += 1
                    if p > p0:
                        stalls += pair_contacts(
                            poses, u, stop, pi[p0:p], pj[p0:p], radii, t_pair[p0:p]
                        )
    for i in range(n):
        if t_wall[i] < np.inf and (not stop_on_contact or t_wall[i] <= stop[i]):
            m = _add(c_robot, c_other, c_time, m, i, BOUNDARY, t_wall[i])
            boundary_mask[i] = True
    for i in range(n):
        if t_obs[i] < np.inf and (not stop_on_contact or t_obs[i] <= stop[i]):
            m = _add(c_robot, c_other, c_time, m, i, OBSTACLE, t_obs[i])
            obstacle_mask[i] = True
    for a in range(1, m):  # stable insertion sort by (time, robot), as list.sort
        r, o, t = c_robot[a], c_other[a], c_time[a]
        b = a - 1
        while b >= 0 and (c_time[b] > t or (c_time[b] == t and c_robot[b] > r)):
            c_robot[b + 1] = c_robot[b]
            c_other[b + 1] = c_other[b]
            c_time[b + 1] = c_time[b]
            b -= 1
        c_robot[b + 1] = r
        c_other[b + 1] = o
        c_time[b + 1] = t
    return m, stalls


@njit(cache=True, error_model="numpy")
def sweep_copies(
    copies,
    n_robots,
    poses,
    u,
    params,
    radii,
    near_wall,
    near_obs,
    dist,
    live,
    terminate,
    pairs_flag,
    bounds,
    seg,
    n_seg,
    step_count,
    hit,
    count,
    other,
    when,
    stop_t,
    stopped,
    touch_obs,
    touch_wall,
):  # pragma: no cover - compiled
    """:func:`sweep_fleet` for every copy in ``copies`` (the vector env's narrow phase).

    Per copy ``c`` the arguments are those ``CollisionWorld.sweep`` gets from the
    ParallelEnv (``tau = params[c, 0]``, the first ``n_robots[c]`` robots, the
    obstacle segments ``seg[c, :n_seg[c]]``); returns the ``(C,)`` stalls per copy.
    Writes, per robot of the copy: the contact count, the first contact's other party
    and absolute time (live robots
    only, as the ParallelEnv's infos), the stop time, and (``terminate`` False) the
    obstacle and boundary touch masks; ``stopped[c]`` when a contact stopped a robot.
    """
    n_max = poses.shape[1]
    cap = n_max * (n_max + 1)
    c_robot = np.empty(cap, dtype=np.int64)
    c_other = np.empty(cap, dtype=np.int64)
    c_time = np.empty(cap)
    om = np.empty(n_max, dtype=np.bool_)
    bm = np.empty(n_max, dtype=np.bool_)
    stop = np.empty(n_max)
    stalls = np.zeros(poses.shape[0], dtype=np.int64)
    for q in range(copies.shape[0]):
        c = copies[q]
        n = n_robots[c]
        tau = params[c, 0]
        m, st = sweep_fleet(
            poses[c, :n],
            u[c, :n],
            tau,
            radii[c, :n],
            near_wall[c, :n],
            near_obs[c, :n],
            dist[c, : n * n].reshape((n, n)),
            live[c, :n],
            terminate,
            pairs_flag[c],
            bounds[c],
            seg[c, : n_seg[c]],
            stop[:n],
            c_robot,
            c_other,
            c_time,
            om[:n],
            bm[:n],
        )
        stalls[c] = st
        if not terminate:
            for i in range(n):
                touch_obs[c, i] = om[i]
                touch_wall[c, i] = bm[i]
        elif m > 0:
            stopped[c] = True
            for i in range(n):
                stop_t[c, i] = stop[i]
        t0 = float(step_count[c]) * tau
        for k in range(m):
            i = c_robot[k]
            if live[c, i]:
                if count[c, i] == 0:
                    other[c, i] = c_other[k]
                    when[c, i] = t0 + c_time[k]
                count[c, i] += 1
                hit[c, i] = True
    return stalls

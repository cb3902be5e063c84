"""Compiled inner loops of the environment's step (numba, cached on disk).

At fleet sizes of a few robots a step made of numpy calls costs its per-call
overhead (about a microsecond each, 100+ calls), not its arithmetic. These two
kernels do a whole step's geometry in one call each:

* :func:`advance`: the exact unicycle flow of every robot (the sinc form of
  :mod:`zonoenv.dynamics`), the centre distances, the clearances to the
  obstacle edges and the walls, the distances to the box goals, and the broad
  phase of the swept collision test (which robots need the narrow phase of
  :mod:`zonoenv.sim.collision`).
* :func:`sense`: the observation rows (pose, goal in the robot frame, the K
  nearest neighbours within R, L lidar rays against edges, walls and disks)
  and the neighbour lists for the infos.

They compute the same quantities as the numpy reference implementations in
:mod:`zonoenv.sim.sensing` and :mod:`zonoenv.dynamics` (tests compare them), with
the same conventions: positions [m], angles [rad], edges in the normal form of
:class:`zonoenv.sim.sensing.StaticScene` (the walls are its last four edges).
Division follows IEEE rules (``error_model="numpy"``), like numpy's.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from zonoenv.sim.rewards import motion_reward

_PI = math.pi
_TWO_PI = 2.0 * math.pi

FLAG_NEAR = 1  # some robot may touch a wall or an obstacle during the step
FLAG_PAIRS = 2  # some pair of robots may meet during the step
FLAG_REACHED = 4  # some robot is in its goal after the step


@njit(cache=True, error_model="numpy", inline="always")
def _wrap(theta: float) -> float:
    """Wrap to ``[-pi, pi)``, angles already there unchanged (as ``sim.state.wrap_headings``)."""
    if abs(theta) >= _PI:
        return (theta + _PI) % _TWO_PI - _PI
    return theta


@njit(cache=True, error_model="numpy")
def in_bounds(u, lo, hi):  # pragma: no cover - compiled
    """Whether every entry of ``u`` lies in ``[lo, hi]`` (NaN does not); all ``(m, 2)``."""
    for a in range(u.shape[0]):
        for c in range(u.shape[1]):
            if not (lo[a, c] <= u[a, c] <= hi[a, c]):
                return False
    return True


@njit(cache=True, error_model="numpy")
def loose_pairs(dist, u, tau, radii, check_mask, tol, out):  # pragma: no cover - compiled
    """Pairs ``i < j``, one of them checked, whose disks can meet within a step.

    The same test as ``zonoenv.sim.pairs.RobotPairs.loose_pairs`` (in the
    same floating-point order): with ``span = |v| tau + r``, a pair is loose when
    ``dist[i, j] < span_i + span_j + tol``.

    Args:
        dist: ``(n, n)`` centre distances; u ``(n, 2)`` inputs; tau [s];
            radii ``(n,)``; check_mask ``(n,)``; tol [m].
        out: ``(n, n)`` bool output, True only above the diagonal.

    Returns:
        Whether any pair is loose.
    """
    n = dist.shape[0]
    found = False
    for i in range(n):
        si = abs(u[i, 0]) * tau + radii[i]
        for j in range(n):
            out[i, j] = False
            near = dist[i, j] < (si + (abs(u[j, 0]) * tau + radii[j])) + tol
            if j > i and (check_mask[i] or check_mask[j]) and near:
                out[i, j] = True
                found = True
    return found


@njit(cache=True, error_model="numpy", inline="always")
def still(live, v, w, ti, x, y, th):  # pragma: no cover - compiled
    """Whether a robot's step is the identity, so that :func:`advance` may skip its motion.

    A robot that is not live has the input zero. With ``v = w = 0`` and a finite
    ``ti``, the flow adds ``(0 ti) cos(th)`` to ``x``, the same with ``sin`` to ``y``
    and ``0 ti`` to ``th``: signed zeros, which leave every nonzero number as it is
    bit for bit (a zero could change its sign, so a zero coordinate takes the full
    path). Then the new pose is the old one (heading wrapped as always), without the
    two trigonometric calls per finished robot and step.
    """
    return (
        not live
        and v == 0.0
        and w == 0.0
        and math.isfinite(ti)
        and x != 0.0
        and y != 0.0
        and th != 0.0
    )


@njit(cache=True, error_model="numpy", inline="always")
def advance(
    poses0,
    u_rows,
    rows,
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
):  # pragma: no cover - compiled
    """One step of every robot: motion, geometry, rewards, and the collision broad phase.

    Args:
        poses0: ``(n, 3)`` poses at the start of the step.
        u_rows: ``(m, 2)`` inputs ``(v, omega)`` [m/s, rad/s] of the live robots ``rows``.
        rows: ``(m,)`` the live robots.
        t: ``(n,)`` how long each robot moves [s] (``tau``, or its stop time).
        live: ``(n,)`` bool, the robots whose clearances and contacts matter.
        start_step: ``(n,)`` the first step each robot moves in; ``k`` is this step.
        radii: ``(n,)`` [m].
        edges: ``(5, e)`` edges in normal form (rows: conjugate normal's real and
            imaginary parts, line offset, tangent centre, half length), walls last.
        n_obs_edges: how many of the edges are obstacle edges.
        goal_box: ``(n, 4)`` goal boxes ``xmin, xmax, ymin, ymax`` (polygon goals:
            their bounds; the caller replaces those distances and rewards).
        goal_dist0: ``(n,)`` distances to the goals at ``poses0`` [m].
        free0_obs, free0_wall: ``(n,)`` clearances minus radius at ``poses0`` [m].
        dist0: ``(n, n)`` centre distances at ``poses0``, ``inf`` on the diagonal.
        params: ``(5,)`` ``tau`` (the step the broad phase assumes) [s], contact
            tolerance [m], progress reward, time penalty, goal reward
            (:func:`zonoenv.sim.rewards.step_params`).
        small_turns: every ``|omega| tau <= pi`` (sagitta bound ``s |omega| tau / 8``).
        check: run the broad phase (False when only the geometry is wanted).
        u, poses1, dist1, free1_obs, free1_wall, goal_dist1, near_wall, near_obs:
            outputs over all ``n`` robots: the inputs applied (zero for robots
            finished or not started), the new poses, distances and clearances (those
            of robots that are not live are copied from ``free0``), goal distances,
            and the broad phase's masks.
        reward, reached: ``(m,)`` outputs for the rows: the step's reward without
            collision terms (:func:`zonoenv.sim.rewards.motion_reward`), and whether
            the robot is in its goal (robots not started get 0 and False).

    Returns:
        ``FLAG_NEAR | FLAG_PAIRS`` bits: whether the narrow phase is needed, and
        ``FLAG_REACHED`` if some row reached its goal.
    """
    n = poses0.shape[0]
    n_edges = edges.shape[1]
    tau, tol = params[0], params[1]
    u[:, :] = 0.0
    for a in range(rows.shape[0]):
        i = rows[a]
        if start_step[i] <= k:
            u[i, 0] = u_rows[a, 0]
            u[i, 1] = u_rows[a, 1]
    for i in range(n):
        x, y, th = poses0[i, 0], poses0[i, 1], poses0[i, 2]
        v, w, ti = u[i, 0], u[i, 1], t[i]
        if still(live[i], v, w, ti, x, y, th):  # a finished robot: no work, the same numbers
            poses1[i, 0] = x
            poses1[i, 1] = y
            poses1[i, 2] = _wrap(th)
            gx = min(max(x, goal_box[i, 0]), goal_box[i, 1])
            gy = min(max(y, goal_box[i, 2]), goal_box[i, 3])
            goal_dist1[i] = math.hypot(x - gx, y - gy)
            free1_obs[i] = free0_obs[i]
            free1_wall[i] = free0_wall[i]
            continue
        half = w * (0.5 * ti)
        s = 1.0 if half == 0.0 else math.sin(half) / half
        d = (v * ti) * s
        mid = th + half
        x1 = x + d * math.cos(mid)
        y1 = y + d * math.sin(mid)
        poses1[i, 0] = x1
        poses1[i, 1] = y1
        poses1[i, 2] = _wrap(th + w * ti)
        gx = min(max(x1, goal_box[i, 0]), goal_box[i, 1])
        gy = min(max(y1, goal_box[i, 2]), goal_box[i, 3])
        goal_dist1[i] = math.hypot(x1 - gx, y1 - gy)
        if not live[i]:
            free1_obs[i] = free0_obs[i]
            free1_wall[i] = free0_wall[i]
            continue
        c_obs2 = np.inf  # squared clearance: one square root per robot, not per edge
        c_wall = np.inf
        for e in range(n_obs_edges):  # padding edges (inert) sit between these and the walls
            dl = edges[2, e] - (edges[0, e] * x1 - edges[1, e] * y1)
            du = max(abs(edges[0, e] * y1 + edges[1, e] * x1 - edges[3, e]) - edges[4, e], 0.0)
            c_obs2 = min(c_obs2, dl * dl + du * du)
        for e in range(n_edges - 4, n_edges):
            dl = edges[2, e] - (edges[0, e] * x1 - edges[1, e] * y1)
            c_wall = min(c_wall, dl)
        free1_obs[i] = math.sqrt(c_obs2) - radii[i]
        free1_wall[i] = c_wall - radii[i]
    for i in range(n):
        dist1[i, i] = np.inf
        for j in range(i + 1, n):
            dij = math.hypot(poses1[i, 0] - poses1[j, 0], poses1[i, 1] - poses1[j, 1])
            dist1[i, j] = dij
            dist1[j, i] = dij
    flags = 0
    for a in range(rows.shape[0]):
        i = rows[a]
        if start_step[i] <= k:
            reached[a] = goal_dist1[i] == 0.0
            reward[a] = motion_reward(params, goal_dist0[i], goal_dist1[i], reached[a])
            if reached[a]:
                flags |= FLAG_REACHED
        else:
            reward[a] = 0.0
            reached[a] = False
    if not check:
        return flags
    for i in range(n):
        near_wall[i] = False
        near_obs[i] = False
        if not live[i]:
            continue
        reach = abs(u[i, 0]) * tau
        phi = abs(u[i, 1]) * tau
        sag = reach * phi / 8.0 if small_turns else reach * (phi / 8.0 if phi <= _PI else 0.5)
        limit = sag + tol
        if min(free0_wall[i], free1_wall[i]) < limit:
            near_wall[i] = True
            flags |= FLAG_NEAR
        chord = math.hypot(poses1[i, 0] - poses0[i, 0], poses1[i, 1] - poses0[i, 1])
        if free0_obs[i] + free1_obs[i] - chord < 2.0 * limit:
            near_obs[i] = True
            flags |= FLAG_NEAR
    for i in range(n):
        if not live[i]:
            continue
        ri = abs(u[i, 0]) * tau
        for j in range(n):
            if j == i:
                continue
            rsum = radii[i] + radii[j]
            spread = ri + abs(u[j, 0]) * tau
            if dist0[i, j] + dist1[i, j] - 2.0 * rsum - spread < 2.0 * tol:
                return flags | FLAG_PAIRS
    return flags


@njit(cache=True, error_model="numpy", inline="always")
def sense(
    poses,
    rows,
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
    """Observation rows and neighbour lists (the layout of the env's manual, :mod:`zonoenv`).

    Args:
        poses: ``(n, 3)`` current poses.
        rows: ``(m,)`` the robots to observe.
        dist: ``(n, n)`` centre distances, ``inf`` on the diagonal.
        radii: ``(n,)`` [m].
        target: ``(n, 2)`` goal target points [m].
        edges: ``(5, e)`` edges in normal form (as for :func:`advance`).
        n_obs_edges: how many of the edges are obstacle edges (as for :func:`advance`).
        ray_c, ray_s: ``(L,)`` cosines and sines of the ray angles in the robot frame.
        sensing_radius: R [m]; a neighbour counts when its centre distance is ``<= R``.
        lidar_range: range cap [m].
        k_neighbors: K, neighbour slots in the observation.
        inside_only: zero every ray of a robot whose centre is outside ``bounds``.
        bounds: ``(4,)`` ``xmin, xmax, ymin, ymax``.
        obs: ``(m, 5 + 4 K + L)`` float32 output, zero on entry.
        nb_count: ``(m,)`` output, number of neighbours within R.
        nb_idx: ``(m, n)`` output, their indices nearest first (ties by index).

    Returns:
        The total number of neighbour entries.
    """
    n = poses.shape[0]
    m = rows.shape[0]
    n_edges = edges.shape[1]
    n_rays = ray_c.shape[0]
    skip = n_edges - 4 - n_obs_edges  # inert padding edges between obstacles and walls
    base = 5 + 4 * k_neighbors
    total = 0
    ranges = np.empty(n_rays)
    rc = np.empty(n_rays)  # ray directions in the world frame
    rs = np.empty(n_rays)
    for a in range(m):
        i = rows[a]
        x, y, th = poses[i, 0], poses[i, 1], poses[i, 2]
        c, s = math.cos(th), math.sin(th)
        obs[a, 0] = x
        obs[a, 1] = y
        obs[a, 2] = th
        dx, dy = target[i, 0] - x, target[i, 1] - y
        obs[a, 3] = dx * c + dy * s
        obs[a, 4] = dy * c - dx * s
        # neighbours within R, nearest first (insertion sort; ties keep index order)
        cnt = 0
        for j in range(n):
            dij = dist[i, j]
            if dij <= sensing_radius:
                p = cnt
                while p > 0 and dist[i, nb_idx[a, p - 1]] > dij:
                    nb_idx[a, p] = nb_idx[a, p - 1]
                    p -= 1
                nb_idx[a, p] = j
                cnt += 1
        nb_count[a] = cnt
        total += cnt
        for k in range(min(cnt, k_neighbors)):
            j = nb_idx[a, k]
            ddx, ddy = poses[j, 0] - x, poses[j, 1] - y
            obs[a, 5 + 4 * k] = ddx * c + ddy * s
            obs[a, 6 + 4 * k] = ddy * c - ddx * s
            obs[a, 7 + 4 * k] = _wrap(poses[j, 2] - th)
            obs[a, 8 + 4 * k] = 1.0
        if n_rays == 0:
            continue
        if inside_only and (x < bounds[0] or x > bounds[1] or y < bounds[2] or y > bounds[3]):
            continue  # every ray reads 0
        ranges[:] = lidar_range
        for r in range(n_rays):
            rc[r] = c * ray_c[r] - s * ray_s[r]
            rs[r] = s * ray_c[r] + c * ray_s[r]
        range2 = lidar_range * lidar_range
        for q in range(n_obs_edges + 4):  # the obstacle edges, then the four walls
            e = q if q < n_obs_edges else q + skip
            ex, ey, half = edges[0, e], edges[1, e], edges[4, e]
            dl = edges[2, e] - (ex * x - ey * y)
            du = ex * y + ey * x - edges[3, e]
            off = max(abs(du) - half, 0.0)
            if dl * dl + off * off > range2:  # the edge is out of range: no ray reaches it
                continue
            for r in range(n_rays):  # branch-free, so that it vectorises; the same minimum
                qr = ex * rc[r] - ey * rs[r]
                qi = ex * rs[r] + ey * rc[r]
                tt = dl / qr
                uu = du + tt * qi
                cur = ranges[r]
                ranges[r] = tt if (tt >= 0.0) & (abs(uu) <= half) & (tt < cur) else cur
        for j in range(n):
            if dist[i, j] > lidar_range + radii[j]:
                continue
            ddx, ddy = poses[j, 0] - x, poses[j, 1] - y
            rj2 = radii[j] * radii[j]
            for r in range(n_rays):
                proj = ddx * rc[r] + ddy * rs[r]
                perp = ddy * rc[r] - ddx * rs[r]
                disc = rj2 - perp * perp
                if disc > 0.0:
                    root = math.sqrt(disc)
                    if proj + root > 0.0:
                        hit = max(proj - root, 0.0)
                        if hit < ranges[r]:
                            ranges[r] = hit
        for r in range(n_rays):
            obs[a, base + r] = ranges[r]
    return total

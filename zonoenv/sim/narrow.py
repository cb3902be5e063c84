"""Compiled narrow phase against the static scene: walls and obstacles (numba, cached on disk).

The certified advancement of :mod:`zonoenv.sim.collision` in compiled loops,
for every robot the broad phase flags, in one call per step
(:func:`static_contacts`). Walls are lines (:func:`line_contact`, the same
arithmetic as :func:`zonoenv.sim.contacts.line_contact`, which stays the
reference). Obstacles are the boundary segments of the obstacles' union:

* clearance: the distance from the centre to the nearest segment, negative
  inside an obstacle (even-odd crossing count over the same segments);
* straight-motion first contact of a disk of radius ``R``: the first time its
  centre comes within ``R`` of a segment, solved in closed form against the
  segment's two end circles and its two offset lines (the disk starts clear);
* the mid phase: no segment within ``r + sagitta + TOL`` of the chord means no
  contact in the step.

The geometry is exact up to floating-point rounding (about 1e-15 m), which is
what the pymunk queries it replaces gave; the tolerance :data:`TOL` (1e-9 m)
is six orders above it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from zonoenv.sim.contacts import MAX_ITER, TOL

_PI = math.pi


@njit(cache=True, error_model="numpy")
def flow_one(x, y, theta, v, omega, t):  # pragma: no cover - compiled
    """:func:`zonoenv.dynamics.flow_one`, the same operations in the same order."""
    half = 0.5 * omega * t
    d = v * t * (math.sin(half) / half if half != 0.0 else 1.0)
    mid = theta + half
    return x + d * math.cos(mid), y + d * math.sin(mid), theta + omega * t


@njit(cache=True, error_model="numpy")
def line_contact(x, y, th, v, w, tau, nx, ny, b):  # pragma: no cover - compiled
    """:func:`zonoenv.sim.contacts.line_contact` compiled: ``(time, converged)``."""
    acc = abs(v * w)
    t = 0.0
    hint = tau
    for _ in range(MAX_ITER):
        cx, cy, ct = flow_one(x, y, th, v, w, t)
        g = nx * cx + ny * cy - b
        if g < TOL:
            return t, True
        remaining = tau - t
        if remaining <= 0.0:
            return np.inf, True
        g1 = v * (nx * math.cos(ct) + ny * math.sin(ct))
        hmax = min(remaining, 2.0 * g / -g1 if g1 < 0.0 else hint)
        closing = 0.5 * acc * hmax - g1
        s = g / closing if closing > 0.0 else np.inf
        if s >= hmax:
            t = tau if hmax == remaining else t + hmax
            hint = 2.0 * hmax
        else:
            t += s
            hint = 2.0 * s
    return t, False


@njit(cache=True, error_model="numpy", inline="always")
def _point_segment(px, py, ax, ay, bx, by):  # pragma: no cover - compiled
    """Distance from ``p`` to the segment ``ab``."""
    dx, dy = bx - ax, by - ay
    qx, qy = px - ax, py - ay
    ll = dx * dx + dy * dy
    s = 0.0 if ll == 0.0 else min(max((qx * dx + qy * dy) / ll, 0.0), 1.0)
    return math.hypot(qx - s * dx, qy - s * dy)


@njit(cache=True, error_model="numpy")
def signed_distance(px, py, seg):  # pragma: no cover - compiled
    """Distance [m] from ``p`` to the obstacles whose boundary is ``seg`` ``(e, 4)``; < 0 inside."""
    best = np.inf
    inside = False
    for e in range(seg.shape[0]):
        ax, ay, bx, by = seg[e, 0], seg[e, 1], seg[e, 2], seg[e, 3]
        best = min(best, _point_segment(px, py, ax, ay, bx, by))
        if (ay > py) != (by > py):  # even-odd crossing of the ray to +x
            xc = ax + (py - ay) * (bx - ax) / (by - ay)
            if px < xc:
                inside = not inside
    return -best if inside else best


@njit(cache=True, error_model="numpy")
def segment_distance(px, py, qx, qy, seg):  # pragma: no cover - compiled
    """Distance [m] from the segment ``pq`` to the obstacles (0 if it meets or starts in one)."""
    if signed_distance(px, py, seg) <= 0.0:
        return 0.0
    best = np.inf
    rx, ry = qx - px, qy - py
    for e in range(seg.shape[0]):
        ax, ay, bx, by = seg[e, 0], seg[e, 1], seg[e, 2], seg[e, 3]
        sx, sy = bx - ax, by - ay
        den = rx * sy - ry * sx
        if den != 0.0:  # proper crossing of the two segments
            wx, wy = ax - px, ay - py
            t = (wx * sy - wy * sx) / den
            u = (wx * ry - wy * rx) / den
            if 0.0 <= t <= 1.0 and 0.0 <= u <= 1.0:
                return 0.0
        d = min(
            _point_segment(px, py, ax, ay, bx, by),
            _point_segment(qx, qy, ax, ay, bx, by),
            _point_segment(ax, ay, px, py, qx, qy),
            _point_segment(bx, by, px, py, qx, qy),
        )
        best = min(best, d)
    return best


@njit(cache=True, error_model="numpy", inline="always")
def _circle_first(cx, cy, vx, vy, ax, ay, rr):  # pragma: no cover - compiled
    """First ``s >= 0`` with ``|c + v s - a| = R`` while closing (inf if never); ``rr = R^2``."""
    qx, qy = cx - ax, cy - ay
    a = vx * vx + vy * vy
    b = qx * vx + qy * vy
    c0 = qx * qx + qy * qy - rr
    if c0 <= 0.0:
        return 0.0
    if b >= 0.0 or a == 0.0:
        return np.inf
    disc = b * b - a * c0
    if disc < 0.0:
        return np.inf
    return c0 / (-b + math.sqrt(disc))  # = (-b - sqrt(disc)) / a, without cancellation


@njit(cache=True, error_model="numpy")
def capsule_first(cx, cy, vx, vy, h, radius, seg):  # pragma: no cover - compiled
    """First time in ``[0, h]`` a disk of ``radius`` moving from ``c`` at ``v`` meets a segment.

    The disk is assumed clear at ``s = 0``; returns inf when it stays clear.
    """
    best = np.inf
    rr = radius * radius
    for e in range(seg.shape[0]):
        ax, ay, bx, by = seg[e, 0], seg[e, 1], seg[e, 2], seg[e, 3]
        s = min(
            _circle_first(cx, cy, vx, vy, ax, ay, rr), _circle_first(cx, cy, vx, vy, bx, by, rr)
        )
        dx, dy = bx - ax, by - ay
        length = math.hypot(dx, dy)
        if length > 0.0:
            nx, ny = -dy / length, dx / length
            dn = (cx - ax) * nx + (cy - ay) * ny  # signed offset from the segment's line
            vn = vx * nx + vy * ny
            if vn != 0.0 and abs(dn) > radius and dn * vn < 0.0:
                side = radius if dn > 0.0 else -radius
                t = (side - dn) / vn
                px, py = cx + vx * t - ax, cy + vy * t - ay
                along = (px * dx + py * dy) / length
                if 0.0 <= along <= length:
                    s = min(s, t)
        best = min(best, s)
    return best if best <= h else np.inf


@njit(cache=True, error_model="numpy")
def obstacle_contact(x, y, th, v, w, tau, r, seg):  # pragma: no cover - compiled
    """First time [s] the disk meets an obstacle in ``[0, tau]``: ``(time, converged)``.

    The certified advancement of :class:`zonoenv.sim.collision.CollisionWorld`:
    over ``[t, t + s]`` the arc stays within ``|v w| s^2 / 2`` of its tangent line,
    so a straight-motion first contact with that slack added to the radius
    bounds the true one from below.
    """
    if seg.shape[0] == 0:
        return np.inf, True
    acc = abs(v * w)
    speed = abs(v)
    if speed == 0.0:
        return (0.0 if signed_distance(x, y, seg) - r < TOL else np.inf), True
    x1, y1, _ = flow_one(x, y, th, v, w, tau)
    phi = abs(w) * tau
    sag = speed * tau * (phi / 8.0 if phi <= _PI else 0.5)
    if segment_distance(x, y, x1, y1, seg) > r + sag + TOL:
        return np.inf, True
    t = 0.0
    hint = tau
    for _ in range(MAX_ITER):
        remaining = tau - t
        cx, cy, ct = flow_one(x, y, th, v, w, t)
        d = signed_distance(cx, cy, seg)
        if d > r + speed * remaining + 2 * TOL:
            return np.inf, True
        g = d - r
        if g < TOL:
            return t, True
        if remaining <= 0.0:
            return np.inf, True
        vx, vy = v * math.cos(ct), v * math.sin(ct)
        s_lin = capsule_first(cx, cy, vx, vy, remaining, r, seg)
        hmax = min(remaining, 2.0 * s_lin if s_lin < np.inf else hint)
        if acc > 0.0:
            hmax = min(hmax, math.sqrt(g / acc))  # remainder <= g / 2: the start stays clear
            slack = 0.5 * acc * hmax * hmax
            s = capsule_first(cx, cy, vx, vy, hmax, r + slack, seg)
        else:
            s = s_lin
        if s >= hmax:
            t = tau if hmax == remaining else t + hmax
            hint = 2.0 * hmax
        else:
            t += s
            hint = 2.0 * s
    return t, False


@njit(cache=True, error_model="numpy")
def static_contacts(
    poses, u, tau, radii, check_wall, check_obs, bounds, seg, t_wall, t_obs
):  # pragma: no cover - compiled
    """First wall and obstacle contacts [s] of the flagged robots (inf: none), in place.

    Args:
        poses: ``(n, 3)`` poses at the start of the step; u ``(n, 2)``; tau [s];
            radii ``(n,)``.
        check_wall, check_obs: ``(n,)`` bool, the robots to check against each.
        bounds: ``(4,)`` ``xmin, xmax, ymin, ymax`` [m].
        seg: ``(e, 4)`` obstacle boundary segments ``ax, ay, bx, by``.
        t_wall, t_obs: ``(n,)`` outputs.

    Returns:
        The number of searches that did not converge in ``MAX_ITER`` iterations.
    """
    stalls = 0
    xmin, xmax, ymin, ymax = bounds[0], bounds[1], bounds[2], bounds[3]
    for i in range(poses.shape[0]):
        t_wall[i] = np.inf
        t_obs[i] = np.inf
        x, y, th = poses[i, 0], poses[i, 1], poses[i, 2]
        v, w, r = u[i, 0], u[i, 1], radii[i]
        if check_wall[i]:
            reach = abs(v) * tau + TOL
            for k in range(4):
                if k == 0:
                    nx, ny, b = 1.0, 0.0, xmin
                elif k == 1:
                    nx, ny, b = -1.0, 0.0, -xmax
                elif k == 2:
                    nx, ny, b = 0.0, 1.0, ymin
                else:
                    nx, ny, b = 0.0, -1.0, -ymax
                if nx * x + ny * y - b - r < reach:
                    t, ok = line_contact(x, y, th, v, w, tau, nx, ny, b + r)
                    stalls += not ok
                    t_wall[i] = min(t_wall[i], t)
        if check_obs[i]:
            t, ok = obstacle_contact(x, y, th, v, w, tau, r, seg)
            stalls += not ok
            t_obs[i] = t
    return stalls


@njit(cache=True, error_model="numpy", inline="always")
def _first_root(c, beta, alpha):  # pragma: no cover - compiled
    """Smallest positive root of ``alpha s^2 + 2 beta s + c`` where ``c > 0``, else inf."""
    disc = beta * beta - alpha * c
    if disc < 0.0:
        return np.inf
    den = -beta + math.sqrt(disc)
    return c / den if den > 0.0 else np.inf


@njit(cache=True, error_model="numpy")
def pair_contacts(poses, u, stop, pi, pj, radii, out):  # pragma: no cover - compiled
    """First contact time [s] of each robot pair ``(pi[k], pj[k])`` into ``out`` (inf: none).

    The certified advancement of :meth:`zonoenv.sim.pairs.RobotPairs.contacts`,
    one pair at a time: robot ``i`` moves by the exact flow until ``stop[i]`` and
    stands still after; over ``[t, t + s]`` the relative position stays within
    ``(A h / 2) s`` of its straight motion (``A = |v_i w_i| + |v_j w_j|``).

    Returns:
        The number of pairs that did not converge in ``MAX_ITER`` iterations (their
        time is the last certified one: a conservative contact).
    """
    stalls = 0
    for k in range(pi.shape[0]):
        i, j = pi[k], pj[k]
        xi0, yi0, thi, vi0, wi = poses[i, 0], poses[i, 1], poses[i, 2], u[i, 0], u[i, 1]
        xj0, yj0, thj, vj0, wj = poses[j, 0], poses[j, 1], poses[j, 2], u[j, 0], u[j, 1]
        si, sj = stop[i], stop[j]
        rsum = radii[i] + radii[j]
        total = max(si, sj)
        t = 0.0
        hint = total
        out[k] = np.inf
        done = False
        for _ in range(MAX_ITER):
            mi, mj = t < si, t < sj
            xi, yi, ci = flow_one(xi0, yi0, thi, vi0, wi, min(t, si))
            xj, yj, cj = flow_one(xj0, yj0, thj, vj0, wj, min(t, sj))
            vi = vi0 if mi else 0.0
            vj = vj0 if mj else 0.0
            px, py = xi - xj, yi - yj
            qx = vi * math.cos(ci) - vj * math.cos(cj)
            qy = vi * math.sin(ci) - vj * math.sin(cj)
            pp = px * px + py * py
            if math.sqrt(pp) - rsum < TOL:
                out[k] = t
                done = True
                break
            end = min(total, min(si if mi else np.inf, sj if mj else np.inf))
            remaining = end - t
            if remaining <= 0.0:
                done = True
                break
            pv = px * qx + py * qy
            vv = qx * qx + qy * qy
            a = (abs(vi0 * wi) if mi else 0.0) + (abs(vj0 * wj) if mj else 0.0)
            c0 = pp - rsum * rsum
            s_lin = _first_root(c0, pv, vv)
            hmax = min(remaining, 2.0 * s_lin if s_lin < np.inf else hint)
            kk = 0.5 * a * hmax
            s = _first_root(c0, pv - rsum * kk, vv - kk * kk)
            if s >= hmax:
                t = end if hmax == remaining else t + hmax
                hint = 2.0 * hmax
            else:
                t = t + s
                hint = 2.0 * s
        if not done:
            stalls += 1
            out[k] = t
    return stalls

"""The Python narrow phase that the compiled one replaced: a reference for the tests.

:class:`ReferenceWorld` is :class:`zonoenv.sim.collision.CollisionWorld` with the
sweep it had before :mod:`zonoenv.sim.sweep_kernel`: obstacles by pymunk queries
against the convex pieces (``point_query_nearest`` for the clearance,
``segment_query_first`` of a radius segment for the straight-motion contact), walls
by :func:`zonoenv.sim.contacts.line_contact` in Python, robot pairs vectorised in
numpy. Independent geometry (pymunk's, not the boundary segments of the union), the
same certified advancement: the two must report the same contacts, with times equal
up to rounding.
"""

from __future__ import annotations

import math

import numpy as np
import pymunk
from numpy.typing import NDArray

from zonoenv.dynamics import flow_arrays, flow_one
from zonoenv.scenario import Scenario
from zonoenv.sim.collision import _OBSTACLE_FILTER, CollisionWorld
from zonoenv.sim.contacts import BOUNDARY, MAX_ITER, OBSTACLE, TOL, Contact, Sweep, line_contact
from zonoenv.sim.kernels import loose_pairs
from zonoenv.sim.pairs import RobotPairs

_MIN_QUERY_LENGTH = 1e-2  # [m] shortest pymunk segment query (see _segment_first_hit)


def first_root(c: NDArray, beta: NDArray, alpha: NDArray) -> NDArray:
    """Smallest positive root of ``alpha s^2 + 2 beta s + c`` where ``c > 0``, else inf."""
    disc = beta * beta - alpha * c
    ok = disc >= 0.0
    den = -beta + np.sqrt(np.where(ok, disc, 0.0))
    ok &= den > 0.0
    return np.where(ok, c / np.where(ok, den, 1.0), np.inf)


class ReferencePairs(RobotPairs):
    """The pair searches in numpy (the compiled ones: :func:`zonoenv.sim.narrow.pair_contacts`)."""

    def contacts(
        self, poses: NDArray, u: NDArray, stop: NDArray, pi: NDArray, pj: NDArray
    ) -> NDArray[np.float64]:
        """First contact time [s] of each robot pair ``(pi, pj)``, ``(p,)``, inf if none.

        Robot ``i`` moves by the exact flow until ``stop[i]`` and stands still
        after. Certified advancement, vectorised over the pairs: with relative
        position ``p``, velocity ``q`` and acceleration bound ``A = |v_i w_i| +
        |v_j w_j|``, over ``[t, t + s]``, ``s <= h`` (no robot stopping inside),
        ``|p(t + s)| >= |p + q s| - (A h / 2) s``; time advances to the first
        root of ``|p + q s| = r_i + r_j + (A h / 2) s`` (a quadratic), with ``h``
        twice the straight-motion contact time (or doubled after a full step).
        """
        radii = self.radii
        x, y, th = poses[:, 0], poses[:, 1], poses[:, 2]
        v, w = u[:, 0], u[:, 1]
        acc_all = np.abs(v * w)
        m = len(pi)
        rsum_all = radii[pi] + radii[pj]
        total = np.maximum(stop[pi], stop[pj])
        t = np.zeros(m)
        hint = total.copy()
        result = np.full(m, np.inf)
        active = np.ones(m, dtype=bool)
        for _ in range(MAX_ITER):
            idx = np.flatnonzero(active)
            if len(idx) == 0:
                return result
            ti, i, j = t[idx], pi[idx], pj[idx]
            si, sj = stop[i], stop[j]
            mi, mj = ti < si, ti < sj  # still moving
            xi, yi, ci = flow_arrays(x[i], y[i], th[i], v[i], w[i], np.minimum(ti, si))
            xj, yj, cj = flow_arrays(x[j], y[j], th[j], v[j], w[j], np.minimum(ti, sj))
            vi, vj = np.where(mi, v[i], 0.0), np.where(mj, v[j], 0.0)
            px, py = xi - xj, yi - yj
            qx, qy = vi * np.cos(ci) - vj * np.cos(cj), vi * np.sin(ci) - vj * np.sin(cj)
            rsum = rsum_all[idx]
            pp = px * px + py * py
            hit = np.sqrt(pp) - rsum < TOL
            result[idx[hit]] = ti[hit]
            end = np.minimum(
                total[idx], np.minimum(np.where(mi, si, np.inf), np.where(mj, sj, np.inf))
            )
            remaining = end - ti
            active[idx[hit | (remaining <= 0.0)]] = False
            go = ~hit & (remaining > 0.0)
            if not go.any():
                continue
            idx, ti, end, remaining = idx[go], ti[go], end[go], remaining[go]
            pp, rsum = pp[go], rsum[go]
            pv = (px * qx + py * qy)[go]
            vv = (qx * qx + qy * qy)[go]
            a = (np.where(mi, acc_all[i], 0.0) + np.where(mj, acc_all[j], 0.0))[go]
            c0 = pp - rsum * rsum
            s_lin = first_root(c0, pv, vv)
            hmax = np.minimum(remaining, np.where(np.isfinite(s_lin), 2.0 * s_lin, hint[idx]))
            k = 0.5 * a * hmax
            s = first_root(c0, pv - rsum * k, vv - k * k)
            full = s >= hmax
            adv = np.where(full, hmax, s)
            t[idx] = np.where(full & (hmax == remaining), end, ti + adv)
            hint[idx] = 2.0 * adv
        idx = np.flatnonzero(active)  # conservative fallback: a contact where not converged
        self.stalls += len(idx)
        result[idx] = t[idx]
        return result

    def resolve_in_time_order(
        self,
        poses: NDArray,
        u: NDArray,
        tau: float,
        stop: NDArray,
        loose: NDArray,
        pairs_possible: bool,
        contacts: list[Contact],
    ) -> None:
        """Robot contacts, earliest first; each stops both robots (updates ``stop``).

        The pairs searched are the ``loose`` ones (all of them if
        ``pairs_possible``, else those of robots that stop early); a robot that
        stops brings in its pairs, since others may now run into it.
        """
        included = loose.copy() if pairs_possible else np.zeros_like(loose)
        if not pairs_possible:
            early = stop < tau
            included = loose & (early[:, None] | early[None, :])
        pi, pj = np.nonzero(included)
        t_pair = self.contacts(poses, u, stop, pi, pj) if len(pi) else np.zeros(0)
        done = np.zeros(len(pi), dtype=bool)
        while len(pi):
            pending = np.where(done, np.inf, t_pair)
            k = int(np.argmin(pending))
            te = float(pending[k])
            if not math.isfinite(te):
                return
            done[k] = True
            i, j = int(pi[k]), int(pj[k])
            contacts.append(Contact(i, j, te))
            contacts.append(Contact(j, i, te))
            changed = [r for r in (i, j) if stop[r] > te]
            if not changed:
                continue
            stop[changed] = te
            hit = np.zeros(len(stop), dtype=bool)
            hit[changed] = True
            redo = np.flatnonzero(~done & (hit[pi] | hit[pj]))
            if len(redo):
                t_pair[redo] = self.contacts(poses, u, stop, pi[redo], pj[redo])
            new = loose & ~included & (hit[:, None] | hit[None, :])
            if np.count_nonzero(new):
                included |= new
                ni, nj = np.nonzero(new)
                pi, pj = np.concatenate([pi, ni]), np.concatenate([pj, nj])
                t_pair = np.concatenate([t_pair, self.contacts(poses, u, stop, ni, nj)])
                done = np.concatenate([done, np.zeros(len(ni), dtype=bool)])


class ReferenceWorld(CollisionWorld):
    """A collision world whose :meth:`sweep` is the Python reference (see the module)."""

    def __init__(self, scenario: Scenario):
        super().__init__(scenario)
        self.pairs = ReferencePairs(self.radii)

    def sweep(
        self,
        poses: NDArray[np.float64],
        u: NDArray[np.float64],
        tau: float,
        *,
        near_wall: NDArray[np.bool_],
        near_obstacle: NDArray[np.bool_],
        centre_distance: NDArray[np.float64],
        check_mask: NDArray[np.bool_],
        stop_on_contact: bool,
        pairs_possible: bool = True,
    ) -> Sweep:
        """First contacts of every robot's disk over one step, moving by the exact flow.

        Args:
            poses: ``(n, 3)`` poses at the start of the step.
            u: ``(n, 2)`` inputs held over the step (zero for robots standing still).
            tau: step length [s].
            near_wall: ``(n,)`` robots to check against the boundary (the caller's
                broad phase: those whose path ``|v| tau`` may reach it, or that touch it).
            near_obstacle: ``(n,)`` robots to check against the obstacles (likewise).
            centre_distance: ``(n, n)`` centre distances [m] at the start of the step,
                ``inf`` on the diagonal; pairs that cannot meet are skipped.
            check_mask: ``(n,)`` robots whose contacts matter (the live ones);
                the others are obstacles only.
            stop_on_contact: whether a robot stops at its first contact (and stays
                there as an obstacle for the rest of the step) or moves on.
            pairs_possible: ``False`` when the caller has shown that no two robots
                can meet if every robot moves for the whole step; pairs are then
                checked only for robots that stop early.

        Returns:
            The stop times and contacts (see :class:`Sweep`).
        """
        n = len(poses)
        radii = self.radii
        stop = np.full(n, float(tau))
        t_wall: dict[int, float] = {}  # robot -> first boundary contact [s]
        t_obs: dict[int, float] = {}  # robot -> first obstacle contact [s]
        idx = np.flatnonzero(near_wall & check_mask)
        if len(idx):
            walls = self._wall_contacts(poses[idx], u[idx], tau, radii[idx])
            for i, t in zip(idx.tolist(), walls.tolist(), strict=True):
                if t < math.inf:
                    t_wall[i] = t
        for i in np.flatnonzero(near_obstacle & check_mask).tolist():
            (x, y, th), (v, w) = poses[i].tolist(), u[i].tolist()
            t = self._obstacle_contact(x, y, th, v, w, tau, float(radii[i]))
            if t < math.inf:
                t_obs[i] = t
        if stop_on_contact:
            for i, t in (*t_wall.items(), *t_obs.items()):
                stop[i] = min(stop[i], t)

        contacts: list[Contact] = []
        early = stop_on_contact and (t_wall or t_obs)  # some robots stop early
        if pairs_possible or early:
            loose = np.empty((n, n), dtype=bool)  # compiled test, as RobotPairs.loose_pairs
            any_loose = loose_pairs(centre_distance, u, float(tau), radii, check_mask, TOL, loose)
            if any_loose and stop_on_contact:
                self.pairs.resolve_in_time_order(
                    poses, u, tau, stop, loose, pairs_possible, contacts
                )
            elif any_loose:
                pair_i, pair_j = np.nonzero(loose)
                t_pair = self.pairs.contacts(poses, u, stop, pair_i, pair_j)
                for k in np.flatnonzero(np.isfinite(t_pair)).tolist():
                    i, j, t = int(pair_i[k]), int(pair_j[k]), float(t_pair[k])
                    contacts.append(Contact(i, j, t))
                    contacts.append(Contact(j, i, t))

        obstacle_mask = np.zeros(n, dtype=bool)
        boundary_mask = np.zeros(n, dtype=bool)
        for i, t in t_wall.items():
            if not stop_on_contact or t <= stop[i]:
                contacts.append(Contact(i, BOUNDARY, t))
                boundary_mask[i] = True
        for i, t in t_obs.items():
            if not stop_on_contact or t <= stop[i]:
                contacts.append(Contact(i, OBSTACLE, t))
                obstacle_mask[i] = True
        contacts.sort(key=lambda c: (c.time, c.robot))
        return Sweep(stop, tuple(contacts), obstacle_mask, boundary_mask)

    # -- walls -------------------------------------------------------------------------------

    def _wall_contacts(
        self, poses: NDArray, u: NDArray, tau: float, radii: NDArray
    ) -> NDArray[np.float64]:
        """First time [s] each robot's disk crosses the boundary (inf if never), ``(m,)``."""
        out = [math.inf] * len(poses)
        walls = (
            (1.0, 0.0, self.xmin),
            (-1.0, 0.0, -self.xmax),
            (0.0, 1.0, self.ymin),
            (0.0, -1.0, -self.ymax),
        )
        for k, ((x, y, th), (v, w), r) in enumerate(
            zip(poses.tolist(), u.tolist(), radii.tolist(), strict=True)
        ):
            reach = abs(v) * tau + TOL
            for nx, ny, b in walls:
                if nx * x + ny * y - b - r < reach:
                    t, converged = line_contact(x, y, th, v, w, tau, nx, ny, b + r)
                    self._stalls += not converged
                    out[k] = min(out[k], t)
        return np.array(out)

    # -- obstacles -------------------------------------------------------------------------

    def _obstacle_contact(
        self, x: float, y: float, th: float, v: float, w: float, tau: float, r: float
    ) -> float:
        """First time [s] the disk meets an obstacle in ``[0, tau]`` (inf if never).

        Certified advancement with pymunk queries: the clearance by
        ``point_query_nearest``, the straight-motion first contact by
        ``segment_query_first`` of a segment of radius ``r`` (exact for a
        capsule against a convex polygon), the arc's remainder added to the
        radius.
        """
        space = self._space()
        acc = abs(v * w)
        speed = abs(v)
        if speed == 0.0:
            info = space.point_query_nearest((x, y), r + 2 * TOL, _OBSTACLE_FILTER)
            return 0.0 if info is not None and info.distance - r < TOL else math.inf
        # Mid phase: the swept disk lies in the capsule of the chord, radius r + sagitta.
        x1, y1, _ = flow_one(x, y, th, v, w, tau)
        phi = abs(w) * tau
        sag = speed * tau * (phi / 8.0 if phi <= math.pi else 0.5)
        dx, dy = x1 - x, y1 - y
        chord = math.hypot(dx, dy)
        if chord > 0.0:
            scale = max(1.0, _MIN_QUERY_LENGTH / chord)
            end = (x + dx * scale, y + dy * scale)
            hit = space.segment_query_first((x, y), end, r + sag + TOL, _OBSTACLE_FILTER)
            if hit is None or hit.alpha * scale > 1.0:
                return math.inf
        t = 0.0
        hint = tau
        for _ in range(MAX_ITER):
            remaining = tau - t
            cx, cy, ct = flow_one(x, y, th, v, w, t)
            info = space.point_query_nearest(
                (cx, cy), r + speed * remaining + 2 * TOL, _OBSTACLE_FILTER
            )
            if info is None:
                return math.inf
            g = info.distance - r
            if g < TOL:
                return t
            if remaining <= 0.0 or speed == 0.0:
                return math.inf
            vx, vy = v * math.cos(ct), v * math.sin(ct)
            s_lin = _segment_first_hit(space, cx, cy, vx, vy, speed, remaining, r)
            hmax = min(remaining, 2.0 * s_lin if math.isfinite(s_lin) else hint)
            if acc > 0.0:
                hmax = min(hmax, math.sqrt(g / acc))  # remainder <= g / 2: start stays clear
                slack = 0.5 * acc * hmax * hmax
                s = _segment_first_hit(space, cx, cy, vx, vy, speed, hmax, r + slack)
            else:
                s = s_lin
            if s >= hmax:
                t = tau if hmax == remaining else t + hmax
                hint = 2.0 * hmax
            else:
                t += s
                hint = 2.0 * s
        self._stalls += 1
        return t


def _segment_first_hit(
    space: pymunk.Space,
    cx: float,
    cy: float,
    vx: float,
    vy: float,
    speed: float,
    h: float,
    radius: float,
) -> float:
    """First time in ``[0, h]`` at which a disk of ``radius`` moving straight from
    ``(cx, cy)`` at velocity ``(vx, vy)`` meets an obstacle (inf if it does not).

    pymunk's swept query misses hits on segments shorter than about 1e-4 m, so
    the query segment is at least :data:`_MIN_QUERY_LENGTH` long (the same
    line, extended) and hits beyond ``h`` are discarded.
    """
    length = speed * h
    reach = h if length >= _MIN_QUERY_LENGTH else h * (_MIN_QUERY_LENGTH / length)
    q = space.segment_query_first(
        (cx, cy), (cx + vx * reach, cy + vy * reach), radius, _OBSTACLE_FILTER
    )
    if q is None:
        return math.inf
    s = q.alpha * reach
    return s if s <= h else math.inf

"""Swept contacts between robot pairs: certified advancement, vectorised over the pairs.

:class:`RobotPairs` is the robot-robot half of
:meth:`zonoenv.sim.collision.CollisionWorld.sweep` (see that module for the method
and its guarantees): every robot moves by the exact unicycle flow until its stop
time and stands still after it; a pair's first contact is the first time its
centre distance drops below ``r_i + r_j + TOL``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from zonoenv.dynamics import flow_arrays
from zonoenv.sim.contacts import MAX_ITER, TOL, Contact


def first_root(c: NDArray, beta: NDArray, alpha: NDArray) -> NDArray:
    """Smallest positive root of ``alpha s^2 + 2 beta s + c`` where ``c > 0``, else inf."""
    disc = beta * beta - alpha * c
    ok = disc >= 0.0
    den = -beta + np.sqrt(np.where(ok, disc, 0.0))
    ok &= den > 0.0
    return np.where(ok, c / np.where(ok, den, 1.0), np.inf)


class RobotPairs:
    """The pair searches of one fleet.

    Args:
        radii: ``(n,)`` robot radii [m].

    Attributes:
        stalls: number of pair searches that hit :data:`~zonoenv.sim.contacts.MAX_ITER`.
    """

    def __init__(self, radii: NDArray[np.float64]) -> None:
        self.radii = radii
        self.stalls = 0

    def loose_pairs(self, dist: NDArray, reach: NDArray, check_mask: NDArray) -> NDArray:
        """``(n, n)`` mask of pairs ``i < j``, one of them checked, whose disks can meet.

        The numpy reference of :func:`zonoenv.sim.kernels.loose_pairs`, which
        :meth:`~zonoenv.sim.collision.CollisionWorld.sweep` calls (a test compares them).

        The centres start ``dist`` apart and each moves at most ``reach`` [m] along
        any part of its path, so a pair is skipped when
        ``dist >= r_i + r_j + reach_i + reach_j + TOL``.
        """
        span = reach + self.radii
        near = dist < (span[:, None] + span[None, :] + TOL)
        near &= check_mask[:, None] | check_mask[None, :]
        return np.triu(near, 1)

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

"""Swept contacts between robot pairs: certified advancement (compiled, one pair at a time).

:class:`RobotPairs` is the robot-robot half of
:meth:`zonoenv.sim.collision.CollisionWorld.sweep` (see that module for the method
and its guarantees): every robot moves by the exact unicycle flow until its stop
time and stands still after it; a pair's first contact is the first time its
centre distance drops below ``r_i + r_j + TOL``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from zonoenv.sim.contacts import TOL
from zonoenv.sim.narrow import pair_contacts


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
        after. Certified advancement (compiled, one pair at a time): with relative
        position ``p``, velocity ``q`` and acceleration bound ``A = |v_i w_i| +
        |v_j w_j|``, over ``[t, t + s]``, ``s <= h`` (no robot stopping inside),
        ``|p(t + s)| >= |p + q s| - (A h / 2) s``; time advances to the first
        root of ``|p + q s| = r_i + r_j + (A h / 2) s`` (a quadratic), with ``h``
        twice the straight-motion contact time (or doubled after a full step).
        """
        out = np.empty(len(pi))
        self.stalls += pair_contacts(
            np.ascontiguousarray(poses, np.float64), np.ascontiguousarray(u, np.float64),
            np.ascontiguousarray(stop, np.float64), np.asarray(pi, np.int64),
            np.asarray(pj, np.int64), self.radii, out,
        )  # fmt: skip
        return out

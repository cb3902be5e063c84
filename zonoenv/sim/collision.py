"""Swept collision checks: robot disks against obstacles, the boundary and each other.

Every robot is a disk whose centre follows the exact unicycle flow over a step
of length ``tau`` with its input held. :class:`CollisionWorld` finds, for every
robot, the first time in the step at which its disk's *interior* meets an
obstacle (``dist(centre, obstacle) < r``), leaves the workspace
(``x - r < xmin`` and so on), or meets another robot's disk
(``|c_i - c_j| < r_i + r_j``), the other robot moving or not.

How (and what is exact):

* **Certified advancement.** Time is only ever advanced over an interval on
  which the clearance is *proven* positive: over ``[t, t + s]`` the arc
  differs from its tangent line by at most ``|v omega| s^2 / 2`` (the centre's
  acceleration is ``|v omega|``), so the clearance is bounded below by that of
  the straight tangent motion minus this remainder. The straight-motion first
  contact with the remainder added is solved in closed form (robots, walls, and
  the obstacles' boundary segments: a disk against each segment's end circles
  and offset lines, :func:`zonoenv.sim.narrow.capsule_first`). Near a
  contact the remainder shrinks quadratically, so a handful of iterations
  reach the contact; straight motions (``omega = 0``) are solved in one.
* **Tolerance.** A contact is reported once the clearance drops below
  :data:`TOL` (``1e-9`` m). Hence no contact is ever missed (no tunnelling, at
  any speed), the reported time is never later than the true first contact,
  the disk at the reported time is not overlapping (clearance in
  ``[0, TOL)``, up to floating-point rounding of about 1e-14 m), and a
  motion that only grazes within ``TOL`` counts as a contact. Positions come
  from the well-conditioned closed form (:func:`zonoenv.dynamics.flow_arrays`), accurate to
  rounding for every ``omega`` including tiny ones. Should an interval
  search not converge in :data:`MAX_ITER` iterations (pathological grazing),
  the contact is reported at the current certified time: conservative, never
  a miss; ``CollisionWorld.stalls`` counts such cases (none in the tests).
* **Compiled.** The whole sweep of a step is one numba call
  (:func:`zonoenv.sim.sweep_kernel.sweep_fleet`): walls are lines
  (:func:`zonoenv.sim.narrow.line_contact`, the arithmetic of
  :func:`zonoenv.sim.contacts.line_contact`), obstacles the boundary segments of
  their union (clearance signed by an even-odd crossing count), robot pairs
  one at a time (:func:`zonoenv.sim.narrow.pair_contacts`). The vector env runs
  the same function for all its flagged copies
  (:func:`zonoenv.sim.sweep_kernel.sweep_copies`), so the two agree bit for bit.
  The Python version it replaced (pymunk queries against convex pieces, numpy
  pairs) is the tests' reference (``tests/zonoenv/sim/sweep_reference.py``).
* **Broad phase.** The env calls :meth:`CollisionWorld.sweep` only for
  robots whose swept capsule may reach something (the broad phase of
  :func:`zonoenv.sim.kernels.advance`), and the obstacle search starts with one
  capsule test of the whole step (chord, radius ``r`` + sagitta bound).

The pymunk space (a fresh ``pymunk.Space(threaded=False)`` per :meth:`reset`)
holds the obstacles as static convex polygons for the static queries
(:meth:`CollisionWorld.obstacle_distance`, :meth:`CollisionWorld.disk_is_free`); the
robots' kinematic disks are added and moved on demand
(:meth:`CollisionWorld.sync_robots`), not on every step. The swept checks do not use it.
"""

from __future__ import annotations

import math

import numpy as np
import pymunk
from numpy.typing import ArrayLike, NDArray

from zonoenv.geometry import polygon_edges
from zonoenv.scenario import Scenario
from zonoenv.sim.contacts import Contact, Sweep
from zonoenv.sim.pairs import RobotPairs
from zonoenv.sim.sweep_kernel import sweep_fleet

_OBSTACLE_CAT = 0b01
_ROBOT_CAT = 0b10
_OBSTACLE_FILTER = pymunk.ShapeFilter(mask=_OBSTACLE_CAT)
_ROBOT_FILTER = pymunk.ShapeFilter(mask=_ROBOT_CAT)


# --------------------------------------------------------------------------- world


class CollisionWorld:
    """The scenario's static geometry in a pymunk space, and the swept checks of a step.

    Args:
        scenario: the scenario; obstacles are split into convex pieces.

    Attributes:
        radii: ``(n,)`` robot radii [m].
        edges: ``(e, 2, 2)`` obstacle boundary segments (of the obstacles' union) [m].
        stalls: number of searches that hit :data:`MAX_ITER` (see module docstring).
    """

    def __init__(self, scenario: Scenario):
        self.scenario = scenario
        (self.xmin, self.xmax), (self.ymin, self.ymax) = scenario.bounds
        self.radii = np.array([r.radius for r in scenario.robots], dtype=np.float64)
        self.pieces: list[NDArray[np.float64]] = []
        self.piece_obstacle: list[int] = []
        for k, obs in enumerate(scenario.obstacles):
            for piece in obs.convex_pieces:
                self.pieces.append(piece)
                self.piece_obstacle.append(k)
        if scenario.obstacles:
            self.edges = polygon_edges(scenario.obstacle_union)
        else:
            self.edges = np.zeros((0, 2, 2))
        self.segments = np.ascontiguousarray(self.edges.reshape(-1, 4), dtype=np.float64)
        self.bounds4 = np.array([self.xmin, self.xmax, self.ymin, self.ymax], dtype=np.float64)
        self.pairs = RobotPairs(self.radii)
        self._stalls = 0  # walls and obstacles; the pairs keep their own count
        self.space: pymunk.Space | None = None
        self._robot_bodies: list[pymunk.Body] = []
        self._robot_shapes: dict = {}

    @property
    def stalls(self) -> int:
        """Searches that hit :data:`~zonoenv.sim.contacts.MAX_ITER` (see the module docstring)."""
        return self._stalls + self.pairs.stalls

    # -- pymunk space ----------------------------------------------------------------

    def reset(self, poses: ArrayLike | None = None) -> None:
        """Build a fresh pymunk space with the obstacles (and the robot disks at ``poses``).

        Args:
            poses: ``(n, 3)`` robot poses; ``None`` leaves the robot disks out until
                the first :meth:`sync_robots` (the swept checks do not need them).
        """
        space = pymunk.Space(threaded=False)
        obstacle_filter = pymunk.ShapeFilter(categories=_OBSTACLE_CAT)
        shapes = []
        for piece in self.pieces:
            shape = pymunk.Poly(space.static_body, [tuple(p) for p in piece.tolist()])
            shape.filter = obstacle_filter
            shapes.append(shape)
        if shapes:
            space.add(*shapes)
        self.space = space
        self._robot_bodies = []
        self._robot_shapes: dict[pymunk.Shape, int] = {}
        if poses is not None:
            self.sync_robots(poses)

    def sync_robots(self, poses: ArrayLike) -> None:
        """Move the robots' pymunk disks to ``poses`` ``(n, 3)`` (adding them the first time)."""
        space = self._space()
        if not self._robot_bodies:
            robot_filter = pymunk.ShapeFilter(categories=_ROBOT_CAT)
            for i, r in enumerate(self.radii.tolist()):
                body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
                shape = pymunk.Circle(body, r)
                shape.filter = robot_filter
                space.add(body, shape)
                self._robot_bodies.append(body)
                self._robot_shapes[shape] = i
        for body, (x, y, th) in zip(
            self._robot_bodies, np.asarray(poses, dtype=float).tolist(), strict=True
        ):
            body.position = (x, y)
            body.angle = th
            space.reindex_shapes_for_body(body)

    def _space(self) -> pymunk.Space:
        if self.space is None:
            raise RuntimeError("CollisionWorld: call reset() before querying the space")
        return self.space

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        poses = None
        if self._robot_bodies:
            poses = np.array([[*b.position, b.angle] for b in self._robot_bodies])
        state["_rebuild"] = (self.space is not None, poses)
        state["space"] = None
        state["_robot_bodies"] = []
        state["_robot_shapes"] = {}
        return state

    def __setstate__(self, state: dict) -> None:
        built, poses = state.pop("_rebuild")
        self.__dict__.update(state)
        if built:
            self.reset(poses)

    # -- static queries ------------------------------------------------------------------

    def obstacle_distance(self, x: float, y: float, max_distance: float = math.inf) -> float:
        """Distance [m] from ``(x, y)`` to the nearest obstacle (negative inside one).

        Returns ``inf`` if no obstacle lies within ``max_distance``.
        """
        space = self._space()
        reach = max_distance if math.isfinite(max_distance) else self._diagonal()
        info = space.point_query_nearest((x, y), reach, _OBSTACLE_FILTER)
        return math.inf if info is None else float(info.distance)

    def disk_is_free(
        self, x: float, y: float, radius: float, ignore_robot: int | None = None
    ) -> bool:
        """Whether a disk is inside the workspace and meets no obstacle and no robot disk.

        Robot disks are those of the last :meth:`sync_robots` (none before it).
        Touching (distance exactly ``radius``) counts as free.
        """
        if not (
            self.xmin + radius <= x <= self.xmax - radius
            and self.ymin + radius <= y <= self.ymax - radius
        ):
            return False
        space = self._space()
        info = space.point_query_nearest((x, y), radius, _OBSTACLE_FILTER)
        if info is not None and info.distance < radius:
            return False
        for info in space.point_query((x, y), radius, _ROBOT_FILTER):
            if self._robot_shapes.get(info.shape) != ignore_robot and info.distance < radius:
                return False
        return True

    def _diagonal(self) -> float:
        return math.hypot(self.xmax - self.xmin, self.ymax - self.ymin)

    # -- the swept check of one step ---------------------------------------------------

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
        cap = n * (n + 1)
        stop = np.empty(n)
        c_robot, c_other, c_time = np.empty(cap, np.int64), np.empty(cap, np.int64), np.empty(cap)
        obstacle_mask, boundary_mask = np.empty(n, dtype=bool), np.empty(n, dtype=bool)
        m, stalls = sweep_fleet(
            np.ascontiguousarray(poses, np.float64), np.ascontiguousarray(u, np.float64),
            float(tau), self.radii, near_wall, near_obstacle,
            np.ascontiguousarray(centre_distance, np.float64), check_mask,
            bool(stop_on_contact), bool(pairs_possible), self.bounds4, self.segments,
            stop, c_robot, c_other, c_time, obstacle_mask, boundary_mask,
        )  # fmt: skip
        self._stalls += stalls
        contacts = tuple(
            Contact(i, j, t)
            for i, j, t in zip(
                c_robot[:m].tolist(), c_other[:m].tolist(), c_time[:m].tolist(), strict=True
            )
        )
        return Sweep(stop, contacts, obstacle_mask, boundary_mask)

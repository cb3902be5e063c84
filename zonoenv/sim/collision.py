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
  contact with the remainder added is solved in closed form (robots, walls) or
  by a pymunk swept-capsule query (``Space.segment_query_first`` of a
  ``radius`` segment against the obstacles, split into convex pieces). Near a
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
* **Walls** are lines: the same certified advancement in scalar arithmetic
  (exact geometry, no pymunk; :func:`zonoenv.sim.contacts.line_contact`). **Robot
  pairs** (both moving, or one standing) are vectorised over the pairs in numpy
  (:mod:`zonoenv.sim.pairs`).
* **Broad phase.** The env calls :meth:`CollisionWorld.sweep` only for
  robots whose swept capsule may reach something (the broad phase of
  :func:`zonoenv.sim.kernels.advance`), and the obstacle search starts with one
  pymunk capsule query of the whole step (chord, radius ``r`` + sagitta bound).

The pymunk space (a fresh ``pymunk.Space(threaded=False)`` per :meth:`reset`)
holds the obstacles as static convex polygons; the robots' kinematic disks are
added and moved on demand (:meth:`CollisionWorld.sync_robots`) for disk
queries such as :meth:`CollisionWorld.disk_is_free`, not on every step (robot
pairs are checked in numpy, moving or not).
"""

from __future__ import annotations

import math

import numpy as np
import pymunk
from numpy.typing import ArrayLike, NDArray

from zonoenv.dynamics import flow_one
from zonoenv.geometry import convex_pieces, polygon_edges
from zonoenv.scenario import Scenario
from zonoenv.sim.contacts import BOUNDARY, MAX_ITER, OBSTACLE, TOL, Contact, Sweep, line_contact
from zonoenv.sim.kernels import loose_pairs
from zonoenv.sim.pairs import RobotPairs

_MIN_QUERY_LENGTH = 1e-2  # [m] shortest pymunk segment query (see _segment_first_hit)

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
            for piece in convex_pieces(obs.polygon):
                self.pieces.append(piece)
                self.piece_obstacle.append(k)
        if scenario.obstacles:
            self.edges = polygon_edges(scenario.obstacle_union)
        else:
            self.edges = np.zeros((0, 2, 2))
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

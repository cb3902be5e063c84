"""What the simulator knows of a fleet: the fixed layout, and the state a step changes.

:class:`FleetLayout` holds every array derived once from a scenario (radii,
edges in normal form, goals, input bounds, nominal starts); it is what the
ParallelEnv (:class:`zonoenv.environment.ZonoEnv`, its ``layout``) and the
vector env (:mod:`zonoenv.vector_state`) share, so that both use one definition
of every quantity. :class:`FleetState` is the geometry at the current poses,
which :func:`zonoenv.sim.step.advance` takes and returns (a new one each
step). Shapes: ``n`` robots, ``e`` edges.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from zonoenv import limits
from zonoenv.dynamics import wrap_angle
from zonoenv.errors import ScenarioError
from zonoenv.scenario import Region, Scenario
from zonoenv.sim.collision import CollisionWorld
from zonoenv.sim.sensing import Goals, StaticScene

PAIR_BYTES = 40  # [bytes] per robot pair in an env's (n, n) arrays (distances, indices)
NO_GOAL = Region.box(1e9, 1e9 + 1.0, 1e9, 1e9 + 1.0)
"""The kernels' goal of a robot with an LTLf task: a box far outside every workspace
(coordinates are within 1e4 m), which the kernels never find reached; the task layer
(:mod:`zonoenv.tasks.runtime`) decides its termination, reward and target point."""


def check_pair_memory(n: int) -> None:
    """Raise ScenarioError before allocating if ``n`` robots' pairwise arrays exceed the limit.

    About ``40 n^2`` bytes against ``max_env_bytes`` of :mod:`zonoenv.limits`.
    """
    lim = limits.current()
    if PAIR_BYTES * n * n > lim.max_env_bytes:
        raise ScenarioError(
            "robots",
            f"<{n} robots>",
            f"need about {PAIR_BYTES * n * n / 2**30:.3g} GiB of pairwise arrays in the "
            f"env, more than the limit of {lim.max_env_bytes / 2**30:.3g} GiB "
            "(zonoenv.limits max_env_bytes)",
        )


def wrap_headings(theta: NDArray) -> NDArray:
    """Wrap to ``[-pi, pi)``, leaving angles already there bit-for-bit unchanged."""
    out_mask = np.abs(theta) >= math.pi  # (-pi itself maps to itself)
    if np.count_nonzero(out_mask):
        theta = np.where(out_mask, wrap_angle(theta), theta)
    return theta


@dataclass(frozen=True, eq=False)
class FleetLayout:
    """The arrays of a scenario's fleet that never change within an env.

    Attributes:
        n: number of robots.
        tau: control period [s].
        max_steps: steps until ``max_time`` truncates.
        sensing_radius: R [m].
        radii: ``(n,)`` [m].
        edges: ``(5, e)`` obstacle edges then the four walls in the normal form of
            :class:`~zonoenv.sim.sensing.StaticScene` (rows: conjugate normal's real
            and imaginary parts, line offset, tangent centre, half length).
        n_obstacle_edges: how many of ``edges`` are obstacle edges.
        goals: the goal regions (closed-form boxes, shapely polygons; :data:`NO_GOAL`
            for a robot with a task).
        goal_box: ``(n, 4)`` goal bounds ``xmin, xmax, ymin, ymax``.
        target: ``(n, 2)`` goal target points [m].
        bounds: ``(4,)`` workspace ``xmin, xmax, ymin, ymax``.
        small_turns: every robot's ``|omega| tau <= pi`` (the broad phase's sagitta bound).
        u_low, u_high: ``(n, 2)`` input bounds ``(v, omega)`` [m/s, rad/s].
        u_check_low, u_check_high: ``(n, 2)`` the bounds widened to their float32
            roundings (values within float32 rounding of a bound count as the bound).
        nominal_starts: ``(n, 3)`` start poses, heading wrapped to ``[-pi, pi)``.
        nominal_start_times: ``(n,)`` [s].
        has_polygon_goals: some goal is a polygon (its distance is computed by shapely).
    """

    n: int
    tau: float
    max_steps: int
    sensing_radius: float
    radii: NDArray[np.float64]
    edges: NDArray[np.float64]
    n_obstacle_edges: int
    goals: Goals
    goal_box: NDArray[np.float64]
    target: NDArray[np.float64]
    bounds: NDArray[np.float64]
    small_turns: bool
    u_low: NDArray[np.float64]
    u_high: NDArray[np.float64]
    u_check_low: NDArray[np.float64]
    u_check_high: NDArray[np.float64]
    nominal_starts: NDArray[np.float64]
    nominal_start_times: NDArray[np.float64]
    has_polygon_goals: bool

    @classmethod
    def build(cls, s: Scenario, world: CollisionWorld) -> FleetLayout:
        """The layout of scenario ``s`` whose obstacles ``world`` holds."""
        tau = float(s.tau)
        goals = Goals([r if r.goal is not None else replace(r, goal=NO_GOAL) for r in s.robots])
        scene = StaticScene(world.edges, s.bounds)
        edges = np.ascontiguousarray(
            np.stack(
                [
                    scene.conj_normal.real,
                    scene.conj_normal.imag,
                    scene.offset,
                    scene.mid,
                    scene.half,
                ]
            ),
            dtype=np.float64,
        )
        u_low = np.array([[r.v_range[0], r.omega_range[0]] for r in s.robots])
        u_high = np.array([[r.v_range[1], r.omega_range[1]] for r in s.robots])
        starts = np.array([r.start for r in s.robots], dtype=np.float64)
        starts[:, 2] = wrap_headings(starts[:, 2])
        return cls(
            n=s.n_robots,
            tau=tau,
            max_steps=max(1, math.ceil(s.max_time / tau - 1e-9)),
            sensing_radius=s.sensing_radius,
            radii=world.radii,
            edges=edges,
            n_obstacle_edges=scene.n_obstacle_edges,
            goals=goals,
            goal_box=np.ascontiguousarray(
                np.stack([goals.xlo, goals.xhi, goals.ylo, goals.yhi], axis=1)
            ),
            target=np.ascontiguousarray(np.stack([goals.target.real, goals.target.imag], axis=1)),
            bounds=np.array(s.bounds, dtype=np.float64).reshape(4),
            small_turns=all(
                max(abs(r.omega_range[0]), abs(r.omega_range[1])) * tau <= math.pi for r in s.robots
            ),
            u_low=u_low,
            u_high=u_high,
            u_check_low=np.minimum(u_low, u_low.astype(np.float32).astype(np.float64)),
            u_check_high=np.maximum(u_high, u_high.astype(np.float32).astype(np.float64)),
            nominal_starts=starts,
            nominal_start_times=np.array([r.start_time for r in s.robots], dtype=np.float64),
            has_polygon_goals=goals.poly_idx.size > 0,
        )


@dataclass(slots=True, eq=False)  # made every step: slots, not frozen (cheaper)
class FleetState:
    """The geometry of the fleet at its current poses.

    Attributes:
        poses: ``(n, 3)`` ``x, y`` [m], ``theta`` [rad] in ``[-pi, pi)``.
        dist: ``(n, n)`` centre distances [m], ``inf`` on the diagonal.
        free_obstacle: ``(n,)`` clearance to the obstacles minus the radius [m]
            (``-inf`` for a robot in contact when contacts do not terminate, so
            that the next step checks it again).
        free_wall: ``(n,)`` the same for the workspace walls.
        goal_dist: ``(n,)`` centre distance to the goal region [m].
    """

    poses: NDArray[np.float64]
    dist: NDArray[np.float64]
    free_obstacle: NDArray[np.float64]
    free_wall: NDArray[np.float64]
    goal_dist: NDArray[np.float64]

    @classmethod
    def unknown(cls, poses: NDArray[np.float64]) -> FleetState:
        """The state before the geometry of ``poses`` is known (a reset's starting point)."""
        n = len(poses)
        inf = np.full(n, np.inf)
        return cls(poses, np.full((n, n), np.inf), inf, inf.copy(), np.zeros(n))

    def mark_touching(self, obstacle_mask: NDArray[np.bool_], wall_mask: NDArray[np.bool_]) -> None:
        """Set the clearances of robots in contact to ``-inf`` (in place, before install)."""
        self.free_obstacle[obstacle_mask] = -np.inf
        self.free_wall[wall_mask] = -np.inf


__all__ = [
    "NO_GOAL",
    "PAIR_BYTES",
    "FleetLayout",
    "FleetState",
    "check_pair_memory",
    "wrap_headings",
]

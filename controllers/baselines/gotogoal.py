"""``GoToGoal``: pure pursuit along each robot's zonotope route; ignores the other robots.

Every robot follows :attr:`Route.path <controllers.abstraction.graph.Route.path>`
of its shortest Lemma-1 route through the scenario's covering (the same routes
the abstraction controller uses, so a comparison with it is about coordination,
not about finding the way around obstacles). The law, per robot and step:

1. **Progress.** The robot's arc-length position ``s`` [m] on its path is the
   nearest point of the path segments that start within ``window`` ahead of the
   last ``s`` (``s`` never decreases, so a path that doubles back past a thin
   wall is not skipped ahead).
2. **Carrot.** The target is the path point ``lookahead`` [m] further on (the
   path's end at most, which lies in the goal region).
3. **Pose law.** With ``alpha`` the heading error to the carrot and ``rho``
   the distance to it: ``omega = heading_gain * alpha / tau`` (a fraction of
   the error removed in one step, no overshoot for ``heading_gain <= 1``) and
   ``v = min(v_max, rho / tau) * max(cos alpha, 0) ** 2`` (turn on the spot
   when the carrot is behind, slow in sharp turns and at the end).
4. **Bounds.** Both are clipped to the robot's ``U`` exactly; a robot that has
   not started gets zero (clipped into ``U``).

Everything is vectorised over robots; :meth:`GoToGoal.nominal` is the same law
for given poses, which :class:`~controllers.baselines.cbf.CBFController` filters.
A robot with no route (a start or goal the covering cannot use) follows the
straight segment from its start to its goal's centre, and is listed in
:attr:`GoToGoal.straight_line`.

**LTLf tasks** (the heuristic of every baseline built on this class: CBF, ORCA,
PPO+CBF). A robot with a task follows the route path from where it is to its *next
target*, the point the env reports in ``infos[agent]["task_target"]`` (the face of the
region visit that the cheapest accepted path of its automaton needs next,
:mod:`zonoenv.tasks.product`); whenever that point moves (the automaton moved on, or
a cheaper path appeared), its path is routed again from its pose into a square of
side ``2 * TARGET_HALF`` around the point. Regions to keep out of (``G !hazard``,
``!b U a``) are not avoided: the baselines drive to targets only, and their task
success shows it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray

from controllers.abstraction.covering import cover_scenario
from controllers.abstraction.errors import RealisabilityError
from controllers.abstraction.graph import RouteGraph
from zonoenv.scenario import Scenario

TARGET_HALF = 0.15  # [m] half side of the square a task robot's path is routed into


def route_paths(scenario: Scenario) -> tuple[list[NDArray[np.float64]], list[int]]:
    """Each robot's route path through the scenario's covering.

    Args:
        scenario: the scenario.

    Returns:
        ``(paths, straight)``: one ``(p_i, 2)`` polyline [m] per robot, from its start
        into its goal region, and the robots that got the straight start-goal
        segment because the covering has no route for them.
    """
    graph = RouteGraph(scenario, cover_scenario(scenario))
    paths, straight = [], []
    for i, robot in enumerate(scenario.robots):
        try:
            paths.append(np.array(graph.route(i).path, dtype=np.float64))
        except RealisabilityError:
            goal = robot.goal.polygon.centroid
            paths.append(np.array([robot.start[:2], (goal.x, goal.y)], dtype=np.float64))
            straight.append(i)
    return paths, straight


class PathSet:
    """The robots' paths, padded into arrays for vectorised projection and look-ahead.

    Args:
        paths: one ``(p_i, 2)`` polyline [m] per robot, ``p_i >= 1``.

    Attributes:
        points: ``(n, P, 2)`` vertices, each path padded by repeating its end.
        cum: ``(n, P)`` arc length [m] at each vertex.
        length: ``(n,)`` total length [m].
    """

    def __init__(self, paths: list[NDArray[np.float64]]):
        if not paths:
            raise ValueError("PathSet: paths must not be empty")
        for i, p in enumerate(paths):
            if p.ndim != 2 or p.shape[1] != 2 or len(p) < 1 or not np.all(np.isfinite(p)):
                raise ValueError(f"PathSet: path {i} must be finite, shape (p, 2), got {p.shape}")
        size = max(2, max(len(p) for p in paths))
        pts = np.empty((len(paths), size, 2))
        for i, p in enumerate(paths):
            pts[i, : len(p)] = p
            pts[i, len(p) :] = p[-1]
        seg = np.diff(pts, axis=1)
        seg_len = np.hypot(seg[..., 0], seg[..., 1])
        self.points = pts
        self.seg = seg  # (n, P - 1, 2)
        self.seg_len = seg_len  # (n, P - 1)
        self.seg_len2 = np.maximum(seg_len * seg_len, 1e-18)
        self.cum = np.concatenate([np.zeros((len(paths), 1)), np.cumsum(seg_len, axis=1)], axis=1)
        self.length = self.cum[:, -1].copy()

    def project(
        self, rows: NDArray[np.intp], xy: NDArray[np.float64], s: NDArray[np.float64], window: float
    ) -> NDArray[np.float64]:
        """Arc length of the nearest path point within ``[s, s + window]`` of each row.

        Args:
            rows: ``(m,)`` robot indices.
            xy: ``(m, 2)`` positions [m].
            s: ``(m,)`` current arc lengths [m].
            window: [m] how far ahead a segment may start.

        Returns:
            ``(m,)`` new arc lengths, ``>= s``.
        """
        a = self.points[rows, :-1]  # (m, P - 1, 2)
        ab = self.seg[rows]
        rel = xy[:, None, :] - a
        t = np.clip(np.einsum("mkd,mkd->mk", rel, ab) / self.seg_len2[rows], 0.0, 1.0)
        diff = rel - t[..., None] * ab
        d2 = np.einsum("mkd,mkd->mk", diff, diff)
        arc = self.cum[rows, :-1] + t * self.seg_len[rows]
        seg_start = self.cum[rows, :-1]
        ahead = (self.cum[rows, 1:] >= s[:, None]) & (seg_start <= (s + window)[:, None])
        d2 = np.where(ahead, d2, np.inf)
        best = np.argmin(d2, axis=1)
        found = np.take_along_axis(arc, best[:, None], axis=1)[:, 0]
        return np.maximum(s, np.minimum(found, self.length[rows]))

    def point_at(self, rows: NDArray[np.intp], sigma: NDArray[np.float64]) -> NDArray[np.float64]:
        """``(m, 2)`` path points [m] at arc lengths ``sigma`` ``(m,)`` (clipped to the path)."""
        cum = self.cum[rows]
        sigma = np.clip(sigma, 0.0, self.length[rows])
        k = np.clip((cum[:, 1:-1] <= sigma[:, None]).sum(axis=1), 0, cum.shape[1] - 2)
        t = (sigma - cum[np.arange(len(rows)), k]) / np.maximum(self.seg_len[rows, k], 1e-12)
        t = np.clip(t, 0.0, 1.0)
        return self.points[rows, k] + t[:, None] * self.seg[rows, k]


class GoToGoal:
    """A :class:`~controllers.base.Policy`: pure pursuit on each robot's zonotope route path.

    Args:
        lookahead: [m] carrot distance ahead on the path.
        heading_gain: fraction of the heading error turned in one step (``(0, 1]``).
        window: [m] how far ahead of its last position a robot may find itself on
            its path in one step (more than a step's travel, less than the gap
            between path legs that run side by side past a thin wall).

    Attributes:
        paths: the current scenario's :class:`PathSet` (built at ``reset``, reused
            while the scenario does not change).
        straight_line: robots following a straight segment (no route, see above).
        progress: ``(n,)`` each robot's arc length [m] on its path.
    """

    def __init__(self, lookahead: float = 0.35, heading_gain: float = 0.8, window: float = 0.6):
        self.lookahead = _positive("lookahead", lookahead)
        self.heading_gain = _positive("heading_gain", heading_gain)
        if self.heading_gain > 1.0:
            raise ValueError(f"GoToGoal: heading_gain must be in (0, 1], got {heading_gain!r}")
        self.window = _positive("window", window)
        self.paths: PathSet | None = None
        self.straight_line: list[int] = []
        self.progress = np.zeros(0)
        self._scenario: Scenario | None = None
        self._index: dict[str, int] = {}
        self._tasks: RouteGraph | None = None  # the route graph of task robots' next targets

    def reset(self, env: Any, seed: int | None = None) -> None:
        """Build (or reuse) the route paths of ``env.scenario`` and rewind progress."""
        scenario = env.scenario
        if self._scenario is None or scenario != self._scenario:
            self._tasks = None
            planning = scenario
            if scenario.has_tasks:  # a route graph on which every robot has a goal
                from controllers.tasks.driver import planning_scenario

                planning = planning_scenario(scenario)
                self._tasks = RouteGraph(planning, cover_scenario(planning))
            paths, self.straight_line = route_paths(planning)
            self._base_paths = paths
            self._scenario = scenario
            robots = scenario.robots
            self._low = np.array([[r.v_range[0], r.omega_range[0]] for r in robots])
            self._high = np.array([[r.v_range[1], r.omega_range[1]] for r in robots])
        self.tau = float(env.tau)
        self._env = env
        self._index = {a: i for i, a in enumerate(env.possible_agents)}
        self.progress = np.zeros(scenario.n_robots)
        self._paths = list(self._base_paths)
        self._targets: dict[int, tuple[float, float]] = {}
        self.paths = PathSet(self._paths)

    def act(self, observations: dict, infos: dict) -> dict[str, np.ndarray]:
        """Inputs ``(2,)`` float64 ``[v m/s, omega rad/s]`` for every live agent."""
        agents = self.live(observations)
        rows, poses, active = self.gather(agents, infos)
        u = self.nominal(rows, poses, active)
        return dict(zip(agents, u, strict=True))

    def live(self, observations: dict) -> list[str]:
        """The agents of ``observations`` that are still live in the env (``env.agents``).

        After a step the env returns observations for the agents that were live
        before it, including those that just finished; they take no action.
        """
        if self.paths is None:
            raise RuntimeError("GoToGoal: act() called before reset()")
        live = set(self._env.agents)
        return [a for a in observations if a in live]

    def gather(
        self, agents: list[str], infos: dict
    ) -> tuple[NDArray[np.intp], NDArray[np.float64], NDArray[np.bool_]]:
        """Robot indices ``(m,)``, exact poses ``(m, 3)`` and active flags ``(m,)``."""
        if self.paths is None:
            raise RuntimeError("GoToGoal: act() called before reset()")
        try:
            rows = np.array([self._index[a] for a in agents], dtype=np.intp)
        except KeyError as err:
            raise ValueError(f"GoToGoal: unknown agent {err.args[0]!r}") from None
        poses = np.array([infos[a]["pose"] for a in agents], dtype=np.float64).reshape(-1, 3)
        active = np.array([bool(infos[a]["active"]) for a in agents], dtype=bool)
        if self._tasks is not None:
            self._follow_tasks(agents, rows, poses, infos)
        return rows, poses, active

    def _follow_tasks(
        self, agents: list[str], rows: NDArray[np.intp], poses: NDArray[np.float64], infos: dict
    ) -> None:
        """Route task robots whose next target moved toward it (see the module docstring)."""
        changed = False
        for a, i, pose in zip(agents, rows.tolist(), poses, strict=True):
            if self._scenario.robots[i].task is None or "task_target" not in infos[a]:
                continue
            tx, ty = (float(v) for v in infos[a]["task_target"])
            if self._targets.get(i) == (tx, ty):
                continue
            self._targets[i] = (tx, ty)
            h = TARGET_HALF
            square = shapely.box(tx - h, ty - h, tx + h, ty + h)
            try:
                path = np.array(self._tasks.route(i, start=pose[:2], goal=square).path)
            except (RealisabilityError, ValueError):
                path = np.array([pose[:2], (tx, ty)], dtype=np.float64)
            self._paths[i] = path
            self.progress[i] = 0.0
            changed = True
        if changed:
            self.paths = PathSet(self._paths)

    def nominal(
        self,
        rows: NDArray[np.intp],
        poses: NDArray[np.float64],
        active: NDArray[np.bool_],
        turn: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        """The pursuit law for robots ``rows`` ``(m,)`` at ``poses`` ``(m, 3)``.

        Args:
            rows: ``(m,)`` robot indices.
            poses: ``(m, 3)`` exact poses.
            active: ``(m,)`` whether each robot has started.
            turn: ``(m,)`` [rad] optional rotation of each robot's direction to the
                carrot (positive: to the left), e.g. a safety filter's keep-right rule.

        Returns:
            ``(m, 2)`` inputs inside each robot's U; inactive robots get zero clipped
            into U. Advances :attr:`progress` of the active robots.
        """
        paths = self.paths
        if paths is None:
            raise RuntimeError("GoToGoal: nominal() called before reset()")
        lo, hi = self._low[rows], self._high[rows]
        u = np.zeros((len(rows), 2))
        live = np.flatnonzero(active)
        if len(live):
            r, p = rows[live], poses[live]
            xy = p[:, :2]
            s = paths.project(r, xy, self.progress[r], self.window)
            self.progress[r] = s
            carrot = paths.point_at(r, s + self.lookahead)
            d = carrot - xy
            rho = np.hypot(d[:, 0], d[:, 1])
            bearing = np.arctan2(d[:, 1], d[:, 0])
            if turn is not None:
                bearing = bearing + turn[live]
            alpha = _wrap(bearing - p[:, 2])
            tau = self.tau
            cos_a = np.maximum(np.cos(alpha), 0.0)
            u[live, 0] = np.minimum(hi[live, 0], rho / tau) * cos_a * cos_a
            u[live, 1] = self.heading_gain * alpha / tau
        return np.minimum(np.maximum(u, lo), hi)


def _wrap(theta: NDArray[np.float64]) -> NDArray[np.float64]:
    return (theta + math.pi) % (2.0 * math.pi) - math.pi


def _positive(name: str, value: object) -> float:
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
    if not ok or not math.isfinite(float(value)) or float(value) <= 0:  # type: ignore[arg-type]
        raise ValueError(f"GoToGoal: {name} must be a positive number, got {value!r}")
    return float(value)  # type: ignore[arg-type]

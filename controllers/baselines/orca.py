"""``ORCAPolicy``: reciprocal collision avoidance (RVO2 via ``pyrvo``), tracked by unicycles.

ORCA (van den Berg, Guy, Lin, Manocha, 2011) gives every agent a holonomic
velocity that avoids collisions with its neighbours for ``time_horizon``
seconds, each agent taking half the responsibility, and with static obstacles
for ``time_horizon_obst`` seconds. This policy runs the RVO2 library (the
``pyrvo`` bindings, extra ``baselines``: ``pip install 'zonoenv[baselines]'``)
once per env step, for all moving robots together, then turns each ORCA
velocity into an input of the robot's box U. Per step:

1. **Agents.** One ORCA agent per live, active robot at its exact pose
   (``infos[agent]["pose"]``), with radius ``radius + margin`` [m], max speed
   ``v_range[1]`` [m/s], neighbour distance the scenario's sensing radius R (so
   an agent reacts to exactly the robots the env reports in
   ``infos[agent]["neighbors"]``: centre distance within R) and current
   velocity ``v_prev (cos theta, sin theta)``, the robot's true velocity (its
   last input ``v`` along its current heading).
2. **Static obstacles** (ORCA polygons, counter-clockwise as RVO2 requires):
   the union of the scenario's obstacles clipped to the workspace (holes,
   clockwise, as negative obstacles); the workspace walls (the bounds
   rectangle listed clockwise: a negative obstacle the agents stay inside);
   and every robot that a live robot senses but that does not move, parked
   after finishing (``neighbor_finished``) or not yet started (its info says
   not ``active``), as the regular octagon circumscribing its disk. ORCA's
   reciprocity assumes the other agent reacts, which such robots do not, so
   they are obstacles, not agents. The simulator is rebuilt when that set
   changes (a few times an episode).
3. **Preferred velocity** along the same route paths :class:`GoToGoal`
   follows (its :class:`~controllers.baselines.gotogoal.PathSet` projection
   and carrot, reused, not copied): towards the carrot ``lookahead`` [m] ahead
   on the path at speed ``min(v_max, rho / tau)``, ``rho`` the distance to it.
4. **Tracking** (the usual heading controller for a unicycle following a
   velocity vector ``w``): with ``err`` the heading error to ``w``'s direction,
   ``omega = heading_gain * err / tau`` (a fraction of the error removed in one
   step) and ``v = |w| max(cos err, 0)`` (the projection of ``w`` on the heading:
   turn on the spot when ``w`` points backwards), both clipped into U.
5. **Keeping to ORCA's lines** (``respect_lines``, default on): the unicycle's
   mean velocity over the step, ``v sinc(omega tau / 2)`` along the chord
   heading ``theta + omega tau / 2``, is usually not ``w`` and may leave ORCA's
   half-planes (RVO2's ``orcaLines``, read back from the library). ``v`` is
   lowered to the largest speed in ``[v_min, v]`` whose mean velocity satisfies
   them all; when none does, by ``infeasible``: the speed violating them least
   (``"least"``, default) or ``v_min`` (``"stop"``). Only the speed changes.

ORCA's guarantee holds for holonomic agents; a unicycle can only move along
(about) its heading, so where every admissible velocity points sideways it
cannot keep to the lines, and contacts remain possible. ``margin`` (default
0.15 m, 1.5 robot radii on the shipped scenarios) widens every robot in ORCA to
absorb part of that tracking error. Measured (``tests/controllers/baselines/
test_orca.py``): no contact on ``crossing`` and
``circle_swap:n=8`` as shipped; with the benchmark's start noise and start-time
jitter a few episodes have one (``"least"``), or robots stop for good where
ORCA itself deadlocks (``"stop"``, no contact). A smaller margin (0.1) has
more contacts on ``circle_swap:n=8``; a larger one more four-way deadlocks on
``crossing`` with start noise alone. Without step 5, or with ``margin=0``,
contacts are frequent.
Robots that have not started get zero (clipped into U).

The simulator keeps one agent per robot for the whole episode (see
:meth:`ORCAPolicy.velocities`): pyrvo's ``clear_agents`` frees the agents but
RVO2's agent k-d tree keeps pointing at them, so agents are never removed.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import Polygon, box
from shapely.geometry.polygon import orient

from controllers.baselines.gotogoal import GoToGoal
from zonoenv.errors import DependencyNotInstalled
from zonoenv.scenario import Scenario

INSTALL_HINT = "pip install 'zonoenv[baselines]'"
OCTAGON = 8  # sides of the polygon that stands for a static robot's disk
LINE_SAMPLES = 41  # speeds tried by ORCAPolicy.line_speed


def import_pyrvo() -> Any:
    """The ``pyrvo`` module, or :class:`DependencyNotInstalled` naming the extra."""
    try:
        import pyrvo
    except ImportError as err:
        raise DependencyNotInstalled(
            "ORCAPolicy needs the 'pyrvo' package (Python bindings of RVO2/ORCA), which "
            f"does not import ({type(err).__name__}: {err}); install it with {INSTALL_HINT}"
        ) from err
    return pyrvo


def obstacle_polygons(scenario: Scenario) -> list[NDArray[np.float64]]:
    """The scenario's static ORCA obstacles: ``(k, 2)`` vertex arrays [m].

    The obstacle union clipped to the workspace, each exterior counter-clockwise
    and each hole clockwise, then the workspace rectangle clockwise (a negative
    obstacle: the agents stay inside it), as RVO2 reads them.
    """
    (x0, x1), (y0, y1) = scenario.bounds
    out: list[NDArray[np.float64]] = []
    union = scenario.obstacle_union
    if not union.is_empty:
        clipped = union.intersection(box(x0, y0, x1, y1))
        for geom in shapely.get_parts(clipped):
            if not isinstance(geom, Polygon) or geom.is_empty or geom.area <= 0:
                continue
            poly = orient(shapely.remove_repeated_points(geom), sign=1.0)
            out.append(np.asarray(poly.exterior.coords[:-1], dtype=np.float64))
            out.extend(np.asarray(r.coords[:-1], dtype=np.float64) for r in poly.interiors)
    out.append(np.array([[x0, y0], [x0, y1], [x1, y1], [x1, y0]], dtype=np.float64))
    return out


def disk_polygon(x: float, y: float, radius: float, sides: int = OCTAGON) -> NDArray[np.float64]:
    """``(sides, 2)`` counter-clockwise vertices of the regular polygon circumscribing a disk."""
    ang = 2.0 * math.pi * np.arange(sides) / sides
    rr = radius / math.cos(math.pi / sides)
    return np.stack([x + rr * np.cos(ang), y + rr * np.sin(ang)], axis=1)


class ORCAPolicy:
    """A :class:`~controllers.base.Policy`: RVO2's ORCA velocities tracked by unicycles.

    Args:
        time_horizon: [s] how far ahead ORCA keeps agents apart (``tau`` in the paper).
        time_horizon_obst: [s] the same for static obstacles.
        margin: [m] added to every robot's radius in ORCA (see the module docstring).
        heading_gain: fraction of the heading error turned in one step (``(0, 1]``).
        lookahead: [m] carrot distance on the route path (as :class:`GoToGoal`).
        window: [m] path projection window (as :class:`GoToGoal`).
        max_neighbors: at most this many neighbours per agent (None: all robots).
        respect_lines: lower the tracked speed to keep to ORCA's lines (step 5).
        infeasible: where no speed along the heading keeps to the lines: ``"least"``
            takes the speed violating them least (ORCA's own rule for an infeasible
            program), ``"stop"`` the lowest speed (``v_min``); see the module docstring for
            what each costs.

    Attributes:
        route: the :class:`GoToGoal` whose route paths and progress give the
            preferred velocities.
        orca_velocity: ``(n, 2)`` [m/s] each robot's last ORCA velocity (NaN before one).
        rebuilds: how many times this episode the simulator was rebuilt.
        infeasible_steps: this episode's robot-steps where no speed kept to the lines.

    Raises:
        DependencyNotInstalled: ``pyrvo`` is missing (``pip install 'zonoenv[baselines]'``).
        ValueError: a parameter out of range.
    """

    def __init__(
        self,
        time_horizon: float = 2.0,
        time_horizon_obst: float = 1.0,
        margin: float = 0.15,
        heading_gain: float = 0.8,
        lookahead: float = 0.35,
        window: float = 0.6,
        max_neighbors: int | None = None,
        respect_lines: bool = True,
        infeasible: str = "least",
    ):
        self._rvo = import_pyrvo()
        self.time_horizon = _positive("time_horizon", time_horizon)
        self.time_horizon_obst = _positive("time_horizon_obst", time_horizon_obst)
        self.margin = _number("margin", margin)
        if self.margin < 0:
            raise ValueError(f"ORCAPolicy: margin must be >= 0, got {margin!r}")
        self.heading_gain = _positive("heading_gain", heading_gain)
        if self.heading_gain > 1.0:
            raise ValueError(f"ORCAPolicy: heading_gain must be in (0, 1], got {heading_gain!r}")
        if max_neighbors is not None and (
            isinstance(max_neighbors, bool)
            or not isinstance(max_neighbors, (int, np.integer))
            or max_neighbors < 1
        ):
            raise ValueError(
                f"ORCAPolicy: max_neighbors must be an integer >= 1 or None, got {max_neighbors!r}"
            )
        self.max_neighbors = max_neighbors
        self.respect_lines = bool(respect_lines)
        if infeasible not in ("least", "stop"):
            raise ValueError(
                f"ORCAPolicy: infeasible must be 'least' or 'stop', got {infeasible!r}"
            )
        self.infeasible = infeasible
        self.route = GoToGoal(lookahead=lookahead, heading_gain=heading_gain, window=window)
        self.orca_velocity = np.zeros((0, 2))
        self.rebuilds = 0
        self.infeasible_steps = 0
        self._scenario: Scenario | None = None
        self._sim: Any = None

    # ------------------------------------------------------------------ Policy

    def reset(self, env: Any, seed: int | None = None) -> None:
        """Build (or reuse) the route paths and static ORCA obstacles of ``env.scenario``."""
        self.route.reset(env, seed)
        scenario = env.scenario
        if self._scenario is None or scenario != self._scenario:
            robots = scenario.robots
            self._low = np.array([[r.v_range[0], r.omega_range[0]] for r in robots])
            self._high = np.array([[r.v_range[1], r.omega_range[1]] for r in robots])
            self._radius = np.array([r.radius for r in robots], dtype=np.float64)
            self._obstacles = obstacle_polygons(scenario)
            self._scenario = scenario
        n = scenario.n_robots
        self.tau = float(env.tau)
        self._neighbor_dist = float(scenario.sensing_radius)
        self._k = max(1, n - 1) if self.max_neighbors is None else int(self.max_neighbors)
        self._index = {a: i for i, a in enumerate(env.possible_agents)}
        self._v_prev = np.zeros(n)
        self.orca_velocity = np.full((n, 2), np.nan)
        self.rebuilds = 0
        self.infeasible_steps = 0
        self._static_key: tuple | None = None
        (x0, x1), (y0, y1) = scenario.bounds
        far = 10.0 * (x1 - x0 + y1 - y0) + 100.0 * self._neighbor_dist
        spacing = 10.0 * self._neighbor_dist + 1.0
        self._away = [(float(x1 + far + spacing * i), float(y1 + far)) for i in range(n)]
        self._sim = None

    def act(self, observations: dict, infos: dict) -> dict[str, np.ndarray]:
        """Inputs ``(2,)`` float64 ``[v m/s, omega rad/s]`` for every live agent."""
        agents = self.route.live(observations)
        rows, poses, active = self.route.gather(agents, infos)
        lo, hi = self._low[rows], self._high[rows]
        u = np.zeros((len(rows), 2))
        mov = np.flatnonzero(active)
        if len(mov):
            r, p = rows[mov], poses[mov]
            self._prepare_sim(agents, infos)
            w = self.velocities(r, p, self.preferred(r, p))
            self.orca_velocity[r] = w
            um = np.minimum(np.maximum(self.track(p, w), lo[mov]), hi[mov])
            if self.respect_lines:
                um[:, 0] = self.line_speed(r, p, um, lo[mov, 0])
            u[mov] = um
        u = np.minimum(np.maximum(u, lo), hi)
        self._v_prev[rows] = u[:, 0]
        return dict(zip(agents, u, strict=True))

    def episode_stats(self) -> dict[str, int]:
        """This episode's simulator rebuilds and robot-steps with no speed keeping to the lines."""
        return {
            "orca_rebuilds": int(self.rebuilds),
            "infeasible_steps": int(self.infeasible_steps),
        }

    # ------------------------------------------------------------------ pieces

    def preferred(self, rows: NDArray[np.intp], poses: NDArray[np.float64]) -> NDArray[np.float64]:
        """``(m, 2)`` [m/s] preferred velocities of robots ``rows`` at ``poses`` ``(m, 3)``.

        Towards the route carrot at ``min(v_max, rho / tau)``; advances the route progress.
        """
        paths = self.route.paths
        if paths is None:
            raise RuntimeError("ORCAPolicy: act() called before reset()")
        xy = poses[:, :2]
        s = paths.project(rows, xy, self.route.progress[rows], self.route.window)
        self.route.progress[rows] = s
        d = paths.point_at(rows, s + self.route.lookahead) - xy
        rho = np.hypot(d[:, 0], d[:, 1])
        speed = np.minimum(self._high[rows, 0], rho / self.tau)
        return d * (speed / np.maximum(rho, 1e-12))[:, None]

    def velocities(
        self, rows: NDArray[np.intp], poses: NDArray[np.float64], pref: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """``(m, 2)`` [m/s] ORCA velocities of the moving robots ``rows`` (one RVO2 step).

        The simulator holds one agent per robot (agent ``i`` is robot ``i``); robots
        that do not move this step are parked far outside the workspace, apart, where
        they are nobody's neighbour. (Agents are never removed: pyrvo's
        ``clear_agents`` leaves RVO2's agent k-d tree pointing at the freed agents.)
        """
        sim = self._sim
        th = poses[:, 2]
        vel = self._v_prev[rows, None] * np.stack([np.cos(th), np.sin(th)], axis=1)
        here = np.zeros(len(self._radius), dtype=bool)
        here[rows] = True
        for i in np.flatnonzero(~here).tolist():
            sim.set_agent_position(i, self._away[i])
            sim.set_agent_velocity(i, (0.0, 0.0))
            sim.set_agent_pref_velocity(i, (0.0, 0.0))
        for q, i in enumerate(rows.tolist()):
            sim.set_agent_position(i, (float(poses[q, 0]), float(poses[q, 1])))
            sim.set_agent_velocity(i, (float(vel[q, 0]), float(vel[q, 1])))
            sim.set_agent_pref_velocity(i, (float(pref[q, 0]), float(pref[q, 1])))
        sim.do_step()
        out = np.empty((len(rows), 2))
        for q, i in enumerate(rows.tolist()):
            v = sim.get_agent_velocity(i)
            out[q] = (v.x, v.y)
        return out

    def track(self, poses: NDArray[np.float64], w: NDArray[np.float64]) -> NDArray[np.float64]:
        """``(m, 2)`` unclipped ``(v, omega)`` following velocity vectors ``w`` ``(m, 2)``."""
        speed = np.hypot(w[:, 0], w[:, 1])
        heading = np.where(speed > 1e-9, np.arctan2(w[:, 1], w[:, 0]), poses[:, 2])
        err = (heading - poses[:, 2] + math.pi) % (2.0 * math.pi) - math.pi
        return np.stack(
            [speed * np.maximum(np.cos(err), 0.0), self.heading_gain * err / self.tau], axis=1
        )

    def orca_lines(self, q: int) -> NDArray[np.float64]:
        """``(k, 2, 2)`` robot ``q``'s ORCA lines of the last step: ``(direction, point)``.

        A velocity ``x`` [m/s] is allowed by a line iff ``det(direction, point - x) <= 0``.
        """
        sim = self._sim
        k = sim.get_agent_num_orca_lines(q)
        return np.array([sim.get_agent_orca_line(q, j) for j in range(k)]).reshape(k, 2, 2)

    def line_speed(
        self,
        rows: NDArray[np.intp],
        poses: NDArray[np.float64],
        u: NDArray[np.float64],
        v_low: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """``(m,)`` speeds in ``[v_low, u[:, 0]]`` whose step keeps to ORCA's lines.

        For robots ``rows`` ``(m,)`` at ``poses`` ``(m, 3)`` with tracked inputs ``u``
        ``(m, 2)`` and speed floors ``v_low`` ``(m,)`` [m/s].

        Over a step with ``(v, omega)`` held, the robot's mean velocity is ``v
        sinc(omega tau / 2)`` along the chord heading ``theta + omega tau / 2``.
        Among :data:`LINE_SAMPLES` speeds from ``v_low`` to the tracked ``v`` the
        largest whose mean velocity satisfies all the agent's ORCA lines is kept;
        if none does, by ``infeasible``: the largest of those violating them least,
        or ``v_low``.
        """
        out = u[:, 0].copy()
        half = 0.5 * u[:, 1] * self.tau
        sinc = np.sinc(half / math.pi)
        chord = np.stack([np.cos(poses[:, 2] + half), np.sin(poses[:, 2] + half)], axis=1)
        frac = np.linspace(1.0, 0.0, LINE_SAMPLES)
        for q in range(len(u)):
            lines = self.orca_lines(int(rows[q]))
            if not len(lines) or out[q] <= v_low[q]:
                continue
            speeds = v_low[q] + frac * (out[q] - v_low[q])  # (S,) largest first
            x = (speeds * sinc[q])[:, None] * chord[q][None]  # (S, 2) mean velocities
            d, p = lines[:, 0], lines[:, 1]  # (k, 2)
            rel = p[None] - x[:, None]  # (S, k, 2)
            viol = (d[None, :, 0] * rel[..., 1] - d[None, :, 1] * rel[..., 0]).max(axis=1)
            self.infeasible_steps += int(viol.min() > 1e-6)
            if viol.min() > 1e-6 and self.infeasible == "stop":
                out[q] = v_low[q]
                continue
            best = max(float(viol.min()), 0.0) + 1e-6
            out[q] = speeds[int(np.argmax(viol <= best))]
        return out

    def static_robots(self, agents: list[str], infos: dict) -> dict[str, tuple[float, float]]:
        """Robots some live agent senses that do not move: name -> centre ``(x, y)`` [m].

        Finished (``neighbor_finished``) or live but not yet ``active``.
        """
        out: dict[str, tuple[float, float]] = {}
        for a in agents:
            info = infos[a]
            names = info["neighbors"]
            if not names:
                continue
            nb = np.asarray(info["neighbor_poses"], dtype=np.float64)
            done = info["neighbor_finished"]
            for k, name in enumerate(names):
                other = infos.get(name)
                still = bool(done[k]) or (other is not None and not bool(other["active"]))
                if still and name not in out:
                    out[name] = (float(nb[k, 0]), float(nb[k, 1]))
        for a in agents:  # a live robot that has not started is still too
            if not bool(infos[a]["active"]):
                pose = infos[a]["pose"]
                out.setdefault(a, (float(pose[0]), float(pose[1])))
        return out

    def _prepare_sim(self, agents: list[str], infos: dict) -> None:
        """(Re)build the RVO2 simulator when the set of static robots changed."""
        static = self.static_robots(agents, infos)
        key = tuple(sorted(static.items()))
        if self._sim is not None and key == self._static_key:
            return
        sim = self._rvo.RVOSimulator()
        sim.set_time_step(self.tau)
        for poly in self._obstacles:
            sim.add_obstacle([(float(x), float(y)) for x, y in poly])
        for name, (x, y) in static.items():
            disk = disk_polygon(x, y, float(self._radius[self._index[name]]))
            sim.add_obstacle([(float(a), float(b)) for a, b in disk])
        sim.process_obstacles()
        for i, r in enumerate(self._radius.tolist()):
            sim.add_agent(
                self._away[i],
                self._neighbor_dist,
                self._k,
                self.time_horizon,
                self.time_horizon_obst,
                float(r + self.margin),
                float(max(self._high[i, 0], 0.0)),
            )
        self._sim, self._static_key = sim, key
        self.rebuilds += 1


def _number(name: str, value: object) -> float:
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
    if not ok or not math.isfinite(float(value)):  # type: ignore[arg-type]
        raise ValueError(f"ORCAPolicy: {name} must be a finite number, got {value!r}")
    return float(value)  # type: ignore[arg-type]


def _positive(name: str, value: object) -> float:
    out = _number(name, value)
    if out <= 0:
        raise ValueError(f"ORCAPolicy: {name} must be a positive number, got {value!r}")
    return out


__all__ = ["INSTALL_HINT", "ORCAPolicy", "disk_polygon", "import_pyrvo", "obstacle_polygons"]

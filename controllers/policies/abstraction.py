"""``AbstractionController``: the paper's distributed REG/DET coordination as one fleet policy.

It sees the world only through what the env returns (observations and infos)
and what the scenario declares, read at :meth:`~AbstractionController.reset`:
robot names and indices from ``env.possible_agents``, radii, start times, and
whether a contact ends a robot. A robot has finished when its info says so
(``reached``, or ``collided`` if contacts end robots); it gets no action.

The policy owns one :class:`~controllers.coordination.agent.CoordinationAgent`
per robot and plays the network: each step it collects every agent's
broadcast and delivers a message only between robots that the env reports
within the sensing radius R of each other (``infos[agent]["neighbors"]``).
Agents decide in priority order, so an agent receives its higher-priority
neighbours' final decisions of this step; nothing else crosses between agents.

Arrival (beyond the paper) is one layer above REG/DET, :mod:`controllers.arrival`:
after every step's decisions it reads the fleet and tells the robots which zones not
to enter (passages in use the other way, goals they may not park in yet), their
priority ranks, and new targets (re-plans around parked robots, refuges, the way
back); deadlocks are found exactly, as cycles of its wait-for graph. Its liveness
argument is ``docs/arrival.md``.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from controllers.abstraction.planner import OfflinePlanner, check_precision
from controllers.abstraction.realisability import diagnose
from controllers.abstraction.refine import Refinement, layer_precision
from controllers.abstraction.regions import avoid_mask
from controllers.abstraction.store import ControllerCache
from controllers.abstraction.workers import Workers
from controllers.arrival.wiring import Arrival
from controllers.coordination.agent import CoordinationAgent
from controllers.coordination.cells import cells_half
from controllers.coordination.decision import RobotState
from controllers.coordination.detection import route_overlaps
from controllers.coordination.messages import EventLog, Message, Neighbour
from controllers.coordination.modes import Mode
from controllers.coordination.preconditions import (
    CappedAgent,
    sensing_problem,
    speed_cap,
    stop_problem,
)
from controllers.coordination.search import FALLBACK_EXPANSIONS, LocalSearch
from controllers.errors import ControllerError
from controllers.policies.offline import OfflineController
from zonoenv.scenario import AbstractionParams


def _check_flag(name: str, value: object) -> None:
    """Raise ControllerError naming the option unless ``value`` is True or False."""
    if not isinstance(value, bool):
        raise ControllerError(f"AbstractionController: {name} must be True or False, got {value!r}")


class AbstractionController:
    """The abstraction-based REG/DET motion coordination controller, as a Policy.

    Args:
        params: abstraction parameters (default: the scenario's ``[abstraction]``).
        cache: controller cache (default: the user cache directory).
        progress: show offline synthesis progress.
        beam: cells kept per depth of the local search.
        strict: raise at :meth:`reset` if eps is too small for the guarantees, the
            sensing radius too small (see :mod:`~controllers.coordination.preconditions`),
            or a robot's task not realisable on either layer of the abstraction (a
            :class:`ControllerError` naming the robot, the reason, the place and the least
            parameter that works, :mod:`~controllers.abstraction.realisability`). With
            False these are only logged: a robot whose task is not realisable gets an
            ``unrealisable`` event with that text and stands still the whole episode
            (its outcome is ``unrealisable``). Robots that cannot stop (``v_range`` or
            ``omega_range`` excluding 0) are refused either way
            (:func:`~controllers.coordination.preconditions.stop_problem`).
        speed_cap: on a map whose sensing radius is too small, cap every robot's forward
            speed so that it suffices (logged as a ``speed_cap`` event) instead of
            raising.
        refinement: the fine layer of the abstraction, used only where the coarse one
            has no winning domain (goals close to walls, narrow doors; see
            :mod:`~controllers.abstraction.refine`); None: none (such maps are refused).
        fallback_expansions: flows per decision the complete fallback search of problem
            (11) may spend when the beam finds nothing (0: no fallback); a count, never
            wall time, so that the same seed drives the same way on any machine
            (:data:`~controllers.coordination.search.FALLBACK_EXPANSIONS`).
        offline: an :class:`OfflineController` whose offline stage to share (e.g. one
            that just drove the same scenario); default: a new one.
        workers: where the offline stage's local controllers are synthesised (see
            :class:`OfflineController`; None: ``ZONOENV_WORKERS``, by default one
            process per core); ignored when ``offline`` is given.

    Attributes:
        log: the :class:`EventLog` of the current episode.
        planner: the offline stage (shared across episodes of one scenario).
    """

    def __init__(
        self,
        params: AbstractionParams | None = None,
        cache: ControllerCache | None = None,
        progress: bool | None = None,
        beam: int = 96,
        strict: bool = True,
        offline: OfflineController | None = None,
        speed_cap: bool = False,
        fallback_expansions: int = FALLBACK_EXPANSIONS,
        refinement: Refinement | None = Refinement(),  # noqa: B008 - frozen, shared
        workers: Workers | int | str | None = None,
    ):
        _check_flag("speed_cap", speed_cap)
        if (
            isinstance(fallback_expansions, bool)
            or not isinstance(fallback_expansions, (int, np.integer))
            or fallback_expansions < 0
        ):
            raise ControllerError(
                "AbstractionController: fallback_expansions must be an integer count of "
                f"flows >= 0, got {fallback_expansions!r}"
            )
        self.speed_cap = speed_cap
        self.fallback_expansions = int(fallback_expansions)
        self._offline = offline or OfflineController(
            params=params, cache=cache, progress=progress, refinement=refinement, workers=workers
        )
        self.beam = beam
        self.strict = strict
        self.log = EventLog()
        self.agents: dict[str, CoordinationAgent] = {}
        self._safe: dict[tuple[str, float], np.ndarray] = {}
        self._arrival = Arrival()

    @property
    def planner(self) -> OfflinePlanner | None:
        """The offline stage of the current scenario."""
        return self._offline.planner

    @property
    def arrival(self):
        """The episode's arrival layer (None before the first reset)."""
        return self._arrival.layer

    def reset(self, env: Any, seed: int | None = None) -> None:
        """Build (or reuse) the offline stage and fresh agents for a new episode."""
        scenario = env.scenario
        cannot_stop = [p for i, r in enumerate(scenario.robots) if (p := stop_problem(i, r))]
        if cannot_stop:
            raise ControllerError("AbstractionController: " + "; ".join(cannot_stop))
        params = self._offline.params or scenario.abstraction or AbstractionParams()
        fine = self._offline.refinement
        problems = [
            f"robot {i}: {p}"
            for i, r in enumerate(scenario.robots)
            for p in check_precision(params, r, scenario.tau)
            + ([] if fine is None else layer_precision(params, r, scenario.tau, fine))
        ]
        if problems and self.strict:
            raise ControllerError(
                "AbstractionController: the precision eps is too small for the guarantees: "
                + "; ".join(problems)
            )
        v_cap, sensing = self._sensing_precondition(scenario)
        planner = self._offline.planner_for(scenario, search=True)
        refused = {i: diagnose(planner, i, e) for i, e in sorted(planner.errors.items())}
        if refused and self.strict:
            raise ControllerError(
                "AbstractionController: not every robot's task is realisable: "
                + "; ".join(str(r) for r in refused.values())
            )
        self._offline.plan_tasks(env)  # robots with LTLf tasks: their first legs
        self.log = EventLog()
        if problems:
            self.log.event(0.0, "-", "warning", detail="; ".join(problems))
        if sensing is not None:
            self.log.event(0.0, "-", "warning", detail=sensing)
        if v_cap < math.inf:
            self.log.event(
                0.0,
                "-",
                "speed_cap",
                detail=f"forward speed capped at {v_cap:.6g} m/s so that sensing_radius "
                f"{scenario.sensing_radius:g} m suffices (see coordination.preconditions)",
                v_cap=v_cap,
            )
        grid = planner.grid
        half = cells_half(params.eps, grid.step)
        overlap = route_overlaps(planner.covering.polygons)
        self.agents = {}
        self._tau = scenario.tau
        # what the env and the scenario declare, read once: robot indices and radii by
        # name, and whether a contact ends a robot (then its info says ``collided``)
        self._radius = {
            name: scenario.robots[i].radius for i, name in enumerate(env.possible_agents)
        }
        self._contact_ends = bool(getattr(env, "terminate_on_collision", True))
        # the env may jitter start times at reset: each robot knows its own
        start_times = np.asarray(
            getattr(env, "start_times", [r.start_time for r in scenario.robots]), dtype=float
        )
        safe_masks: dict[float, np.ndarray] = {}
        for i, name in enumerate(env.possible_agents):
            r = scenario.robots[i]
            margin = planner.margin(i)
            key = (scenario.fingerprint(), margin)  # one mask per map and robot margin
            safe = self._safe.get(key)
            if safe is None:
                if len(self._safe) > 8:
                    self._safe.clear()
                safe = self._safe[key] = ~avoid_mask(
                    grid, scenario.obstacle_union, scenario.workspace, margin
                )
            safe_masks[margin] = safe
            plan = self._offline.plans[i]
            if plan is None:  # not realisable (strict=False): the robot stands still
                self.log.event(0.0, name, "unrealisable", detail=str(refused[i]))
                continue
            inputs = planner.posts_for(i).u
            if v_cap < math.inf:
                inputs = inputs[np.abs(inputs[:, 0]) <= v_cap]
                if not np.any(inputs[:, 0] != 0):
                    raise ControllerError(
                        f"AbstractionController: speed_cap: no input of robot {i} moves at "
                        f"|v| <= {v_cap:.6g} m/s (the cap that sensing_radius "
                        f"{scenario.sensing_radius:g} m needs); refine the input grid"
                    )
            stats = {"REG": [], "DET": [], "FALLBACK": []}
            self.log.decision_seconds[name] = stats
            search = LocalSearch(
                plan=plan,
                grid=grid,
                safe=safe,
                inputs=inputs,
                tau=scenario.tau,
                horizon=params.horizon,
                half=half,
                beam=self.beam,
                fallback_expansions=self.fallback_expansions,
                fallback_seconds=stats["FALLBACK"],  # log.timing("FALLBACK")
            )
            if i in planner.refined:  # a fine stage may hold it inside the coarse margin
                search.slow = self._slow_search(env, planner, i, search)
            capped = v_cap < math.inf
            self.agents[name] = (CappedAgent if capped else CoordinationAgent)(
                name=name,
                index=i,
                plan=plan,
                search=search,
                horizon=params.horizon,
                tau=scenario.tau,
                half=half,
                radius=r.radius,
                start_step=math.ceil(float(start_times[i]) / scenario.tau - 1e-9),
                route_overlap=overlap,
                v_max=min(max(abs(r.v_range[0]), abs(r.v_range[1])), v_cap),
                w_max=max(abs(r.omega_range[0]), abs(r.omega_range[1])),
                **({"v_cap": v_cap} if capped else {}),
            )
        tasks = self._offline.tasks
        for i in [] if tasks is None else tasks.robots:
            leg = tasks.current.get(i)
            name = env.possible_agents[i]
            if leg is not None and name in self.agents:
                self.agents[name].search.use_safe(leg.safe)
        self._arrival.reset(planner, self.agents, safe_masks, self.log)
        self._step = 0

    def _slow_search(self, env, planner, i: int, search: LocalSearch) -> LocalSearch | None:
        """The fine layer's local search for robot ``i`` (its inputs with ``|v| <= v_f``,
        safe cells ``radius + eps_f`` clear; see ``LocalSearch.slow``), None if no such
        input moves."""
        scenario = env.scenario
        inputs = search.inputs[np.abs(search.inputs[:, 0]) <= planner.fine.refinement.speed]
        if not np.any(inputs[:, 0] != 0):
            return None
        margin = planner.margin(i, fine=True)
        key = (scenario.fingerprint(), margin)
        if key not in self._safe:
            self._safe[key] = ~avoid_mask(
                planner.grid, scenario.obstacle_union, scenario.workspace, margin
            )
        return LocalSearch(
            plan=search.plan,
            grid=search.grid,
            safe=self._safe[key],
            inputs=inputs,
            tau=search.tau,
            horizon=search.horizon,
            half=search.half,
            beam=search.beam,
            fallback_expansions=search.fallback_expansions,
            fallback_seconds=search.fallback_seconds,
            exact_values=True,
        )

    def _sensing_precondition(self, scenario) -> tuple[float, str | None]:
        """Condition (P) of :mod:`~controllers.coordination.preconditions` on this map:
        ``(v_cap, warning)``; ``v_cap`` is ``inf`` unless the speed cap is needed and on.

        Raises:
            ControllerError: (P) fails and neither ``speed_cap`` nor ``strict=False``
                allows the map, or no positive speed cap helps.
        """
        problem = sensing_problem(scenario.robots, scenario.tau, scenario.sensing_radius)
        if problem is None:
            return math.inf, None
        if self.speed_cap:
            cap = speed_cap(scenario.robots, scenario.tau, scenario.sensing_radius)
            if cap is None:
                raise ControllerError(
                    f"AbstractionController: {problem}; no speed cap helps either: two "
                    "robots' radii alone reach the sensing radius"
                )
            return cap, None
        if self.strict:
            raise ControllerError(f"AbstractionController: {problem}")
        return math.inf, problem

    def act(self, observations: dict, infos: dict) -> dict[str, np.ndarray]:
        """One control period of the whole fleet (see the module docstring)."""
        alive = {a for a in observations if not self._finished(infos.get(a, {}))}
        live = [a for a in observations if a in self.agents and a in alive]
        idle = {a: np.zeros(2) for a in observations if a in alive and a not in self.agents}
        if not live:
            return idle
        step = self._step
        now = float(infos[live[0]].get("time", step * self._tau))
        self._task_legs(live, infos, now)
        first: dict[str, Message] = {}
        spent: dict[str, float] = {}
        states: dict[str, RobotState] = {}
        for a in live:
            t0 = time.perf_counter()
            pose = np.asarray(infos[a]["pose"])
            states[a] = RobotState(pose, step, now, infos[a].get("active"))
            self.agents[a].intend(states[a])
            if infos[a].get("neighbors"):  # only robots within R of someone are heard
                first[a] = self.agents[a].message(final=False)
            spent[a] = time.perf_counter() - t0
        order = sorted(live, key=lambda a: self.agents[a].priority)
        final: dict[str, Message] = {}
        actions: dict[str, np.ndarray] = {}
        modes: dict[str, str] = {}
        for a in order:
            agent = self.agents[a]
            info = infos[a]
            neighbours = []
            poses = np.asarray(info.get("neighbor_poses", np.zeros((0, 3))))
            for k, b in enumerate(info.get("neighbors", ())):
                if b in first:
                    msg = final.get(b, first[b])
                    nb_agent = self.agents[b]
                    neighbours.append(
                        Neighbour(b, msg, poses[k], nb_agent.radius, higher=b in final)
                    )
                else:  # no longer acts: a static obstacle, sensed
                    neighbours.append(Neighbour(b, None, poses[k], self._radius[b], higher=True))
            t0 = time.perf_counter()
            decision = agent.decide(states[a], agent.prediction, neighbours)
            agent.commit(decision)
            for ev in decision.events:
                self.log.event(now, a, ev.kind, ev.neighbour, **ev.detail)
            u = decision.action
            if a in first:
                final[a] = agent.message(final=True)
            spent[a] += time.perf_counter() - t0
            bucket = self.log.decision_seconds.setdefault(a, {"REG": [], "DET": []})
            bucket["DET" if agent.searched else "REG"].append(spent[a])
            actions[a] = u
            modes[a] = agent.mode.value  # the log keeps the names as plain text
        self._arrival.step(step, now, live, self.agents, infos, self._radius)
        modes.update({a: Mode.NOPLAN.value for a in idle})
        self.log.modes.append(modes)
        self.log.times.append(now)
        self._step += 1
        actions.update(idle)
        return actions

    def _task_legs(self, live: list[str], infos: dict, now: float) -> None:
        """Robots with LTLf tasks whose automaton moved on take their next leg: its plan
        and its safe cells (:mod:`controllers.tasks.driver`), swapped in here only."""
        tasks = self._offline.tasks
        if tasks is None:
            return
        for a in live:
            i = self.agents[a].index
            if i not in tasks.legs or "task_state" not in infos[a]:
                continue
            pose = np.asarray(infos[a]["pose"], dtype=np.float64)
            nxt = tasks.update(i, int(infos[a]["task_state"]), pose)
            if nxt is None:  # a plan home from the arrival layer: back to the current leg
                nxt = tasks.reclaim(i, self.agents[a].plan, pose)
            if nxt is not None:
                self.agents[a].replace_plan(nxt.plan, pose)
                self.agents[a].search.use_safe(nxt.safe)
                self.log.event(now, a, "task_leg", detail=f"state {nxt.leg.q_from}")

    def _finished(self, info: dict) -> bool:
        """Whether the env's info says the robot no longer acts (it left ``env.agents``)."""
        return bool(info.get("reached")) or (self._contact_ends and bool(info.get("collided")))

    def outcomes(self, final_infos: dict[str, dict]) -> dict[str, str]:
        """How each robot's episode ended: ``reached``, ``collided``, ``unrealisable``
        (no admissible route or plan), ``deadlocked`` (in a deadlock of the arrival
        layer's wait-for graph at the end), or ``timeout``.

        Args:
            final_infos: per agent, the last info the env gave (``run_episode``'s ``final``).
        """
        out = {}
        stuck = self._arrival.layer.deadlocked if self._arrival.layer is not None else ()
        for name, info in final_infos.items():
            if info.get("reached"):
                out[name] = "reached"
            elif info.get("collided"):
                out[name] = "collided"
            elif name not in self.agents:
                out[name] = "unrealisable"
            elif name in stuck:
                out[name] = "deadlocked"
            else:
                out[name] = "timeout"
        return out

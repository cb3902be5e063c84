"""``OfflineController``: every robot follows its offline controller and ignores the others.

This is the paper's dotted curves of Fig. 1 (b): each robot's route and chained
local reach-avoid controllers (:mod:`controllers.abstraction.planner`) drive it
to its goal without obstacle contact, and robots whose routes cross collide,
which the online half (``AbstractionController``) fixes.
"""

from __future__ import annotations

import threading
from typing import Any

import numpy as np

from controllers.abstraction.planner import OfflinePlanner, RobotPlan
from controllers.abstraction.refine import Refinement
from controllers.abstraction.store import ControllerCache
from controllers.abstraction.workers import Workers
from controllers.errors import ControllerError
from controllers.tasks.driver import TaskDriver, planning_scenario
from zonoenv.scenario import AbstractionParams, Scenario


class OfflineController:
    """A :class:`~controllers.base.Policy` driving every robot by its offline controller.

    Args:
        params: abstraction parameters (default: the scenario's ``[abstraction]`` table).
        cache: controller cache (default: the user cache directory).
        progress: show synthesis progress (None: follow ``ZONOENV_PROGRESS``).
        strict: raise if a robot's task is not realisable; by default such a
            robot stands still and is reported in :attr:`unplanned`.
        refinement: the fine layer the planner uses where the coarse one fails
            (:mod:`controllers.abstraction.refine`; None: none).
        workers: where the local controllers are synthesised
            (:class:`~controllers.abstraction.workers.Workers`, a number of worker
            processes, ``"ray"`` or ``"ray:ADDRESS"``; None: ``ZONOENV_WORKERS``, by
            default one process per core). The controllers are the same wherever
            they are solved.

    Robots with LTLf tasks follow one leg after another (:mod:`controllers.tasks`).

    Attributes:
        planner: the offline stage of the current scenario (built at ``reset``;
            reused while the scenario does not change).
        tasks: the task robots' legs (None when no robot has a task).
        plans: one :class:`RobotPlan` per robot.
        off_plan: per robot, the number of steps it spent outside every
            remaining winning domain (it then stands still).
    """

    def __init__(
        self,
        params: AbstractionParams | None = None,
        cache: ControllerCache | None = None,
        progress: bool | None = None,
        strict: bool = False,
        refinement: Refinement | None = Refinement(),  # noqa: B008 - frozen, shared
        workers: Workers | int | str | None = None,
    ):
        if refinement is not None and not isinstance(refinement, Refinement):
            raise ControllerError(
                f"OfflineController: refinement must be a Refinement or None, got {refinement!r}"
            )
        self.refinement = refinement
        self.workers = None if workers is None else Workers.of(workers)
        self.params = params
        self.strict = strict
        self.cache = cache
        self.progress = progress
        self.planner: OfflinePlanner | None = None
        self.plans: list[RobotPlan] = []
        self.tasks: TaskDriver | None = None
        self._key: tuple | None = None
        self._env: Any = None
        self._names: list[str] = []
        self._index: dict[str, int] = {}
        self._stage: list[int] = []
        self.off_plan: list[int] = []

    def planner_for(self, scenario: Scenario, search: bool = False) -> OfflinePlanner:
        """The offline stage for ``scenario`` (cached across episodes of the same scenario).

        While a new one is built, a thread compiles (or loads from numba's disk cache)
        the kernels of the first steps, most needed first: solving here, the
        synthesis kernels (while the covering and the graph are built; a synthesis
        that comes sooner waits for what it needs); then the refined controller's
        input choice, which the first action needs (with workers, the workers compile
        the synthesis kernels and this thread starts here); then, with ``search``, the
        local search's expansion, which only a robot's first local search needs. This
        returns once the input choice is compiled: the search's kernels compile from
        then on, beside the first steps (a call of one of them before that waits for
        it, under numba's lock), so the first action does not wait for them (cold
        start, issue 21). What is computed is the same either way.
        """
        key = (scenario.fingerprint(), self.params, self.refinement)
        if self.planner is None or key != self._key:
            serial = scenario.n_robots <= 1 or Workers.of(self.workers).serial
            choice, planned = threading.Event(), threading.Event()
            warm = threading.Thread(
                target=compile_kernels,
                args=(search, serial, choice, planned),
                name="zonoenv-compile",
                daemon=True,
            )
            warm.start()
            try:
                planning = scenario
                if scenario.has_tasks:  # the planner's map: a task robot's goal where it ends
                    if self.params is not None and scenario.abstraction != self.params:
                        scenario = scenario.replace(abstraction=self.params)
                    planning = planning_scenario(scenario)
                self.planner = OfflinePlanner(
                    planning,
                    params=self.params,
                    cache=self.cache,
                    progress=self.progress,
                    refinement=self.refinement,
                    workers=self.workers,
                )
                self.tasks = TaskDriver(self.planner, scenario) if scenario.has_tasks else None
                skip = self.tasks.robots if self.tasks is not None else ()
                self.plans = self.planner.plan_all(strict=self.strict, skip=skip)
                self._key = key
            finally:
                planned.set()
                choice.wait()
        return self.planner

    def plan_tasks(self, env: Any) -> None:
        """The first leg of every task robot from this episode's start poses (into
        :attr:`plans`; see :mod:`controllers.tasks.driver`)."""
        if self.tasks is not None:
            for i, plan in self.tasks.plan_all(np.asarray(env.poses)).items():
                self.plans[i] = plan

    @property
    def unplanned(self) -> dict[int, str]:
        """Robots whose task is not realisable (they stand still), with the reason."""
        errors = getattr(self.planner, "errors", {}) if self.planner is not None else {}
        return {i: str(e) for i, e in errors.items()}

    def reset(self, env: Any, seed: int | None = None) -> None:
        """Build (or reuse) the offline controllers of ``env.scenario``."""
        self.planner_for(env.scenario)
        self.plan_tasks(env)
        self._env = env
        self._names = list(env.possible_agents)
        self._index = {a: i for i, a in enumerate(self._names)}
        self._stage = [0] * len(self._names)
        self.off_plan = [0] * len(self._names)

    def act(self, observations: dict, infos: dict) -> dict[str, np.ndarray]:
        """Offline inputs for every live agent (zero for inactive or off-plan robots)."""
        actions = {}
        alive = set(getattr(self._env, "agents", observations))
        for agent in observations:
            if agent not in alive:
                continue  # terminated at the last step: no action
            i = self._index[agent]
            info = infos[agent]
            u = None
            if self.tasks is not None and i in self.tasks.legs:  # a task: its next leg
                nxt = self.tasks.update(i, int(info["task_state"]), np.asarray(info["pose"]))
                if nxt is not None:
                    self.plans[i], self._stage[i] = nxt.plan, 0
            if info.get("active", True):
                plan = self.plans[i]
                if plan is None:
                    actions[agent] = np.zeros(2)
                    continue
                u, self._stage[i] = plan.control(info["pose"], self._stage[i])
                if u is None:
                    self.off_plan[i] += 1
            actions[agent] = np.zeros(2) if u is None else np.asarray(u, dtype=np.float64)
        return actions


def compile_kernels(
    search: bool = False,
    synthesis: bool = False,
    choice: threading.Event | None = None,
    planned: threading.Event | None = None,
) -> None:
    """Compile (or load) numba kernels, each once per process: with ``synthesis`` the
    synthesis kernels first, then the refined controller's input choice, then (with
    ``search``, once ``planned`` is set) the local search's; ``choice`` is set once the
    input choice's are compiled (or failed to: its first call then compiles it). The
    search's wait for the offline stage, so as not to take a core from its syntheses
    (on a loaded machine, or with workers on every core) for what no action needs yet."""
    try:
        if synthesis:
            from controllers.abstraction.synthesis import compile_synthesis

            compile_synthesis()
        from controllers.abstraction.choice import warm_up

        warm_up()
    finally:
        if choice is not None:
            choice.set()
    if search:
        if planned is not None:
            planned.wait()
        from controllers.coordination.expand import warm_up as warm_search

        warm_search()
    if planned is not None:
        planned.wait()
    from controllers.arrival.parking import warm_up as warm_parking

    warm_parking()  # the parking check's import, beside the first steps

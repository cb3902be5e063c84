"""The paper's offline stage: local abstractions and reach-avoid controllers along each route.

For every robot (Section III-D, eqs. (7)-(8)):

1. the covering (Alg. 1) and the route graph (Alg. 2, Lemma 1) give the route
   ``Z_1 ... Z_n`` and its overlaps;
2. every route cell ``Z_k`` gets a local symbolic model on a window of ONE
   common grid over the whole workspace (same eta, tau, inputs for every robot
   and cell, so that all robots share one abstract workspace): the state space
   ``A(Z_k x Gamma, lambda)`` is the cells whose centre lies in ``Z_k``; the
   avoid set is every cell touching an obstacle or the boundary grown by the
   robot's radius plus eps (OUTER);
3. the reach-avoid target of ``Z_k`` is the exit overlap ``Z_k ∩ Z_{k+1}``
   (INNER), intersected with the winning domain of ``Z_{k+1}``'s controller,
   and the last cell's target is the goal region (INNER): the controllers are
   synthesised backward from the goal, so that reaching a target always lands
   in the next controller's domain (the chaining is sound by construction);
4. the cost is the minimal worst-case number of steps (eq. (8) with time as J).

The robot's start must lie in the first cell's winning domain (checked, with
a :class:`~controllers.errors.RealisabilityError` naming the robot and cell).

Where the coarse abstraction cannot win (a goal close to a wall, a door narrower
than the coarse margins leave, a start near an obstacle), the planner routes
again on the graph at the fine layer's clearance and solves each cell on the
coarse layer first and on the fine one (:mod:`.refine`) only where the coarse
one has no winning domain: the multi-layered, lazy refinement of Mascot. It is
tried only after every coarse attempt failed, so maps the coarse layer solves
are driven exactly as without it.

The local controllers (either layer, cached by their producer's hash in memory
and on disk) are built by :mod:`.stages`; plans are keyed by the request that
determines them (:class:`PlanKey`). The precision conditions the guarantees rely
on are in :mod:`.precision` (and :func:`.refine.layer_precision`); a plan's data
(:class:`RobotPlan`, :class:`Stage`, :class:`PlanKey`) in :mod:`.plan`; the last
resorts of :meth:`OfflinePlanner.plan` (a start cell put first, the fine layer) in
:mod:`.last_resorts`.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from controllers.abstraction.covering import Covering, cover_scenario
from controllers.abstraction.graph import Route, RouteGraph
from controllers.abstraction.grid import UniformGrid, state_grid
from controllers.abstraction.last_resorts import plan_prefixed, plan_refined
from controllers.abstraction.lru import ByteLRU
from controllers.abstraction.plan import PlanKey, RobotPlan, Stage
from controllers.abstraction.posts import UnicyclePosts
from controllers.abstraction.precision import check_precision
from controllers.abstraction.refine import FineLayer, Refinement, fine_layer
from controllers.abstraction.stages import StageBuilder, controller_bytes
from controllers.abstraction.stages import empty as _empty
from controllers.abstraction.store import ControllerCache
from controllers.abstraction.turns import Turns, plan_fleet
from controllers.abstraction.workers import Workers, pool_for
from controllers.errors import ControllerError, RealisabilityError
from controllers.progress import Progress
from zonoenv.scenario import AbstractionParams, Scenario

# [bytes] budgets of the in-memory caches of local controllers and of re-routed plans
# (least recently used first out; the scenario's own plans are never dropped)
STAGE_CACHE_BYTES = 256 * 2**20
PLAN_CACHE_BYTES = 256 * 2**20
FAILED_PLANS = 4096
"""How many failed :meth:`OfflinePlanner.plan` calls are remembered (least recently
used first out): the same arguments fail the same way (the graph and the syntheses are
deterministic), and a robot sheltering with no way home asks again every step."""

MAX_REROUTES = 3
"""How many times :meth:`OfflinePlanner.plan` routes again when a local controller fails.

A route can pass Lemma 1 and still fail at synthesis (an empty winning domain, or a
start outside the first one: targets are rounded inward, obstacles outward). Each
retry excludes the failing cell (and maybe its successor, whose small domain may be
the cause) and asks the graph for the next route; after ``1 + MAX_REROUTES`` routes
the last error is raised. Each retry costs up to a route's worth of syntheses."""


@dataclass(eq=False)
class OfflinePlanner:
    """Everything of the offline stage for one scenario: covering, graph, common grid, plans.

    Args:
        scenario: the scenario.
        params: abstraction parameters (default: the scenario's ``[abstraction]``
            table, or :class:`AbstractionParams` defaults).
        cache: controller cache (default: the user cache directory).
        progress: show progress (None: follow ``ZONOENV_PROGRESS``).
        refinement: the fine layer tried where the coarse one fails (None: none).
        workers: where :meth:`plan_all` solves the local problems
            (:class:`~controllers.abstraction.workers.Workers`, a number of worker
            processes, or a string such as ``"ray"``; None: ``ZONOENV_WORKERS``, by
            default one worker process per core). The plans are the same bit for bit
            wherever they are solved.

    Attributes:
        errors: after :meth:`plan_all` with ``strict=False``, the error of each robot
            whose task is not realisable (empty before).
        fine: the fine layer (None without refinement).
        refined: robots whose scenario plan needed the fine layer; their re-plans
            from other poses may use it too (others' never do: a fine synthesis takes
            seconds, too long for a decision online).
    """

    scenario: Scenario
    params: AbstractionParams | None = None
    cache: ControllerCache | None = None
    progress: bool | None = None
    refinement: Refinement | None = field(default_factory=Refinement)
    workers: Workers | int | str | None = None
    covering: Covering = field(init=False)
    graph: RouteGraph = field(init=False)
    grid: UniformGrid = field(init=False)
    fine: FineLayer | None = field(init=False)
    errors: dict[int, RealisabilityError] = field(default_factory=dict, init=False)
    refined: set[int] = field(default_factory=set, init=False)
    _builder: StageBuilder = field(init=False, repr=False)
    _fine_graph: RouteGraph | None = field(default=None, init=False, repr=False)
    _plans: ByteLRU[RobotPlan] = field(  # keyed by PlanKey
        default_factory=lambda: ByteLRU(PLAN_CACHE_BYTES), init=False, repr=False
    )
    _failed: OrderedDict[PlanKey, RealisabilityError] = field(
        default_factory=OrderedDict, init=False, repr=False
    )

    def __post_init__(self) -> None:
        if self.params is None:
            self.params = self.scenario.abstraction or AbstractionParams()
        if self.cache is None:
            self.cache = ControllerCache()
        self.workers = Workers.of(self.workers)
        p = self.params
        (x0, x1), (y0, y1) = self.scenario.bounds
        self.grid = state_grid(
            (x0, y0, -math.pi), (x1, y1, math.pi), p.state_eta, periodic_theta=True
        )
        tau = self.scenario.tau
        self.fine = None if self.refinement is None else fine_layer(self.grid, self.refinement, tau)
        self._builder = StageBuilder(
            self.scenario, p, self.grid, None, self.cache, self.fine, stages=_stage_cache()
        )
        self._builder.check_memory()
        scenario = self.scenario
        if scenario.abstraction != p:
            scenario = scenario.replace(abstraction=p)
        self.covering = self._builder.covering = cover_scenario(scenario)
        self._builder.check_memory()
        self.graph = RouteGraph(scenario, self.covering, min_width=self._min_width(p.state_eta))

    def _min_width(self, eta_xy: tuple[float, ...]) -> float:
        """Narrowest overlap [m] the routes may use as a target, for grid steps ``eta_xy``.

        Targets are rounded inward and must hold a post, which spans at least two
        cells in x and y, so three grid steps are asked for; but neighbouring
        cells overlap only by ``eps * |g|`` after the expansion (6), so never
        more than three quarters of the narrowest overlap (and never less than
        the graph's default of two grid steps).
        """
        eta = max(eta_xy[0], eta_xy[1])
        side = min(float(np.linalg.norm(g, axis=0).min()) for g in self.covering.generators)
        return float(np.clip(0.75 * self.params.eps * side, 2 * eta, 3 * eta))

    @property
    def _stages(self) -> ByteLRU[Stage]:
        """The in-memory cache of local controllers (both layers)."""
        return self._builder.stages

    @property
    def fine_graph(self) -> RouteGraph:
        """Alg. 2's graph at the fine layer's clearance (radius + eps_f), built on first use.

        Raises:
            ControllerError: the planner has no fine layer.
        """
        if self.fine is None:
            raise ControllerError("OfflinePlanner: no fine layer (refinement=None)")
        if self._fine_graph is None:
            clearance = {i: self.margin(i, fine=True) for i in range(self.scenario.n_robots)}
            self._fine_graph = RouteGraph(
                self.graph.scenario,
                self.covering,
                clearance,
                min_width=self._min_width(self.fine.grid.step),
            )
        return self._fine_graph

    # -- building blocks ------------------------------------------------------------------

    def margin(self, robot: int, fine: bool = False) -> float:
        """Obstacle growth [m] for robot ``robot``: its radius plus eps (``eps_f`` if ``fine``)."""
        return self._builder.margin(robot, fine)

    def posts_for(self, robot: int, fine: bool = False) -> UnicyclePosts | None:
        """The layer's posts for the robot's input set (shared by robots with equal U)."""
        return self._builder.posts_for(robot, fine)

    def window(self, cell: int, fine: bool = False) -> tuple[UniformGrid, tuple[int, int]]:
        """The layer's window over a cell's bounding box: ``(grid, (i0, j0))``."""
        return self._builder.window(cell, fine)

    # -- plans ----------------------------------------------------------------------------

    def plan(
        self,
        robot: int,
        exclude: Iterable[int] = (),
        start: ArrayLike | None = None,
        obstacles: Iterable[tuple[float, float, float]] = (),
    ) -> RobotPlan:
        """The offline controller of robot ``robot``.

        Args:
            robot: robot index.
            exclude: covering cells the route must not use (re-routing).
            start: ``(3,)`` pose to start from instead of the scenario's start.
            obstacles: extra square obstacles ``(x, y, half-width)`` [m] the local
                controllers avoid besides the map's (robots parked for good, seen
                online; grown by radius + eps like every obstacle).

        Raises:
            RealisabilityError: no admissible route, an empty local winning domain,
                or a start outside the first controller's winning domain. A call that
                failed before raises its error again at once (see ``FAILED_PLANS``).
        """
        key = PlanKey.of(robot, exclude, start, obstacles)
        cached = self._plans.get(key)
        if cached is not None:
            return cached
        failed = self._failed.get(key)
        if failed is not None:
            self._failed.move_to_end(key)
            raise failed.with_traceback(None)  # (no traceback piling up on the one object)
        try:
            plan = self._plan_new(key, robot, start)
        except RealisabilityError as coarse:
            plan, err = None if start is None else plan_prefixed(self, key, robot, start), coarse
            if plan is None and self.fine is not None and (start is None or robot in self.refined):
                try:  # the fine layer, where the coarse one fails (see the module docstring)
                    plan = self._plan_new(key, robot, start, refine=True)
                    if start is None:
                        self.refined.add(robot)
                except RealisabilityError as fine:
                    err = fine
            if plan is None:
                self._failed[key] = err
                if len(self._failed) > FAILED_PLANS:
                    self._failed.popitem(last=False)
                raise err from None
        # the scenario's own plans are kept for good; re-routes are forgotten least
        # recently used first (the cache is bounded by size, see PLAN_CACHE_BYTES)
        nbytes = sum(controller_bytes(st.controller) for st in plan.stages)
        self._plans.put(key, plan, nbytes, pinned=not key.exclude and start is None)
        return plan

    def _plan_new(
        self, key: PlanKey, robot: int, start: ArrayLike | None, refine: bool = False
    ) -> RobotPlan:
        """:meth:`plan` without its caches: route, synthesise, route again on failure
        (with ``refine``: on the fine graph, cells refined where needed)."""
        pose = np.asarray(
            self.scenario.robots[robot].start if start is None else start, dtype=np.float64
        )
        obstacles = key.obstacles
        graph = self.fine_graph if refine else self.graph
        plan = None
        avoid = set(key.exclude)
        for attempt in range(MAX_REROUTES + 1):
            route = graph.route(
                robot, exclude=sorted(avoid), start=None if start is None else pose[:2]
            )
            try:
                if refine:
                    plan = plan_refined(self, robot, route, pose, obstacles)
                else:
                    plan = self.plan_route(robot, route, pose, obstacles=obstacles)
                break
            except RealisabilityError as err:
                # A cell whose local controller fails (empty winning domain, or a
                # start it cannot win from): try the next route without it.
                if err.cell is None or err.cell in avoid or attempt == MAX_REROUTES:
                    raise
                k = route.cells.index(err.cell)
                if obstacles and k == 0 and start is not None and len(route.cells) > 1:
                    # around extra obstacles the start cell's exit is what fails (one
                    # may lie in the overlap): keep the start cell, try another next cell
                    avoid.add(route.cells[1])
                    continue
                avoid.add(err.cell)
                if k + 2 < len(route.cells) and route.cells[k + 1] not in route.cells[: k + 1]:
                    # an empty domain may come from the next cell's small winning domain;
                    # never the last cell, though: it holds the goal, and without it there
                    # may be no route at all (around a robot parked next to the goal, the
                    # cell before it failed and another way into the goal's cell won)
                    avoid.add(route.cells[k + 1])
        return plan

    def plan_route(
        self,
        robot: int,
        route: Route,
        pose: NDArray[np.float64],
        check_start: bool = True,
        obstacles: tuple[tuple[float, float, float], ...] = (),
        refine: bool = False,
        fine: frozenset[int] = frozenset(),
        extra: Any = None,
    ) -> RobotPlan:
        """The local controllers along ``route``, synthesised backward from its goal.

        Args:
            robot: robot index.
            route: a route of this planner's covering (of any scenario on the same map
                and robots, e.g. one whose goal was moved to a refuge).
            pose: ``(3,)`` the pose the plan starts from.
            check_start: raise if ``pose`` lies outside every stage's winning domain.
            obstacles: extra squares ``(x, y, half-width)`` [m], as in :meth:`plan`.
            refine: a cell whose coarse controller has no winning domain (or, for the
                first, does not win from ``pose``) is solved on the fine layer.
            fine: cells solved on the fine layer at once.
            extra: more obstacles as one shapely geometry (grown like every obstacle; a
                task's regions to keep out of, :mod:`controllers.tasks`).

        Raises:
            RealisabilityError: an empty local winning domain (naming its cell), or a
                start outside the winning domains.
        """
        union = None
        more = [] if extra is None or extra.is_empty else [extra]
        if obstacles or more:
            squares = [shapely.box(x - h, y - h, x + h, y + h) for x, y, h in obstacles]
            union = shapely.union_all([self.scenario.obstacle_union, *squares, *more])
        refine = refine and self.fine is not None
        stages = self._builder.chain(robot, route, union, refine, fine)
        plan = RobotPlan(robot=robot, route=route, stages=stages, grid=self.grid)
        if check_start and plan.stage_of(pose, 0, lookahead=len(stages)) is None:
            if refine and stages[0].layer == 0:  # the start may need the fine layer
                first = self._builder.stage(
                    robot, route.cells[0], route.exits[0], (stages[1:] or [None])[0], union, True
                )
                if not _empty(first):
                    stages[0] = first
                    plan = RobotPlan(robot=robot, route=route, stages=stages, grid=self.grid)
            if plan.stage_of(pose, 0, lookahead=len(stages)) is None:
                margin = f"radius + eps = {self.margin(robot):.3g} m"
                if refine:
                    margin += (
                        f", on the fine layer radius + eps_f = {self.margin(robot, True):.3g} m"
                    )
                raise RealisabilityError(
                    robot,
                    route.cells[0],
                    f"the start pose {tuple(np.round(pose, 4))} is outside the winning domain "
                    f"of the first cell's controller (too close to an obstacle or the boundary "
                    f"for {margin}?)",
                )
        return plan

    def plan_all(self, strict: bool = True, skip: Iterable[int] = ()) -> list[RobotPlan | None]:
        """Plans of every robot, with a progress line per robot.

        With more than one worker (:attr:`workers`) the robots are planned at once,
        their local syntheses in the workers (:func:`~.turns.plan_fleet`); the plans,
        the errors and the error raised are those of the serial run, bit for bit.

        Args:
            strict: raise the first :class:`RealisabilityError` (in robot order); with
                ``False`` a robot whose task is not realisable gets ``None`` and its
                error is kept in :attr:`errors`.
            skip: robots planned elsewhere (LTLf tasks, :mod:`controllers.tasks`): None.
        """
        n = self.scenario.n_robots
        skipped = frozenset(skip)

        def plan(i: int) -> RobotPlan | None:
            return None if i in skipped else self.plan(i)

        bar = Progress(n, desc="offline controllers", unit="robots", enabled=self.progress)
        pool = pool_for(self.workers) if n > 1 else None
        if pool is not None:
            self._builder.turns = Turns(pool)
        try:
            plans, self.errors = plan_fleet(plan, n, strict, bar, self._builder.turns)
        finally:
            self._builder.turns = None
            bar.close()
        return plans


def _stage_cache() -> ByteLRU[Stage]:
    """The in-memory cache of local controllers (read at construction, for the tests)."""
    return ByteLRU(STAGE_CACHE_BYTES)


__all__ = [
    "MAX_REROUTES",
    "OfflinePlanner",
    "PlanKey",
    "Refinement",
    "RobotPlan",
    "Stage",
    "check_precision",
]

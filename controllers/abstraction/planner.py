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

Every local controller is described by its *producer* (grid window, inputs,
tau, the target and avoid cells) and keyed by the producer's hash (with the code
version), the same key in memory and on disk: a second run of a scenario loads
instead of recomputing, and re-routes that reuse a cell reuse its controller.
Plans are keyed by the request that determines them (:class:`PlanKey`).

The precision conditions the guarantees rely on are in :mod:`.precision`; a
plan's data (:class:`RobotPlan`, :class:`Stage`, :class:`PlanKey`) in :mod:`.plan`.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from controllers.abstraction.controller import StaticController
from controllers.abstraction.covering import Covering, cover_scenario
from controllers.abstraction.graph import Route, RouteGraph
from controllers.abstraction.grid import UniformGrid, input_grid, state_grid, window_over
from controllers.abstraction.limits import MAX_POST_SPAN, check_offline_memory
from controllers.abstraction.local_problem import local_problem
from controllers.abstraction.lru import ByteLRU
from controllers.abstraction.plan import PlanKey, RobotPlan, Stage, winning_in_window, worst_entry
from controllers.abstraction.posts import UnicyclePosts, unicycle_posts
from controllers.abstraction.precision import check_precision
from controllers.abstraction.store import ControllerCache, producer_hash
from controllers.abstraction.synthesis import ReachAvoidResult, solve_reach_avoid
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

A route can pass Lemma 1 and still fail at synthesis (a cell's winning domain is
empty, or the start lies outside the first one, since the controller rounds
targets inward and obstacles outward). Each retry excludes the failing cell (and
maybe its successor, whose small domain may be the cause) and asks the graph for
the next route; after ``MAX_REROUTES`` retries, ``1 + MAX_REROUTES`` routes in
all, the last error is raised. Each retry costs up to a route's worth of
syntheses, so the bound is small.
"""


@dataclass(eq=False)
class OfflinePlanner:
    """Everything of the offline stage for one scenario: covering, graph, common grid, plans.

    Args:
        scenario: the scenario.
        params: abstraction parameters (default: the scenario's ``[abstraction]``
            table, or :class:`AbstractionParams` defaults).
        cache: controller cache (default: the user cache directory).
        progress: show progress (None: follow ``ZONOENV_PROGRESS``).
        workers: where :meth:`plan_all` solves the local problems
            (:class:`~controllers.abstraction.workers.Workers`, a number of worker
            processes, or a string such as ``"ray"``; None: ``ZONOENV_WORKERS``, by
            default one worker process per core). The plans are the same bit for bit
            wherever they are solved.

    Attributes:
        errors: after :meth:`plan_all` with ``strict=False``, the error of each robot
            whose task is not realisable (empty before).
    """

    scenario: Scenario
    params: AbstractionParams | None = None
    cache: ControllerCache | None = None
    progress: bool | None = None
    workers: Workers | int | str | None = None
    covering: Covering = field(init=False)
    graph: RouteGraph = field(init=False)
    grid: UniformGrid = field(init=False)
    errors: dict[int, RealisabilityError] = field(default_factory=dict, init=False)
    _posts: dict[tuple, UnicyclePosts] = field(default_factory=dict, init=False, repr=False)
    _stages: ByteLRU[Stage] = field(  # keyed by producer hash
        default_factory=lambda: ByteLRU(STAGE_CACHE_BYTES), init=False, repr=False
    )
    _plans: ByteLRU[RobotPlan] = field(  # keyed by PlanKey
        default_factory=lambda: ByteLRU(PLAN_CACHE_BYTES), init=False, repr=False
    )
    _failed: OrderedDict[PlanKey, RealisabilityError] = field(
        default_factory=OrderedDict, init=False, repr=False
    )
    _turns: Turns | None = field(default=None, init=False, repr=False)  # during plan_all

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
        self._check_memory(None)
        scenario = self.scenario
        if scenario.abstraction != p:
            scenario = scenario.replace(abstraction=p)
        self.covering = cover_scenario(scenario)
        self._check_memory(self.covering)
        self.graph = RouteGraph(scenario, self.covering, min_width=self._min_width())

    def _min_width(self) -> float:
        """Narrowest overlap [m] the routes may use as a target.

        Targets are rounded inward and must hold a post, which spans at least two
        cells in x and y, so three grid steps are asked for; but neighbouring
        cells overlap only by ``eps * |g|`` after the expansion (6), so never
        more than three quarters of the narrowest overlap (and never less than
        the graph's default of two grid steps).
        """
        eta = max(self.params.state_eta[0], self.params.state_eta[1])
        side = min(float(np.linalg.norm(g, axis=0).min()) for g in self.covering.generators)
        return float(np.clip(0.75 * self.params.eps * side, 2 * eta, 3 * eta))

    def _check_memory(self, covering: Covering | None) -> None:
        """Refuse grids that would exceed the memory limit, before anything of their size.

        Without ``covering``: the common grid's (x, y) masks and the posts of every
        input set; with it: the synthesis of the largest cell window
        (:func:`~controllers.abstraction.limits.synthesis_bytes`); then posts wider
        than the solver handles.

        Raises:
            MemoryLimitError: naming ``abstraction.state_eta`` (or ``input_eta``).
            ControllerError: a step moves further than 63 cells in x.
        """
        sizes = {}
        for r in self.scenario.robots:
            key = (r.v_range, r.omega_range)
            if key not in sizes:
                lo, hi = (r.v_range[0], r.omega_range[0]), (r.v_range[1], r.omega_range[1])
                sizes[key] = UniformGrid(lo, hi, self.params.input_eta).size
        windows = None
        if covering is not None:
            windows = [self.window(c)[0].shape for c in range(len(covering.polygons))]
        check_offline_memory(
            self.grid.shape,
            list(sizes.values()),
            windows,
            (self.params.state_eta, self.params.input_eta),
            source=f"scenario {self.scenario.name!r}",
        )
        if covering is None:
            return
        for i in range(self.scenario.n_robots):
            lo, hi = self.posts_for(i).lo[..., 0], self.posts_for(i).hi[..., 0]
            span = int(max(np.abs(lo).max(), np.abs(hi).max()))
            if span > MAX_POST_SPAN:
                raise ControllerError(
                    f"scenario {self.scenario.name!r}: abstraction.state_eta: robot {i} moves "
                    f"up to {span} cells in x in one step, the solver handles at most "
                    f"{MAX_POST_SPAN}; use an x step of at least about "
                    f"{self.grid.step[0] * span / MAX_POST_SPAN:.3g} m, "
                    f"got {self.params.state_eta}"
                )

    # -- building blocks ------------------------------------------------------------------

    def margin(self, robot: int) -> float:
        """Obstacle growth [m] for robot ``robot``: its radius plus eps."""
        return self.scenario.robots[robot].radius + self.params.eps

    def posts_for(self, robot: int) -> UnicyclePosts:
        """The common grid's posts for the robot's input set (shared by robots with equal U)."""
        r = self.scenario.robots[robot]
        key = (r.v_range, r.omega_range)
        posts = self._posts.get(key)
        if posts is None:
            inputs = input_grid(
                (r.v_range[0], r.omega_range[0]),
                (r.v_range[1], r.omega_range[1]),
                self.params.input_eta,
            )
            posts = self._posts[key] = unicycle_posts(
                self.grid, inputs, self.scenario.tau, exact_rest=True
            )
        return posts

    def window(self, cell: int) -> tuple[UniformGrid, tuple[int, int]]:
        """The common grid's window over a cell's bounding box: ``(grid, (i0, j0))``."""
        return window_over(self.grid, self.covering.polygons[cell].bounds)

    def _stage(
        self,
        robot: int,
        cell: int,
        exit_region: Any,
        nxt: Stage | None,
        obstacles: Any = None,
    ) -> Stage:
        """The local controller of ``cell`` toward ``exit_region`` (then ``nxt``'s domain).

        Args:
            robot: robot index (its inputs and margin).
            cell: covering cell id.
            exit_region: the exit overlap (the goal for the last cell), rounded inward.
            nxt: the next cell's stage (None for the last cell).
            obstacles: the obstacle union to avoid instead of the map's (shapely).
        """
        sub, (i0, j0) = self.window(cell)
        scenario = self.scenario
        problem = local_problem(
            replace(self.posts_for(robot), grid=sub),
            scenario.obstacle_union if obstacles is None else obstacles,
            scenario.workspace,
            self.margin(robot),
            self.covering.polygons[cell],
            exit_region,
            None if nxt is None else winning_in_window(nxt, sub.shape, (i0, j0)),
        )
        posts = problem.posts
        producer = problem.producer
        key = producer_hash(producer)  # the disk cache's key too

        def build() -> StaticController:
            result = self._solve(key, posts, problem.target, problem.avoid_cells)
            meta = {"cell": cell, "levels": result.levels, "seconds": round(result.seconds, 4)}
            return StaticController(posts=posts, value_tyx=result.value_tyx, meta=meta)

        stage = self._stages.get(key)
        if stage is None:
            ctrl = self.cache.get_or_build(producer, build)
            if ctrl.posts is not posts:  # loaded: on the planner's shared posts instead
                ctrl = StaticController(posts=posts, value_tyx=ctrl.value_tyx, meta=ctrl.meta)
            stage = Stage(cell=cell, offset=(i0, j0), controller=ctrl)
            self._stages.put(key, stage, _controller_bytes(ctrl))
        if nxt is not None:
            stage = Stage(
                cell=cell,
                offset=stage.offset,
                controller=stage.controller,
                worst_exit=nxt.worst_exit + worst_entry(stage, nxt),
            )
        return stage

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
        except RealisabilityError as err:
            plan = None if start is None else self._plan_prefixed(key, robot, start)
            if plan is None:
                self._failed[key] = err
                if len(self._failed) > FAILED_PLANS:
                    self._failed.popitem(last=False)
                raise
        # the scenario's own plans are kept for good; re-routes are forgotten least
        # recently used first (the cache is bounded by size, see PLAN_CACHE_BYTES)
        nbytes = sum(_controller_bytes(st.controller) for st in plan.stages)
        self._plans.put(key, plan, nbytes, pinned=not key.exclude and start is None)
        return plan

    def _plan_prefixed(self, key: PlanKey, robot: int, start: ArrayLike) -> RobotPlan | None:
        """The last resort of :meth:`plan` from a pose that lies in several cells: the
        graph's route with another cell that holds the pose put first, or None.

        The graph starts a route in the cheapest cell holding the start, and when that
        cell's controller does not win from the pose (it points out of the cell near its
        edge, say) the retries exclude that cell, which may leave no route at all:
        measured on ``corridor:n_robots=20`` layout 500081039, a robot stood for 200 s in
        the overlap of a room's corner cell and the cell the graph chose, off every
        winning domain, while the corner cell's controller, whose exit is that overlap,
        won from its pose. Each candidate is an ordinary plan: Lemma 1 on the route, the
        start checked against the first winning domain."""
        pose = np.asarray(start, dtype=np.float64)
        try:
            first = self.graph.route(robot, exclude=list(key.exclude), start=pose[:2])
        except RealisabilityError:
            return None
        point = shapely.Point(float(pose[0]), float(pose[1]))
        for cell in range(self.covering.m):
            if cell in first.cells or cell in key.exclude:
                continue
            if not self.covering.polygons[cell].covers(point):
                continue
            try:
                route = self.graph.route_through(robot, [cell, *first.cells], start=pose[:2])
                return self.plan_route(robot, route, pose, obstacles=key.obstacles)
            except (ControllerError, ValueError):
                continue
        return None

    def _plan_new(self, key: PlanKey, robot: int, start: ArrayLike | None) -> RobotPlan:
        """:meth:`plan` without its caches: route, synthesise, route again on failure."""
        pose = np.asarray(
            self.scenario.robots[robot].start if start is None else start, dtype=np.float64
        )
        obstacles = key.obstacles
        plan = None
        avoid = set(key.exclude)
        for attempt in range(MAX_REROUTES + 1):
            route = self.graph.route(
                robot, exclude=sorted(avoid), start=None if start is None else pose[:2]
            )
            try:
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
    ) -> RobotPlan:
        """The local controllers along ``route``, synthesised backward from its goal.

        Args:
            robot: robot index.
            route: a route of this planner's covering (of any scenario on the same map
                and robots, e.g. one whose goal was moved to a refuge).
            pose: ``(3,)`` the pose the plan starts from.
            check_start: raise if ``pose`` lies outside every stage's winning domain.
            obstacles: extra squares ``(x, y, half-width)`` [m], as in :meth:`plan`.

        Raises:
            RealisabilityError: an empty local winning domain (naming its cell), or a
                start outside the winning domains.
        """
        union = None
        if obstacles:
            import shapely

            squares = [shapely.box(x - h, y - h, x + h, y + h) for x, y, h in obstacles]
            union = shapely.union_all([self.scenario.obstacle_union, *squares])
        stages: list[Stage] = []
        nxt = None
        for k in range(len(route.cells) - 1, -1, -1):
            stage = self._stage(robot, route.cells[k], route.exits[k], nxt, obstacles=union)
            if stage.controller.n_winning == 0:
                raise RealisabilityError(
                    robot, route.cells[k], "the local controller's winning domain is empty"
                )
            stages.append(stage)
            nxt = stage
        stages.reverse()
        plan = RobotPlan(robot=robot, route=route, stages=stages, grid=self.grid)
        if check_start and plan.stage_of(pose, 0, lookahead=len(stages)) is None:
            raise RealisabilityError(
                robot,
                route.cells[0],
                f"the start pose {tuple(np.round(pose, 4))} is outside the winning domain of "
                f"the first cell's controller (too close to an obstacle or the boundary for "
                f"radius + eps = {self.margin(robot):.3g} m?)",
            )
        return plan

    def _solve(
        self, key: str, posts: UnicyclePosts, target: np.ndarray, avoid: np.ndarray
    ) -> ReachAvoidResult:
        """One local reach-avoid problem: in the pool during :meth:`plan_all`, else here."""
        if self._turns is not None:
            return self._turns.solve(key, posts, target, avoid)
        return solve_reach_avoid(posts, target, avoid)

    def plan_all(self, strict: bool = True) -> list[RobotPlan | None]:
        """Plans of every robot, with a progress line per robot.

        With more than one worker (:attr:`workers`) the robots are planned at once,
        their local syntheses in the workers (:func:`~.turns.plan_fleet`); the plans,
        the errors and the error raised are those of the serial run, bit for bit.

        Args:
            strict: raise the first :class:`RealisabilityError` (in robot order); with
                ``False`` a robot whose task is not realisable gets ``None`` and its
                error is kept in :attr:`errors`.
        """
        n = self.scenario.n_robots
        bar = Progress(n, desc="offline controllers", unit="robots", enabled=self.progress)
        pool = pool_for(self.workers) if n > 1 else None
        if pool is not None:
            self._turns = Turns(pool)
        try:
            plans, self.errors = plan_fleet(self.plan, n, strict, bar, self._turns)
        finally:
            self._turns = None
            bar.close()
        return plans


def _controller_bytes(ctrl: StaticController) -> int:
    """Bytes a local controller holds: its values, their padded copy and lookup tables."""
    return 3 * int(ctrl.value_tyx.nbytes)


__all__ = [
    "MAX_REROUTES",
    "OfflinePlanner",
    "PlanKey",
    "RobotPlan",
    "Stage",
    "check_precision",
]

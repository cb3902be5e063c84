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

Every local controller is cached on disk by a hash of exactly what determines
it (grid window, inputs, tau, the target and avoid cells, the code version), so
a second run of a scenario loads instead of recomputing, and re-routes that
reuse a cell reuse its controller.

Precision requirements (checked by :func:`check_precision`): eps >= v_max tau / 2
makes inter-sample safety follow from the sampled one (a point of the step's
arc is within v tau / 2 of an end point, whose cell keeps radius + eps from
every obstacle), and eps >= radius + eta / 2 + sagitta makes the eps-boxes of
the online collision check contain the robot's swept disk.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controllers.abstraction.controller import StaticController
from controllers.abstraction.covering import Covering, cover_scenario
from controllers.abstraction.graph import Route, RouteGraph
from controllers.abstraction.grid import UniformGrid, input_grid, state_grid
from controllers.abstraction.limits import (
    MAX_POST_SPAN,
    check_memory,
    memory_limit,
    plane_bytes,
    posts_bytes,
    synthesis_bytes,
)
from controllers.abstraction.lru import ByteLRU
from controllers.abstraction.posts import UnicyclePosts, unicycle_posts
from controllers.abstraction.regions import avoid_mask, centres_in, inner, lift
from controllers.abstraction.store import ControllerCache
from controllers.abstraction.synthesis import solve_reach_avoid
from controllers.errors import ControllerError, RealisabilityError
from zonoenv.dynamics import arc_sagitta
from zonoenv.errors import ScenarioError
from zonoenv.progress import Progress
from zonoenv.scenario import AbstractionParams, Region, RobotSpec, Scenario

# [bytes] budgets of the in-memory caches of local controllers and of re-routed plans
# (least recently used first out; the scenario's own plans are never dropped)
STAGE_CACHE_BYTES = 256 * 2**20
PLAN_CACHE_BYTES = 256 * 2**20


def check_precision(params: AbstractionParams, robot: RobotSpec, tau: float) -> list[str]:
    """The precision conditions the offline and online guarantees rely on; problems found.

    Returns:
        Human-readable violations (empty when eps is large enough).
    """
    v_max = max(abs(robot.v_range[0]), abs(robot.v_range[1]))
    w_max = max(abs(robot.omega_range[0]), abs(robot.omega_range[1]))
    eta = max(params.state_eta[0], params.state_eta[1])
    out = []
    if params.eps < v_max * tau / 2:
        out.append(
            f"eps {params.eps} < v_max tau / 2 = {v_max * tau / 2:.3g} (inter-sample safety)"
        )
    need = robot.radius + eta / 2 + float(arc_sagitta(v_max, w_max, tau))
    if params.eps < need:
        out.append(f"eps {params.eps} < radius + eta/2 + sagitta = {need:.3g} (online cells)")
    return out


@dataclass(eq=False)
class Stage:
    """One route cell's local controller.

    Attributes:
        cell: covering cell id.
        offset: ``(i0, j0)`` index of the local window's first cell in the common grid.
        controller: the local reach-avoid controller (on the window's grid).
        worst_exit: worst-case steps left after this stage's target is reached
            (sum over the later stages), used to compare costs across stages.
    """

    cell: int
    offset: tuple[int, int]
    controller: StaticController
    worst_exit: int = 0


@dataclass(eq=False)
class RobotPlan:
    """A robot's offline controller: its route and one local controller per route cell.

    :meth:`control` follows the stages in order; a state that reaches the target
    of stage ``s`` (value 0) moves on to stage ``s + 1``, and a state already
    inside a later stage's winning domain jumps ahead.
    """

    robot: int
    route: Route
    stages: list[Stage]
    grid: UniformGrid

    def stage_of(self, x: ArrayLike, current: int = 0, lookahead: int = 2) -> int | None:
        """The stage that drives state ``x`` from stage ``current`` on, None if none wins.

        Takes the last stage in ``current .. current + lookahead`` whose winning
        domain contains ``x`` and that is not already finished (value 0 before
        the last stage). One step moves a robot by at most ``v_max tau``, far
        less than a cell, so looking two stages ahead is enough.
        """
        found = None
        last = len(self.stages) - 1
        for s in range(min(last, current + lookahead), current - 1, -1):
            v = self.stages[s].controller.value_at(x)
            if v > 0 or (v == 0 and s == last):
                return s
            if v == 0 and found is None:
                found = s + 1
        return found

    def control(self, x: ArrayLike, current: int = 0) -> tuple[NDArray[np.float64] | None, int]:
        """The offline input at ``x`` and the stage it belongs to.

        Returns:
            ``(u, stage)``; ``u`` is None when ``x`` is outside every remaining
            stage's winning domain (the robot has been pushed off its plan).
        """
        s = self.stage_of(x, current)
        if s is None:
            return None, current
        return self.stages[s].controller.peek_control(x), s

    def cost_to_go(self, x: ArrayLike, current: int = 0) -> int | None:
        """Upper bound on the steps to the goal from ``x`` (None outside the plan)."""
        s = self.stage_of(x, current)
        if s is None:
            return None
        v = self.stages[s].controller.value_at(x)
        return v + self.stages[s].worst_exit if v >= 0 else None

    def at_goal(self, x: ArrayLike) -> bool:
        """Whether ``x`` lies in the last stage's target cells."""
        return self.stages[-1].controller.value_at(x) == 0


@dataclass(eq=False)
class OfflinePlanner:
    """Everything of the offline stage for one scenario: covering, graph, common grid, plans.

    Args:
        scenario: the scenario.
        params: abstraction parameters (default: the scenario's ``[abstraction]``
            table, or :class:`AbstractionParams` defaults).
        cache: controller cache (default: the user cache directory).
        progress: show progress (None: follow ``ZONOENV_PROGRESS``).
    """

    scenario: Scenario
    params: AbstractionParams | None = None
    cache: ControllerCache | None = None
    progress: bool | None = None
    covering: Covering = field(init=False)
    graph: RouteGraph = field(init=False)
    grid: UniformGrid = field(init=False)
    _posts: dict[tuple, UnicyclePosts] = field(default_factory=dict, init=False, repr=False)
    _stages: ByteLRU[Stage] = field(
        default_factory=lambda: ByteLRU(STAGE_CACHE_BYTES), init=False, repr=False
    )
    _plans: ByteLRU[RobotPlan] = field(
        default_factory=lambda: ByteLRU(PLAN_CACHE_BYTES), init=False, repr=False
    )

    def __post_init__(self) -> None:
        if self.params is None:
            self.params = self.scenario.abstraction or AbstractionParams()
        if self.cache is None:
            self.cache = ControllerCache()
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
        nx, ny, nt = self.grid.shape
        sizes = {}
        for r in self.scenario.robots:
            key = (r.v_range, r.omega_range)
            if key not in sizes:
                lo, hi = (r.v_range[0], r.omega_range[0]), (r.v_range[1], r.omega_range[1])
                sizes[key] = UniformGrid(lo, hi, self.params.input_eta).size

        def estimate_for(n_inputs: list[int]) -> int:
            posts = sum(posts_bytes(nt, n) for n in n_inputs)
            if covering is None:
                return plane_bytes(nx, ny) + posts
            windows = [self.window(c)[0].shape for c in range(len(covering.polygons))]
            return posts + max((synthesis_bytes(w, max(n_inputs)) for w in windows), default=0)

        estimate = estimate_for(list(sizes.values()))
        field_, value = "abstraction.state_eta", self.params.state_eta
        if estimate_for([1]) <= memory_limit():  # the inputs alone make it too large
            field_, value = "abstraction.input_eta", self.params.input_eta
        check_memory(estimate, field_, value, source=f"scenario {self.scenario.name!r}")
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
        poly = self.covering.polygons[cell]
        xmin, ymin, xmax, ymax = poly.bounds
        g = self.grid
        nx, ny, _ = g.shape
        i0 = max(0, math.floor((xmin - g.first[0]) / g.step[0]))
        i1 = min(nx - 1, math.ceil((xmax - g.first[0]) / g.step[0]))
        j0 = max(0, math.floor((ymin - g.first[1]) / g.step[1]))
        j1 = min(ny - 1, math.ceil((ymax - g.first[1]) / g.step[1]))
        lower = (g.first[0] + i0 * g.step[0], g.first[1] + j0 * g.step[1], g.lower[2])
        upper = (g.first[0] + i1 * g.step[0], g.first[1] + j1 * g.step[1], g.upper[2])
        sub = UniformGrid(lower, upper, tuple(g.eta), g.periodic)
        if sub.shape != (i1 - i0 + 1, j1 - j0 + 1, g.shape[2]):  # pragma: no cover - guard
            raise RuntimeError(f"OfflinePlanner: window of cell {cell} misaligned: {sub.shape}")
        return sub, (i0, j0)

    def _stage(
        self,
        robot: int,
        cell: int,
        region: Any,
        exit_region: Any,
        nxt: Stage | None,
        obstacles: Any = None,
    ) -> Stage:
        sub, (i0, j0) = self.window(cell)
        nt = sub.shape[2]
        scenario = self.scenario
        union = scenario.obstacle_union if obstacles is None else obstacles
        avoid2 = avoid_mask(sub, union, scenario.workspace, self.margin(robot))
        avoid2 |= ~centres_in(sub, self.covering.polygons[cell])
        target3 = lift(inner(sub, exit_region) & ~avoid2, nt)
        if nxt is not None:
            target3 &= _winning_in_window(nxt, sub.shape, (i0, j0))
        avoid3 = lift(avoid2, nt)
        posts = replace(self.posts_for(robot), grid=sub)
        producer = {
            "kind": "local reach-avoid",
            "grid": sub.to_dict(),
            "inputs": posts.inputs.to_dict(),
            "tau": posts.tau,
            "exact_rest": posts.exact_rest,
            "target": _mask_digest(target3),
            "avoid": _mask_digest(avoid3),
        }

        def build() -> StaticController:
            result = solve_reach_avoid(posts, target3, avoid3)
            meta = {"cell": cell, "levels": result.levels, "seconds": round(result.seconds, 4)}
            return StaticController(posts=posts, value_tyx=result.value_tyx, meta=meta)

        key = (
            producer["target"],
            producer["avoid"],
            producer["grid"]["lower"][0],
            producer["grid"]["lower"][1],
            posts.inputs.lower,
            posts.inputs.upper,
        )
        stage = self._stages.get(key)
        if stage is None:
            ctrl = self.cache.get_or_build(producer, build)
            ctrl = StaticController(posts=posts, value_tyx=ctrl.value_tyx, meta=ctrl.meta)
            stage = Stage(cell=cell, offset=(i0, j0), controller=ctrl)
            self._stages.put(key, stage, _controller_bytes(ctrl))
        if nxt is not None:
            stage = Stage(
                cell=cell,
                offset=stage.offset,
                controller=stage.controller,
                worst_exit=nxt.worst_exit + _worst_entry(stage, nxt),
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
                or a start outside the first controller's winning domain.
        """
        exclude = tuple(sorted(set(int(c) for c in exclude)))
        pose = np.asarray(
            self.scenario.robots[robot].start if start is None else start, dtype=np.float64
        )
        obstacles = tuple(sorted(tuple(float(v) for v in b) for b in obstacles))
        key = (robot, exclude, None if start is None else tuple(pose))
        if obstacles:
            key = (*key, obstacles)
        cached = self._plans.get(key)
        if cached is not None:
            return cached
        plan = None
        avoid = set(exclude)
        for _attempt in range(4):
            route = self.graph.route(
                robot, exclude=sorted(avoid), start=None if start is None else pose[:2]
            )
            try:
                plan = self._plan_route(robot, route, pose, obstacles=obstacles)
                break
            except RealisabilityError as err:
                # A cell whose local controller fails (empty winning domain, or a
                # start it cannot win from): try the next route without it.
                if err.cell is None or err.cell in avoid or _attempt == 3:
                    raise
                k = route.cells.index(err.cell)
                if obstacles and k == 0 and start is not None and len(route.cells) > 1:
                    # around extra obstacles the start cell's exit is what fails (one
                    # may lie in the overlap): keep the start cell, try another next cell
                    avoid.add(route.cells[1])
                    continue
                avoid.add(err.cell)
                if k + 1 < len(route.cells) and route.cells[k + 1] not in route.cells[: k + 1]:
                    # an empty domain may come from the next cell's small winning domain
                    avoid.add(route.cells[k + 1])
        # the scenario's own plans are kept for good; re-routes are forgotten least
        # recently used first (the cache is bounded by size, see PLAN_CACHE_BYTES)
        nbytes = sum(_controller_bytes(st.controller) for st in plan.stages)
        self._plans.put(key, plan, nbytes, pinned=not exclude and start is None)
        return plan

    def plan_refuge(
        self,
        robot: int,
        start: ArrayLike,
        avoid_cells: Iterable[int],
        exclude: Iterable[int] = (),
        tries: int = 6,
        check_start: bool = True,
    ) -> RobotPlan:
        """A plan from ``start`` to the nearest free cell not in ``avoid_cells`` (a refuge).

        The refuge's target is a square of about 0.6 m inside the cell's free part
        (the plan's last stage reaches it and the robot waits there). The way there
        may cross ``avoid_cells`` but not ``exclude`` (the cells holding the blocker).
        With ``check_start=False`` the start may lie outside the first controller's
        winning domain (the online local search then steers the robot into it).

        Raises:
            RealisabilityError: no refuge is reachable.
        """
        pose = np.asarray(start, dtype=np.float64)
        avoid = set(int(c) for c in avoid_cells)
        blocked = sorted(set(int(c) for c in exclude))
        graph_nodes = set(self.graph.graph.nodes)
        centres = self.covering.centers
        order = np.argsort(np.linalg.norm(centres - pose[:2], axis=1), kind="stable")
        last_err: Exception | None = None
        tried = 0
        for c in order:
            c = int(c)
            if c in avoid or c in blocked or c not in graph_nodes:
                continue
            parts = self.graph.free_parts(c, robot)
            if not parts:
                continue
            region = max(parts, key=lambda g: g.area)
            core = region.buffer(-0.3)
            if core.is_empty:
                continue
            p = core.representative_point()
            goal = Region.box(p.x - 0.3, p.x + 0.3, p.y - 0.3, p.y + 0.3)
            robots = list(self.scenario.robots)
            robots[robot] = replace(robots[robot], goal=goal)
            try:
                scenario = self.scenario.replace(robots=tuple(robots))
                graph = RouteGraph(scenario, self.covering, min_width=self.graph.min_width)
                route = graph.route(robot, exclude=blocked, start=pose[:2])
                return self._plan_route(robot, route, pose, check_start=check_start)
            except (RealisabilityError, ScenarioError) as err:
                last_err = err
            tried += 1
            if tried >= tries:
                break
        raise RealisabilityError(robot, None, f"no refuge cell reachable ({last_err})")

    def _plan_route(
        self,
        robot: int,
        route: Route,
        pose: NDArray[np.float64],
        check_start: bool = True,
        obstacles: tuple[tuple[float, float, float], ...] = (),
    ) -> RobotPlan:
        union = None
        if obstacles:
            import shapely

            squares = [shapely.box(x - h, y - h, x + h, y + h) for x, y, h in obstacles]
            union = shapely.union_all([self.scenario.obstacle_union, *squares])
        stages: list[Stage] = []
        nxt = None
        for k in range(len(route.cells) - 1, -1, -1):
            stage = self._stage(
                robot, route.cells[k], route.regions[k], route.exits[k], nxt, obstacles=union
            )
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

    def plan_all(self, strict: bool = True) -> list[RobotPlan | None]:
        """Plans of every robot, with a progress line per robot.

        Args:
            strict: raise the first :class:`RealisabilityError`; with ``False`` a
                robot whose task is not realisable gets ``None`` and its error is
                kept in :attr:`errors`.
        """
        bar = Progress(
            self.scenario.n_robots, desc="offline controllers", unit="robots", enabled=self.progress
        )
        plans: list[RobotPlan | None] = []
        self.errors: dict[int, RealisabilityError] = {}
        for i in range(self.scenario.n_robots):
            try:
                plans.append(self.plan(i))
                bar.update(1, postfix=f"{len(plans[-1].stages)} cells")
            except RealisabilityError as err:
                if strict:
                    bar.close()
                    raise
                self.errors[i] = err
                plans.append(None)
                bar.update(1, postfix=f"robot {i} not realisable")
        bar.close()
        return plans


def _controller_bytes(ctrl: StaticController) -> int:
    """Bytes a local controller holds: its values, their padded copy and lookup tables."""
    return 3 * int(ctrl.value_tyx.nbytes)


def _mask_digest(mask: NDArray[np.bool_]) -> str:
    return hashlib.sha256(np.packbits(mask).tobytes() + str(mask.shape).encode()).hexdigest()


def _into_window(
    values: NDArray,
    values_offset: tuple[int, int],
    shape: tuple[int, int, int],
    offset: tuple[int, int],
    fill: object,
) -> NDArray:
    """Copy ``values`` (a window of the common grid at ``values_offset``) into a new
    array for the window of ``shape`` at ``offset``; cells outside it get ``fill``."""
    out = np.full(shape, fill, dtype=values.dtype)
    a0, b0 = offset
    c0, d0 = values_offset
    x_lo, x_hi = max(a0, c0), min(a0 + shape[0], c0 + values.shape[0])
    y_lo, y_hi = max(b0, d0), min(b0 + shape[1], d0 + values.shape[1])
    if x_lo < x_hi and y_lo < y_hi:
        out[x_lo - a0 : x_hi - a0, y_lo - b0 : y_hi - b0] = values[
            x_lo - c0 : x_hi - c0, y_lo - d0 : y_hi - d0
        ]
    return out


def _winning_in_window(
    stage: Stage, shape: tuple[int, int, int], offset: tuple[int, int]
) -> NDArray[np.bool_]:
    """``shape`` bool: which cells of a window at ``offset`` lie in ``stage``'s winning domain."""
    return _into_window(stage.controller.winning, stage.offset, shape, offset, False)


def _worst_entry(stage: Stage, nxt: Stage) -> int:
    """Worst value of ``nxt`` over ``stage``'s target cells (steps left after the stage)."""
    target = stage.controller.value == 0
    if not target.any():
        return 0
    vals = _into_window(nxt.controller.value, nxt.offset, target.shape, stage.offset, 0)
    return int(vals[target].max())


__all__ = ["OfflinePlanner", "RobotPlan", "Stage", "check_precision"]

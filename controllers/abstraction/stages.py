"""The local controllers of route cells, on the coarse layer or the fine one, built once.

A stage is one route cell's reach-avoid controller (eqs. (7)-(8),
:mod:`.local_problem`) on a window of a common grid: the coarse grid of the
scenario's ``[abstraction]``, or the fine layer of :mod:`.refine` where the
coarse one has no winning domain. Every local controller is described by its
*producer* (grid window, inputs, tau, the target and avoid cells) and keyed by
the producer's hash (with the code version), the same key in memory and on
disk: a second run of a scenario loads instead of recomputing, and re-routes
that reuse a cell reuse its controller.
"""

from __future__ import annotations

from collections.abc import Callable
from contextlib import nullcontext
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import shapely

from controllers.abstraction.controller import StaticController
from controllers.abstraction.covering import Covering
from controllers.abstraction.grid import UniformGrid, input_grid, window_over
from controllers.abstraction.limits import (
    MAX_POST_SPAN,
    check_memory,
    check_offline_memory,
    synthesis_bytes,
)
from controllers.abstraction.local_problem import local_problem
from controllers.abstraction.lru import ByteLRU
from controllers.abstraction.plan import Stage, worst_entry
from controllers.abstraction.posts import UnicyclePosts, unicycle_posts
from controllers.abstraction.refine import FineLayer, common_view, project
from controllers.abstraction.store import ControllerCache, producer_hash
from controllers.abstraction.synthesis import solve_reach_avoid
from controllers.abstraction.turns import Turns
from controllers.errors import ControllerError, RealisabilityError
from zonoenv.scenario import AbstractionParams, Scenario

CHAIN_CACHE_BYTES = 128 * 2**20
"""[bytes] budget of the remembered chains of stages (their controllers' bytes; most are
held by the stage cache as well): a robot re-planned from a new pose on the same route
(turning in place, say) gets the same stages again without building a local problem."""


@dataclass(eq=False)
class StageBuilder:
    """Posts, windows and local controllers of one scenario, on both layers.

    Args:
        scenario: the scenario.
        params: its abstraction parameters.
        grid: the coarse common grid.
        covering: the covering whose cells the stages control.
        cache: the disk cache of controllers.
        fine: the fine layer, or None (no refinement).
        stages: the in-memory cache of local controllers, keyed by producer hash.
    """

    scenario: Scenario
    params: AbstractionParams
    grid: UniformGrid
    covering: Covering | None
    cache: ControllerCache
    fine: FineLayer | None = None
    _posts: dict[tuple, UnicyclePosts | None] = field(default_factory=dict, repr=False)
    stages: ByteLRU[Stage] = field(default_factory=lambda: ByteLRU(256 * 2**20), repr=False)
    turns: Turns | None = field(default=None, repr=False)
    """Where syntheses go while the planner plans every robot at once (else: here)."""
    chains: ByteLRU[list[Stage] | RealisabilityError] = field(
        default_factory=lambda: ByteLRU(CHAIN_CACHE_BYTES), repr=False
    )
    """:meth:`chain`'s answers (stages or the error), by what determines them."""

    def margin(self, robot: int, fine: bool = False) -> float:
        """Obstacle growth [m] for ``robot``: its radius plus eps (``eps_f`` if ``fine``)."""
        eps = self.fine.eps if fine and self.fine is not None else self.params.eps
        return self.scenario.robots[robot].radius + eps

    def posts_for(self, robot: int, fine: bool = False) -> UnicyclePosts | None:
        """The layer's posts for the robot's input set (shared by robots with equal U);
        None on the fine layer when no fine input moves."""
        r = self.scenario.robots[robot]
        key = (r.v_range, r.omega_range, fine)
        if key not in self._posts:
            if fine:
                inputs = self.fine.inputs(r, self.params.input_eta)
                grid = self.fine.grid
            else:
                lo, hi = (r.v_range[0], r.omega_range[0]), (r.v_range[1], r.omega_range[1])
                inputs, grid = input_grid(lo, hi, self.params.input_eta), self.grid
            posts = None
            if inputs is not None:
                posts = unicycle_posts(grid, inputs, self.scenario.tau, exact_rest=True)
            self._posts[key] = posts
        return self._posts[key]

    def window(self, cell: int, fine: bool = False) -> tuple[UniformGrid, tuple[int, int]]:
        """The layer's window over a cell's bounding box: ``(grid, (i0, j0))``."""
        grid = self.fine.grid if fine else self.grid
        return window_over(grid, self.covering.polygons[cell].bounds)

    def check_memory(self) -> None:
        """Refuse grids that would exceed the memory limit, before anything of their size.

        Before the covering exists: the common grid's (x, y) masks and the posts of
        every input set; after: the synthesis of the largest cell window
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
        covering = self.covering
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

    def stage(
        self,
        robot: int,
        cell: int,
        exit_region: Any,
        nxt: Stage | None,
        obstacles: Any = None,
        fine: bool = False,
    ) -> Stage | None:
        """The local controller of ``cell`` toward ``exit_region`` (then ``nxt``'s domain).

        Args:
            robot: robot index (its inputs and margin).
            cell: covering cell id.
            exit_region: the exit overlap (the goal for the last cell), rounded inward.
            nxt: the next cell's stage, of either layer (None for the last cell).
            obstacles: the obstacle union to avoid instead of the map's (shapely).
            fine: on the fine layer (then None if the robot has no fine input).

        Raises:
            MemoryLimitError: the fine window's synthesis would exceed the memory limit
                (naming ``Refinement.factor``).
        """
        posts = self.posts_for(robot, fine)
        if posts is None:
            return None
        sub, (i0, j0) = self.window(cell, fine)
        if fine:
            check_memory(
                synthesis_bytes(sub.shape, len(posts.u)),
                "Refinement.factor",
                self.fine.factor,
                source=f"scenario {self.scenario.name!r}, cell {cell}",
            )
        scenario = self.scenario
        problem = local_problem(
            replace(posts, grid=sub),
            scenario.obstacle_union if obstacles is None else obstacles,
            scenario.workspace,
            self.margin(robot, fine),
            self.covering.polygons[cell],
            exit_region,
            None if nxt is None else project(nxt, sub.shape, (i0, j0), fine, self.fine) >= 0,
        )
        local_posts = problem.posts
        producer = problem.producer
        key = producer_hash(producer)  # the disk cache's key too

        def build() -> StaticController:
            target, avoid = problem.target, problem.avoid_cells
            if self.turns is None:
                result = solve_reach_avoid(local_posts, target, avoid)
            else:  # in a worker, while the other robots plan
                result = self.turns.solve(key, local_posts, target, avoid)
            meta = {"cell": cell, "levels": result.levels, "seconds": round(result.seconds, 4)}
            return StaticController(posts=local_posts, value_tyx=result.value_tyx, meta=meta)

        stage = self.stages.get(key)
        if stage is None and self.turns is not None and self.turns.await_build(key):
            stage = self.stages.get(key)  # built meanwhile by another robot's thread
        if stage is None:
            with nullcontext() if self.turns is None else self.turns.building(key):
                stage = self._build_stage(key, producer, build, local_posts, cell, (i0, j0), fine)
        if nxt is not None:
            stage = replace(stage, worst_exit=nxt.worst_exit + self._entry(stage, nxt))
        return stage

    def _build_stage(
        self,
        key: str,
        producer: dict[str, Any],
        build: Callable[[], StaticController],
        local_posts: UnicyclePosts,
        cell: int,
        offset: tuple[int, int],
        fine: bool,
    ) -> Stage:
        """A new stage: its controller loaded from the cache or built, kept in memory."""
        ctrl = self.cache.get_or_build(producer, build, local_posts)
        if ctrl.posts is not local_posts:  # loaded: on the builder's shared posts instead
            ctrl = StaticController(posts=local_posts, value_tyx=ctrl.value_tyx, meta=ctrl.meta)
        stage = Stage(cell=cell, offset=offset, controller=ctrl, layer=int(fine))
        if fine:
            window, common = self.window(cell)
            stage.common = (common_view(stage, window.shape, common, self.fine), common)
        self.stages.put(key, stage, controller_bytes(ctrl))
        return stage

    def chain(
        self,
        robot: int,
        route: Any,
        obstacles: Any = None,
        refine: bool = False,
        fine: frozenset[int] = frozenset(),
    ) -> list[Stage]:
        """The stages along ``route`` (a :class:`~controllers.abstraction.graph.Route`),
        synthesised backward from its goal, so that each target lands in the next
        stage's domain.

        Args:
            robot: robot index.
            route: the route.
            obstacles: the obstacle union to avoid instead of the map's.
            refine: a cell whose coarse controller wins nowhere is solved on the fine layer.
            fine: cells solved on the fine layer at once.

        Raises:
            RealisabilityError: an empty local winning domain, naming its cell.
        """
        if self.turns is not None:  # planning the fleet at once: syntheses in workers
            return self._chain(robot, route, obstacles, refine, fine)
        # the stages depend only on these (every stage is a pure function of its producer,
        # the next stage and the layer): the route's cells and exact exits, the exact
        # obstacles, the layers asked for; the start of the route plays no part
        key = (
            robot,
            route.cells,
            tuple(shapely.to_wkb(x) for x in route.exits),
            None if obstacles is None else shapely.to_wkb(obstacles),
            refine,
            fine,
        )
        got = self.chains.get(key)
        if got is None:
            try:
                got = self._chain(robot, route, obstacles, refine, fine)
            except RealisabilityError as err:
                got = err
            nbytes = (
                0
                if isinstance(got, Exception)
                else sum(controller_bytes(st.controller) for st in got)
            )
            self.chains.put(key, got, nbytes)
        if isinstance(got, Exception):
            raise got.with_traceback(None)
        return list(got)  # the caller may replace a stage in its list

    def _chain(
        self, robot: int, route: Any, obstacles: Any, refine: bool, fine: frozenset[int]
    ) -> list[Stage]:
        """:meth:`chain` without its cache."""
        stages: list[Stage] = []
        nxt = None
        for k in range(len(route.cells) - 1, -1, -1):
            cell, exit_region = route.cells[k], route.exits[k]
            stage = None
            if cell not in fine:
                stage = self.stage(robot, cell, exit_region, nxt, obstacles)
            if self.fine is not None and (refine or cell in fine) and empty(stage):
                stage = self.stage(robot, cell, exit_region, nxt, obstacles, fine=True)
            if empty(stage):
                layers = " on either layer" if refine and self.fine is not None else ""
                raise RealisabilityError(
                    robot, cell, f"the local controller's winning domain is empty{layers}"
                )
            stages.append(stage)
            nxt = stage
        stages.reverse()
        return stages

    def _entry(self, stage: Stage, nxt: Stage) -> int:
        """Worst value of ``nxt`` over ``stage``'s target cells (steps left after it)."""
        if stage.layer == nxt.layer:
            return worst_entry(stage, nxt)
        target = stage.controller.value == 0
        if not target.any():
            return 0
        vals = project(nxt, target.shape, stage.offset, bool(stage.layer), self.fine)
        return max(0, int(vals[target].max()))


def empty(stage: Stage | None) -> bool:
    """Whether a stage is missing or wins nowhere."""
    return stage is None or stage.controller.n_winning == 0


def controller_bytes(ctrl: StaticController) -> int:
    """Bytes a local controller holds (:meth:`StaticController.held_bytes`)."""
    return ctrl.held_bytes()


__all__ = ["StageBuilder", "controller_bytes", "empty"]

"""A robot's offline controller: its route and one local reach-avoid controller per cell.

Also the key that determines a plan (:class:`PlanKey`, the planner's plan cache key).

Each local controller lives on a window of the common grid; the helpers here
carry values between windows (a stage's target is cut to the next stage's
winning domain, and the worst steps left after a stage are read from the next).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controllers.abstraction.controller import StaticController
from controllers.abstraction.graph import Route
from controllers.abstraction.grid import UniformGrid


class PlanKey(NamedTuple):
    """What determines a robot's plan: the key of :class:`OfflinePlanner`'s plan cache.

    Attributes:
        robot: robot index.
        exclude: sorted covering cells the route must not use.
        start: the start pose ``(x, y, theta)``, or None for the scenario's start.
        obstacles: sorted extra squares ``(x, y, half-width)`` [m].
    """

    robot: int
    exclude: tuple[int, ...]
    start: tuple[float, ...] | None
    obstacles: tuple[tuple[float, ...], ...]

    @classmethod
    def of(
        cls,
        robot: int,
        exclude: Iterable[int] = (),
        start: ArrayLike | None = None,
        obstacles: Iterable[Iterable[float]] = (),
    ) -> PlanKey:
        """The key of :meth:`OfflinePlanner.plan`'s arguments, normalised (sorted, floats)."""
        pose = None if start is None else tuple(np.asarray(start, dtype=np.float64))
        return cls(
            robot,
            tuple(sorted(set(int(c) for c in exclude))),
            pose,
            tuple(sorted(tuple(float(v) for v in b) for b in obstacles)),
        )


@dataclass(eq=False)
class Stage:
    """One route cell's local controller.

    Attributes:
        cell: covering cell id.
        offset: ``(i0, j0)`` index of the local window's first cell in its layer's
            common grid (the coarse one, or the fine one of :mod:`.refine`).
        controller: the local reach-avoid controller (on the window's grid).
        worst_exit: worst-case steps left after this stage's target is reached
            (sum over the later stages), used to compare costs across stages.
        layer: 0 on the coarse common grid, 1 on the fine layer (:mod:`.refine`).
        common: for a fine stage, its values on the coarse window over its cell
            ``((n_theta, n_y, n_x) int32, (i0, j0))``, rounded INNER
            (:func:`.refine.common_view`): what the online search reads.
    """

    cell: int
    offset: tuple[int, int]
    controller: StaticController
    worst_exit: int = 0
    layer: int = 0
    common: tuple[NDArray[np.int32], tuple[int, int]] | None = None

    @property
    def common_values(self) -> tuple[NDArray[np.int32], tuple[int, int]]:
        """``(value_tyx, (i0, j0))`` on the coarse common grid, whatever the layer."""
        if self.common is None:
            return self.controller.value_tyx, self.offset
        return self.common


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


def into_window(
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


def winning_in_window(
    stage: Stage, shape: tuple[int, int, int], offset: tuple[int, int]
) -> NDArray[np.bool_]:
    """``shape`` bool: which cells of a window at ``offset`` lie in ``stage``'s winning domain."""
    return into_window(stage.controller.winning, stage.offset, shape, offset, False)


def worst_entry(stage: Stage, nxt: Stage) -> int:
    """Worst value of ``nxt`` over ``stage``'s target cells (steps left after the stage)."""
    target = stage.controller.value == 0
    if not target.any():
        return 0
    vals = into_window(nxt.controller.value, nxt.offset, target.shape, stage.offset, 0)
    return int(vals[target].max())


__all__ = [
    "PlanKey",
    "RobotPlan",
    "Stage",
    "into_window",
    "winning_in_window",
    "worst_entry",
]

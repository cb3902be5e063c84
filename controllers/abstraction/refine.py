"""A finer layer of the abstraction, used only where the coarse one fails.

The anchor is the multi-layered abstraction-based synthesis of Hsu et al. (HSCC
2018, the tool Mascot): several abstractions of one system, nested, the fine ones
used lazily where the coarse ones cannot win. Here there are two layers and the
choice is per route cell: a cell's local reach-avoid problem (eqs. (7)-(8)) is
solved on the coarse grid, and only where that has no winning domain (a goal
close to a wall, a door narrower than the coarse margins leave, a start too near
an obstacle) on the fine one.

**The fine layer.** State steps ``eta / k`` in x and y for an odd ``k``
(:attr:`Refinement.factor`), the same orientation step, inputs with
``|v| <= v_f`` (:attr:`Refinement.speed`), and the precision
``eps_f = v_f tau / 2``. Obstacles and the boundary are grown by
``radius + eps_f`` instead of ``radius + eps``.

**Soundness, as for the coarse layer.** The fine posts are the same growth-bound
posts on the fine grid (every state of a cell flows into its post), so a fine
controller is sound by the same argument as a coarse one. Between samples a
centre is within ``v_f tau / 2 = eps_f`` of a sampled position, which is at least
``radius + eps_f`` from every obstacle, so the disk never touches one: that is
the first condition of :func:`~controllers.abstraction.precision.check_precision`
with the layer's eps and speed (:func:`layer_precision`).

**Nesting.** With ``k`` odd, the fine cells of coarse cell ``n`` are exactly the
fine cells ``k n + s - k//2 .. k n + s + k//2`` (``s`` the shift of the two
grids' first points, an integer): their extents tile the coarse cell. Values move
between the layers through that map, rounded the sound way: a coarse cell counts
as winning for a fine controller only if *all* its fine cells are (its value is
their worst, :func:`project` INNER), a fine cell is in a coarse controller's
domain if its coarse parent is. Chained stages of different layers therefore hand
over exactly as two coarse stages do: reaching a target lands in the next
controller's domain.

**The online check stays on the coarse grid.** Robots still compare coarse cells
and their eps-boxes ``C(q)``: a robot in a fine stage is at a concrete position,
and the coarse cell holding it is well defined (fine cells are nested in coarse
ones); its eps-box contains its swept disk because the coarse condition
``eps >= radius + eta / 2 + sagitta(v_max)`` holds and the fine layer is slower
(its sagitta is smaller). What changes is the map near walls: a robot in a fine
stage may stand in a coarse cell that touches the coarse margin, from where a
full-speed step could graze the wall. There the local search uses the fine
layer's inputs and margin (see :class:`~controllers.coordination.search.LocalSearch`,
``slow``): both ends of every step are then ``radius + eps_f`` clear and the step
moves at most ``v_f tau``, the fine layer's own inter-sample argument.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from controllers.abstraction.grid import UniformGrid, input_grid, state_grid
from controllers.abstraction.plan import Stage, into_window
from controllers.errors import ControllerError
from zonoenv.dynamics import arc_sagitta
from zonoenv.scenario import AbstractionParams, RobotSpec


@dataclass(frozen=True)
class Refinement:
    """The fine layer's parameters.

    Attributes:
        factor: odd ``k >= 3``; the fine x and y steps are ``eta / k``.
        speed: ``v_f`` [m/s], the largest ``|v|`` of the fine layer's inputs;
            its precision is ``eps_f = v_f tau / 2``.
    """

    factor: int = 3
    speed: float = 0.2

    def __post_init__(self) -> None:
        k = self.factor
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 3 or k % 2 == 0:
            raise ControllerError(f"Refinement: factor must be an odd integer >= 3, got {k!r}")
        v = self.speed
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (0 < v < math.inf):
            raise ControllerError(f"Refinement: speed must be a positive number [m/s], got {v!r}")

    def eps(self, tau: float) -> float:
        """``eps_f = v_f tau / 2`` [m]: the least precision the fine inputs allow."""
        return self.speed * tau / 2


@dataclass(frozen=True, eq=False)
class FineLayer:
    """The fine layer of one scenario: its common grid and how it nests in the coarse one.

    Attributes:
        refinement: the parameters.
        grid: the fine common grid over the workspace.
        eps: ``eps_f`` [m].
        shift: ``(s_x, s_y)``: fine index of the centre of coarse cell ``(0, 0)``.
        min_width: [m] narrowest overlap the fine routes may use (three fine steps).
    """

    refinement: Refinement
    grid: UniformGrid
    eps: float
    shift: tuple[int, int]
    min_width: float

    @property
    def factor(self) -> int:
        """``k``."""
        return self.refinement.factor

    def inputs(self, robot: RobotSpec, input_eta: tuple[float, float]) -> UniformGrid | None:
        """The robot's fine input grid (``|v| <= v_f``), None if no input moves."""
        v_lo = max(robot.v_range[0], -self.refinement.speed)
        v_hi = min(robot.v_range[1], self.refinement.speed)
        grid = input_grid((v_lo, robot.omega_range[0]), (v_hi, robot.omega_range[1]), input_eta)
        v = grid.axis(0)
        return grid if np.any(np.abs(v) > 1e-12) else None


def fine_layer(coarse: UniformGrid, refinement: Refinement, tau: float) -> FineLayer:
    """The fine layer nested in the coarse common grid ``coarse``."""
    k = refinement.factor
    eta = coarse.step[0] / k, coarse.step[1] / k, float(coarse.eta[2])
    grid = state_grid(coarse.lower, coarse.upper, eta, periodic_theta=bool(coarse.periodic[2]))
    shift = tuple(round(float((coarse.first[d] - grid.first[d]) / grid.step[d])) for d in range(2))
    return FineLayer(refinement, grid, refinement.eps(tau), shift, 3 * max(eta[0], eta[1]))


def layer_precision(
    params: AbstractionParams, robot: RobotSpec, tau: float, layer: Refinement
) -> list[str]:
    """The precision conditions of the fine layer for ``robot``; problems found.

    Inter-sample safety with the fine layer's own eps and speed
    (``eps_f >= v_f tau / 2``, true by construction), and the online cells on the
    coarse grid at the fine speed (``eps >= radius + eta / 2 + sagitta(v_f)``,
    implied by the coarse condition).
    """
    v = min(layer.speed, max(abs(robot.v_range[0]), abs(robot.v_range[1])))
    w = max(abs(robot.omega_range[0]), abs(robot.omega_range[1]))
    out = []
    if layer.eps(tau) < v * tau / 2:  # pragma: no cover - equality by construction
        out.append(f"fine layer: eps_f {layer.eps(tau):.3g} < v_f tau / 2 = {v * tau / 2:.3g}")
    eta = max(params.state_eta[0], params.state_eta[1])
    need = robot.radius + eta / 2 + float(arc_sagitta(v, w, tau))
    if params.eps < need:
        out.append(
            f"fine layer: eps {params.eps} < radius + eta/2 + sagitta(v_f) = {need:.3g} "
            "(online cells)"
        )
    return out


def project(
    stage: Stage,
    shape: tuple[int, int, int],
    offset: tuple[int, int],
    fine: bool,
    layer: FineLayer | None,
) -> NDArray[np.int32]:
    """``shape`` values of ``stage`` on a window of either layer; -1 where losing.

    Args:
        stage: a stage of either layer (``stage.layer``).
        shape: ``(n_x, n_y, n_theta)`` of the window.
        offset: ``(i0, j0)`` of the window in its layer's common grid.
        fine: whether the window is on the fine grid.
        layer: the fine layer (needed when the layers differ).

    Rounded INNER: a coarse cell of a fine stage takes the worst value of its fine
    cells, -1 if any is losing or outside the stage's window; a fine cell of a
    coarse stage takes its coarse parent's value.
    """
    values = stage.controller.value
    if bool(stage.layer) == fine:
        return into_window(values, stage.offset, shape, offset, -1)
    if layer is None:
        raise ValueError("project: a fine layer is needed to move values between layers")
    k, h = layer.factor, layer.factor // 2
    (sx, sy), (i0, j0) = layer.shift, offset
    if fine:  # a coarse stage on a fine window: each fine cell reads its parent
        pi = np.floor((i0 + np.arange(shape[0]) - sx + h) / k).astype(np.int64)
        pj = np.floor((j0 + np.arange(shape[1]) - sy + h) / k).astype(np.int64)
        li, lj = pi - stage.offset[0], pj - stage.offset[1]
        ok_i = (li >= 0) & (li < values.shape[0])
        ok_j = (lj >= 0) & (lj < values.shape[1])
        out = values[np.clip(li, 0, values.shape[0] - 1)][:, np.clip(lj, 0, values.shape[1] - 1)]
        return np.where((ok_i[:, None] & ok_j[None, :])[:, :, None], out, -1).astype(np.int32)
    # a fine stage on a coarse window: the worst of the k x k fine cells of each
    nx, ny, nt = shape
    children = into_window(
        values, stage.offset, (k * nx, k * ny, nt), (k * i0 + sx - h, k * j0 + sy - h), -1
    )
    blocks = children.reshape(nx, k, ny, k, nt)
    worst = blocks.max(axis=(1, 3))
    return np.where((blocks < 0).any(axis=(1, 3)), -1, worst).astype(np.int32)


def common_view(
    stage: Stage, shape: tuple[int, int, int], offset: tuple[int, int], layer: FineLayer
) -> NDArray[np.int32]:
    """``(n_theta, n_y, n_x)`` the fine ``stage``'s values on a coarse window (INNER),
    in the layout of :attr:`StaticController.value_tyx`: what the online search,
    which works on the coarse grid, reads of a fine stage."""
    return np.ascontiguousarray(project(stage, shape, offset, False, layer).transpose(2, 1, 0))


__all__ = ["FineLayer", "Refinement", "common_view", "fine_layer", "layer_precision", "project"]

"""N-step prediction of a robot's own motion (Section IV-A).

The environment is deterministic and a robot knows its exact pose, its plan and
its dynamics, so its prediction of its own next ``N`` steps is exact as long as
it keeps to the plan: the offline controller (REG), or the rest of a local plan
(DET) followed by the offline controller, or standing still (stopped, or not
started yet). The abstract positions ``q(k, h)``, ``h = 0..N``, are the cells of
the common grid that contain the predicted states.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from controllers.abstraction.grid import UniformGrid
from controllers.abstraction.planner import RobotPlan
from controllers.coordination.geometry import quantise, quantise_one
from zonoenv.dynamics import flow_one, wrap_one


@dataclass(frozen=True)
class Prediction:
    """A robot's predicted motion over the horizon.

    Attributes:
        states: ``(N + 1, 3)`` exact predicted poses, ``states[0]`` the current one.
        inputs: ``(N, 2)`` the inputs that produce them.
        stages: ``(N + 1,)`` the plan stage at each predicted pose.
        cells: ``(N + 1, 2)`` abstract positions (x, y cell indices of the common grid).
        on_plan: False if the offline controller had no input somewhere (the
            robot then stands still from there on).
    """

    states: NDArray[np.float64]
    inputs: NDArray[np.float64]
    stages: NDArray[np.int64]
    cells: NDArray[np.int64]
    on_plan: bool = True

    @property
    def horizon(self) -> int:
        """N."""
        return int(self.inputs.shape[0])


def cells_of(grid: UniformGrid, states: NDArray[np.float64]) -> NDArray[np.int64]:
    """Abstract positions ``(..., 2)`` of poses ``(..., 3)`` on the common grid."""
    return quantise(states[..., :2], grid.first[:2], grid.step[:2])


def predict(
    plan: RobotPlan,
    x: NDArray[np.float64],
    stage: int,
    horizon: int,
    tau: float,
    *,
    prefix: NDArray[np.float64] | None = None,
    wait: int = 0,
    stopped: bool = False,
    hold_after_prefix: bool = False,
) -> Prediction:
    """Predict ``horizon`` steps from pose ``x``.

    Args:
        plan: the robot's offline controller.
        x: ``(3,)`` current exact pose.
        stage: current plan stage.
        horizon: N.
        tau: step length [s].
        prefix: ``(m, 2)`` inputs to apply first (the rest of a local plan).
        wait: steps to stand still first (the robot has not started yet).
        stopped: stand still over the whole horizon.
        hold_after_prefix: stand still after the prefix instead of following the
            offline controller (a committed local plan ends where the robot may
            always stop; what comes after is decided then).

    Returns:
        The prediction.
    """
    states = np.empty((horizon + 1, 3))
    inputs = np.zeros((horizon, 2))
    stages = np.empty(horizon + 1, dtype=np.int64)
    states[0] = x
    stages[0] = stage
    on_plan = True
    pre = 0 if prefix is None else len(prefix)
    for h in range(horizon):
        s = stages[h]
        if stopped or h < wait or not on_plan:
            u = np.zeros(2)
        elif h - wait < pre:
            u = prefix[h - wait]  # type: ignore[index]
        elif hold_after_prefix and pre:
            u = np.zeros(2)
        else:
            u, s = plan.control(states[h], s)
            if u is None:
                on_plan = False
                u = np.zeros(2)
        inputs[h] = u
        x, y, th = flow_one(*states[h], u[0], u[1], tau)
        states[h + 1] = (x, y, wrap_one(th))
        stages[h + 1] = s
    return Prediction(
        states=states,
        inputs=inputs,
        stages=stages,
        cells=cells_of(plan.grid, states),
        on_plan=on_plan,
    )


def shift(pred: Prediction, plan: RobotPlan, tau: float) -> Prediction:
    """The prediction one step later, after its first input was applied.

    Reuses ``states[1:]`` (exact: the world is deterministic) and predicts one
    more step with the offline controller, which is all REG needs per step.
    """
    last = pred.states[-1]
    s = int(pred.stages[-1])
    u, s = plan.control(last, s) if pred.on_plan else (None, s)
    on_plan = pred.on_plan and u is not None
    u = np.zeros(2) if u is None else u
    x, y, th = flow_one(*last, u[0], u[1], tau)
    nxt = np.array([x, y, wrap_one(th)])
    states = np.empty_like(pred.states)
    states[:-1] = pred.states[1:]
    states[-1] = nxt
    inputs = np.empty_like(pred.inputs)
    inputs[:-1] = pred.inputs[1:]
    inputs[-1] = u
    cells = np.empty_like(pred.cells)
    cells[:-1] = pred.cells[1:]
    g = plan.grid
    cells[-1, 0] = quantise_one(x, g.first[0], g.step[0])  # cells_of, in scalars
    cells[-1, 1] = quantise_one(y, g.first[1], g.step[1])
    stages = np.empty_like(pred.stages)
    stages[:-1] = pred.stages[1:]
    stages[-1] = s
    return Prediction(states=states, inputs=inputs, stages=stages, cells=cells, on_plan=on_plan)

"""The sensing-radius precondition of the online guarantee, and the speed cap that enforces it.

**Setting.** Robot ``i`` is a disk of radius ``r_i`` whose centre moves with speed
``|v| <= v_i`` (its ``v_max``) along the exact unicycle arcs, inputs held for one
step ``tau``. At every step ``k`` the env reports the poses at ``t_k = k tau``
and, per robot, the robots whose centre distance is ``<= R``; only those
exchange messages, and every robot decides its step ``[t_k, t_k+1]`` from that
information. So a pair that is farther than ``R`` apart at ``t_k`` moves one
whole step knowing nothing of each other: that is the policy's one-step
delay (the first message between them is sent at ``t_k+1``).

**Within R the local layer keeps the pair apart, whatever N.** Take a pair
within ``R`` at ``t_k`` (priority ``i`` before ``j``). Either their current
eps-boxes are disjoint and the cell constraints apply: ``i``'s step avoids
``j``'s current box, ``j``'s step avoids ``i``'s announced swept boxes, and if
``j``'s search finds nothing it stops, i.e. stays in its current box, which
``i``'s step avoids; the boxes contain the swept disks because
``eps >= r + eta / 2 + sagitta`` (``planner.check_precision``). Or the boxes
already meet and the close-range capsules apply (chords grown by radius and
sagitta, exact segment distances, :mod:`geometry`), with the same structure:
``i`` keeps off ``j``'s current disk, ``j`` off ``i``'s chord, and stopping is
always one admissible choice of ``j`` for the step that is executed. In both
cases only step 0 of a plan is ever executed before the next decision, so the
horizon ``N`` and the look-ahead of condition (9) decide *how early* a
conflict is seen (liveness, smoothness) but not whether the executed step is
safe; ``eps`` enters through ``check_precision`` only.

**Out of R: the unaware step.** If ``|p_i(t_k) - p_j(t_k)| > R``, then during
the step each centre travels an arc of length at most ``v tau``, so for
``t`` in ``[t_k, t_k+1]``::

    |p_i(t) - p_j(t)| >= |p_i(t_k) - p_j(t_k)| - (v_i + v_j) (t - t_k)
                      >  R - (v_i + v_j) tau.

Contact needs ``|p_i - p_j| < r_i + r_j`` (the disks overlap). Hence no
contact before the pair can be detected and the local layer react (at
``t_k+1``, when the distance is still above ``r_i + r_j`` and the argument
above takes over) if, for every pair,

    R >= R_min = max over pairs i != j of  r_i + r_j + (v_i + v_j) tau.       (P)

It is tight: two robots head-on at distance ``R + delta`` cover
``(v_i + v_j) tau`` in one step. (P) is what :func:`least_sensing_radius`
computes and what ``AbstractionController.reset`` checks beside
``check_precision``.

*Not required, stated for the record:* the paper's detection (9) works on the
eps-boxes; for the first contact of a pair to be always in the cell regime
(boxes still disjoint) one would also need
``R > sqrt(2) (2 eps + eta) + (v_i + v_j) tau`` (1.24 m on ``paper``, whose R is
1 m); below it the close-range capsules take over, which is why (P) is the
condition and this is not.

**Speed cap.** If (P) fails for the given ``R`` but ``R > r_i + r_j`` for every
pair, capping every robot's forward speed at

    v_cap = min over pairs (R - r_i - r_j) / (2 tau)

restores (P): ``r_i + r_j + 2 v_cap tau <= R``. The cap is applied to every
input the robot can execute: the local search keeps only inputs with
``|v| <= v_cap``, and the offline controller is wrapped by :class:`CappedPlan`,
which replaces an input above the cap by the best capped input of the same cell
whose whole post has a lower value (sound, for obstacles and progress, by the
same growth-bound argument as the offline controller); where there is none the
robot is off its offline plan and the local search, with capped inputs only,
drives it (slower robots often need more than one step per value level). Every
re-routed plan is wrapped too (:class:`CappedAgent`).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controllers.abstraction.planner import RobotPlan
from controllers.coordination.agent import CoordinationAgent
from zonoenv.scenario import RobotSpec


def v_max_of(robot: RobotSpec) -> float:
    """The robot's largest speed ``|v|`` [m/s]."""
    return max(abs(robot.v_range[0]), abs(robot.v_range[1]))


def stop_problem(index: int, robot: RobotSpec) -> str | None:
    """Why robot ``index`` cannot stand still (naming ``v_range`` or ``omega_range``, the
    value given and the least change that works), or None if it can.

    Stopping (``v = 0, omega = 0``, which keeps a unicycle exactly in place) is the
    controller's safe action: DET stops when no local plan is found, a robot waits for
    a neighbour standing, and every argument of the online guarantee has a stopped
    robot as one admissible choice. A robot whose input box excludes it cannot be
    driven by this design, so it is refused; driving it by one that never stops would
    need a different safety argument (circling in place has no fixed footprint).
    """
    for name, (lo, hi) in (("v_range", robot.v_range), ("omega_range", robot.omega_range)):
        if not lo <= 0.0 <= hi:
            fix = (min(lo, 0.0), max(hi, 0.0))
            return (
                f"robot {index}: {name} [{lo:g}, {hi:g}] excludes 0, so the robot cannot stop; "
                "stopping (v = 0, omega = 0) is the controller's safe action (DET's stop, "
                "waiting for a neighbour, standing in its goal), so it drives only robots "
                f"that can stand still. Least that works: {name} = [{fix[0]:g}, {fix[1]:g}]"
            )
    return None


def least_sensing_radius(robots: Sequence[RobotSpec], tau: float) -> float:
    """``R_min`` of condition (P) [m]: the least sensing radius under which no pair can go
    from out of sensing range to contact within the one step before detection (0 for
    fewer than two robots)."""
    return max(
        (
            a.radius + b.radius + (v_max_of(a) + v_max_of(b)) * tau
            for a, b in itertools.combinations(robots, 2)
        ),
        default=0.0,
    )


def sensing_problem(robots: Sequence[RobotSpec], tau: float, sensing_radius: float) -> str | None:
    """The violation of (P) in words (naming ``sensing_radius``, the value given and the
    least value that works), or None if the radius suffices."""
    need = least_sensing_radius(robots, tau)
    if sensing_radius >= need:
        return None
    pair = max(
        itertools.combinations(range(len(robots)), 2),
        key=lambda p: (
            robots[p[0]].radius
            + robots[p[1]].radius
            + (v_max_of(robots[p[0]]) + v_max_of(robots[p[1]])) * tau
        ),
    )
    a, b = (robots[k] for k in pair)
    return (
        f"sensing_radius {sensing_radius:g} m is below the least value that works, "
        f"{need:.6g} m = r_i + r_j + (v_i + v_j) tau (robots {pair[0]} and {pair[1]}: radii "
        f"{a.radius:g}, {b.radius:g} m, v_max {v_max_of(a):g}, {v_max_of(b):g} m/s, tau "
        f"{tau:g} s): two robots out of range can touch within the one step before they "
        f"detect each other. Use sensing_radius >= {need:.6g}, or "
        "AbstractionController(speed_cap=True) to cap the robots' speed instead"
    )


def speed_cap(robots: Sequence[RobotSpec], tau: float, sensing_radius: float) -> float | None:
    """The forward-speed cap [m/s] under which ``sensing_radius`` satisfies (P), None if no
    positive cap does (some pair's radii alone reach ``R``). ``inf`` if no cap is needed."""
    if sensing_radius >= least_sensing_radius(robots, tau):
        return math.inf
    cap = min(
        (sensing_radius - a.radius - b.radius) / (2.0 * tau)
        for a, b in itertools.combinations(robots, 2)
    )
    return cap if cap > 0 else None


@dataclass(eq=False)
class CappedPlan:
    """A :class:`RobotPlan` whose inputs never exceed ``v_cap`` in ``|v|``.

    Every attribute but :meth:`control` is the wrapped plan's.

    Args:
        plan: the offline controller.
        v_cap: the speed cap [m/s].
    """

    plan: RobotPlan
    v_cap: float
    _choice: dict[tuple, int | None] = field(default_factory=dict, repr=False)

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__"):
            raise AttributeError(name)
        return getattr(self.plan, name)

    def control(self, x: ArrayLike, current: int = 0) -> tuple[NDArray[np.float64] | None, int]:
        """The offline input at ``x`` if its speed is within the cap, else the best capped
        input of the cell whose whole post has a lower value (the offline controller's
        order, :mod:`controllers.abstraction.choice`: least worst value, then least mean
        value, then largest ``|v|``, then least ``|omega|``, then index); ``(None,
        stage)`` if there is none (the robot is then off its offline plan and the capped
        local search drives it)."""
        u, s = self.plan.control(x, current)
        if u is None or abs(u[0]) <= self.v_cap:
            return u, s
        ctrl = self.plan.stages[s].controller
        idx = ctrl.cell(x)
        if idx is None:
            return None, s
        key = (s, *idx)
        if key not in self._choice:
            worst, _ = ctrl.post_values(idx)
            # admissible: within the cap, the whole post winning, and the value drops
            ok = (np.abs(ctrl.posts.u[:, 0]) <= self.v_cap) & (worst < ctrl.value_at(x))
            if ok.any():
                pool = np.flatnonzero(ok)
                self._choice[key] = int(ctrl.input_order(idx, pool)[0])
            else:
                self._choice[key] = None  # the local search takes over
        pick = self._choice[key]
        return (None, s) if pick is None else (ctrl.posts.u[pick].copy(), s)


@dataclass(eq=False)
class CappedAgent(CoordinationAgent):
    """A :class:`CoordinationAgent` whose every plan, re-routes included, is capped."""

    v_cap: float = math.inf

    def __post_init__(self) -> None:
        parent = getattr(super(), "__post_init__", None)
        if parent is not None:
            parent()
        if not isinstance(self.plan, CappedPlan):
            self.plan = CappedPlan(self.plan, self.v_cap)
        self.search.use_plan(self.plan)

    def replace_plan(self, plan: RobotPlan, pose: NDArray[np.float64] | None = None) -> None:
        """Switch to a new offline controller, capped (see ``CoordinationAgent.replace_plan``)."""
        if not isinstance(plan, CappedPlan):
            plan = CappedPlan(plan, self.v_cap)
        super().replace_plan(plan, pose)


__all__ = [
    "CappedAgent",
    "CappedPlan",
    "least_sensing_radius",
    "sensing_problem",
    "speed_cap",
    "stop_problem",
    "v_max_of",
]

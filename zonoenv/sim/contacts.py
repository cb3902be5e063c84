"""What a swept collision check reports, and the certified search against one line.

Shared by :mod:`zonoenv.sim.collision` (obstacles, walls) and
:mod:`zonoenv.sim.pairs` (robot pairs).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from zonoenv.dynamics import flow_one

TOL = 1e-9  # [m] clearance below which a contact is reported
MAX_ITER = 200  # iterations of one certified search before the conservative fallback

OBSTACLE = -1  # ``other`` of a contact with an obstacle
BOUNDARY = -2  # ``other`` of a contact with the workspace boundary


@dataclass(frozen=True)
class Contact:
    """A first contact within one step.

    Attributes:
        robot: index of the robot.
        other: index of the other robot, or :data:`OBSTACLE` / :data:`BOUNDARY`.
        time: ``[s]`` since the start of the step.
    """

    robot: int
    other: int
    time: float


@dataclass(frozen=True)
class Sweep:
    """What :meth:`CollisionWorld.sweep` found for one step.

    Attributes:
        stop_time: ``(n,)`` [s] how long each robot moves in the step (``tau``, or the
            first contact time where collisions stop robots).
        contacts: first contacts, each listed once per robot involved (a
            robot-robot contact appears for both robots).
        obstacle_mask: ``(n,)`` whether the robot touched an obstacle in the step.
        boundary_mask: ``(n,)`` whether the robot touched the boundary in the step.
    """

    stop_time: NDArray[np.float64]
    contacts: tuple[Contact, ...]
    obstacle_mask: NDArray[np.bool_]
    boundary_mask: NDArray[np.bool_]


def line_contact(
    x: float, y: float, th: float, v: float, w: float, tau: float, nx: float, ny: float, b: float
) -> tuple[float, bool]:
    """First time [s] in ``[0, tau]`` at which ``n . c(t) - b`` drops below :data:`TOL`.

    Certified advancement in scalar arithmetic: over ``[t, t + s]``, ``s <= h``,
    the clearance is at least ``g + g1 s - (|v w| h / 2) s``.

    Returns:
        ``(time, converged)``: time is inf without contact; without convergence
        it is the last certified time (a conservative contact).
    """
    acc = abs(v * w)
    t = 0.0
    hint = tau
    for _ in range(MAX_ITER):
        cx, cy, ct = flow_one(x, y, th, v, w, t)
        g = nx * cx + ny * cy - b
        if g < TOL:
            return t, True
        remaining = tau - t
        if remaining <= 0.0:
            return math.inf, True
        g1 = v * (nx * math.cos(ct) + ny * math.sin(ct))
        hmax = min(remaining, 2.0 * g / -g1 if g1 < 0.0 else hint)
        closing = 0.5 * acc * hmax - g1
        s = g / closing if closing > 0.0 else math.inf
        if s >= hmax:
            t = tau if hmax == remaining else t + hmax
            hint = 2.0 * hmax
        else:
            t += s
            hint = 2.0 * s
    return t, False

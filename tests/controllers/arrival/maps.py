"""Generated maps for the arrival layer's failure classes (seeded, small).

* :func:`pocket`: a room with a dead-end corridor (a pocket) whose goals are handed
  out shallowest first, to robots that start in the room shallowest goal first, and one
  robot that starts at the pocket's bottom with its goal in the room: parking in the
  order of arrival boxes in both that robot and the robots bound deeper.
* :func:`shared_goal`: robots on a ring around one small goal region that all of them
  share.

Both return an ordinary validated :class:`~zonoenv.scenario.Scenario` with the shipped
abstraction parameters (eps 0.2 m), radius 0.1 m and sensing radius 1.5 m.
"""

from __future__ import annotations

import math

import numpy as np

from zonoenv.scenario import AbstractionParams, Region, RobotSpec, Scenario

RADIUS = 0.1
_KW = {"radius": RADIUS, "v_range": (0.0, 1.0), "omega_range": (-1.5, 1.5)}


def _scenario(name: str, size: tuple[float, float], obstacles, robots, max_time: float):
    w, h = size
    return Scenario(
        name=name,
        description="generated for the arrival tests",
        tau=0.3,
        max_time=max_time,
        sensing_radius=1.5,
        bounds=((0.0, w), (0.0, h)),
        obstacles=tuple(obstacles),
        robots=tuple(robots),
        abstraction=AbstractionParams(zonotopes=max(9, round(w * h / 2.5))),
    )


def pocket(seed: int = 0, goals: int = 3, width: float = 1.0, pitch: float = 1.0) -> Scenario:
    """A 5 m room on the left, a pocket of ``goals`` goal slots ``pitch`` apart on the right.

    Robot ``k < goals`` starts in the room and is bound for the ``k``-th shallowest goal
    (robot 0 the shallowest, and the earliest to start); robot ``goals`` starts at the
    pocket's bottom and is bound for a goal in the room. ``seed`` jitters the starts,
    the room goal and the pocket's height.
    """
    rng = np.random.default_rng(seed)
    room = 5.0
    depth = pitch * (goals + 1) + 0.3
    w, h = room + depth, 5.0
    yc = round(float(2.5 + rng.uniform(-0.5, 0.5)), 3)
    lo, hi = yc - width / 2, yc + width / 2
    obstacles = [
        Region.box(room, w, 0.0, lo),  # below the pocket
        Region.box(room, w, hi, h),  # above it
    ]
    robots = []
    g = 0.5 * min(width, 0.8) / 2 * 2  # goal side [m]
    for k in range(goals):
        gx = room + pitch * (k + 0.8)
        y = 0.8 + 3.4 * (k + 0.5) / goals + rng.uniform(-0.2, 0.2)
        robots.append(
            RobotSpec(
                start=(round(0.8 + rng.uniform(-0.2, 0.2), 3), round(y, 3), 0.0),
                goal=Region.box(gx - g / 2, gx + g / 2, yc - g / 2, yc + g / 2),
                start_time=0.6 * k,
                **_KW,
            )
        )
    gy = round(float(rng.uniform(1.0, 4.0)), 3)
    robots.append(
        RobotSpec(
            start=(round(w - 0.45, 3), yc, math.pi),
            goal=Region.box(2.2, 2.8, gy - 0.3, gy + 0.3),
            **_KW,
        )
    )
    return _scenario(f"pocket-{seed}", (w, h), obstacles, robots, 90.0)


def shared_goal(seed: int = 0, n: int = 2, side: float = 0.5) -> Scenario:
    """``n`` robots on a ring of radius 2.5 m around one goal box of side ``side`` [m],
    in an open 7 m square; ``seed`` turns the ring and moves the goal."""
    rng = np.random.default_rng(seed)
    c = 3.5 + rng.uniform(-0.3, 0.3, size=2)
    turn = rng.uniform(0, 2 * math.pi)
    goal = Region.box(c[0] - side / 2, c[0] + side / 2, c[1] - side / 2, c[1] + side / 2)
    robots = []
    for k in range(n):
        a = turn + 2 * math.pi * k / n
        x, y = c[0] + 2.5 * math.cos(a), c[1] + 2.5 * math.sin(a)
        robots.append(
            RobotSpec(start=(round(x, 3), round(y, 3), round(a + math.pi, 3)), goal=goal, **_KW)
        )
    return _scenario(f"shared-{seed}", (7.0, 7.0), [], robots, 60.0)

"""Small generated maps for the realisability tests: docking goals, doors, robots that cannot stop.

Each generator is parameterised by the quantity whose boundary the tests probe, and
builds a validated :class:`~zonoenv.scenario.Scenario` with the shipped abstraction
(eps 0.2 m, eta 0.05 m, inputs 0.1, tau 0.3 s) and robots of radius 0.1 m.
"""

from __future__ import annotations

import math

from zonoenv.scenario import AbstractionParams, Region, RobotSpec, Scenario

WALL = 0.2  # [m] wall thickness
PARAMS = AbstractionParams(eps=0.2, zonotopes=6)


def docking(
    reach: float, near: float = 0.12, n_robots: int = 3, side: float = 0.3, seed: int = 0
) -> Scenario:
    """A 5 x 3 m room with a 4 m wall across it at y = 2, and "docking" goals under it:
    each robot's goal is a box ``side`` [m] wide along the wall that spans from ``near``
    to ``reach`` [m] below the wall's face, so the robot must bring its centre within
    ``reach`` of the wall.

    Args:
        reach: [m] from the wall face to the goal's far edge.
        near: [m] from the wall face to the goal's near edge (``< reach``).
        n_robots: 1 to 3 robots, goals 1.5 m apart along the wall.
        side: [m] the goals' extent along the wall.
        seed: shifts the goals and starts along the wall by up to 0.2 m.
    """
    shift = 0.05 * (seed % 5)
    robots = []
    for k in range(n_robots):
        gx = 1.0 + 1.5 * k + shift
        goal = Region.box(gx - side / 2, gx + side / 2, 2.0 - reach, 2.0 - near)
        robots.append(RobotSpec(start=(gx - 0.3, 0.6, math.pi / 2), goal=goal))
    return Scenario(
        name=f"docking_{near:g}_{reach:g}",
        tau=0.3,
        max_time=60.0,
        sensing_radius=1.0,
        bounds=((0.0, 5.0), (0.0, 3.0)),
        obstacles=(Region.box(0.5, 4.5, 2.0, 2.0 + WALL),),
        robots=tuple(robots),
        abstraction=PARAMS,
    )


def door(width: float, n_robots: int = 2) -> Scenario:
    """Two 3 x 3 m rooms joined by one door of ``width`` [m] in a 0.2 m wall at x = 3;
    robots start in the left room and go to the right one.

    Args:
        width: [m] the door's opening.
        n_robots: 1 or 2.
    """
    y0, y1 = 1.5 - width / 2, 1.5 + width / 2
    walls = (Region.box(3.0, 3.0 + WALL, 0.0, y0), Region.box(3.0, 3.0 + WALL, y1, 3.0))
    robots = tuple(
        RobotSpec(
            start=(1.0, 0.8 + 1.4 * k, 0.0), goal=Region.box(4.7, 5.3, 0.5 + 1.4 * k, 1.1 + 1.4 * k)
        )
        for k in range(n_robots)
    )
    return Scenario(
        name=f"door_{width:g}",
        tau=0.3,
        max_time=90.0,
        sensing_radius=1.0,
        bounds=((0.0, 6.2), (0.0, 3.0)),
        obstacles=walls,
        robots=robots,
        abstraction=AbstractionParams(eps=0.2, zonotopes=8),
    )


def open_room(
    v_range: tuple[float, float], omega_range: tuple[float, float] = (-1.5, 1.5)
) -> Scenario:
    """A 4 x 3 m empty room with two robots of the given input box crossing it."""
    robots = tuple(
        RobotSpec(
            start=(0.8, 0.8 + 1.4 * k, 0.0),
            goal=Region.box(2.9, 3.5, 0.5 + 1.4 * k, 1.1 + 1.4 * k),
            v_range=v_range,
            omega_range=omega_range,
        )
        for k in range(2)
    )
    return Scenario(
        name="open_room",
        tau=0.3,
        max_time=40.0,
        sensing_radius=1.0,
        bounds=((0.0, 4.0), (0.0, 3.0)),
        robots=robots,
        abstraction=PARAMS,
    )

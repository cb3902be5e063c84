"""The scenario dataclass :class:`Scenario`, validated on construction.

Its parts (:class:`~zonoenv.scenario.parts.Region`, robots, defaults, controller
parameters) are in :mod:`zonoenv.scenario.parts`; the rules it is checked
against in :mod:`zonoenv.scenario.validate`; the manual and the file schema in
:mod:`zonoenv.scenario`, which re-exports everything.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, replace
from functools import cached_property
from typing import Any

import shapely
from shapely.geometry import Polygon
from shapely.geometry.base import BaseGeometry

from zonoenv.geometry import free_space
from zonoenv.scenario.parts import (
    AbstractionParams,
    NamedRegion,
    Region,
    RobotDefaults,
    RobotSpec,
    _mat,
    _num,
    _set,
)
from zonoenv.scenario.toml_write import to_dict
from zonoenv.scenario.validate import validate


@dataclass(frozen=True)
class Scenario:
    """A multi-robot scenario: reach-avoid goals or LTLf tasks. Validated on construction.

    Attributes:
        name: short identifier.
        description: free text.
        tau: control period ``[s]``; one env step.
        max_time: episode limit ``[s]``.
        sensing_radius: ``[m]`` R: robots within this distance sense each other.
        bounds: ``((xmin, xmax), (ymin, ymax))`` of the rectangular workspace [m].
        obstacles: obstacle regions.
        robots: the robots.
        regions: the named regions that task formulas refer to.
        robot_defaults: the file's defaults table (kept so that dump round-trips).
        abstraction: optional controller parameters.
    """

    name: str
    tau: float
    max_time: float
    sensing_radius: float
    bounds: tuple[tuple[float, float], tuple[float, float]]
    robots: tuple[RobotSpec, ...]
    obstacles: tuple[Region, ...] = ()
    description: str = ""
    regions: tuple[NamedRegion, ...] = ()
    robot_defaults: RobotDefaults | None = None
    abstraction: AbstractionParams | None = None

    def __post_init__(self) -> None:
        seq = (list, tuple)
        _set(
            self,
            tau=_num(self.tau),
            max_time=_num(self.max_time),
            sensing_radius=_num(self.sensing_radius),
            bounds=_mat(self.bounds),
            robots=tuple(self.robots) if isinstance(self.robots, seq) else self.robots,
            obstacles=tuple(self.obstacles) if isinstance(self.obstacles, seq) else self.obstacles,
            regions=tuple(self.regions) if isinstance(self.regions, seq) else self.regions,
        )
        validate(self)

    # -- derived geometry -------------------------------------------------------------

    @property
    def n_robots(self) -> int:
        """Number of robots."""
        return len(self.robots)

    @cached_property
    def workspace(self) -> Polygon:
        """The workspace rectangle."""
        (x0, x1), (y0, y1) = self.bounds
        return shapely.box(x0, y0, x1, y1)

    @cached_property
    def obstacle_union(self) -> BaseGeometry:
        """The union of all obstacles (may be empty)."""
        if not self.obstacles:
            return shapely.GeometryCollection()
        return shapely.union_all([o.polygon for o in self.obstacles])

    @property
    def has_tasks(self) -> bool:
        """Whether some robot has an LTLf task (rather than a goal)."""
        return any(r.task is not None for r in self.robots)

    def free_space(self, margin: float) -> BaseGeometry:
        """Disk centres of radius ``margin`` [m] clear of the obstacles and the boundary."""
        return free_space(self.workspace, self.obstacle_union, margin)

    def fingerprint(self) -> str:
        """A SHA-256 of the scenario's content, for caches keyed by scenario.

        It hashes the file form's nested dict as canonical JSON (sorted keys, every
        float in its shortest exact form), not the TOML text, so that the writer's
        layout can change without moving a fingerprint.
        """
        text = json.dumps(to_dict(self), sort_keys=True, separators=(",", ":"), allow_nan=False)
        return hashlib.sha256(text.encode()).hexdigest()

    def replace(self, **changes: Any) -> Scenario:
        """A validated copy with some fields changed (``dataclasses.replace``)."""
        return replace(self, **changes)


__all__ = ["AbstractionParams", "NamedRegion", "Region", "RobotDefaults", "RobotSpec", "Scenario"]

"""The passages of a map: the parts of the free space where two robots cannot pass.

A *passage* is a resource of the arrival layer used one direction at a time
(:mod:`.board`). Found once per map at reset, from the geometry alone:

* **Narrow parts.** The free space minus its morphological opening by a square of side
  ``PASSAGE_WIDTH`` (mitre joins, so box-shaped rooms open back exactly): every part
  narrower than that. Parts of at least ``PASSAGE_WIDTH**2 / 2`` are *corridors*
  (two mouths), *junctions* (more) or *pockets* (one mouth: a dead end); a mouth is
  where the part touches the wide free space, at the centroid of the touching piece.
* **Doors.** A smaller narrow part that is a rectangle at most ``WALL_MAX`` across and
  under ``PASSAGE_WIDTH`` along the wall, with free space ``DOOR_DEPTH`` deep on both
  sides, is a gap in a thin wall: its zone is the gap grown across the wall by
  ``DOOR_DEPTH`` each side (so a robot is seen entering before it reaches the gap) and
  its two mouths are the zone's ends. Other small parts (slivers along walls) are none.

Each passage has an *apron*, its zone with discs of radius ``APRON`` (``DOOR_APRON``
for doors) around its mouths: a robot waiting for a passage stands outside it, so
robots coming out can pass.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry.base import BaseGeometry

from controllers.arrival.arms import OUTSIDE, Arms, find_arms

PASSAGE_WIDTH = 1.6  # [m] free width below which two robots are taken not to pass
WALL_MAX = 0.5  # [m] thickest wall whose gap is taken for a door
DOOR_DEPTH = 0.5  # [m] a door's zone reaches this far from the wall's centre line
APRON = 1.0  # [m] radius of the waiting-free disc around a corridor's or junction's mouth
DOOR_APRON = 0.6  # [m] the same around a door's mouth (rooms are small)


class PassageKind(str, Enum):
    """The shape of a passage, by its number of mouths (doors by their geometry)."""

    POCKET = "pocket"
    CORRIDOR = "corridor"
    JUNCTION = "junction"
    DOOR = "door"

    def __str__(self) -> str:
        return self.value


@dataclass(frozen=True, eq=False)
class Passage:
    """One passage of a map.

    Attributes:
        index: its number among the map's passages.
        kind: pocket, corridor, junction or door.
        zone: the passage (prepared polygon).
        apron: the zone with the discs around its mouths (prepared).
        mouths: ``(K, 2)`` mouth centres [m].
        apron_radius: the radius of the apron's discs [m].
        arms: a junction's arms (:mod:`.arms`), None for the other kinds.
    """

    index: int
    kind: PassageKind
    zone: BaseGeometry
    apron: BaseGeometry
    mouths: NDArray[np.float64]
    apron_radius: float = APRON
    arms: Arms | None = None

    @property
    def in_file(self) -> bool:
        """Whether robots that enter at one mouth go in one at a time in a fixed order
        (every passage but a junction, whose arms merge and cross)."""
        return self.kind is not PassageKind.JUNCTION

    def contains(self, x: float, y: float) -> bool:
        """Whether the point lies in the zone."""
        return bool(shapely.contains_xy(self.zone, x, y))

    def arm(self, x: float, y: float) -> int:
        """The mouth whose arm ``(x, y)`` [m] lies in, ``HUB`` where the arms meet, or
        ``OUTSIDE`` (also for every passage but a junction, which has no arms)."""
        return self.arms.of(x, y) if self.arms is not None else OUTSIDE

    def nearest_mouth(self, point: NDArray[np.float64]) -> int:
        """The index of the mouth nearest to ``point`` ``(2,)`` [m] (-1 without mouths)."""
        if not len(self.mouths):
            return -1
        d = np.hypot(self.mouths[:, 0] - point[0], self.mouths[:, 1] - point[1])
        return int(np.argmin(d))


def free_of(bounds: tuple, obstacles: BaseGeometry | None) -> BaseGeometry:
    """The workspace ``((x0, x1), (y0, y1))`` minus the obstacles."""
    (x0, x1), (y0, y1) = bounds
    free = shapely.box(x0, y0, x1, y1)
    if obstacles is not None and not obstacles.is_empty:
        free = free.difference(obstacles)
    return free


def narrow_parts(
    bounds: tuple, obstacles: BaseGeometry | None, width: float = PASSAGE_WIDTH
) -> list[BaseGeometry]:
    """Every part of the free space narrower than ``width`` [m] (see the module docstring)."""
    free = free_of(bounds, obstacles)
    h = width / 2
    wide = free.buffer(-h, join_style="mitre").buffer(h, join_style="mitre")
    return list(shapely.get_parts(free.difference(wide)))


def find_passages(
    bounds: tuple, obstacles: BaseGeometry | None, width: float = PASSAGE_WIDTH
) -> list[Passage]:
    """The passages of a map: corridors, junctions and pockets first, then doors.

    Args:
        bounds: ``((x0, x1), (y0, y1))`` of the workspace [m].
        obstacles: the union of the obstacles, or None.
        width: [m] the free width below which two robots do not pass.
    """
    free = free_of(bounds, obstacles)
    parts = narrow_parts(bounds, obstacles, width)
    large = [p for p in parts if p.area >= width * width / 2]
    rest = free.difference(shapely.union_all(large)) if large else free
    out: list[Passage] = []
    for zone in large:
        touch = zone.buffer(1e-3).intersection(rest)
        pts = [p.centroid for p in shapely.get_parts(touch) if p.area > 1e-6]
        mouths = np.array([(p.x, p.y) for p in pts], dtype=np.float64).reshape(-1, 2)
        k = len(mouths)
        kind = (
            PassageKind.POCKET
            if k <= 1
            else PassageKind.CORRIDOR
            if k == 2
            else PassageKind.JUNCTION
        )
        arms = find_arms(zone, mouths, width) if kind is PassageKind.JUNCTION else None
        out.append(_passage(len(out), kind, zone, mouths, APRON, arms))
    if obstacles is None or obstacles.is_empty:
        return out
    for part in parts:
        if part.area >= width * width / 2:
            continue
        # drop the zero-width slivers that the opening leaves along walls
        part = part.buffer(-1e-4, join_style="mitre").buffer(1e-4, join_style="mitre")
        for gap in shapely.get_parts(part):
            door = _door(gap, free, width)
            if door is not None:
                out.append(_passage(len(out), PassageKind.DOOR, *door, DOOR_APRON))
    return out


def _passage(
    index: int,
    kind: PassageKind,
    zone: BaseGeometry,
    mouths: NDArray,
    apron_radius: float,
    arms: Arms | None = None,
) -> Passage:
    discs = [shapely.Point(p).buffer(apron_radius) for p in mouths]
    apron = zone.union(shapely.union_all(discs)) if discs else zone
    shapely.prepare(zone)
    shapely.prepare(apron)
    return Passage(index, kind, zone, apron, mouths, apron_radius, arms)


def _door(
    gap: BaseGeometry, free: BaseGeometry, width: float
) -> tuple[BaseGeometry, NDArray[np.float64]] | None:
    """``(zone, mouths)`` of a door whose gap is ``gap``, or None if it is no door."""
    if gap.area < 1e-3:
        return None
    rect = gap.minimum_rotated_rectangle
    if rect.area > 1.05 * gap.area:
        return None  # not a rectangle: a sliver of some other shape
    c = np.asarray(rect.exterior.coords)[:4]
    e1, e2 = c[1] - c[0], c[2] - c[1]
    l1, l2 = float(np.hypot(*e1)), float(np.hypot(*e2))
    thick, along = (e1, e2) if l1 <= l2 else (e2, e1)
    t, a = min(l1, l2), max(l1, l2)
    if t > WALL_MAX or a >= width:
        return None
    axis, u = thick / t, along / a
    centre = c.mean(axis=0)
    half_t, half_a = t / 2 + DOOR_DEPTH, a / 2
    corners = [centre + sx * half_t * axis + sy * half_a * u for sx, sy in _CORNERS]
    zone = shapely.Polygon(corners)
    if zone.difference(free).area > 1e-6:
        return None  # no room on both sides: not a door between two rooms
    mouths = np.array([centre - half_t * axis, centre + half_t * axis])
    return zone, mouths


_CORNERS = ((-1, -1), (1, -1), (1, 1), (-1, 1))


__all__ = [
    "APRON",
    "DOOR_APRON",
    "DOOR_DEPTH",
    "PASSAGE_WIDTH",
    "WALL_MAX",
    "Passage",
    "PassageKind",
    "find_passages",
    "free_of",
    "narrow_parts",
]

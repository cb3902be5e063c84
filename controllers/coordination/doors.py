"""Door claims: one-way traffic through doors in thin walls (beyond the paper).

A door (a 1 m gap in a 0.2 m wall between two rooms) is too narrow for two robots
to pass, but too short to be a narrow passage of
:func:`~controllers.coordination.reservations.narrow_passages` (its gap is dropped
there). Without claims, robots that meet at a door from both sides stand nose to
nose in it: measured on ``doorways:n_robots=10`` (seed 1990548236), four robots
at one door took refuges over and over (36 deadlock attempts) until the time
limit. Here every door becomes a passage of the fleet's
:class:`~controllers.coordination.passages.PassageBoard` (first come first
served claims, holds, right of way inside), with these changes for doors:

* **Zone and mouths.** The door's zone is its gap grown along the door's axis
  (across the wall) by ``DOOR_DEPTH`` on each side, so a robot's prediction is
  seen entering it before it reaches the gap; its two mouths are the zone's ends.
* **Traversal by cells.** A door lies in the overlap of two covering cells of
  the rooms on its two sides, and no cell has a tenth of its area in it, so the
  cell test of corridors never sees it. A route *crosses* a door where two
  consecutive route cells both meet the gap and lie on the two sides of the wall;
  the crossing must be at most ``DOOR_AHEAD`` cells ahead to be requested (a
  request farther out would hold up the robots at the door for a robot that is
  rooms away). Entry and exit are the mouths on the two cells' sides.
* **Granted at the door only.** A door's manager (the reservation table every
  robot within ``DOOR_REACH`` of the door talks to) grants only the robots
  within its reach: a robot elsewhere, that knows of no one, would grant itself
  and meet a robot granted at the door head-on. Every grant of a door is then
  given by one table, which serialises them (:meth:`PassageBoard._managed`).
* **A small apron, released when stuck.** Rooms are 4 m: a robot waiting for a
  door stands ``DOOR_APRON`` (0.6 m, corridors 1 m) from its mouth, nearer the
  door and out of the room's middle, and a robot out of the door that makes no
  progress for ``DOOR_STUCK`` steps in the apron (often: a robot waiting for it
  stands in its way) releases the door, so that robot gets it and goes. No refuge
  is taken out of a door's exit (:mod:`exits` clears corridor and junction mouths only).

Measured (``zonoenv bench``, 20 episodes, seed 0, 2026-12-15, on a shared 2-core
machine) on ``doorways:n_robots=10``: every robot arrives in 15/20 episodes
without door claims, 16/20 with a 1 m apron and no release, 18/20 as here; on 20
other layouts (seeds 1-20, same start noise) 15/20 without, 18/20 as here. In
the two bench episodes left a robot parked at its goal (next to a door, or
between two doors) leaves the robots behind it no plan (the planned-around box
of a parked robot, ``DeadlockResolver._avoid_parked``): not a door meeting. With
routes around parked robots (:mod:`parked_routes`), the parking order
(:mod:`parking`) and no refuge through a door another robot holds
(:func:`crosses_held_door`; two robots nose to nose at a door, each one's refuge
behind the other) all 20 arrive (2026-12-24).

As for corridors, only waits are added (a hold is a stop), so the safety argument
of :mod:`agent` holds unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry.base import BaseGeometry

from controllers.coordination.messages import EventLog
from controllers.coordination.passages import Claim, PassageBoard, passage_mouths
from controllers.coordination.reservations import PASSAGE_WIDTH, narrow_parts

DOOR_DEPTH = 0.5  # [m] a door's zone reaches this far from the wall's centre line
DOOR_AHEAD = 1  # a door crossing at most this many route cells ahead is requested
DOOR_REACH = 2.5  # [m] a door's manager talks to the robots within this of its zone
WALL_MAX = 0.5  # [m] thickest wall whose gap is taken for a door
DOOR_APRON = 0.6  # [m] radius of a door's apron around each mouth (corridors: 1 m)
DOOR_STUCK = 5  # steps without progress after which a robot out of a door releases it


@dataclass(frozen=True, eq=False)
class Door:
    """One door.

    Attributes:
        gap: the free gap in the wall (prepared polygon).
        zone: the gap grown along ``axis`` by ``DOOR_DEPTH`` each side (prepared).
        centre: ``(2,)`` the gap's centre [m].
        axis: ``(2,)`` unit vector across the wall.
        mouths: ``(2, 2)`` the zone's two ends [m]: ``centre -/+ depth * axis``.
    """

    gap: BaseGeometry
    zone: BaseGeometry
    centre: NDArray[np.float64]
    axis: NDArray[np.float64]
    mouths: NDArray[np.float64]

    def side(self, pts: NDArray[np.float64]) -> NDArray[np.int64]:
        """``(K,)`` which side of the wall each point ``(K, 2)`` lies: 0 or 1 (its mouth)."""
        d = (np.asarray(pts, dtype=np.float64).reshape(-1, 2) - self.centre) @ self.axis
        return (d > 0).astype(np.int64)


def find_doors(
    bounds: tuple,
    obstacles: BaseGeometry | None,
    width: float = PASSAGE_WIDTH,
    depth: float = DOOR_DEPTH,
) -> list[Door]:
    """The doors of a map: gaps narrower than ``width`` [m] in walls at most ``WALL_MAX``
    thick, with free space on both sides ``depth`` [m] deep.

    A door is a part of the narrow free space (:func:`narrow_parts`) too small to be a
    narrow passage that is a rectangle (its minimum rotated rectangle has its area),
    at most ``WALL_MAX`` across and under ``width`` along the wall; its zone (the
    rectangle grown across the wall by ``depth`` each side) must lie in the free space.

    Args:
        bounds: ``((x0, x1), (y0, y1))`` of the workspace [m].
        obstacles: the union of the obstacles, or None (no doors).
    """
    if obstacles is None or obstacles.is_empty:
        return []
    (x0, x1), (y0, y1) = bounds
    free = shapely.box(x0, y0, x1, y1).difference(obstacles)
    out = []
    for part in narrow_parts(bounds, obstacles, width):
        if part.area >= width * width / 2:
            continue  # a narrow passage (corridor)
        # drop the zero-width slivers that the opening leaves along walls
        part = part.buffer(-1e-4, join_style="mitre").buffer(1e-4, join_style="mitre")
        for gap in shapely.get_parts(part):
            door = _door(gap, free, width, depth)
            if door is not None:
                out.append(door)
    return out


def _door(gap: BaseGeometry, free: BaseGeometry, width: float, depth: float) -> Door | None:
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
    axis = thick / t
    centre = c.mean(axis=0)
    half_t, half_a = t / 2 + depth, a / 2
    u = along / a
    corners = [centre + sx * half_t * axis + sy * half_a * u for sx, sy in _CORNERS]
    zone = shapely.Polygon(corners)
    if zone.difference(free).area > 1e-6:
        return None  # no room on both sides: not a door between two rooms
    shapely.prepare(gap)
    shapely.prepare(zone)
    mouths = np.array([centre - (t / 2 + depth) * axis, centre + (t / 2 + depth) * axis])
    return Door(gap, zone, centre, axis, mouths)


_CORNERS = ((-1, -1), (1, -1), (1, 1), (-1, 1))


@dataclass(eq=False)
class DoorBoard(PassageBoard):
    """A :class:`PassageBoard` whose last ``len(doors)`` passages are doors.

    Args (besides the board's):
        doors: the doors, in the order of their passages at the end of ``zones``.
    """

    doors: list[Door] = field(default_factory=list)
    _door_cells: list[tuple[dict[int, int]]] = field(default_factory=list)
    _groups: list[set[str]] = field(default_factory=list)

    def __post_init__(self) -> None:
        super().__post_init__()
        for k in range(self.first_door, len(self.zones)):
            discs = [shapely.Point(p).buffer(DOOR_APRON) for p in self.mouths[k]]
            apron = self.zones[k].union(shapely.union_all(discs))
            shapely.prepare(apron)
            self.aprons[k] = apron

    @property
    def first_door(self) -> int:
        """Index of the first door among the passages."""
        return len(self.zones) - len(self.doors)

    def is_door(self, k: int) -> bool:
        """Whether passage ``k`` is a door."""
        return k >= self.first_door

    def cell_inside(self, k: int) -> NDArray[np.bool_]:
        """As the board's, but no cell lies in a door (doors are crossed, see
        :meth:`traversal`)."""
        if self.is_door(k):
            return np.zeros(len(self.centres), dtype=bool)
        return super().cell_inside(k)

    def door_cells(self, d: int) -> dict[int, int]:
        """Covering cells that meet door ``d``'s gap -> the side (mouth) of their centroid."""
        while len(self._door_cells) < len(self.doors):
            door = self.doors[len(self._door_cells)]
            polys = np.asarray(self.polygons, dtype=object)
            hit = np.flatnonzero(shapely.intersects(polys, door.gap)) if len(polys) else []
            sides = door.side(self.centres[hit]) if len(hit) else []
            self._door_cells.append({int(c): int(s) for c, s in zip(hit, sides, strict=True)})
        return self._door_cells[d]

    def _traversal(self, plan, stage: int) -> tuple[int, int, int, int] | None:
        """The board's (corridors), or a door crossed within ``DOOR_AHEAD`` cells if nearer:
        ``(passage, entry, exit, cells_ahead)`` (the board's :meth:`traversal` caches it)."""
        best = super()._traversal(plan, stage)
        cells = [st.cell for st in plan.stages[stage : stage + DOOR_AHEAD + 2]]
        if self.polygons is not None:
            for j in range(len(cells) - 1):
                if best is not None and best[3] <= j:
                    break
                hit = self._crossing(cells[j], cells[j + 1])
                if hit is not None:
                    d, entry, exit_ = hit
                    best = (self.first_door + d, entry, exit_, j)
                    break
        return best

    def _crossing(self, a: int, b: int) -> tuple[int, int, int] | None:
        for d in range(len(self.doors)):
            cells = self.door_cells(d)
            sa, sb = cells.get(a), cells.get(b)
            if sa is not None and sb is not None and sa != sb:
                return d, sa, sb
        return None

    def _reach_areas(self) -> list[BaseGeometry]:
        if not self._areas:
            for k, zone in enumerate(self.zones):
                area = zone.buffer(DOOR_REACH if self.is_door(k) else self.reach)
                shapely.prepare(area)
                self._areas.append(area)
        return self._areas

    def _managed(self, agents: dict, live: list[str]) -> list[set[str]]:
        self._groups = super()._managed(agents, live)
        return self._groups

    def _own_claim(
        self, name: str, ag, step: int, now: float, heard: set[int] | None = None
    ) -> None:
        super()._own_claim(name, ag, step, now, heard)
        c = self.tables[name][name]
        if c.passage < 0 or not self.is_door(c.passage) or c.state != "inside":
            return
        pose = getattr(ag, "pose", None)
        if pose is None or shapely.contains_xy(self.zones[c.passage], pose[0], pose[1]):
            return
        if getattr(ag, "no_progress", 0) >= DOOR_STUCK:
            # out of the door but stuck in its apron: let the robots waiting go
            self.log.event(now, name, "release", None, passage=c.passage, detail="stuck")
            self.tables[name][name] = Claim(name, ag.index, step)
            ag.stop_rank = 0

    def blocker(self, name: str, mine: Claim, step: int | None = None) -> str | None:
        """As the board's; besides, a door is granted only to the robots its manager
        reaches (``"passage"`` for one farther out)."""
        k = mine.passage
        if k >= 0 and self.is_door(k) and self._groups and name not in self._groups[k]:
            return "passage"
        return super().blocker(name, mine, step)


def is_door(board: PassageBoard, k: int) -> bool:
    """Whether passage ``k`` of ``board`` is a door."""
    return isinstance(board, DoorBoard) and board.is_door(k)


def crosses_held_door(board: PassageBoard | None, plan, name: str) -> bool:
    """Whether ``plan``'s way (from its first stage) crosses a door that a robot other
    than ``name`` holds (granted or inside) in ``name``'s table of ``board``: a refuge
    there is refused (``DeadlockResolver._take_refuge``), the robot would wait at the
    door for the very robot it gives way to. Measured on ``doorways:n_robots=10``
    layout 53535937: two robots nose to nose at a door, each one's refuge behind the
    other, took refuges in turn until the time limit."""
    if board is None:
        return False
    trav = board.traversal(plan, 0)
    if trav is None or not is_door(board, trav[0]):
        return False
    for who, c in board.tables.get(name, {}).items():
        if who != name and c.passage == trav[0] and c.state in ("granted", "inside"):
            return True
    return False


def passage_board(
    zones: list[BaseGeometry],
    doors: list[Door],
    scenario,
    polygons: list,
    log: EventLog,
    reach: float | None,
) -> PassageBoard:
    """The fleet's board for a map's narrow passages ``zones`` and ``doors``: a
    :class:`DoorBoard` if there are doors, else a plain :class:`PassageBoard`.

    Args:
        zones: :func:`~controllers.coordination.reservations.narrow_passages` of the map.
        doors: :func:`find_doors` of the map.
        scenario: the scenario (bounds and obstacles).
        polygons: the covering cells.
        log: the episode's event log.
        reach: the managers' reach [m] (None: relaying only).
    """
    centres = np.array([(p.centroid.x, p.centroid.y) for p in polygons], dtype=np.float64)
    centres = centres.reshape(-1, 2)
    mouths = passage_mouths(list(zones), scenario.bounds, scenario.obstacle_union) if zones else []
    if not doors:
        return PassageBoard(list(zones), mouths, centres, log, reach=reach, polygons=polygons)
    return DoorBoard(
        list(zones) + [d.zone for d in doors],
        list(mouths) + [d.mouths for d in doors],
        centres,
        log,
        reach=reach,
        polygons=polygons,
        doors=list(doors),
    )


__all__ = [
    "DOOR_AHEAD",
    "DOOR_DEPTH",
    "DOOR_REACH",
    "Door",
    "DoorBoard",
    "crosses_held_door",
    "find_doors",
    "is_door",
    "passage_board",
]

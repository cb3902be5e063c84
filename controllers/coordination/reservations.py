"""Priority inheritance: a blocked robot asks the lower-priority robots in its way to
make way (beyond the paper, in the spirit of PIBT).

The paper's priority rule lets the higher-priority robot of a conflict go first,
but a lower-priority robot that *stands* in its way (stopped, waiting, or simply
slower to leave) makes it stop too: both stand, and only the deadlock resolver,
``deadlock_steps`` later, gets them moving. Here the higher-priority robot does
what PIBT's priority inheritance does instead, within one control period:

1. **Ask.** A robot that ends its decision standing (STOP or WAIT) puts into its
   final message the swept eps-boxes of the path it *wanted* (its intention
   before the decision, ``Message.wanted``) and the names of the lower-priority
   robots whose current eps-box meets that path (``Message.push``). Both come
   from its own prediction and its neighbours' messages, so a message within R
   carries them like every other field.
2. **Make way.** A robot named in the ``push`` of a higher-priority neighbour
   (it decides later in the same period, so it has that final message) adds the
   asker's wanted boxes to the constraints of the *last* step of its horizon
   and searches (problem (11), preferring plans that move): a plan it finds ends
   out of the asker's way within N steps. It follows it as a DET plan (a
   ``make_way`` event). If none exists it decides as before; it may in turn ask
   the robots in its own way (the request is inherited down the priority order).

**Narrow passages** (:func:`narrow_passages`, :func:`passage_holder`). Where the
free space is too narrow for two robots to pass at the abstraction's resolution
(corridors, the arms and crossing of a junction), two robots that meet inside
stand nose to nose, and a crossing fills up until nothing moves. So a robot
outside such a passage does not enter it while a robot it hears (a neighbour's
message) is inside it going another way (not within 60 degrees of its own
direction: robots in file may follow each other), or while a higher-priority
neighbour's final decision enters it; it stands where it is (mode ``WAIT``, a
``hold`` event) instead, for at most ``HOLD_STEPS`` steps in a row. A robot
inside never holds. Lower-priority robots decide after the higher ones and see
their final messages, so of two robots about to enter the lower one holds.

When the deadlock resolver has a :class:`~controllers.coordination.passages.PassageBoard`
(every map with a narrow passage), ``zones`` is a robot's
:class:`~controllers.coordination.passages.PassageView` and the hold follows the whole
passage's claims instead (:mod:`passages`: first come first served, relayed over the
sensing graph, so a passage longer than R is reserved too).

Only constraints are added, never removed (a hold is a stop, and a robot that
stops is avoided by everyone), so everything that keeps robots apart
(``agent``'s induction over the priority order) holds unchanged.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry.base import BaseGeometry

from controllers.coordination.messages import Message
from controllers.coordination.search import Constraints


def push_targets(wanted: NDArray[np.float64], neighbours: list) -> frozenset[str]:
    """Lower-priority acting neighbours whose current eps-box meets the wanted path.

    Args:
        wanted: ``(N, 4)`` swept eps-boxes (grid units) of the path the robot wanted.
        neighbours: this step's :class:`~controllers.coordination.agent.Neighbour` list.
    """
    out = []
    w = np.asarray(wanted)
    if not len(w):
        return frozenset()
    for nb in neighbours:
        msg = nb.message
        if nb.higher or msg is None or msg.box0 is None:
            continue
        b = msg.box0
        if np.any((w[:, 0] <= b[1]) & (b[0] <= w[:, 1]) & (w[:, 2] <= b[3]) & (b[2] <= w[:, 3])):
            out.append(nb.name)
    return frozenset(out)


def pushers(name: str, neighbours: list) -> list[Message]:
    """Final messages of higher-priority neighbours that ask ``name`` to make way."""
    return [
        nb.message
        for nb in neighbours
        if nb.higher
        and nb.message is not None
        and nb.message.wanted is not None
        and name in nb.message.push
    ]


def make_way_constraints(
    cons: Constraints | None, asks: list[Message], horizon: int
) -> Constraints:
    """``cons`` with the askers' wanted boxes added to the last step ``N - 1``."""
    base = cons.boxes if cons is not None else [np.zeros((0, 4))] * horizon
    boxes = [np.asarray(b).reshape(-1, 4) for b in base]
    extra = np.concatenate([np.asarray(m.wanted).reshape(-1, 4) for m in asks])
    boxes[horizon - 1] = np.concatenate([boxes[horizon - 1], extra])
    if cons is None:
        return Constraints(boxes=boxes)
    return replace(cons, boxes=boxes)


PASSAGE_WIDTH = 1.6  # [m] free width below which two robots are taken not to pass
HOLD_STEPS = 100  # a robot holds at most this many steps in a row, then enters anyway


def narrow_parts(
    bounds: tuple, obstacles: BaseGeometry | None, width: float = PASSAGE_WIDTH
) -> list[BaseGeometry]:
    """Every part of the free space narrower than ``width`` [m], large or small.

    The free space minus its morphological opening by a square of side ``width``
    (mitre joins: box-shaped rooms open back exactly).

    Args:
        bounds: ``((x0, x1), (y0, y1))`` of the workspace [m].
        obstacles: the union of the obstacles, or None.
    """
    (x0, x1), (y0, y1) = bounds
    free = shapely.box(x0, y0, x1, y1)
    if obstacles is not None and not obstacles.is_empty:
        free = free.difference(obstacles)
    h = width / 2
    wide = free.buffer(-h, join_style="mitre").buffer(h, join_style="mitre")
    return list(shapely.get_parts(free.difference(wide)))


def narrow_passages(
    bounds: tuple, obstacles: BaseGeometry | None, width: float = PASSAGE_WIDTH
) -> list[BaseGeometry]:
    """Parts of the free space narrower than ``width`` [m] (prepared polygons).

    The parts of :func:`narrow_parts` of at least ``width**2 / 2`` [m^2]; smaller
    ones (door gaps in thin walls, slivers) are dropped here: the doors among them
    get claims of their own (:func:`~controllers.coordination.doors.find_doors`).

    Args:
        bounds: ``((x0, x1), (y0, y1))`` of the workspace [m].
        obstacles: the union of the obstacles, or None.
    """
    parts = [p for p in narrow_parts(bounds, obstacles, width) if p.area >= width * width / 2]
    for p in parts:
        shapely.prepare(p)
    return parts


def _inside(zone: BaseGeometry, pts: NDArray[np.float64]) -> NDArray[np.bool_]:
    return shapely.contains_xy(zone, pts[:, 0], pts[:, 1])


def passage_holder(states: NDArray[np.float64], zones: list, neighbours: list) -> str | None:
    """The neighbour for which a robot about to enter a narrow passage must wait, or None.

    Args:
        states: ``(N + 1, 3)`` the robot's predicted poses (its intention).
        zones: :func:`narrow_passages` of the map.
        neighbours: this step's :class:`~controllers.coordination.agent.Neighbour` list.
    """
    claims = getattr(zones, "holder", None)
    if claims is not None:  # the whole passage is reserved (:mod:`passages`)
        return claims(states)
    pts = np.asarray(states)[:, :2]
    for zone in zones:
        inside = _inside(zone, pts)
        if inside[0] or not inside[1:].any():
            continue  # already inside (never holds), or not entering this one
        mine = pts[-1] - pts[0]
        for nb in neighbours:
            msg = nb.message
            if msg is None:
                continue
            q = np.asarray(msg.states)[:, :2]
            theirs = _inside(zone, q)
            if not theirs[0] and not (nb.higher and msg.final and theirs[1:].any()):
                continue
            d = q[-1] - q[0]
            norm = float(np.hypot(*d) * np.hypot(*mine))
            if norm <= 0.0 or float(d @ mine) < 0.5 * norm:
                return nb.name
    return None


__all__ = [
    "make_way_constraints",
    "narrow_parts",
    "narrow_passages",
    "passage_holder",
    "push_targets",
    "pushers",
]

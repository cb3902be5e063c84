"""Priority inheritance: a blocked robot asks the lower-priority robots in its way to
make way (beyond the paper, in the spirit of PIBT).

The paper's priority rule lets the higher-priority robot of a conflict go first, but a
lower-priority robot that *stands* in its way (stopped, waiting, or slower to leave)
makes it stop too. Here the higher-priority robot does what PIBT's priority inheritance
does instead, within one control period:

1. **Ask.** A robot that ends its decision standing (STOP or WAIT) puts into its final
   message the swept eps-boxes of the path it *wanted* (its intention before the
   decision, ``Message.wanted``) and the names of the lower-priority robots whose
   current eps-box meets that path (``Message.push``). Both come from its own prediction
   and its neighbours' messages, so a message within R carries them like every other
   field.
2. **Make way.** A robot named in the ``push`` of a higher-priority neighbour (it decides
   later in the same period, so it has that final message) adds the asker's wanted
   boxes to the constraints of the *last* step of its horizon and searches (problem
   (11), preferring plans that move): a plan it finds ends out of the asker's way within
   N steps. It follows it as a DET plan (a ``make_way`` event). If none exists it decides
   as before; it may in turn ask the robots in its own way (the request is inherited
   down the priority order).

Only constraints are added, never removed, so everything that keeps robots apart
(``agent``'s induction over the priority order) holds unchanged.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from controllers.coordination.constraints import Constraints
from controllers.coordination.messages import Message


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


__all__ = ["make_way_constraints", "push_targets", "pushers"]

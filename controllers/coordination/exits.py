"""Clear exits: a robot that waits for a passage grant in front of a mouth leaves it
while a granted robot is to come out there (beyond the paper).

A robot waiting for a grant (:mod:`passages`) stands where its prediction first
meets the mouth's apron: on its own route to the mouth, which is where the robots
coming out of the passage at that mouth go too (into the room, to their goals). At
a junction every mouth is both an entry and an exit, and five robots of a room
waiting for the crossing stood in a crescent about 1 to 1.5 m in front of the mouth:
a robot granted to come out there stood in the mouth, nose to nose with them, for
tens of seconds, and the robots behind it in the passage with it
(``junction:n_robots=20``, layout 23827898: 12 of 20 robots arrived; the passage
held one robot at a time for most of the episode).

The rule (:func:`exit_clearers`): a robot that holds for a grant (``held > 0``),
outside the passage and within ``CLEAR_RADIUS`` of the mouth it is to enter at,
whose table knows a granted or inside claim on that passage that comes out at that
mouth (a conflicting claim: the waiting robot cannot go before it anyway), takes
refuge off that robot's remaining route (the resolver's ``_take_refuge``, an offline
plan) and comes back when it has gone by (``_leave_refuges``). The claim is known
through the passage's manager, so the mouth is cleared before the robot coming out
is within R of the waiting ones (waiting until it is heard, within R = 1.5 m, was
too late: it was in the mouth by then).

Before, this held for corridors only and only inside the 1 m apron, for the blocker
the robot heard. Measured (``zonoenv bench --scenarios junction:n_robots=20 --policies
abstraction --seed 0``, issue 9's env options): 1 of 5 episodes with every robot
arriving (82 of 100 robots) before; 20 of 20 (400 of 400, makespan 89 s mean) with
this rule. Variants on the same 5 layouts: the old rule at junctions too, 2 of 5;
within 1 m of the mouth for any robot coming out that is heard, 1 of 5; within 2 m
(or 3 m) for one heard, 4 of 5 (98 of 100). Keeping the refuge until the robot made
way for has come out (about 40 refuges an episode instead of 120) did worse: 9 of 10
(layout 783959133: 10 of 20 arrived; not diagnosed), so it was left out. Elsewhere
(20 episodes each): ``junction:n_robots=10`` 20 of 20 (as before), ``corridor:
n_robots=10`` 20 of 20 (19 before), ``random:n_robots=10`` and ``corridor_swap`` 20 of
20 (as before); ``corridor:n_robots=20`` (10 episodes) 6 of 10, 184 of 200 robots
(3 of 10, 170 of 200 before).

Only the goal of a waiting robot changes (a refuge is an offline plan like any other,
and the robot keeps every constraint of :mod:`agent` on its way), so the safety
argument is unchanged.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping

import numpy as np
import shapely

from controllers.coordination.doors import is_door
from controllers.coordination.passages import Claim, PassageBoard

CLEAR_RADIUS = 2.0  # [m] a robot waiting within this distance of its entry mouth clears it


def coming_out(board: PassageBoard, name: str, mine: Claim, live: Collection[str]) -> str | None:
    """The live robot whose granted (or inside) claim, as ``name`` knows it, comes out of
    ``mine``'s passage at ``mine``'s entry mouth, or None. One already inside comes
    first, then the smaller key (the earlier request)."""
    found = []
    for who, c in board.tables.get(name, {}).items():
        if who == name or who not in live or c.passage != mine.passage:
            continue
        if c.state in ("granted", "inside") and c.exit == mine.entry and c.exit >= 0:
            found.append((c.state != "inside", c.key, who))
    return min(found)[2] if found else None


def exit_clearers(
    board: PassageBoard,
    agents: Mapping[str, object],
    live: Collection[str],
    skip: Collection[str] = (),
    radius: float = CLEAR_RADIUS,
) -> list[tuple[str, str]]:
    """The robots that must leave the mouth they wait at, each with the robot coming out.

    Args:
        board: the fleet's passage claims.
        agents: name -> agent (``held`` [steps], ``pose`` ``(3,)``).
        live: the robots still acting.
        skip: robots that are not asked (already in a refuge).
        radius: [m] distance from the entry mouth within which a waiting robot is in
            the way of the robots coming out there.

    Returns:
        ``(waiting robot, robot coming out)`` pairs, in name order (doors excluded: a
        robot waits outside a door in a room, see :mod:`doors`).
    """
    out = []
    for name in sorted(live):
        ag = agents[name]
        mine = board.own(name)
        if getattr(ag, "held", 0) <= 0 or name in skip or mine is None or mine.passage < 0:
            continue
        k = mine.passage
        if mine.entry < 0 or is_door(board, k):
            continue
        pose = getattr(ag, "pose", None)
        if pose is None or shapely.contains_xy(board.zones[k], pose[0], pose[1]):
            continue
        mouth = board.mouths[k][mine.entry]
        if float(np.hypot(pose[0] - mouth[0], pose[1] - mouth[1])) > radius:
            continue
        who = coming_out(board, name, mine, live)
        if who is not None:
            out.append((name, who))
    return out


__all__ = ["CLEAR_RADIUS", "coming_out", "exit_clearers"]

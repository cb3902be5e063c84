"""Passage claims: each passage is used one direction at a time, first come first served.

The board is the reservation table of a map's passages (:mod:`.passages`), one for the
fleet (an intersection manager that every robot reaches, an assumption beyond the
paper; the REG/DET layer beneath still hears only robots within R). Each step,
:func:`step_board` turns the claims and the robots' traversals (:mod:`.traversal`) into
the next claims, the robots' holds and their waits:

* **Request.** A robot whose route enters a passage within ``REQUEST_AHEAD`` stages,
  and that is within ``REACH`` of its zone, requests its traversal; the request's key
  is ``(since, index)``, the step of the request then the robot's index, kept while
  the traversal stays the same.
* **Grant.** Requests are served in key order. A request is granted when no granted
  or inside claim conflicts with it (:meth:`~.traversal.Traversal.conflicts`: one arm
  used both ways) and no older request does. At a junction, an older request that a
  grant holds anyway may be passed by a newer one that conflicts with no grant and does
  not come out where the older one waits, at most ``BYPASS`` times: a count, so the
  older one is served after a bounded number of others.
* **Inside, release.** A claim becomes inside when the robot is in the zone, stays so
  on its way out while it is within ``OUT`` apron radii of a mouth (past the robots
  waiting outside the apron, which yield to it) unless its route's next traversal is of
  another passage (then it requests that one), and is released beyond, or when its
  route no longer uses the passage. A robot found inside without a claim
  gets an inside claim.
* **In file.** At a corridor, pocket or door, granted robots at one mouth go in one at
  a time, the one whose goal lies deepest first (robots going through count as
  deepest), then the one nearest to the mouth, then by key: a robot never parks in
  front of one bound deeper.
* **Ranks.** A robot in the zone of a door it holds decides first of all, then the
  robots that hold a passage (:meth:`BoardStep.inside`, :meth:`BoardStep.holding`): in a
  door of a few robot widths the robot granted behind would otherwise stand, by its
  index, in the way of the one in the door.
* **Holds.** A robot with a request stands outside the passage and its apron; a granted
  one waiting in file stands outside the zone; a robot with no claim stands outside
  every passage that someone holds near it.

Granted and inside claims never conflict (a grant is given only against every claim that
is granted), and keys are fixed, so the waiting of requests cannot cycle.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, replace
from enum import Enum

import numpy as np
import shapely
from numpy.typing import NDArray

from controllers.arrival.arms import OUTSIDE
from controllers.arrival.directives import Hold, WaitReason
from controllers.arrival.passages import Passage, PassageKind
from controllers.arrival.traversal import Traversal

REQUEST_AHEAD = 6  # stages ahead within which a robot requests a passage
REACH = 2.5  # [m] a robot requests only within this distance of the passage's zone
NEAR = 3.0  # [m] a robot without a claim is held off held passages this close to it
BYPASS = 4  # times an older junction request held by a grant may be passed
OUT = 2.0  # a robot out of a passage keeps its claim within this many apron radii


class ClaimState(str, Enum):
    """The state of one claim."""

    REQUEST = "request"
    GRANTED = "granted"
    INSIDE = "inside"

    def __str__(self) -> str:
        return self.value


@dataclass(frozen=True)
class Claim:
    """One robot's claim on one passage.

    Attributes:
        robot, index: the claimant's name and index.
        traversal: its traversal (passage, entry and exit mouths, depth).
        since: the step of its request (first part of the key).
        state: request, granted or inside.
        bypassed: how many newer requests were granted before it (junctions).
    """

    robot: str
    index: int
    traversal: Traversal
    since: int
    state: ClaimState
    bypassed: int = 0

    @property
    def key(self) -> tuple[int, int]:
        """Who goes first among conflicting requests: smaller first."""
        return (self.since, self.index)

    @property
    def holds(self) -> bool:
        """Whether the claim holds the passage (granted or inside)."""
        return self.state is not ClaimState.REQUEST

    @property
    def passage(self) -> int:
        """The passage's index."""
        return self.traversal.passage


@dataclass(frozen=True)
class BoardRobot:
    """What the board reads of one live robot.

    Attributes:
        name, index: its name and index.
        pose: ``(2,)`` its position after this step's decision [m].
        traversal: the next traversal of its route (:meth:`~.traversal.Traversals.next`).
    """

    name: str
    index: int
    pose: NDArray[np.float64]
    traversal: Traversal | None


@dataclass(frozen=True)
class BoardStep:
    """The board's decision for one step: the next claims, holds, and events
    ``(robot, kind, passage, detail)``."""

    claims: dict[str, Claim]
    holds: dict[str, tuple[Hold, ...]]
    events: list[tuple[str, str, int, dict]]

    def holding(self, name: str) -> bool:
        """Whether ``name`` holds a passage (it decides before the others)."""
        c = self.claims.get(name)
        return c is not None and c.holds

    def inside(self, name: str, passages: list[Passage], pose: NDArray[np.float64]) -> bool:
        """Whether ``name``, at ``pose`` ``(2,)``, is in the zone of a door that it holds
        (it decides first of all: the robots granted the door behind it follow)."""
        c = self.claims.get(name)
        if c is None or c.state is not ClaimState.INSIDE:
            return False
        p = passages[c.passage]
        return p.kind is PassageKind.DOOR and p.contains(float(pose[0]), float(pose[1]))


def step_board(
    passages: list[Passage], claims: dict[str, Claim], robots: list[BoardRobot], step: int
) -> BoardStep:
    """The board's next state (see the module docstring); changes nothing given."""
    events: list[tuple[str, str, int, dict]] = []
    new: dict[str, Claim] = {}
    for r in robots:
        c = _update(passages, claims.get(r.name), r, step, events)
        if c is not None:
            new[r.name] = c
    for name, c in claims.items():
        if name not in new and c.holds and not any(r.name == name for r in robots):
            events.append((name, "release", c.passage, {"detail": "gone"}))
    waits = _grant(passages, new, step, events)
    holds = _holds(passages, new, robots, waits)
    return BoardStep(new, holds, events)


def _update(
    passages: list[Passage], cur: Claim | None, r: BoardRobot, step: int, events: list
) -> Claim | None:
    """One robot's own claim after its move (before the grants)."""
    x, y = float(r.pose[0]), float(r.pose[1])
    trav = r.traversal
    if cur is not None and cur.holds:
        p = passages[cur.passage]
        if p.contains(x, y):
            return replace(
                cur, state=ClaimState.INSIDE, traversal=_past_entry(p, cur, x, y, r, events)
            )
        onward = trav is not None and trav.passage != cur.passage
        if (
            cur.state is ClaimState.INSIDE
            and not onward
            and _near_mouth(p, x, y, cur.traversal.exit)
        ):
            return cur  # on its way out: keeps its right of way past the robots waiting
        same = trav is not None and trav.passage == cur.passage
        if cur.state is ClaimState.GRANTED and same:
            return replace(cur, traversal=trav)
        events.append((r.name, "release", cur.passage, {}))
        cur = None
    inside = [p for p in passages if p.contains(x, y)]
    if inside:  # inside without a grant (it starts there, or was pushed in): say so
        p = inside[0]
        exit_ = trav.exit if trav is not None and trav.passage == p.index else -1
        t = Traversal(p.index, -1, exit_, 0)
        events.append((r.name, "claim", p.index, {"entry": -1, "exit": exit_, "state": "inside"}))
        return Claim(r.name, r.index, t, step, ClaimState.INSIDE)
    if trav is None or trav.ahead > REQUEST_AHEAD:
        if cur is not None:
            events.append((r.name, "release", cur.passage, {}))
        return None
    p = passages[trav.passage]
    if p.zone.distance(shapely.Point(x, y)) > REACH:
        if cur is not None:
            events.append((r.name, "release", cur.passage, {}))
        return None
    key_kept = cur is not None and (cur.passage, cur.traversal.entry) == (trav.passage, trav.entry)
    if key_kept:
        return replace(cur, traversal=trav)
    events.append((r.name, "claim", trav.passage, {"entry": trav.entry, "exit": trav.exit}))
    return Claim(r.name, r.index, trav, step, ClaimState.REQUEST)


def _past_entry(
    p: Passage, cur: Claim, x: float, y: float, r: BoardRobot, events: list
) -> Traversal:
    """The claim's traversal once the robot, at ``(x, y)`` in the zone, is: the same, or,
    at a junction it goes through, without its entry (``-1``, as for a robot that starts
    inside) once it is out of its entry's arm (:mod:`.arms`): it no longer uses that arm,
    so robots may be granted to come out there (the release of an arm behind it)."""
    t = cur.traversal
    if t.entry < 0 or t.exit < 0 or p.arms is None:
        return t
    arm = p.arm(x, y)
    if arm == t.entry or arm == OUTSIDE:
        return t
    events.append((r.name, "arm_free", p.index, {"arm": t.entry}))
    return replace(t, entry=-1)


def _near_mouth(p: Passage, x: float, y: float, exit_: int = -1) -> bool:
    """Whether ``(x, y)`` lies within ``OUT`` apron radii of mouth ``exit_`` of ``p``
    (of any of its mouths if ``exit_`` is -1: a traversal that ends inside)."""
    if not len(p.mouths):
        return False
    m = p.mouths if exit_ < 0 else p.mouths[exit_ : exit_ + 1]
    d = np.hypot(m[:, 0] - x, m[:, 1] - y)
    return bool(d.min() <= OUT * p.apron_radius)


def _grant(
    passages: list[Passage], claims: dict[str, Claim], step: int, events: list
) -> dict[str, tuple[str, WaitReason]]:
    """Grant the requests in key order (changes ``claims``, a fresh dict); returns whom
    each robot still requesting waits for."""
    waits: dict[str, tuple[str, WaitReason]] = {}
    held = [c for c in claims.values() if c.holds]
    requests = sorted((c for c in claims.values() if not c.holds), key=lambda c: c.key)
    by_grant: set[str] = set()
    for c in requests:
        blocker = next((h.robot for h in held if h.traversal.conflicts(c.traversal)), None)
        if blocker is None:
            blocker = _older(passages, claims, requests, c, by_grant)
        if blocker is not None:
            waits[c.robot] = (blocker, WaitReason.PASSAGE)
            if any(h.traversal.conflicts(c.traversal) for h in held):
                by_grant.add(c.robot)
            continue
        g = replace(claims[c.robot], state=ClaimState.GRANTED)
        claims[c.robot] = g
        held.append(g)
        events.append((c.robot, "grant", c.passage, {"waited": step - c.since}))
    return waits


def _older(
    passages: list[Passage],
    claims: dict[str, Claim],
    requests: list[Claim],
    c: Claim,
    by_grant: set[str],
) -> str | None:
    """An older conflicting request that ``c`` must wait for, or None (counting the
    bypasses of the older requests it passes, see the module docstring)."""
    kind = passages[c.passage].kind
    passed = []
    for o in requests:
        if o.key >= c.key:
            break
        if not o.traversal.conflicts(c.traversal):
            continue
        cur = claims[o.robot]
        may_pass = (
            kind is not PassageKind.DOOR
            and o.robot in by_grant
            and cur.bypassed < BYPASS
            and (kind is PassageKind.CORRIDOR or c.traversal.exit != o.traversal.entry)
        )
        if not may_pass:
            return o.robot
        passed.append(o.robot)
    for name in passed:
        claims[name] = replace(claims[name], bypassed=claims[name].bypassed + 1)
    return None


def _holds(
    passages: list[Passage],
    claims: dict[str, Claim],
    robots: list[BoardRobot],
    waits: dict[str, tuple[str, WaitReason]],
) -> dict[str, tuple[Hold, ...]]:
    """Every robot's holds for the next step (see the module docstring)."""
    out: dict[str, tuple[Hold, ...]] = {}
    ahead = _file_order(passages, claims, robots)
    held_by: dict[int, list[str]] = {}
    for c in claims.values():
        if c.holds:
            held_by.setdefault(c.passage, []).append(c.robot)
    for r in robots:
        c = claims.get(r.name)
        if c is not None and not c.holds:
            p = passages[c.passage]
            who = (waits[r.name][0],) if r.name in waits else ()
            out[r.name] = (Hold(p.zone, p.apron, who, WaitReason.PASSAGE, p.index),)
            continue
        if c is not None and c.state is ClaimState.GRANTED and r.name in ahead:
            p = passages[c.passage]
            out[r.name] = (Hold(p.zone, None, (ahead[r.name],), WaitReason.FILE, p.index),)
            continue
        own = c.passage if c is not None else -1
        holds = []
        for k, names in held_by.items():
            p = passages[k]
            if k == own or p.zone.distance(shapely.Point(r.pose[0], r.pose[1])) > NEAR:
                continue
            holds.append(Hold(p.zone, None, tuple(sorted(names)), WaitReason.CROSS, k))
        if holds:
            out[r.name] = tuple(holds)
    return out


def _file_order(
    passages: list[Passage], claims: dict[str, Claim], robots: list[BoardRobot]
) -> dict[str, str]:
    """Granted robots that wait in file: robot -> the robot at its mouth that goes first
    (deepest goal first, then the nearest to the mouth, then key), for the passages
    taken in file."""
    files: dict[tuple[int, int], list[Claim]] = {}
    for c in claims.values():
        if c.state is ClaimState.GRANTED and passages[c.passage].in_file:
            files.setdefault((c.passage, c.traversal.entry), []).append(c)
    where = {r.name: r.pose for r in robots}
    out = {}
    for (k, entry), group in files.items():
        mouth = passages[k].mouths[entry] if entry >= 0 else None

        def order(c: Claim, mouth=mouth) -> tuple:
            p = where.get(c.robot)
            d = float(np.hypot(*(p - mouth))) if p is not None and mouth is not None else 0.0
            return (-c.traversal.depth, round(d, 6), c.key)

        group.sort(key=order)
        for before, c in itertools.pairwise(group):
            out[c.robot] = before.robot
    return out


__all__ = [
    "BYPASS",
    "NEAR",
    "REACH",
    "REQUEST_AHEAD",
    "BoardRobot",
    "BoardStep",
    "Claim",
    "ClaimState",
    "step_board",
]

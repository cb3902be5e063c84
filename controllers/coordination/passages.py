"""Passage claims: one-way traffic through narrow passages, announced over the sensing graph
(beyond the paper).

A narrow passage (:func:`~controllers.coordination.reservations.narrow_passages`:
a corridor, the arms and crossing of a junction) is too narrow for two robots to
pass. :func:`~controllers.coordination.reservations.passage_holder` lets a robot
wait only for the robots it hears, within R; a passage longer than R (a 6 m
junction cross, an 8 m corridor) defeats it: a robot at one mouth cannot hear a
robot coming the other way deep inside. Here the whole passage is reserved:

* **Mouths and traversals.** At reset every passage gets its mouths (where it
  opens into the wide free space). A robot's *traversal* of a passage is the
  pair ``(entry, exit)`` of mouths its route uses (``exit = -1``: its route
  ends inside).
* **Claims.** A robot whose route enters a passage within ``REQUEST_AHEAD``
  route cells *requests* it, with the key ``(since, index)``: the step of its
  request, then its index. It is *granted* when, for ``PROPAGATE`` steps since
  the request, it knows of no conflicting granted claim and no conflicting
  request with a smaller key. Two traversals ``(a, b)`` and ``(c, d)`` conflict
  when ``a == d`` or ``b == c`` (they would use one arm both ways); robots that
  enter at one mouth follow each other, and robots from different arms that
  merge or cross go together (every arm then carries one-way traffic, and the
  local REG/DET layer keeps them apart). A granted robot that is inside is
  ``inside``; one that has left (or whose route no longer enters) releases.
  The key is fixed at the request and smaller for the older request, so
  waiting robots are served first come first served: the order cannot cycle.
* **Overtaking** (with a manager only, where the robots at a passage share one
  table, and at passages of more than two mouths: junctions). An older request that
  is itself held by a conflicting grant does not hold a newer one that conflicts with
  no grant, for ``PATIENCE`` steps from its request: the robots of the open arms keep
  going in while the old request could not go anyway (strict first come first served
  let every blocked request block the next: one or two robots in the crossing). Never
  a newer request that comes out where the old one waits (its exit is the old one's
  entry): on ``junction:n_robots=10`` that jammed the mouth (1 of 10 robots arrived in
  layout 1583516998). After
  ``PATIENCE`` steps the old request holds the newer ones again: it is served in
  bounded time. Granted claims
  still never conflict (a grant always blocks). ``junction:n_robots=20``, layout
  215601308: 12/20 robots arrive without, 18/20 with. A corridor keeps strict first come
  first served, which already serves it in batches by direction: with overtaking there
  the open direction's batches grew, the other side crowded its mouth and
  ``corridor:n_robots=10`` fell from 19/20 episodes to 14/18.
* **One at a time through a mouth** (corridors). A granted robot whose prediction
  enters the passage holds while a robot granted before it at the same mouth has not
  gone in yet (two granted robots side by side at a mouth jammed for good). With the claims there
  is no ``HOLD_STEPS`` cap: a robot never enters without a grant (with the cap, a robot
  that had waited 30 s stepped into the mouth, claimed ``inside`` and met the robots
  coming the other way).
* **Announced over the sensing graph.** Each robot keeps a table of the claims
  it knows, one entry per robot with the step at which that robot issued it
  (its own entry is re-issued every step). Each step it merges the tables of
  the robots it hears (one hop per control period, the newest entry of each
  robot wins), so a claim travels along any chain of robots within R of each
  other, and a release overtakes the claim it ends. Entries not refreshed for
  ``FORGET_STEPS`` steps are dropped.
* **The passage's manager** (default; ``DeadlockResolver.claims == "manager"``).
  Relaying alone cannot reach a robot deep in a passage when nobody stands
  between (at the start of a junction episode every room is its own component
  of the sensing graph, and every robot was granted at once). So each passage
  also has a reservation table of its own, as an intersection manager (Dresser
  and Stone's AIM) has: every robot within R of the passage talks to it, the
  tables of those robots are merged each step and a claim a robot makes there
  is known to all of them at once (the manager serialises the grants). A robot
  farther than R from the passage makes no claim yet: it requests (and its key's
  ``since`` is taken) when it first talks to the manager, so the grants go first come
  first served *at the passage* and only the manager grants. (Before, a robot out of
  reach requested from the start and was granted on what it alone knew: on
  ``corridor:n_robots=10`` robots of both rooms were granted at once and met head on,
  and a request of a robot standing behind others in its room, older than theirs,
  kept them all waiting while it could not reach the manager.) Measured on
  ``junction:n_robots=10`` (8 layouts): relay only 4-5 of 8 episodes with every
  robot arriving, with the manager 8 of 8.
* **Hold.** A robot whose prediction enters a passage without a grant stands
  outside (mode ``WAIT``, a ``hold`` event naming the claim it waits for) --
  the agent's ``_passage_hold`` asks :meth:`PassageView.holder`.
* **Out of the exits.** A robot that waits for a grant within 2 m of its mouth while
  a granted robot is to come out there takes refuge off that robot's route, and
  comes back when it has gone by (:mod:`exits`).
* **Right of way inside.** A robot with a grant has ``stop_rank = -1`` (it
  decides before the robots without one): robots coming out of a passage go
  first, and a robot waiting in their way is asked to make way
  (:mod:`reservations`).

Only waits are added and the priority order stays one total order per step
(``stop_rank`` changes between steps only), so the safety argument of
:mod:`agent` (the induction over the priority order) holds unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry.base import BaseGeometry

from controllers.coordination.messages import EventLog
from controllers.coordination.passage_view import PassageView

REQUEST_AHEAD = 6  # route cells ahead within which a robot requests a passage
PROPAGATE = 3  # steps a request waits before it may be granted (its announcement spreads)
FORGET_STEPS = 40  # steps after which an entry not refreshed is dropped
CELL_SHARE = 0.1  # a covering cell with this share of its area in a passage is in it
PATIENCE = 50  # steps an older request held by a grant may be overtaken (with a manager)
APRON = 1.0  # [m] radius around each mouth kept clear by robots waiting for a grant


@dataclass(frozen=True)
class Claim:
    """One robot's claim on one passage, as announced.

    Attributes:
        robot: the claimant's name.
        index: its index (second part of the key).
        issued: step at which the claimant issued this entry (the newest wins).
        passage: index of the passage, or -1: no claim (a release).
        entry, exit: mouths of its traversal (``exit = -1``: its route ends inside).
        since: step of its request (first part of the key).
        state: ``"request"``, ``"granted"`` or ``"inside"`` (``""`` for a release).
    """

    robot: str
    index: int
    issued: int
    passage: int = -1
    entry: int = -1
    exit: int = -1
    since: int = -1
    state: str = ""

    @property
    def key(self) -> tuple[int, int]:
        """Who goes first among conflicting requests: smaller first."""
        return (self.since, self.index)

    def conflicts(self, other: Claim) -> bool:
        """Whether the two traversals would use one arm of the passage both ways."""
        if self.passage < 0 or other.passage != self.passage:
            return False
        if self.exit < 0 or other.exit < 0:  # one stays inside: only followers may come
            return self.entry != other.entry
        return self.entry == other.exit or self.exit == other.entry


def passage_mouths(
    zones: list[BaseGeometry], bounds: tuple, obstacles: BaseGeometry | None
) -> list[NDArray[np.float64]]:
    """Per passage, the ``(K, 2)`` centres [m] of its mouths into the wide free space."""
    (x0, x1), (y0, y1) = bounds
    free = shapely.box(x0, y0, x1, y1)
    if obstacles is not None and not obstacles.is_empty:
        free = free.difference(obstacles)
    rest = free.difference(shapely.union_all(zones)) if zones else free
    out = []
    for zone in zones:
        touch = zone.buffer(1e-3).intersection(rest)
        pts = [p.centroid for p in shapely.get_parts(touch) if p.area > 1e-6]
        out.append(np.array([(p.x, p.y) for p in pts], dtype=np.float64).reshape(-1, 2))
    return out


@dataclass(eq=False)
class PassageBoard:
    """The claims of one fleet: each robot's own table (what it knows) and its own claim.

    Args:
        zones: the narrow passages (prepared polygons).
        mouths: :func:`passage_mouths` of them.
        centres: ``(M, 2)`` centroids [m] of the covering cells.
        log: the episode's event log (``claim``, ``grant``, ``release`` events).
        reach: None: claims travel only robot to robot; a distance [m]: each passage
            also has a manager (a reservation table at the passage, as an intersection
            manager) that every robot within ``reach`` of the passage talks to, so the
            robots near one passage share its claims at once.
    """

    zones: list[BaseGeometry]
    mouths: list[NDArray[np.float64]]
    centres: NDArray[np.float64]
    log: EventLog
    tables: dict[str, dict[str, Claim]] = field(default_factory=dict)
    aprons: list[BaseGeometry] = field(default_factory=list)
    reach: float | None = None
    polygons: list | None = None  # the covering cells (for :meth:`cell_inside`)
    _since: dict[str, tuple[int, int, int]] = field(default_factory=dict)
    _areas: list[BaseGeometry] = field(default_factory=list)
    _inside: dict[int, NDArray[np.bool_]] = field(default_factory=dict)
    _trav: dict[tuple, tuple] = field(default_factory=dict)  # (id, stage) -> (plan, answer)

    def __post_init__(self) -> None:
        self.aprons = []
        for zone, m in zip(self.zones, self.mouths, strict=True):
            discs = [shapely.Point(p).buffer(APRON) for p in m]
            apron = zone.union(shapely.union_all(discs)) if discs else zone
            shapely.prepare(apron)
            self.aprons.append(apron)

    def in_apron(self, k: int, pose: NDArray[np.float64]) -> bool:
        """Whether ``pose`` lies in passage ``k``'s apron but not in the passage."""
        x, y = float(pose[0]), float(pose[1])
        near = shapely.contains_xy(self.aprons[k], x, y)
        return bool(near and not shapely.contains_xy(self.zones[k], x, y))

    def cell_inside(self, k: int) -> NDArray[np.bool_]:
        """``(M,)`` whether each covering cell lies in passage ``k``: its centroid does,
        or at least ``CELL_SHARE`` of its area (the slanted cells of a corridor have
        their centroids outside it)."""
        got = self._inside.get(k)
        if got is None:
            c = self.centres
            got = shapely.contains_xy(self.zones[k], c[:, 0], c[:, 1])
            if self.polygons is not None:
                polys = np.asarray(self.polygons, dtype=object)
                share = shapely.area(shapely.intersection(polys, self.zones[k]))
                got = got | (share >= CELL_SHARE * shapely.area(polys))
            self._inside[k] = got
        return got

    def traversal(self, plan, stage: int) -> tuple[int, int, int, int] | None:
        """The next passage the route enters from ``stage`` on, within ``REQUEST_AHEAD``
        cells: ``(passage, entry, exit, cells_ahead)``, or None (cached per plan and
        stage; subclasses change :meth:`_traversal`)."""
        key = (id(plan), stage)
        got = self._trav.get(key)
        if got is not None and got[0] is plan:  # the plan is kept, so its id is not reused
            return got[1]
        best = self._traversal(plan, stage)
        if len(self._trav) > 4096:
            self._trav.clear()
        self._trav[key] = (plan, best)
        return best

    def _traversal(self, plan, stage: int) -> tuple[int, int, int, int] | None:
        """:meth:`traversal` without the cache."""
        cells = np.array([st.cell for st in plan.stages[stage:]], dtype=np.int64)
        best = None
        for k in range(len(self.zones)):
            inside = self.cell_inside(k)[cells]
            hits = np.flatnonzero(inside)
            if not len(hits) or hits[0] > REQUEST_AHEAD:
                continue
            first = int(hits[0])
            run_end = first
            while run_end + 1 < len(inside) and inside[run_end + 1]:
                run_end += 1
            m = self.mouths[k]
            before = self.centres[cells[max(first - 1, 0)]]
            entry = int(np.argmin(np.hypot(*(m - before).T))) if len(m) else -1
            if run_end + 1 < len(inside):
                after = self.centres[cells[run_end + 1]]
                exit_ = int(np.argmin(np.hypot(*(m - after).T))) if len(m) else -1
            else:
                exit_ = -1
            if best is None or first < best[3]:
                best = (k, entry, exit_, first)
        return best

    def own(self, name: str) -> Claim | None:
        """The robot's own current entry."""
        return self.tables.get(name, {}).get(name)

    def update(self, step: int, now: float, agents: dict, live: list[str], infos: dict) -> None:
        """After this step's decisions: merge the tables one hop over the sensing graph,
        then let each robot update its own claim and its ``stop_rank``."""
        old = {a: dict(self.tables.get(a, {})) for a in live}
        for a in live:
            mine = self.tables.setdefault(a, {})
            for b in infos.get(a, {}).get("neighbors", ()):
                for who, c in old.get(b, {}).items():
                    if who == a:
                        continue
                    have = mine.get(who)
                    if have is None or c.issued > have.issued:
                        mine[who] = c
            for who in [w for w, c in mine.items() if w != a and c.issued < step - FORGET_STEPS]:
                del mine[who]
        members = self._managed(agents, live)
        for a in live:
            heard = None if self.reach is None else {k for k, g in enumerate(members) if a in g}
            self._own_claim(a, agents[a], step, now, heard)
            for group in members:
                if a in group:  # the passage's manager serialises: the others know at once
                    for b in group:
                        self.tables[b][a] = self.tables[a][a]
        for gone in [a for a in self.tables if a not in live]:
            ag = agents.get(gone)
            if ag is not None:
                ag.stop_rank = 0
            del self.tables[gone]

    def _managed(self, agents: dict, live: list[str]) -> list[set[str]]:
        """With a ``reach``: per passage, the live robots within it (within ``reach`` of
        the passage), whose tables the passage's manager merges (newest entry wins)."""
        if self.reach is None:
            return []
        groups = []
        for area in self._reach_areas():
            group = set()
            for a in live:
                pose = _pose(agents[a])
                if pose is not None and shapely.contains_xy(area, pose[0], pose[1]):
                    group.add(a)
            if not group:
                groups.append(group)
                continue
            merged: dict[str, Claim] = {}
            for a in group:
                for who, c in self.tables.setdefault(a, {}).items():
                    have = merged.get(who)
                    if have is None or c.issued > have.issued:
                        merged[who] = c
            for a in group:
                self.tables[a] = dict(merged)
            groups.append(group)
        return groups

    def _reach_areas(self) -> list[BaseGeometry]:
        if not self._areas:
            for zone in self.zones:
                area = zone.buffer(self.reach)
                shapely.prepare(area)
                self._areas.append(area)
        return self._areas

    def _own_claim(
        self, name: str, ag, step: int, now: float, heard: set[int] | None = None
    ) -> None:
        """Update ``name``'s own entry (``heard``: with a manager, the passages whose
        manager the robot talks to this step; a request is granted only there)."""
        table = self.tables.setdefault(name, {})
        cur = table.get(name)
        pose = _pose(ag)
        inside = [
            k
            for k, z in enumerate(self.zones)
            if pose is not None and shapely.contains_xy(z, pose[0], pose[1])
        ]
        new: Claim
        if cur is not None and cur.passage >= 0 and cur.state in ("granted", "inside"):
            if cur.passage in inside:
                new = _with(cur, issued=step, state="inside")
            elif cur.state == "inside" and shapely.contains_xy(
                self.aprons[cur.passage], pose[0], pose[1]
            ):
                new = _with(cur, issued=step)  # on its way out: keeps the mouth clear
            elif cur.state == "inside" or self._traversal_of(ag) is None:
                self.log.event(now, name, "release", None, passage=cur.passage)
                new = Claim(name, ag.index, step)
            else:
                new = _with(cur, issued=step)
        elif inside:
            # inside without a grant (entered before this rule, or held too long): say so
            k = inside[0]
            trav = self._traversal_of(ag)
            ex = trav[2] if trav is not None and trav[0] == k else -1
            m = self.mouths[k]
            en = int(np.argmin(np.hypot(*(m - pose[:2]).T))) if len(m) else -1
            new = Claim(name, ag.index, step, k, en, ex, step, "inside")
            self.log.event(now, name, "claim", None, passage=k, entry=en, exit=ex, state="inside")
        else:
            trav = self._traversal_of(ag)
            if trav is not None and heard is not None and trav[0] not in heard:
                trav = None  # not at the passage's manager yet: no claim (nor key) yet
                self._since.pop(name, None)
            if trav is None:
                if cur is not None and cur.passage >= 0:
                    self.log.event(now, name, "release", None, passage=cur.passage)
                new = Claim(name, ag.index, step)
            else:
                k, en, ex, _ = trav
                same = cur is not None and (cur.passage, cur.entry, cur.exit) == (k, en, ex)
                first = self._since.get(name)
                keep = first is not None and first[:2] == (k, en)
                since = first[2] if keep else step
                self._since[name] = (k, en, since)  # kept over re-plans until granted
                new = Claim(name, ag.index, step, k, en, ex, since, "request")
                if not same:
                    self.log.event(now, name, "claim", None, passage=k, entry=en, exit=ex)
                if (
                    step - cur_since(cur, since) >= PROPAGATE
                    and self.blocker(name, new, step) is None
                ):
                    new = _with(new, state="granted")
                    self._since.pop(name, None)
                    self.log.event(now, name, "grant", None, passage=k, waited=step - since)
        table[name] = new
        ag.stop_rank = -1 if new.state in ("granted", "inside") else 0

    def _traversal_of(self, ag):
        return self.traversal(ag.plan, ag.stage)

    def blocker(self, name: str, mine: Claim, step: int | None = None) -> str | None:
        """A robot whose known claim keeps ``mine`` from a grant, or None.

        A conflicting granted (or inside) claim always blocks. An older conflicting
        request blocks too, unless (with a manager and ``step`` given, at a passage of
        more than two mouths) it is itself held by a grant and has waited less than
        ``PATIENCE`` steps: then ``mine`` may go first (module docstring, *Overtaking*)."""
        table = self.tables.get(name, {})
        for who, c in table.items():
            if who == name or not mine.conflicts(c):
                continue
            if c.state in ("granted", "inside"):
                return who
            if c.state == "request" and c.key < mine.key:
                overtake = (
                    self.reach is not None
                    and step is not None
                    and len(self.mouths[c.passage]) > 2  # a corridor stays strict
                    and step - c.since < PATIENCE
                    and mine.exit != c.entry  # never out where the old one waits
                    and _held_by_grant(table, c)
                )
                if not overtake:
                    return who
        return None

    def ahead(self, name: str, mine: Claim) -> str | None:
        """A robot granted before ``mine`` at the same mouth of a corridor that has not
        entered yet (``mine`` waits for it to go in first), or None.

        Corridors (two mouths) only: on ``junction:n_robots=10`` it cost 2 of 20 episodes
        (not diagnosed; the key order need not be the order in which the robots stand)."""
        if len(self.mouths[mine.passage]) != 2:
            return None
        for who, c in self.tables.get(name, {}).items():
            if who == name or c.state != "granted" or c.passage != mine.passage:
                continue
            if c.entry == mine.entry and c.key < mine.key:
                return who
        return None

    def view(self, name: str, zones: list) -> PassageView:
        """The object a robot's agent keeps as its ``zones``."""
        return PassageView(zones, self, name)


def _held_by_grant(table: dict[str, Claim], c: Claim) -> bool:
    """Whether a granted (or inside) claim in ``table`` conflicts with ``c``."""
    return any(
        who != c.robot and d.state in ("granted", "inside") and c.conflicts(d)
        for who, d in table.items()
    )


def cur_since(cur: Claim | None, since: int) -> int:
    """Step from which a request has been announced (a kept key may be older than the
    current announcement: it must still have been announced ``PROPAGATE`` steps)."""
    if cur is not None and cur.state == "request" and cur.since == since:
        return since
    return 10**9  # announced only now


def _with(c: Claim, **kw) -> Claim:
    return replace(c, **kw)


def _pose(ag) -> NDArray[np.float64] | None:
    pose = getattr(ag, "pose", None)
    if pose is None or callable(pose):
        pose = getattr(ag, "_pose", None)
    return pose


__all__ = ["Claim", "PassageBoard", "PassageView", "passage_mouths"]

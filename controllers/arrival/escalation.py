"""The one escalation of a deadlock, and the way back out of a refuge.

:func:`escalate` gives way in a deadlock (a cycle of the wait-for graph, :mod:`.waitfor`):
its members in order of least priority first, each first by a *re-route* (a route
around the covering cells that hold the other members but not itself), then each by a
*refuge* (the nearest free cell off the other members' remaining routes and off other
refuges, reached without the cells that hold them and through no passage but the one
it is in, behind it from the members within ``AWAY`` first, :meth:`~.replan.Replanner.refuge`;
where none exists, one in a cell that holds a member but is on no member's route, its
square clear of their bodies and of the robot's own place). The refuge a robot is bound
for already is no way, nor is a re-route onto a route the member was re-routed onto
since it last moved (in a packed fleet's cycle of ~30 standing members each was
re-routed onto two routes in turn, one re-route a step, and no one moved for 410 steps,
``packed:n_robots=40`` at bench seed 3119, episode 15).
Last, where a member holds a passage from outside it (an inside claim kept near the
mouth it leaves by, :mod:`.board`) and another member's request waits for that claim,
it *releases* the claim (:func:`releasable`): the robots waiting at the mouth, which
stand in its way out, are granted and go in. The deadlock's attempt count (per set of
members) says where to start, so when the same robots deadlock again the next way is
taken; the robot that gave way counts a ``yield``.

The cells holding a robot are the covering cells that meet its eps-box.

Where no way is left, a member that stands short of the refuge it is bound for gets a
refuge in another cell (``_refuge(elsewhere=True)``), least priority first; where none
has another, the first that can gives its refuge up (back to the target it left,
re-planned from where it stands) rather than the deadlock staying ``unresolved``.

:func:`leave_refuges` sends a robot in a refuge back (to the target it left, re-planned
from where it stands) when none of the robots it gave way to still needs it
(:func:`still_needs`): holds, or has on its remaining route, a cell of its way back, or,
while it has not reached its refuge (held up on its way there), has on its remaining
route a cell that holds it, or stands for it (it is one of that robot's blockers).
Until then it waits for them (an edge of the wait-for graph, so a robot held up short of
its refuge by the robots it gave way to is in a deadlock, and escalated, not sent back
into the same one). A robot it gave way to that now waits for it by the order of a
resource (a passage claim, a file, a parking) does not keep it: the resource's order
comes first; nor does one that shelters itself, has a lower priority and is out of the
way (of two robots sheltering from each other, the higher goes first; short of its own
refuge only once the other is in its refuge, :func:`yields_to`). It decides this when
it stands (at its refuge, or held up on its way there).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import shapely

from controllers.arrival.board import Claim, ClaimState
from controllers.arrival.directives import ArrivalEvent, WaitReason
from controllers.arrival.fleet import RobotView, Shelter
from controllers.arrival.parking import Body
from controllers.arrival.replan import REFUGE_HALF
from controllers.arrival.target import Target, TargetKind, on_way_to_refuge
from controllers.arrival.waitfor import Wait
from controllers.errors import ControllerError

AWAY = 2.0  # [m] a refuge lies behind the robot from the members of its deadlock this near

_ORDERED = frozenset({WaitReason.PASSAGE, WaitReason.FILE, WaitReason.PARKING})


def route_cells(r: RobotView) -> frozenset[int]:
    """The covering cells of ``r``'s remaining route."""
    return frozenset(st.cell for st in r.plan.stages[r.stage :])


def _holding(layer, pose, eps: float) -> set[int]:
    """The covering cells that meet the eps-box of a position ``(2,)``."""
    tree = layer.cell_tree()
    box = shapely.box(pose[0] - eps, pose[1] - eps, pose[0] + eps, pose[1] + eps)
    return {int(c) for c in tree.query(box, predicate="intersects")}


def _known_bodies(name: str, parked: Mapping | None, known: Mapping | None) -> list:
    """The bodies of the robots parked for good that ``name`` knows of, by name."""
    parked, known = parked or {}, known or {}
    return [parked[n] for n in sorted(known.get(name, ())) if n in parked]


def _reroute(layer, m: RobotView, others: list[RobotView], parked, known) -> Target | None:
    eps = layer.planner.params.eps
    mine = _holding(layer, m.pose[:2], 1e-9)
    exclude = set()
    for o in others:
        exclude |= _holding(layer, o.pose[:2], eps)
    exclude = (exclude & route_cells(m)) - mine
    if not exclude:
        return None
    t = layer.targets[m.name]
    bodies = _known_bodies(m.name, parked, known)
    squares = [layer.replanner.square(m.index, b) for b in bodies]
    try:
        plan = layer.replanner.to_region(m.index, t.region, m.pose, squares, exclude)
    except (ControllerError, ValueError):
        return None
    return t.with_plan(plan)


def _refuge(
    layer,
    m: RobotView,
    others: list[RobotView],
    shelters,
    elsewhere: bool = False,
    parked: Mapping[str, Body] | None = None,
    known: Mapping | None = None,
) -> Target | None:
    """A refuge for member ``m`` (module docstring); ``elsewhere``: not in the cell of the
    refuge it is bound for, nor in one it was sent to since it last moved (another
    refuge, for a robot held up on its way to it). Its plan goes around the robots
    parked for good that ``m`` knows of (``known``), as a re-route and the way home do:
    a refuge plan blind to them drove robot_15 of ``doorways:n_robots=20`` (bench seed
    7393, episode 2) to 2.8 cm of parked robot_8, a pose from which no controller of
    either layer wins, for good."""
    eps = layer.planner.params.eps
    avoid: set[int] = set()
    cur = layer.targets[m.name]
    if elsewhere and cur.kind is TargetKind.REFUGE:
        avoid |= set(cur.plan.route.cells[-1:])
        if m.name in shelters:
            avoid |= shelters[m.name].since(m.pose)
    holding: set[int] = set()
    for o in others:
        avoid |= route_cells(o)
        holding |= _holding(layer, o.pose[:2], eps)
    for n, _ in shelters.items():
        if n != m.name and n in layer.targets:
            avoid |= set(layer.targets[n].plan.route.cells[-1:])
    mine = _holding(layer, m.pose[:2], 1e-9)
    near = [o.pose[:2] for o in others if np.hypot(*(o.pose[:2] - m.pose[:2])) <= AWAY]
    bodies = _known_bodies(m.name, parked, known)
    squares = tuple(sorted(layer.replanner.square(m.index, b) for b in bodies))
    # a cell it does not hold first: it is a member of a standstill cycle, so others wait
    # for it where it stands, and a refuge there moves nothing (the same deadlock comes
    # back the next step unless the new target frees a resource it held: a passage)
    passes = [(avoid | holding | off, holding - mine, None)
              for off in (_holding(layer, m.pose[:2], eps), set())]  # fmt: skip
    # last, a refuge in a cell that holds a member (itself or another) but is on no
    # member's way, its square clear of their bodies and off its own place: where a room
    # is a few cells, all holding someone, every refuge of the passes above lies behind
    # another door (two robots face to face at a door's mouth, `unresolved` for good)
    reach = m.margin + REFUGE_HALF * np.sqrt(2)  # the square's centre to the robot's edge
    discs = [shapely.Point(*o.pose[:2]).buffer(reach + o.margin) for o in others]
    discs.append(shapely.Point(*m.pose[:2]).buffer(REFUGE_HALF * np.sqrt(2)))
    local = (holding | _holding(layer, m.pose[:2], eps)) - avoid
    passes.append((set(range(layer.planner.covering.m)) - local, set(), shapely.union_all(discs)))
    for cells, exclude, off_bodies in passes:
        try:
            region, plan = layer.replanner.refuge(
                m.index,
                m.pose,
                cells,
                exclude=exclude,
                away_from=near,
                accept=lambda route: _clear_of_passages(layer, route, m),
                keep_off=off_bodies,
                obstacles=squares,
            )
        except (ControllerError, ValueError):
            continue
        return layer.targets[m.name].refuge(region, plan)
    return None


def _clear_of_passages(layer, route, m: RobotView) -> bool:
    """Whether a refuge's way (its route) uses no passage but the one the robot is in (a
    refuge through a passage would wait in it, or for it)."""
    trav = layer.traversals.first(route)
    return trav is None or layer.passages[trav.passage].contains(float(m.pose[0]), float(m.pose[1]))


def _same_refuge(cur: Target, new: Target, handed: frozenset[int] = frozenset()) -> bool:
    """Whether ``new`` is the refuge ``cur`` already drives into (its region), or one in
    a cell of ``handed``, the refuge cells the robot was sent to since it last moved
    (:meth:`~.fleet.Shelter.since`). Either changes nothing: sent every step to one of
    two refuges in turn (the ordinary pass gives the one it is not bound for, the pass
    ``elsewhere`` the other), a robot held where it stands never moved
    (``doorways:n_robots=10`` at bench seed 6043, episode 14: 320 refuges)."""
    if cur.kind is not TargetKind.REFUGE:
        return False
    return cur.region.coords == new.region.coords or (
        bool(handed) and new.plan.route.cells[-1] in handed
    )


def releasable(
    passages: list, cycle: tuple[str, ...], poses: Mapping, claims: Mapping[str, Claim]
) -> list[str]:
    """The members of ``cycle`` that hold a passage from outside it: an inside claim
    kept on the way out (near the mouth it leaves by) while the robot, at ``poses[name]``
    ``(>=2,)`` [m], stands outside the zone, and that another member's request waits for
    (it conflicts with the claim). Sorted as ``cycle``."""
    out = []
    for n in cycle:
        c = claims.get(n)
        if c is None or c.state is not ClaimState.INSIDE:
            continue
        if passages[c.passage].contains(float(poses[n][0]), float(poses[n][1])):
            continue
        if any(
            (o := claims.get(m)) is not None and not o.holds and o.traversal.conflicts(c.traversal)
            for m in cycle
            if m != n
        ):
            out.append(n)
    return out


def escalate(
    layer,
    cycle: tuple[str, ...],
    robots: Mapping[str, RobotView],
    parked: Mapping[str, Body],
    known: dict,
    targets: dict,
    shelters: dict,
    attempts: dict,
    yields: dict,
    events: list,
    claims: dict | None = None,
    rerouted: dict | None = None,
) -> None:
    """Give way in one deadlock (see the module docstring); fills ``targets``,
    ``shelters``, ``attempts``, ``yields``, ``rerouted`` (where a re-routed member
    stood, and the routes it was re-routed onto from there) and ``events``, and drops
    from ``claims`` (the board's claims of the step) a claim given up."""
    rerouted = {} if rerouted is None else rerouted
    members = sorted(cycle, key=lambda n: robots[n].priority, reverse=True)
    ways = [(n, "reroute") for n in members] + [(n, "refuge") for n in members]
    if claims is not None:
        free = releasable(layer.passages, cycle, {n: robots[n].pose for n in cycle}, claims)
        ways += [(n, "release") for n in members if n in free]
    tried = attempts.get(cycle, 0)
    others_of = {n: [robots[o] for o in cycle if o != n] for n in cycle}
    events.append(
        ArrivalEvent(members[0], "deadlock", ",".join(members[1:]), (("attempt", tried + 1),))
    )

    def _handed(name: str) -> frozenset[int]:
        """The refuge cells ``name`` was sent to since it last moved."""
        sh = shelters.get(name)
        return sh.since(robots[name].pose) if sh is not None else frozenset()

    def give_way(name: str, how: str, attempt: int, detail: tuple, target=None, shelter=False):
        """Record that member ``name`` gives way (``how``, the event's kind): its new
        target, the cycle's attempts, its yield count, its shelter and the event."""
        if target is not None:
            targets[name] = target
        attempts[cycle] = attempt
        yields[name] = yields.get(name, 0) + 1
        if shelter:
            pose = robots[name].pose
            prev = shelters.get(name)
            handed = prev.since(pose) if prev is not None else frozenset()
            cell = target.plan.route.cells[-1]
            shelters[name] = Shelter(
                tuple(o.name for o in others_of[name]),
                handed | {cell},
                (float(pose[0]), float(pose[1])),
            )
        events.append(ArrivalEvent(name, how, ",".join(sorted(cycle)), detail))

    for k in range(len(ways)):
        name, how = ways[(tried + k) % len(ways)]
        m = robots[name]
        if how == "release":
            # it gives up its right of way out of the passage: the members waiting for
            # it at the mouth, which stand in its way out, are granted and go in
            c = claims.pop(name)
            give_way(
                name, "release", tried + k + 1, (("passage", c.passage), ("detail", "deadlock"))
            )
            return
        if how == "reroute":
            new = _reroute(layer, m, others_of[name], parked, known)
            at = (float(m.pose[0]), float(m.pose[1]))
            was = rerouted.get(name)
            routes = was[1] if was is not None and was[0] == at else frozenset()
            if new is not None and tuple(new.plan.route.cells) in routes:
                new = None  # a route it was re-routed onto from here already: no way
            if new is not None:
                rerouted[name] = (at, routes | {tuple(new.plan.route.cells)})
        else:
            new = _refuge(layer, m, others_of[name], shelters, parked=parked, known=known)
            if new is not None and _same_refuge(layer.targets[name], new, _handed(name)):
                new = None  # the refuge it is bound for already: that changes nothing
        if new is None:
            continue
        detail = (("cells", list(new.plan.route.cells)),)
        give_way(name, how, tried + k + 1, detail, new, shelter=how == "refuge")
        return
    # no way left: a member bound for a refuge it stands short of (held up on its way,
    # its refuge found again above) is sent to another one, least priority first
    for name in members:
        if not on_way_to_refuge(layer.targets[name], robots[name].pose):
            continue
        new = _refuge(
            layer, robots[name], others_of[name], shelters, True, parked=parked, known=known
        )
        if new is None or _same_refuge(layer.targets[name], new, _handed(name)):
            continue
        detail = (("cells", list(new.plan.route.cells)), ("detail", "elsewhere"))
        give_way(name, "refuge", tried + 1, detail, new, shelter=True)
        return
    # and where it has no other refuge either, it gives its refuge up: back to the target
    # it left, from where it stands (a room of a few cells, all on someone's way: with
    # the refugees waiting there, `unresolved` for good, doorways:n_robots=10 at bench
    # seed 2027, episodes 8 and 17)
    for name in members:
        t = layer.targets[name]
        if not on_way_to_refuge(t, robots[name].pose) or t.back is None:
            continue
        m = robots[name]
        bodies = _known_bodies(name, parked, known)
        plan = layer.replanner.home(m.index, t.back.region, m.pose, bodies, loose=True)
        if plan is None:
            continue
        shelters.pop(name, None)
        give_way(name, "resume", tried + 1, (("detail", "no way left"),), t.back.with_plan(plan))
        return
    attempts[cycle] = tried + 1
    events.append(ArrivalEvent(members[0], "unresolved", ",".join(members[1:])))


def still_needs(
    name: str,
    reached: bool,
    place: frozenset[int],
    way: set[int] | frozenset[int],
    b: RobotView,
    b_place: set[int] | frozenset[int],
) -> bool:
    """Whether robot ``b``, which the refugee ``name`` gave way to, still needs it out of
    the way: ``b`` holds, or has on its remaining route, a cell of the refugee's way back
    ``way`` (covering cells; ``b_place``: the cells that hold ``b``); or, while the
    refugee has not ``reached`` its refuge (held up on its way there), ``b``'s remaining
    route meets ``place``, the cells that hold the refugee, or ``b`` stands for it
    (``name`` is one of ``b``'s blockers). Sent back from there, the refugee stood where
    it stood when it gave way, and the same deadlock came back the next step
    (the refuge ping-pong, ``docs/arrival.md``)."""
    route = route_cells(b)
    if way & (route | frozenset(b_place)):
        return True
    if reached:
        return False
    return bool(place & route) or name in b.blockers


def in_refuge(r: RobotView, t: Target) -> bool:
    """Whether refugee ``r``, bound for refuge ``t``, has reached it (its pose lies in the
    refuge's square, or in its plan's last target cells)."""
    return bool(r.plan.at_goal(r.pose)) or not on_way_to_refuge(t, r.pose)


def yields_to(
    r: RobotView, reached: bool, b: RobotView, shelters: Mapping, targets: Mapping[str, Target]
) -> bool:
    """Whether refugee ``r`` goes back before ``b``, which it gave way to, although ``b``
    needs its way: ``b`` shelters itself and has a lower priority (of two robots
    sheltering from each other, the higher goes first), and, where ``r`` has not
    ``reached`` its refuge, ``b`` is in its own (out of the way). Two robots each held
    up on its way to a refuge both wait (a cycle of the wait-for graph): with the
    higher one sent back, it stood where it had given way and the lower one stood in
    its way, the same deadlock every step (``junction:n_robots=10`` at bench seed 5261,
    episode 18: robot_2 and robot_9, 50 refuges and 50 ``resume``)."""
    if b.name not in shelters or b.priority <= r.priority:
        return False
    return reached or in_refuge(b, targets[b.name])


def leave_refuges(
    layer,
    robots: Mapping[str, RobotView],
    parked: Mapping[str, Body],
    known: dict,
    shelters: dict,
    targets: dict,
    waits: list,
    events: list,
) -> None:
    """Send back the robots whose refuge is no longer needed (module docstring)."""
    ordered = {(w.robot, w.on) for w in waits if w.reason in _ORDERED}
    for name in sorted(shelters):
        sh = shelters[name]
        t = layer.targets.get(name)
        if name not in robots or t is None or t.kind is not TargetKind.REFUGE:
            del shelters[name]
            continue
        r = robots[name]
        if name in targets or not (r.standing or r.plan.at_goal(r.pose)):
            continue
        reached = in_refuge(r, t)
        there = [b for b in sh.gave_way_to if b in robots]
        back = t.back
        bodies = _known_bodies(name, parked, known)
        plan = layer.replanner.home(r.index, back.region, r.pose, bodies, loose=True)
        if plan is None:
            waits.extend(Wait(name, b, WaitReason.REFUGE) for b in there)
            continue
        start = plan.stage_of(r.pose, 0, lookahead=len(plan.stages)) or 0
        way = {st.cell for st in plan.stages[start:]}
        # the robots it gave way to and that still need its way back (or, held up on
        # its way to the refuge, its place), unless they now wait for it by the order
        # of a resource (then it goes first)
        eps = layer.planner.params.eps
        place = frozenset(_holding(layer, r.pose[:2], eps))
        need = [
            b
            for b in there
            if still_needs(
                name, reached, place, way, robots[b], _holding(layer, robots[b].pose[:2], eps)
            )
            and (b, name) not in ordered
            and not yields_to(r, reached, robots[b], shelters, layer.targets)
        ]
        if need:
            waits.extend(Wait(name, b, WaitReason.REFUGE) for b in need)
            continue
        targets[name] = back.with_plan(plan)
        del shelters[name]
        events.append(
            ArrivalEvent(name, "resume", ",".join(there) or None, (("detail", "left the refuge"),))
        )


def cell_tree(polygons) -> shapely.STRtree:
    """An STRtree of the covering cells (for the cells holding a position)."""
    return shapely.STRtree(np.asarray(polygons, dtype=object))


__all__ = ["cell_tree", "escalate", "leave_refuges", "route_cells"]

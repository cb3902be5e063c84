"""What robots tell each other, and the event log of the online controller.

A robot only ever learns about another through a :class:`Message` delivered
because the two are within the sensing radius R at that step (the env's
``infos[agent]["neighbors"]``), or through its own sensing of a robot that
no longer acts (parked at its goal, crashed): a pose and nothing else.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class Message:
    """One robot's broadcast for one step.

    Attributes:
        sender: agent name.
        priority: the sender's priority key (smaller goes first); both robots of
            a conflict compare the same two keys, so they agree who yields.
        cells: ``(N + 1, 2)`` predicted abstract positions ``q(k, h)``.
        states: ``(N + 1, 3)`` the exact predicted poses behind them (used only
            for the close-range fallback, see ``agent``).
        route_cells: the covering cells of the sender's remaining route.
        final: True if this is the sender's decision for this step (it will do
            exactly this); False for its first broadcast (its intention).
        radius: the sender's disk radius [m].
        sagitta: bound on the sender's arc-to-chord distance per step [m].
        stationary: the sender will not move in position over the horizon.
        standing: the sender stood still last step (stopped as a static obstacle,
            or waiting): until it decides otherwise, others treat it as static.
        swept, box0: the eps-boxes of ``cells``, computed once by the sender (every
            receiver would compute the same).
        wanted: ``(N, 4)`` when the sender ends its decision standing: the swept
            eps-boxes of the path it wanted (its intention); else None.
        push: the lower-priority robots whose current eps-box meets ``wanted``, asked
            to make way (see ``reservations``).
    """

    sender: str
    priority: tuple
    cells: NDArray[np.int64]
    states: NDArray[np.float64]
    route_cells: frozenset[int]
    final: bool
    radius: float
    sagitta: float
    stationary: bool = False
    standing: bool = False
    swept: NDArray[np.float64] | None = None  # (N, 4) swept eps-boxes of cells (grid units)
    box0: NDArray[np.float64] | None = None  # (4,) the eps-box of cells[0]
    wanted: NDArray[np.float64] | None = None  # (N, 4) the path it wanted, when standing
    push: frozenset[str] = frozenset()  # asked to make way


@dataclass
class Neighbour:
    """What a robot knows of one neighbour this step.

    Attributes:
        name: the neighbour's agent name.
        message: its latest broadcast this step (final if ``higher``), or None for a
            robot that no longer acts (only its pose is sensed).
        pose: ``(3,)`` its sensed pose (``infos[agent]["neighbor_poses"]``).
        radius: its disk radius [m].
        higher: it decides before us (its message is final).
    """

    name: str
    message: Message | None
    pose: NDArray[np.float64]
    radius: float
    higher: bool


@dataclass
class EventLog:
    """Every robot's mode per step and every event, for plots and benchmarks.

    Attributes:
        modes: per step, ``{agent: "REG" | "DET" | "STOP" | "WAIT" | "SEPARATE" |
            "IDLE" | "NOPLAN"}``, the values of :class:`~controllers.coordination.modes.Mode`
            as plain strings (what each means: the ``modes`` module).
        times: the env time [s] of each entry of ``modes``.
        events: dicts with ``time``, ``robot``, ``kind``, ``neighbour`` (a name,
            several joined by commas, or None) and free-form ``detail``. Kinds:

            * local layer (``agent``): ``detect`` (condition (9) with a neighbour),
              ``off_plan`` (outside every winning domain), ``resolve`` (a moving
              local plan), ``stop`` (no plan, or a waiting one), ``resume`` (moves
              again after a stop, or leaves a refuge), ``separate`` (starts moving
              apart; ``distance`` [m] to the nearest too-close neighbour),
              ``make_way`` (a plan out of the way of the robots named, who asked,
              see ``reservations``);
            * graph layer (``deadlock``): ``deadlock``, ``reroute``, ``refuge``,
              ``unresolved``, ``ended`` (with ``how`` and ``lasted``), ``recover``
              (re-planned after leaving the winning domains), ``parked`` (re-planned
              around robots that no longer act; ``obstacles``, ``cells``, or
              ``unresolved``);
            * parking order (``parking``, via the deadlock resolver): ``park_hold`` (a
              robot near its goal takes a refuge because, parked there, it would close
              the way of the robots named), ``park_release`` (it goes home; ``detail``
              ``passed``: it blocks no one any more, ``time-out``: its holding time is
              spent);
            * passage layer (``passages``, robot-level, neighbour None, detail
              ``passage``/``entry``/``exit``/``state``/``waited``): ``claim`` (a robot
              announces its traversal of a narrow passage), ``grant`` (it may enter),
              ``release`` (it left, or no longer needs it);
            * set-up (``policy``): ``warning``, ``unrealisable``.
        decision_seconds: per agent name, ``{"REG": [...], "DET": [...]}`` the
            wall time [s] of each step's decision (prediction, messages, detection
            and, in "DET", the local search), by whether the search ran.
    """

    modes: list[dict[str, str]] = field(default_factory=list)
    times: list[float] = field(default_factory=list)
    events: list[dict] = field(default_factory=list)
    decision_seconds: dict[str, dict[str, list[float]]] = field(default_factory=dict)

    def event(
        self, time: float, robot: str, kind: str, neighbour: str | None = None, **detail
    ) -> None:
        """Record one event."""
        self.events.append(
            {
                "time": round(float(time), 6),
                "robot": robot,
                "kind": kind,
                "neighbour": neighbour,
                **detail,
            }
        )

    def count(self, kind: str) -> int:
        """Number of events of a kind."""
        return sum(1 for e in self.events if e["kind"] == kind)

    def timing(self, mode: str) -> NDArray[np.float64]:
        """All decision times [s] of a mode ("REG" or "DET"), over all robots."""
        vals = [t for d in self.decision_seconds.values() for t in d.get(mode, [])]
        return np.asarray(vals, dtype=np.float64)

"""The arrival layer in the policy: built at reset, run once per step.

:class:`Arrival` is what :class:`~controllers.policies.abstraction.AbstractionController`
keeps: the map's passages (found once per map and kept), and per episode an
:class:`~controllers.arrival.layer.ArrivalLayer` whose first targets are the robots'
offline plans, with the slots of shared goal regions (:mod:`.slots`). Each step it turns
the agents' public state into :class:`~controllers.arrival.fleet.RobotView` s, lets the
layer decide, commits the decision to the agents and writes the layer's events to the
episode's log.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from controllers.abstraction.planner import OfflinePlanner
from controllers.arrival.fleet import RobotView
from controllers.arrival.layer import ArrivalLayer, goal_target, slot_target
from controllers.arrival.parking import Body, ParkingMap
from controllers.arrival.passages import Passage, find_passages
from controllers.arrival.slots import assign_slots, shared_groups
from controllers.coordination.messages import EventLog
from controllers.coordination.modes import Mode
from controllers.errors import ControllerError

PASSAGE_MAPS = 8  # maps whose passages are kept


@dataclass(eq=False)
class Arrival:
    """The policy's arrival layer and what it keeps across episodes.

    Attributes:
        layer: the current episode's layer (None before the first reset).
    """

    layer: ArrivalLayer | None = None
    _passages: dict[str, list[Passage]] = field(default_factory=dict, repr=False)
    _log: EventLog | None = field(default=None, repr=False)

    def passages(self, planner: OfflinePlanner) -> list[Passage]:
        """The passages of the planner's map (found once per map)."""
        sc = planner.scenario
        key = sc.fingerprint()
        got = self._passages.get(key)
        if got is None:
            if len(self._passages) >= PASSAGE_MAPS:
                self._passages.pop(next(iter(self._passages)))
            got = self._passages[key] = find_passages(sc.bounds, sc.obstacle_union)
        return got

    def reset(
        self,
        planner: OfflinePlanner,
        agents: Mapping[str, Any],
        safe: Mapping[float, np.ndarray],
        log: EventLog,
    ) -> None:
        """A new episode's layer over ``agents`` (name -> agent, with their first plans).

        Args:
            planner: the scenario's offline stage.
            agents: the acting robots' agents.
            safe: margin [m] -> ``(n_x, n_y)`` safe cells of the common grid.
            log: the episode's event log.
        """
        sc = planner.scenario
        targets = {n: goal_target(ag.plan, sc.robots[ag.index].goal) for n, ag in agents.items()}
        layer = ArrivalLayer(
            planner, targets, self.passages(planner), ParkingMap(planner.grid, safe)
        )
        by_index = {ag.index: n for n, ag in agents.items()}
        acting = sorted(by_index)
        goals = [sc.robots[i].goal for i in acting]
        radii = [sc.robots[i].radius for i in acting]
        for group in shared_groups(goals, radii):
            members = [acting[k] for k in group]
            approach = {
                i: np.asarray(agents[by_index[i]].plan.route.waypoints[-2]) for i in members
            }
            slots = assign_slots(
                members, [r.goal for r in sc.robots], [r.radius for r in sc.robots], approach
            )
            for i, slot in slots.items():
                name = by_index[i]
                try:
                    plan = layer.replanner.to_region(i, slot, np.asarray(sc.robots[i].start))
                except ControllerError:
                    log.event(0.0, name, "slot", detail="no plan into the slot: its whole goal")
                    continue
                agents[name].replace_plan(plan)
                targets[name] = slot_target(targets[name], slot, plan)
                log.event(0.0, name, "slot", slot=list(slot.coords))
        self.layer = layer
        self._log = log

    def step(
        self,
        step: int,
        now: float,
        live: list[str],
        agents: Mapping[str, Any],
        infos: Mapping[str, dict],
        radius: Mapping[str, float],
    ) -> None:
        """After this step's decisions: the layer decides and its decision is applied.

        Args:
            step: the env step.
            now: the env time [s].
            live: the acting robots that have not finished.
            agents: every agent, by name.
            infos: this step's infos (poses of robots without an agent).
            radius: every robot's radius [m], by name.
        """
        layer = self.layer
        live_set = set(live)
        gone: dict[str, Body] = {}
        for name, ag in agents.items():
            if name not in live_set and name not in layer.parked and ag.next_pose is not None:
                gone[name] = Body(float(ag.next_pose[0]), float(ag.next_pose[1]), ag.radius)
        for name, info in infos.items():
            if name not in agents and name not in layer.parked and "pose" in info:
                gone[name] = Body(float(info["pose"][0]), float(info["pose"][1]), radius[name])
        planner = layer.planner
        views = {}
        for name in live:
            ag = agents[name]
            views[name] = RobotView(
                name=name,
                index=ag.index,
                pose=np.asarray(ag.next_pose),
                plan=ag.plan,
                stage=ag.stage,
                states=ag.prediction.states,
                standing=ag.mode is not Mode.IDLE and _stays(ag.pose, ag.next_pose, ag.prediction),
                stood=ag.stationary_steps >= 1,
                halted=not np.any(ag.prediction.inputs[0]),
                hold=ag.hold,
                blockers=tuple(ag.blockers),
                conflicts=tuple(ag.conflicts),
                local=ag.local is not None,
                radius=float(ag.radius),
                margin=float(planner.margin(ag.index)),
                priority=ag.priority,
            )
        plan = layer.decide(step, views, gone)
        layer.commit(plan, agents)
        for ev in plan.events:
            self._log.event(now, ev.robot, ev.kind, ev.neighbour, **dict(ev.detail))


def _stays(pose, nxt, pred) -> bool:
    """Whether an agent's decided step keeps it where it is (in position), from its pose
    ``(3,)``, its next pose ``(3,)`` and its decided prediction (or None).

    A zero decided linear velocity keeps the position exactly under the flow; the
    predicted next pose alone does not say it, since a prediction reused from the last
    step agrees with the env's pose only to ~1e-15 m (a robot halted there read as
    moving, and a standstill cycle through it was never a deadlock).
    """
    if pose is None:
        return False
    if pred is not None and pred.inputs.shape[0] > 0 and pred.inputs[0][0] == 0.0:
        return True
    return pose[0] == nxt[0] and pose[1] == nxt[1]


__all__ = ["PASSAGE_MAPS", "Arrival"]

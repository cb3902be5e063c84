"""Episode metrics, from a recorded trajectory: per robot and per episode.

Definitions (the multi-robot navigation and MAPF conventions; times in s,
lengths in m):

* **outcome** of a robot: ``collided`` if it had any contact, else ``reached``
  if its centre reached its goal region, else ``timeout`` (still under way
  when the episode was truncated). **success** of a robot: reached without
  contact; of an episode: every robot succeeded. With the env's default
  ``terminate_on_collision=True`` a colliding robot stops where it hit and
  stays there as an obstacle, so the two are exclusive.
* **collisions** are contact *onsets*: a pair (robot-robot, robot-obstacle,
  robot-boundary) counts once when its contact begins, however many steps it
  lasts (with ``terminate_on_collision=True`` every contact lasts one step).
  ``robot_collisions`` counts unordered robot pairs once even when both
  robots report the contact; a moving robot hitting a parked one counts too
  (only the moving robot is live and reports it). ``obstacle_collisions``
  counts obstacles and walls, ``boundary_collisions`` the walls among them.
* **arrival_time**: the env time at the end of the step in which the robot
  reached its goal; **travel_time** = arrival minus the robot's (jittered)
  start time. **makespan**: the last arrival time, **flowtime** (sum of costs):
  the sum of travel times; both only for successful episodes (else empty).
* **path_length**: the sum of the chords between consecutive recorded poses
  (one per step); it underestimates a turning step's arc by under 1 % at the
  shipped ``|omega| tau <= 0.45 rad``.
* **effort**: ``sum_k (v_k^2 + omega_k^2) tau`` over the steps in which the
  robot's input was applied (live and started), with v in m/s and omega in
  rad/s (so 1 m counts as 1 rad): unit m^2/s; ``effort_v`` [m^2/s] and
  ``effort_omega`` [rad^2/s] are the two parts. Units of every column:
  :mod:`~controllers.evaluation.units`.
* **min_separation**: the smallest surface gap ``|c_i - c_j| - r_i - r_j``
  between two robots over the recorded poses (start, and the end of every
  step; parked and not-yet-started robots included). Contacts along a step
  are counted by the collision metrics, which are swept.
* **task_violation** (LTLf tasks): the robot's automaton reached a state from which
  no continuation satisfies its formula (it entered a region its task forbids, or
  broke an order); the env then ends it, and its outcome is ``task_failed``. These
  columns appear only for scenarios with tasks.
  **success** of a robot with a task: its task was satisfied (``reached``) without
  contact; **task_violations** of an episode: how many robots violated theirs.
* **stalled**: a robot that timed out and whose position moved less than
  ``stall_tol`` over its last ``stall_steps`` steps. **deadlocks** of an
  episode: the ``deadlock`` events of the policy's event log if it keeps one
  (``AbstractionController.log``), else the number of stalled robots.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

LOG_KINDS = (
    "detect",
    "resolve",
    "stop",
    "deadlock",
    "reroute",
    "refuge",
    "resume",
    "ended",
    "unresolved",
    "recover",
)
"""Event kinds of an ``EventLog`` that become ``ev_<kind>`` columns."""


@dataclass(frozen=True)
class Contact:
    """One contact reported by the env.

    Attributes:
        step: the step (1-based) in which it happened, between ``poses[step - 1]``
            and ``poses[step]``.
        robot: index of the reporting robot.
        other: ``"robot_<j>"``, ``"obstacle"`` or ``"boundary"``.
        time: [s] env time of the contact.
    """

    step: int
    robot: int
    other: str
    time: float


@dataclass
class EpisodeTrace:
    """What a rollout recorded, all a metric needs.

    Attributes:
        names: agent names, ``robot_0 ... robot_{n-1}``.
        tau: [s] control period.
        radii: ``(n,)`` [m].
        start_times: ``(n,)`` [s] the episode's (jittered) start times.
        poses: ``(T + 1, n, 3)`` poses at the start and after every step.
        actions: ``(T, n, 2)`` applied inputs ``(v, omega)``; NaN in a step where
            the robot was not live or had not started.
        reached_step: ``(n,)`` the step (1-based) at whose end the robot reached
            its goal, or -1.
        contacts: every contact, in step order.
        failed_step: ``(n,)`` the step at whose end the robot's LTLf task failed (its
            automaton can no longer accept: a violation of the formula), or -1; empty
            for traces recorded without it (no failures).
        truncated: the episode ended by its time or cycle limit with robots live.
        act_seconds: ``(T,)`` wall time of each ``policy.act`` call.
    """

    names: list[str]
    tau: float
    radii: NDArray[np.float64]
    start_times: NDArray[np.float64]
    poses: NDArray[np.float64]
    actions: NDArray[np.float64]
    reached_step: NDArray[np.int64]
    contacts: list[Contact] = field(default_factory=list)
    failed_step: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    truncated: bool = False
    act_seconds: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))

    @property
    def steps(self) -> int:
        """Number of steps T."""
        return len(self.actions)


def number(value: Any) -> float | None:
    """A JSON-safe float: None for NaN, inf or None."""
    if value is None:
        return None
    out = float(value)
    return out if math.isfinite(out) else None


def _contact_key(c: Contact, index: dict[str, int]) -> tuple:
    if c.other in index:
        j = index[c.other]
        return ("robot", min(c.robot, j), max(c.robot, j))
    return (c.other, c.robot)


def _onsets(contacts: Sequence[Contact], index: dict[str, int]) -> tuple[list[Contact], list]:
    """The contacts that begin a contact, per robot; and the episode's onset keys."""
    by_step: dict[int, list[Contact]] = {}
    for c in contacts:
        by_step.setdefault(c.step, []).append(c)
    robot_onsets: list[Contact] = []
    pair_onsets: list[tuple] = []
    prev_own: set[tuple] = set()
    prev_pairs: set[tuple] = set()
    for step in sorted(by_step):
        own = {(c.robot, c.other) for c in by_step[step]}
        pairs = {_contact_key(c, index) for c in by_step[step]}
        if step - 1 not in by_step:
            prev_own, prev_pairs = set(), set()
        robot_onsets += [c for c in by_step[step] if (c.robot, c.other) not in prev_own]
        pair_onsets += sorted(pairs - prev_pairs, key=repr)
        prev_own, prev_pairs = own, pairs
    return robot_onsets, pair_onsets


def _min_separation(trace: EpisodeTrace) -> NDArray[np.float64]:
    """``(n,)`` each robot's smallest surface gap to another robot (inf if alone)."""
    xy = trace.poses[:, :, :2]
    n = xy.shape[1]
    out = np.full(n, np.inf)
    for i in range(n):
        d = np.linalg.norm(xy - xy[:, i : i + 1], axis=2) - trace.radii[i] - trace.radii
        d[:, i] = np.inf
        if d.size:
            out[i] = d.min()
    return out


def robot_metrics(
    trace: EpisodeTrace, stall_steps: int = 10, stall_tol: float = 1e-3
) -> list[dict[str, Any]]:
    """One dict per robot (see the module docstring for the definitions)."""
    index = {a: i for i, a in enumerate(trace.names)}
    onsets, _ = _onsets(trace.contacts, index)
    first: dict[int, Contact] = {}
    kinds: dict[int, Counter] = {i: Counter() for i in range(len(trace.names))}
    for c in onsets:
        first.setdefault(c.robot, c)
        kind = "robot" if c.other in index else c.other
        kinds[c.robot][kind] += 1
    applied = np.isfinite(trace.actions[..., 0])
    u = np.where(applied[..., None], trace.actions, 0.0)
    effort_v = (u[..., 0] ** 2).sum(axis=0) * trace.tau
    effort_w = (u[..., 1] ** 2).sum(axis=0) * trace.tau
    xy = trace.poses[:, :, :2]
    path = np.linalg.norm(np.diff(xy, axis=0), axis=2).sum(axis=0)
    separation = _min_separation(trace)
    tail = xy[-(stall_steps + 1) :]
    moved = np.linalg.norm(tail - tail[-1], axis=2).max(axis=0)
    rows = []
    for i, name in enumerate(trace.names):
        reached = bool(trace.reached_step[i] >= 0)
        collided = i in first
        tasks = bool(len(trace.failed_step))  # (task columns only for task scenarios)
        failed = tasks and bool(trace.failed_step[i] >= 0)
        outcome = "collided" if collided else ("reached" if reached else "timeout")
        if failed and not collided:
            outcome = "task_failed"
        arrival = trace.reached_step[i] * trace.tau if reached else None
        counts = kinds[i]
        row = {
            "robot": name,
            "outcome": outcome,
            "success": reached and not collided,
            "reached": reached,
            "collided": collided,
            "first_contact": first[i].other if collided else None,
            "first_contact_time": number(first[i].time) if collided else None,
            "robot_contacts": counts["robot"],
            "obstacle_contacts": counts["obstacle"] + counts["boundary"],
            "boundary_contacts": counts["boundary"],
            "start_time": number(trace.start_times[i]),
            "arrival_time": number(arrival),
            "travel_time": number(arrival - trace.start_times[i]) if reached else None,
            "path_length": number(path[i]),
            "effort": number(effort_v[i] + effort_w[i]),
            "effort_v": number(effort_v[i]),
            "effort_omega": number(effort_w[i]),
            "min_separation": number(separation[i]),
            "stalled": outcome == "timeout" and bool(moved[i] < stall_tol),
        }
        if tasks:
            row["task_violation"] = failed
        rows.append(row)
    return rows


def episode_metrics(trace: EpisodeTrace, robots: list[dict[str, Any]]) -> dict[str, Any]:
    """The episode's metrics from its trace and :func:`robot_metrics` rows."""
    index = {a: i for i, a in enumerate(trace.names)}
    _, pairs = _onsets(trace.contacts, index)
    kinds = Counter(key[0] for key in pairs)
    success = all(r["success"] for r in robots)
    n = len(robots)

    def total(key: str) -> float | None:
        return number(sum(r[key] for r in robots))

    separations = [r["min_separation"] for r in robots if r["min_separation"] is not None]
    tasks = {}
    if robots and "task_violation" in robots[0]:  # a scenario with LTLf tasks
        tasks["task_violations"] = sum(r["task_violation"] for r in robots)
    return {
        **tasks,
        "n_robots": n,
        "steps": trace.steps,
        "duration": number(trace.steps * trace.tau),
        "success": success,
        "robot_success": number(sum(r["success"] for r in robots) / n),
        "reached": sum(r["reached"] for r in robots),
        "collided": sum(r["collided"] for r in robots),
        "collisions": len(pairs),
        "robot_collisions": kinds["robot"],
        "obstacle_collisions": kinds["obstacle"] + kinds["boundary"],
        "boundary_collisions": kinds["boundary"],
        "timeouts": sum(r["outcome"] == "timeout" for r in robots),
        "truncated": bool(trace.truncated),
        "stalled": sum(r["stalled"] for r in robots),
        "makespan": max(r["arrival_time"] for r in robots) if success else None,
        "flowtime": total("travel_time") if success else None,
        "path_length": total("path_length"),
        "effort": total("effort"),
        "effort_v": total("effort_v"),
        "effort_omega": total("effort_omega"),
        "min_separation": min(separations) if separations else None,
    }


def policy_stats(policy: Any, names: Sequence[str]) -> tuple[dict, list[dict]]:
    """What the policy itself records, per episode and per robot.

    * an ``EventLog`` at ``policy.log`` (``AbstractionController``): ``ev_<kind>``
      event counts (:data:`LOG_KINDS`), ``det_steps`` and ``stop_steps`` (robot-steps
      in mode DET, STOP), and per robot ``ev_detect`` and ``ev_stop``;
    * ``policy.off_plan`` (``OfflineController``): ``off_plan_steps``, steps spent
      outside every winning domain;
    * ``policy.episode_stats()`` if the policy has it: a dict of numbers, as
      ``policy_<key>`` columns.
    """
    episode: dict[str, Any] = {}
    per_robot: list[dict[str, Any]] = [{} for _ in names]
    log = getattr(policy, "log", None)
    events = getattr(log, "events", None)
    if isinstance(events, list):
        counts = Counter(e.get("kind") for e in events)
        episode.update({f"ev_{k}": counts.get(k, 0) for k in LOG_KINDS})
        modes = Counter(m for step in getattr(log, "modes", []) for m in step.values())
        episode["det_steps"] = modes.get("DET", 0)
        episode["stop_steps"] = modes.get("STOP", 0)
        by_robot = Counter((e.get("robot"), e.get("kind")) for e in events)
        for row, name in zip(per_robot, names, strict=True):
            row["ev_detect"] = by_robot.get((name, "detect"), 0)
            row["ev_stop"] = by_robot.get((name, "stop"), 0)
    off_plan = getattr(policy, "off_plan", None)
    if off_plan is not None and len(off_plan) == len(names):
        episode["off_plan_steps"] = int(sum(off_plan))
        for row, k in zip(per_robot, off_plan, strict=True):
            row["off_plan_steps"] = int(k)
    extra = getattr(policy, "episode_stats", None)
    if callable(extra):
        episode.update({f"policy_{k}": number(v) for k, v in dict(extra()).items()})
    return episode, per_robot


def timing_metrics(
    act_seconds: NDArray[np.float64], reset_seconds: float, episode_seconds: float
) -> dict[str, float | None]:
    """Policy compute time: per ``act`` call (one fleet step) in ms, reset and episode in s."""
    ms = np.asarray(act_seconds, dtype=np.float64) * 1e3
    has = ms.size > 0
    return {
        "act_ms_median": number(np.median(ms)) if has else None,
        "act_ms_p99": number(np.percentile(ms, 99)) if has else None,
        "act_ms_mean": number(ms.mean()) if has else None,
        "act_ms_max": number(ms.max()) if has else None,
        "reset_s": number(reset_seconds),
        "episode_s": number(episode_seconds),
    }


TIMING_COLUMNS = (
    "act_ms_median",
    "act_ms_p99",
    "act_ms_mean",
    "act_ms_max",
    "reset_s",
    "episode_s",
    "worker",
    "finished_at",
)
"""Columns that depend on the machine and the run, not on the episode."""


__all__ = [
    "LOG_KINDS",
    "TIMING_COLUMNS",
    "Contact",
    "EpisodeTrace",
    "episode_metrics",
    "number",
    "policy_stats",
    "robot_metrics",
    "timing_metrics",
]

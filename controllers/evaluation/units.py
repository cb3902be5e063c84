"""The unit and meaning of every column of the bench's tables (``columns.csv``).

The CSV column names stay short and stable for scripts; their units are here,
in ``columns.csv`` beside the tables, and in the summary's headings. Units:
``s``, ``m``, ``ms``; ``m^2/s`` for the control effort (see below); counts
say what they count (``robots``, ``contacts``, ``events``, ``steps``);
``0-1`` is a fraction; ``bool`` is true/false; text columns have none.

**effort** is the control energy ``sum_k (v_k^2 + omega_k^2) tau`` over the
steps in which a robot's input was applied, with ``v`` in m/s, ``omega`` in
rad/s and ``tau`` in s; counting 1 rad as 1 m (the radian is dimensionless),
its unit is ``m^2/s``. ``effort_v`` (``m^2/s``) and ``effort_omega``
(``rad^2/s``) are its two parts.
"""

from __future__ import annotations

from collections.abc import Iterable

# column -> (unit, meaning); one table for episodes.csv and robots.csv (a robot row
# has the per-robot meaning of the same name).
COLUMNS: dict[str, tuple[str, str]] = {
    "scenario": ("", "scenario label, as given to --scenarios"),
    "policy": ("", "policy spec, as given to --policies"),
    "index": ("", "episode index 0 .. K-1"),
    "seed": ("", "episode seed (the same for every policy)"),
    "status": ("", "ok, or error (the episode failed; see error)"),
    "error": ("", "the error's first line"),
    "scenario_name": ("", "the scenario's name (a random layout's own name)"),
    "robot": ("", "agent name"),
    "outcome": ("", "reached, collided, task_failed or timeout"),
    "n_robots": ("robots", "robots in the episode"),
    "steps": ("steps", "env steps of the episode"),
    "duration": ("s", "steps x tau"),
    "success": ("bool", "episode: every robot reached its goal without contact; robot: it did"),
    "robot_success": ("0-1", "fraction of the robots that succeeded"),
    "reached": ("robots", "robots whose centre reached the goal (robot row: bool)"),
    "collided": ("robots", "robots with any contact (robot row: bool)"),
    "task_violations": ("robots", "robots whose LTLf task failed (a dead automaton state)"),
    "task_violation": ("bool", "the robot's LTLf task failed (a dead automaton state)"),
    "collisions": ("contacts", "contact onsets, each pair once"),
    "robot_collisions": ("contacts", "robot-robot contact onsets, unordered pairs"),
    "obstacle_collisions": ("contacts", "robot-obstacle and robot-wall contact onsets"),
    "boundary_collisions": ("contacts", "robot-wall contact onsets"),
    "timeouts": ("robots", "robots still under way at the end"),
    "truncated": ("bool", "the episode ended by its time or cycle limit"),
    "stalled": ("robots", "timed-out robots that stood still over their last stall steps"),
    "deadlocks": ("events", "the policy's deadlock events, else stalled robots"),
    "makespan": ("s", "last arrival time (successful episodes only)"),
    "flowtime": ("s", "sum of travel times (successful episodes only)"),
    "path_length": ("m", "sum of chords between consecutive poses"),
    "effort": ("m^2/s", "sum (v^2 + omega^2) tau over applied steps, 1 rad counted as 1 m"),
    "effort_v": ("m^2/s", "sum v^2 tau"),
    "effort_omega": ("rad^2/s", "sum omega^2 tau"),
    "min_separation": ("m", "smallest surface gap between two robots"),
    "first_contact": ("", "what the robot touched first (robot_<j>, obstacle, boundary)"),
    "first_contact_time": ("s", "env time of the first contact"),
    "robot_contacts": ("contacts", "robot-robot contact onsets of this robot"),
    "obstacle_contacts": ("contacts", "obstacle and wall contact onsets of this robot"),
    "boundary_contacts": ("contacts", "wall contact onsets of this robot"),
    "start_time": ("s", "the robot's (jittered) start time"),
    "arrival_time": ("s", "env time at the end of the step it reached its goal"),
    "travel_time": ("s", "arrival time minus start time"),
    "det_steps": ("robot-steps", "robot-steps in mode DET (AbstractionController)"),
    "stop_steps": ("robot-steps", "robot-steps in mode STOP (AbstractionController)"),
    "off_plan_steps": ("steps", "steps outside every winning domain (OfflineController)"),
    "act_ms_median": ("ms", "median wall time of one policy.act call (one fleet step)"),
    "act_ms_p99": ("ms", "99th percentile of the act time"),
    "act_ms_mean": ("ms", "mean act time"),
    "act_ms_max": ("ms", "largest act time"),
    "reset_s": ("s", "wall time of policy.reset"),
    "episode_s": ("s", "wall time of the whole episode in its worker"),
    "worker": ("", "host:pid of the worker that ran it"),
    "finished_at": ("", "UTC time the episode finished (ISO 8601)"),
}


def unit_of(column: str) -> tuple[str, str]:
    """``(unit, meaning)`` of a table column (event counts and policy statistics included)."""
    if column in COLUMNS:
        return COLUMNS[column]
    if column.startswith("ev_"):
        return "events", f"{column[3:]} events of the policy's event log"
    if column.startswith("policy_"):
        return "", "a number the policy reports itself (episode_stats); its unit is the policy's"
    return "", ""


def columns_csv(columns: Iterable[str]) -> str:
    """``columns.csv``: one row ``column,unit,meaning`` per column, in the given order."""
    import csv
    import io

    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["column", "unit", "meaning"])
    for column in dict.fromkeys(columns):
        writer.writerow([column, *unit_of(column)])
    return buf.getvalue()


__all__ = ["COLUMNS", "columns_csv", "unit_of"]

"""The modes of one robot's online controller, against the paper's two (Alg. 4).

The paper (Section IV) gives each robot two modes: **REG**, "the regular mode
for the collision-free case", where the offline controller of (8) drives the
robot, and **DET**, entered when Alg. 3 detects a potential collision
(condition (9), the set (10)), where the robot solves the local problem (11)
and follows its solution; if (11) has none, "the robot stops as a static
obstacle" and retries (Alg. 4, lines 12-13). The paper folds that stop into
DET; here it is its own mode, with the other states the paper leaves open:

========== ===================================================================
mode       what the robot does this step
========== ===================================================================
REG        follows its offline controller (Alg. 4, line 4)
DET        follows a moving plan of problem (11) (Alg. 4, lines 6-10)
STOP       (11) has no solution: stands still as a static obstacle
           (v = 0, omega = 0) and searches again next step (Alg. 4, 12-13)
WAIT       stands by choice: (11)'s best plan does not move, or a narrow
           passage ahead is in use the other way (``reservations``)
SEPARATE   one exact step apart from a neighbour closer than the cells
           resolve, even standing (``separate``; beyond the paper)
IDLE       its start time has not come: the env ignores its action
NOPLAN     no admissible offline route or plan: it never acts (set by the
           policy, never by an agent)
========== ===================================================================

Members are strings (``Mode.REG == "REG"``), so the event log and the bench
keep the mode names as text; the log stores ``mode.value``.
"""

from __future__ import annotations

from enum import Enum


class Mode(str, Enum):
    """One robot's mode in one control period (see the module docstring)."""

    REG = "REG"
    DET = "DET"
    STOP = "STOP"
    WAIT = "WAIT"
    SEPARATE = "SEPARATE"
    IDLE = "IDLE"
    NOPLAN = "NOPLAN"

    def __str__(self) -> str:
        return self.value

    @property
    def standing(self) -> bool:
        """Whether the robot stands still in this mode by decision (STOP, WAIT, IDLE)."""
        return self in _STANDING

    @property
    def searching(self) -> bool:
        """Whether the robot is already handling a conflict (a new detection is not
        logged again): DET, STOP, WAIT, SEPARATE."""
        return self in _SEARCHING


_STANDING = frozenset({Mode.STOP, Mode.WAIT, Mode.IDLE})
_SEARCHING = frozenset({Mode.DET, Mode.STOP, Mode.WAIT, Mode.SEPARATE})


__all__ = ["Mode"]

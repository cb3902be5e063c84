"""LTLf tasks in the controller: the product of each task's automaton with the free space,
planned as legs of reach-avoid controllers (:mod:`.legs`, :mod:`.driver`).

The automata themselves come from :mod:`zonoenv.tasks` (``ltlf2dfa`` and MONA); the env
reports each robot's automaton state, which the driver follows.
"""

from __future__ import annotations

from controllers.tasks.driver import LegPlan, TaskDriver, planning_scenario
from controllers.tasks.legs import Leg, TaskLegs, as_obstacles

__all__ = ["Leg", "LegPlan", "TaskDriver", "TaskLegs", "as_obstacles", "planning_scenario"]

"""The simulator under the envs: one step of a fleet of unicycle disks, as arrays.

=====================  ==============================================================
module                 job
=====================  ==============================================================
``fleet``              :class:`Fleet`: one episode (state, live robots, start steps,
                       flags) and its step
``state``              :class:`FleetLayout` (the arrays fixed by a scenario) and
                       :class:`FleetState` (the geometry at the current poses)
``step``               :func:`advance` and :func:`sense`: the wrappers that build the
                       compiled calls and return a :class:`Motion` / observations
``kernels``            the compiled step: flow, clearances, broad phase, sensing
``rewards``            the one reward formula (motion part, contact part)
``outcome``            the end of a step: contact events, contact rewards, terminations
``collision``          the swept narrow phase against obstacles and walls (pymunk)
``pairs``              the swept narrow phase between robot pairs
``contacts``           what a swept check reports; the certified search against a line
``sensing``            the numpy reference of the sensors; the goal regions
``starts``             start poses and start steps of an episode
=====================  ==============================================================

Both :class:`zonoenv.environment.ZonoEnv` and the batched
:mod:`zonoenv.vector` run on these; nothing here knows of PettingZoo.
"""

from __future__ import annotations

from zonoenv.sim.fleet import Fleet
from zonoenv.sim.state import FleetLayout, FleetState
from zonoenv.sim.step import Motion, Schedule, SensorConfig, advance, sense

__all__ = [
    "Fleet",
    "FleetLayout",
    "FleetState",
    "Motion",
    "Schedule",
    "SensorConfig",
    "advance",
    "sense",
]

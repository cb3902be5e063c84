"""Scenarios: the workspace, its obstacles and the robots' tasks (goals or LTLf formulas).

A :class:`Scenario` is a frozen dataclass, loaded from TOML by name or path
(:func:`load`), written back by :func:`dump`, and ``load(dump(s)) == s``. Every
scenario is validated when it is built, from a file or in code: a bad one raises
:class:`~zonoenv.errors.ScenarioError` naming the field path and the value.

The file schema (keys exactly these)::

    name = "paper"
    description = "free text"            # optional
    tau = 0.3                            # [s] control period; one env step
    max_time = 120.0                     # [s] episode limit
    sensing_radius = 1.0                 # [m] R

    [workspace]
    bounds = [[0.0, 16.0], [0.0, 10.0]]  # [[xmin, xmax], [ymin, ymax]]

    [[obstacles]]                        # zero or more
    box = [4.0, 6.0, 0.0, 4.0]           # xmin, xmax, ymin, ymax
    [[obstacles]]
    polygon = [[7.0, 1.0], [9.0, 1.0], [8.0, 3.0]]   # simple polygon, concave allowed

    [robot_defaults]                     # optional; every key optional
    radius = 0.1                         # [m]          (default 0.1)
    v_range = [0.0, 1.0]                 # [m/s]        (default [0.0, 1.0])
    omega_range = [-1.5, 1.5]            # [rad/s]      (default [-1.5, 1.5])

    [[regions]]                          # zero or more: named regions for tasks
    name = "pickup"                      # [a-z][a-z0-9_]*, not starting true/false/last
    box = [2.0, 3.0, 7.0, 8.0]           # or polygon = [[x, y], ...]

    [[robots]]                           # one or more
    start = [1.0, 2.0, 0.0]              # x [m], y [m], theta [rad]
    goal = { box = [14.0, 15.0, 8.0, 9.0] }   # or { polygon = [...] }
    # or, instead of goal, an LTLf task over region names (zonoenv.tasks):
    # task = "F(pickup & F dropoff) & G !hazard"
    start_time = 0.0                     # [s], optional (0)
    # radius, v_range, omega_range: optional; a robot's own value wins over
    # [robot_defaults], which wins over the defaults above (those of RobotSpec)

    [abstraction]                        # optional: controller parameters
    eps = 0.2
    state_eta = [0.05, 0.05, 0.05]
    input_eta = [0.1, 0.1]
    horizon = 3                          # N
    zonotopes = 64                       # M

The package's modules, all re-exported here:

================  ==================================================================
``model``         :class:`Scenario`, validated on construction
``parts``         :class:`Region`, :class:`NamedRegion`, :class:`RobotDefaults`,
                  :class:`RobotSpec`, :class:`AbstractionParams`
``validate``      the one validator: every message about a bad value
``toml_read``     :func:`loads`, :func:`from_dict`: a file's tables and keys
``toml_write``    :func:`dumps`, :func:`dump` (atomic), :func:`to_dict`
``catalog``       :func:`load`, :func:`available`, :func:`register_generator`
================  ==================================================================

Size limits are in :mod:`zonoenv.limits`; the shipped files and generators in
:mod:`zonoenv.scenarios` (which import only :mod:`zonoenv.scenario.model` and
:mod:`zonoenv.scenario.parts`, so that nothing imports in a circle).

A robot has *reached* its goal when its centre lies in the goal region.

Validation, in the cases where a rule had to be chosen:

- every number must be finite, and a bool is not a number;
- sizes and ranges are bounded (:mod:`zonoenv.limits`, overridable): at most
  10,000 robots and 100,000 vertices of obstacles (a box counts 4) and polygon
  goals; files of at most 16 MiB (regular files only, UTF-8); ``1e-6 <= tau <=
  3600`` s; ``max_time / tau <= 1e7`` steps; workspace coordinates within
  ``+-1e4`` m; ``sensing_radius <= 3e4`` m; speeds ``|v|``, ``|omega| <= 1e3``;
  at most ``1e13`` abstraction grid cells;
- a robot may *touch* an obstacle, a wall or another robot's start disk, not overlap it;
- a goal may not overlap an obstacle at all (touching its boundary is fine), and it
  must be reachable: the start and some point of the goal lie in one component of
  the free space at the robot's radius;
- a robot has exactly one of ``goal`` and ``task``; a task's rules (region names,
  formula syntax, regions not inside obstacles, a formula that some path of the free
  space satisfies) are listed in :mod:`zonoenv.tasks.check`;
- an ``[abstraction]`` table, when present, needs all five keys (they are the
  parameters the scenario was designed with, so none is silently defaulted).

A scenario built in code is validated the same way, with the same messages, and
its numbers and sequences are normalised (ints, numpy values and lists become
floats and tuples) so that it equals, hashes and dumps like the file it writes.
"""

from __future__ import annotations

from zonoenv.scenario.catalog import (
    SCENARIO_DIR,
    available,
    find_generator,
    load,
    parse_params,
    register_generator,
)
from zonoenv.scenario.model import Scenario
from zonoenv.scenario.parts import (
    AbstractionParams,
    NamedRegion,
    Region,
    RobotDefaults,
    RobotSpec,
)
from zonoenv.scenario.toml_read import from_dict, loads
from zonoenv.scenario.toml_write import dump, dumps, to_dict
from zonoenv.scenario.validate import check_counts

__all__ = [
    "SCENARIO_DIR",
    "AbstractionParams",
    "NamedRegion",
    "Region",
    "RobotDefaults",
    "RobotSpec",
    "Scenario",
    "available",
    "check_counts",
    "dump",
    "dumps",
    "find_generator",
    "from_dict",
    "load",
    "loads",
    "parse_params",
    "register_generator",
    "to_dict",
]

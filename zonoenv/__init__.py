"""zonoenv: a fleet of unicycle robots with reach-avoid tasks, as a PettingZoo environment.

Quick use::

    import zonoenv
    env = zonoenv.parallel_env(scenario="paper")
    observations, infos = env.reset(seed=0)

``zonoenv.env(...)`` is the AEC form; it is always this factory function (the
module that defines it is :mod:`zonoenv.aec`; the ParallelEnv's is
:mod:`zonoenv.environment`). Size and range limits of scenarios are in
:mod:`zonoenv.limits`.

The environment never imports the ``controllers`` package.

The rest of this docstring is the manual of the ParallelEnv, :class:`zonoenv.ZonoEnv`: a
fleet of unicycle robots, each with a reach-avoid task, in a shared 2-D workspace (the
batched env's manual is :mod:`zonoenv.vector`).

## Description

Robots are disks of radius ``r`` whose centres move by the unicycle
``dx/dt = v cos(theta), dy/dt = v sin(theta), dtheta/dt = omega`` in a
rectangular workspace with polygon obstacles (concave allowed). Each robot
has a start pose, a start time and a goal region, all from the
:class:`~zonoenv.scenario.Scenario`. One ``step`` is one control period
``tau``: step ``k`` covers ``[k tau, (k+1) tau]`` and every robot's input
is held over it; the motion is the exact flow of :mod:`zonoenv.dynamics`,
the one model shared with the controllers.
Collisions are found *along* the motion (swept, see
:mod:`zonoenv.sim.collision`: no tunnelling at any speed; a contact is
reported once the clearance falls below 1e-9 m, never after the true first
contact): robot-robot (``|c_i - c_j| < r_i + r_j``), robot-obstacle
(the disk's interior meets the obstacle) and robot-boundary.

Agents are ``robot_0 ... robot_{n-1}`` in scenario order.

## Action Space

``Box(low=[v_min, omega_min], high=[v_max, omega_max], dtype=float32)`` per
robot, its ``v_range`` [m/s] and ``omega_range`` [rad/s]. float32 or
float64 arrays, lists and tuples of two finite numbers are accepted (values
within float32 rounding of a bound count as the bound). Every live agent
needs an action; bad input raises :class:`~zonoenv.errors.ActionError`
(naming agent, field and value) and leaves the env unchanged: NaN or inf,
wrong shape or type, out of bounds (unless ``clip_actions=True``, which
clips and sets ``infos[agent]["clipped"]``), unknown agent, finished
agent, missing live agent. A robot whose start time has not come stays
still; its action is checked, then ignored.

## Observation Space

``Box(float32)`` of size ``5 + 4 K + L`` with finite bounds, per robot:

======================  ==========================================================
index                   content
======================  ==========================================================
``0, 1, 2``             own pose ``x, y`` [m], ``theta`` [rad] in ``[-pi, pi)``
``3, 4``                goal target point in the robot frame [m] (x forward, y left);
                        the target is the goal box's centre (a polygon's centroid,
                        or a point inside a concave goal)
``5 + 4k .. 8 + 4k``    neighbour ``k`` (``k < K``, nearest first) within the sensing
                        radius R: ``dx, dy`` [m] in the robot frame, ``dtheta`` [rad]
                        in ``[-pi, pi)``, mask 1; all zero past the last neighbour
``5 + 4K + l``          lidar ray ``l`` (``l < L``) at ``theta + 2 pi l / L``: range
                        [m] from the centre to the first obstacle, wall or other
                        robot, capped at ``lidar_range`` (0 on every ray while the
                        centre is outside the workspace)
======================  ==========================================================

When some robot has an LTLf task (:mod:`zonoenv.tasks`), every observation ends with
``S = task_obs_states`` more entries: the robot's automaton state one-hot (all zero
for a robot with a goal); entries ``3, 4`` then show a task robot's *next target*
(the point of the region visit its cheapest accepted path needs next).

Pose bounds are the workspace (with ``terminate_on_collision=False`` robots
may pass the boundary, so the bounds grow by each robot's ``v_max *
max_time``). ``state()`` is the global state, ``(8 n,)`` float32: per robot
``x, y, theta, goal_x, goal_y, active, reached, collided``.

``infos[agent]`` (live agents) carries what model-based policies use:
``"pose"`` ``(3,)`` float64 exact pose; ``"time"`` [s]; ``"active"`` (its
next action will be applied); ``"reached"``; ``"collided"`` (in any step so
far); ``"neighbors"`` (tuple of agent names within R, centre distance
``<= R``, any robot present, parked ones included, nearest first);
``"neighbor_poses"`` ``(k, 3)`` float64 and ``"neighbor_finished"``
``(k,)`` bool aligned with it; ``"collisions"`` (list of this step's
contacts, ``{"other": agent name | "obstacle" | "boundary", "time": [s]}``);
``"clipped"`` (whether the action was clipped). With ``array_infos=True``
every value is instead a number or a fixed-shape array (neighbours as
``(n - 1,)`` indices padded with -1, contacts as ``(n + 2,)`` masks and
times), for tensor-based libraries: see :mod:`zonoenv.infos`. In a scenario with
LTLf tasks every info also has ``"task_state"`` (the automaton state, -1 for a goal
robot), ``"task_done"`` (the trace so far satisfies the formula; for a goal robot:
reached), ``"task_failed"`` (no continuation can satisfy it) and ``"task_target"``
``(2,)`` [m] (the next target point; a goal robot's goal point).

## Rewards

Per step, for a robot that has started: ``progress_reward * (d_before -
d_after)`` where ``d`` is the centre's distance to the goal region [m];
``+ goal_reward`` when it reaches the goal; ``- collision_penalty`` in a
step with a contact; ``- time_penalty``. A robot not yet started gets 0.
A robot with an LTLf task instead gets progress toward its next target, ``+
task_stage_reward`` per automaton transition that brings acceptance closer (a
potential over the automaton, in the spirit of reward machines), ``+ goal_reward``
when its task is satisfied and ``- task_fail_penalty`` when it fails, and the same
time and collision terms (:mod:`zonoenv.tasks.runtime`).

## Starting State

The scenario's start poses and start times, optionally perturbed at reset
from the seed: ``start_noise`` (std of Gaussian noise on ``x, y, theta``;
a noisy start that overlaps an obstacle, the boundary or another robot is
redrawn, and after 100 rounds the nominal starts are used) and
``start_time_jitter`` (each start time moves by a uniform draw in
``[-J, J]``, clipped at 0). A robot is active at step ``k`` iff
``k tau >= start_time - 1e-9``.

## Episode End

A robot with an LTLf task terminates when its trace (one label per active step, the
start included) satisfies its formula (reported ``reached``, and it parks there) or
when its automaton reaches a state from which nothing can satisfy it
(``task_failed``); the rest of the fleet goes on. A robot *terminates* when its
centre is in its goal region (closed) at the
end of a step (it then stays parked there as an obstacle), or at its first
contact (it stays at the pose of first contact as an obstacle), unless
``terminate_on_collision=False``, which keeps it running and only reports
contacts (every step it is in contact). Both robots of a robot-robot
contact collide, a robot that has not started yet included; a finished
robot is an obstacle and gets no event. All live robots are *truncated*
when the time reaches the scenario's ``max_time`` or after ``max_cycles``
steps. Finished robots leave ``env.agents`` and are never revived.

## Arguments

``zonoenv.parallel_env(scenario="paper", render_mode=None, **options)``:

* ``scenario``: a name (``zonoenv.scenario.available()``, generators with
  inline parameters such as ``"circle_swap:n=6"``), a path, or a Scenario. A
  generator that takes a ``seed`` and is given none (``"random:n_robots=10"``,
  ``"maze:n_robots=5"``) draws a new layout at every ``reset``, from the reset
  seed (:mod:`zonoenv.layout_stream`: the vector env's rule); its layouts must
  keep the robot count and spaces of the first (the generator's seed-0 layout).
* ``fixed_layout`` (False): keep such a generator's seed-0 layout for every
  episode (``seed=`` in the spec picks another one).
* ``render_mode``: ``None``, ``"human"`` (pygame window) or ``"rgb_array"``.
* ``max_cycles`` (int or None): truncate after this many steps.
* ``clip_actions`` (False): clip out-of-bound actions instead of raising.
* ``terminate_on_collision`` (True): a contact terminates the robot.
* ``n_lidar`` (16) L, ``lidar_range`` (3.0 m), ``k_neighbors`` (4) K.
* ``progress_reward`` (1.0), ``goal_reward`` (10.0),
  ``collision_penalty`` (10.0), ``time_penalty`` (0.01).
* ``start_noise`` (0.0: a number or ``[std_x, std_y, std_theta]``),
  ``start_time_jitter`` (0.0 s).
* ``task_stage_reward`` (1.0), ``task_fail_penalty`` (10.0), ``task_obs_states``
  (16: the one-hot size; an automaton with more states raises ``OptionError``):
  for scenarios with LTLf tasks only.
* ``array_infos`` (False): ``infos`` holds only numbers and fixed-shape arrays
  (no names, no lists of dicts), for TorchRL, SuperSuit and other tensor-based
  libraries; the keys and shapes are in :mod:`zonoenv.infos`.

Unknown options raise ``TypeError``; bad values :class:`~zonoenv.errors.OptionError`
(a ``ValueError``) naming the option. A scenario whose ``(n, n)`` arrays would
exceed ``max_env_bytes`` of :mod:`zonoenv.limits` (about 40 n^2 bytes, 4 GiB by
default: some 10,000 robots) raises :class:`~zonoenv.errors.ScenarioError`
before anything is allocated.
``reset(options=...)``: ``{"layout_seed": k}`` makes a generator env's next episode
the layout ``seed=k`` of its spec (an env with one layout refuses it with
:class:`~zonoenv.errors.OptionError`); other keys are not options of this env and
get a warning naming them (never silently ignored; PettingZoo's own API test
passes ``{"options": 1}``, so they are not an error).

## Version History

* v0: initial version.
"""

from __future__ import annotations

from zonoenv.errors import (
    ActionError,
    DependencyNotInstalled,
    EnvStateError,
    OptionError,
    ScenarioError,
    ZonoEnvError,
)
from zonoenv.scenario import RobotSpec, Scenario, dump, load
from zonoenv.scenarios import circle_swap, random_scenario

__version__ = "0.1.0"

# The environment (gymnasium, pettingzoo, pymunk) is imported on first use, so
# that importing the package (and the CLI) stays light.
# No submodule is named like an export, so importing one never rebinds a name here.
_ENV_EXPORTS = {
    "ZonoEnv": "zonoenv.environment",
    "parallel_env": "zonoenv.environment",
    "ZonoAECEnv": "zonoenv.aec",
    "env": "zonoenv.aec",
}
_VECTOR_EXPORTS = ("VectorZonoEnv", "vector_env")  # the batched env, zonoenv.vector


def __getattr__(name: str) -> object:
    if name in _ENV_EXPORTS:
        import importlib

        value = getattr(importlib.import_module(_ENV_EXPORTS[name]), name)
        globals()[name] = value
        return value
    if name in _VECTOR_EXPORTS:
        import importlib

        value = getattr(importlib.import_module("zonoenv.vector"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'zonoenv' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_ENV_EXPORTS) | set(_VECTOR_EXPORTS))


__all__ = [
    "ActionError",
    "DependencyNotInstalled",
    "EnvStateError",
    "OptionError",
    "RobotSpec",
    "Scenario",
    "ScenarioError",
    "VectorZonoEnv",
    "ZonoAECEnv",
    "ZonoEnv",
    "ZonoEnvError",
    "__version__",
    "circle_swap",
    "dump",
    "env",
    "load",
    "parallel_env",
    "random_scenario",
    "vector_env",
]

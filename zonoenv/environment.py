"""The zonoenv PettingZoo environment: a fleet of unicycles with reach-avoid tasks.

:class:`ZonoEnv` is a :class:`pettingzoo.ParallelEnv`; :func:`parallel_env` makes one
(:mod:`zonoenv.aec` wraps it as an AEC env with PettingZoo's own conversion). Its
manual is the docstring of the package, :mod:`zonoenv`. The simulation (motion, swept
contacts, rewards, sensing) is :mod:`zonoenv.sim`; this module is the PettingZoo
contract around it: options, agents, dicts, with the spaces of :mod:`zonoenv.spaces`,
the infos of :mod:`zonoenv.infos` and a generator's layouts from
:mod:`zonoenv.layout_stream`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from numpy.typing import NDArray
from pettingzoo import ParallelEnv

from zonoenv import spaces as fleet_spaces
from zonoenv.actions import LiveActions
from zonoenv.errors import EnvStateError
from zonoenv.infos import Contacts, Neighbours, fleet_infos
from zonoenv.layout_stream import LayoutStream, is_generator, reset_options
from zonoenv.scenario import Scenario, load
from zonoenv.sim.collision import CollisionWorld
from zonoenv.sim.contacts import TOL
from zonoenv.sim.fleet import Fleet
from zonoenv.sim.rewards import step_params
from zonoenv.sim.starts import episode_starts
from zonoenv.sim.state import FleetLayout, FleetState, check_pair_memory
from zonoenv.sim.step import SensorConfig, sense
from zonoenv.tasks.runtime import TaskRuntime, TaskSpec, TaskWeights
from zonoenv.validation import (
    check_bool,
    check_count,
    check_float,
    check_int,
    check_jitter,
    check_noise,
    check_render_mode,
    check_seed,
)


class ZonoEnv(ParallelEnv):
    """A fleet of unicycle robots, each with a reach-avoid task, in a shared 2-D workspace.

    Agents ``robot_0 ... robot_{n-1}``; one ``step`` is one control period ``tau``. The
    manual (description, spaces, infos, rewards, starting state, episode end, every
    argument) is the docstring of the package, :mod:`zonoenv` (``help(zonoenv)``).
    """

    metadata: dict[str, Any] = {  # noqa: RUF012 (PettingZoo's convention)
        "render_modes": ["human", "rgb_array"],
        "render_fps": 10,
        "name": "zonoenv_v0",
        "is_parallelizable": True,
    }

    def __init__(
        self,
        scenario: str | Scenario = "paper",
        render_mode: str | None = None,
        *,
        max_cycles: int | None = None,
        clip_actions: bool = False,
        terminate_on_collision: bool = True,
        n_lidar: int = 16,
        lidar_range: float = 3.0,
        k_neighbors: int = 4,
        progress_reward: float = 1.0,
        goal_reward: float = 10.0,
        collision_penalty: float = 10.0,
        time_penalty: float = 0.01,
        start_noise: float | tuple[float, float, float] = 0.0,
        start_time_jitter: float = 0.0,
        array_infos: bool = False,
        fixed_layout: bool = False,
        task_stage_reward: float = 1.0,
        task_fail_penalty: float = 10.0,
        task_obs_states: int = 16,
    ) -> None:
        self.scenario: Scenario = load(scenario)
        self.fixed_layout = check_bool("fixed_layout", fixed_layout)
        self._layouts = (
            LayoutStream(scenario) if not fixed_layout and is_generator(scenario) else None
        )
        self.render_mode = check_render_mode(render_mode, self.metadata["render_modes"])
        self.max_cycles = check_int("max_cycles", max_cycles, 1, allow_none=True)
        self.clip_actions = check_bool("clip_actions", clip_actions)
        self.terminate_on_collision = check_bool("terminate_on_collision", terminate_on_collision)
        self.n_lidar = check_count("n_lidar", n_lidar, 0, "max_lidar")
        self.lidar_range = check_float("lidar_range", lidar_range, positive=True)
        self.k_neighbors = check_count("k_neighbors", k_neighbors, 0, "max_neighbors")
        self.progress_reward = check_float("progress_reward", progress_reward)
        self.goal_reward = check_float("goal_reward", goal_reward)
        self.collision_penalty = check_float("collision_penalty", collision_penalty)
        self.time_penalty = check_float("time_penalty", time_penalty)
        self.start_noise = check_noise(start_noise)
        self.start_time_jitter = check_jitter(start_time_jitter, self.scenario.max_time)
        self.array_infos = check_bool("array_infos", array_infos)
        self.task_stage_reward = check_float("task_stage_reward", task_stage_reward)
        self.task_fail_penalty = check_float("task_fail_penalty", task_fail_penalty)
        self.task_obs_states = check_count("task_obs_states", task_obs_states, 1, "max_task_states")

        s = self.scenario
        n = s.n_robots
        check_pair_memory(n)
        self.tau = float(s.tau)
        self.possible_agents = [f"robot_{i}" for i in range(n)]
        self.agent_name_mapping = {a: i for i, a in enumerate(self.possible_agents)}
        self.agents: list[str] = []
        self.metadata = {**self.metadata, "render_fps": 1.0 / self.tau}
        self.sensors = SensorConfig.build(
            self.n_lidar, self.lidar_range, self.k_neighbors, not self.terminate_on_collision
        )
        self._tasks: TaskRuntime | None = None
        self._space_scenario = s
        self._space_set: fleet_spaces.Spaces | None = None  # built on first use
        self._use(s)
        self.np_random: np.random.Generator | None = None
        self.np_random_seed: int | None = None
        self._renderer = None

    # ------------------------------------------------------------------ spaces

    def observation_space(self, agent: str) -> spaces.Box:
        """The agent's observation space (the same object on every call).

        Raises:
            UnknownAgentError: not one of ``possible_agents`` (a ``KeyError`` too).
        """
        return fleet_spaces.of_agent(self._first_spaces()[1], agent)

    def action_space(self, agent: str) -> spaces.Box:
        """The agent's action space (the same object on every call).

        Raises:
            UnknownAgentError: not one of ``possible_agents`` (a ``KeyError`` too).
        """
        return fleet_spaces.of_agent(self._first_spaces()[0], agent)

    @property
    def state_space(self) -> spaces.Box:
        """The global state's ``Box(float32)`` ``(8 n,)`` (see :meth:`state`)."""
        return self._first_spaces()[2]

    def _first_spaces(self) -> fleet_spaces.Spaces:
        """The spaces of the first layout, built on first use (a vector env's layouts
        never need theirs)."""
        if self._space_set is None:
            self._space_set = self._spaces(self._space_scenario)
        return self._space_set

    def _spaces(self, s: Scenario) -> fleet_spaces.Spaces:
        """Layout ``s``'s spaces under the options as they are now (PettingZoo's API test
        sets ``max_cycles`` after construction)."""
        return fleet_spaces.build(
            s, self.possible_agents, self.k_neighbors, self.n_lidar, self.lidar_range,
            self.terminate_on_collision, self.max_cycles, self.task_obs_states,
        )  # fmt: skip

    # ------------------------------------------------------------------ read-only views

    @property
    def poses(self) -> NDArray[np.float64]:
        """``(n, 3)`` exact poses ``(x, y, theta)`` of every robot, like ``possible_agents``.

        A read-only array; each step makes a new one, so a reference kept by the
        caller is a snapshot.
        """
        return self._require_reset("poses").poses

    @property
    def task_states(self) -> int:
        """Size of the one-hot automaton state at the end of each observation (the
        ``task_obs_states`` option when some robot has an LTLf task, else 0)."""
        return 0 if self._tasks is None else self.task_obs_states

    @property
    def step_count(self) -> int:
        """Steps taken in this episode."""
        return self._fleet.step_count

    @property
    def time(self) -> float:
        """Current time [s]: ``step_count * tau``."""
        return self.step_count * self.tau

    @property
    def start_times(self) -> NDArray[np.float64]:
        """``(n,)`` this episode's start times [s] (after ``start_time_jitter``)."""
        self._require_reset("start_times")
        return self._fleet.start_times.copy()

    @property
    def world(self) -> CollisionWorld:
        """The scenario's obstacles in a pymunk space, and the swept contact checks."""
        return self._world

    def _require_reset(self, what: str) -> FleetState:
        if self._fleet.state is None:
            raise EnvStateError(f"ZonoEnv: {what} needs reset() first")
        return self._fleet.state

    # ------------------------------------------------------------------ reset

    def reset(
        self, seed: int | None = None, options: dict | None = None
    ) -> tuple[dict[str, NDArray[np.float32]], dict[str, dict]]:
        """Start an episode.

        Args:
            seed: seeds ``self.np_random`` (the only source of randomness, used by
                ``start_noise`` and ``start_time_jitter``); ``None`` continues the
                current stream (or seeds from entropy on the first reset). For a
                generator spec it seeds the layout stream instead, and each reset
                draws a layout and the episode's seed from it.
            options: ``{"layout_seed": k}`` (generator envs): this episode's layout is the
                spec's ``seed=k``; the episode seed is drawn as usual. Other keys are
                warned about (see the manual, :mod:`zonoenv`).

        Returns:
            ``(observations, infos)`` for every agent.

        Raises:
            OptionError: a bad ``layout_seed``, or one for an env with a single layout
                (nothing changes).
        """
        seed = check_seed("ZonoEnv.reset", seed)
        layout_seed = reset_options(options, self._layouts is not None)
        if self._layouts is not None:
            self._next_layout(seed, layout_seed)
        elif seed is not None or self.np_random is None:
            self.np_random, self.np_random_seed = seeding.np_random(seed)
        self._world.reset()
        poses, times = episode_starts(
            self.layout, self._world, self.np_random, self.start_noise, self.start_time_jitter
        )
        params = step_params(  # the reward weights as of reset
            self.tau, TOL, self.progress_reward, self.time_penalty, self.goal_reward
        )
        if self._tasks is not None:
            self._tasks.weights = self._task_weights()
        self._fleet.start(poses, times, params)
        self._active_list: list[bool] | None = None
        self._set_live(self._fleet.rows)
        obs, neighbours = self._sense(self._fleet.rows)
        infos = self._infos(None, [], neighbours)
        observations = dict(zip(self._actions.agents, obs, strict=True))
        if self.render_mode == "human":
            self.render()
        return observations, infos

    def _set_live(self, rows: NDArray[np.intp]) -> None:
        """Make ``rows`` the live robots (of the fleet, and their agents and action checks)."""
        self._fleet.set_live(rows)
        self._actions = LiveActions(
            self.layout, self.possible_agents, self.agent_name_mapping, rows, self.clip_actions
        )
        self.agents = list(self._actions.agents)

    def _use(self, s: Scenario) -> None:
        """Make ``s`` the layout of the coming episodes (world, fleet layout, fleet, tasks)."""
        spec = TaskSpec.build(s, self.task_obs_states) if s.has_tasks else None
        self.scenario = s
        self._world = CollisionWorld(s)
        self.layout = FleetLayout.build(s, self._world)
        self._fleet = Fleet(self.layout, self._world)
        self._tasks = None
        if spec is not None:  # automaton states in obs and infos
            self._tasks = self._fleet.tasks = TaskRuntime(
                spec, self.layout.target, self._task_weights()
            )

    def _next_layout(self, seed: int | None, layout_seed: int | None) -> None:
        """A generator's next layout (:mod:`zonoenv.layout_stream`); seeds ``np_random``."""
        s, episode_seed = self._layouts.next_checked(
            seed, layout_seed, len(self.possible_agents), self.tau,
            lambda s: fleet_spaces.keeps(self._first_spaces(), self._spaces(s)),
        )  # fmt: skip
        self._use(s)
        if self._renderer is not None:  # drawn for the old map
            self._renderer.close()
            self._renderer = None
        self.np_random, self.np_random_seed = seeding.np_random(episode_seed)

    # ------------------------------------------------------------------ step

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        """Advance every robot by one control period ``tau``.

        Args:
            actions: ``{agent: (v, omega)}`` for every live agent.

        Returns:
            ``(observations, rewards, terminations, truncations, infos)``, keyed by
            the agents that were live before the step.

        Raises:
            EnvStateError: before ``reset`` or after every agent is done.
            ActionError: bad actions (the env is left unchanged).
        """
        if self._fleet.state is None:
            raise EnvStateError("ZonoEnv: step() called before reset()")
        if not self.agents:
            raise EnvStateError("ZonoEnv: step() called with no live agents; call reset()")
        u, clipped = self._actions.parse(actions)
        # ---- nothing above this line changes the env
        rows = self._fleet.rows
        out = self._fleet.step(
            u, terminate=self.terminate_on_collision,
            collision_penalty=self.collision_penalty, goal_reward=self.goal_reward,
        )  # fmt: skip
        terminated = out.terminated
        truncate = self.step_count >= self.layout.max_steps or (
            self.max_cycles is not None and self.step_count >= self.max_cycles
        )

        obs, neighbours = self._sense(rows)
        infos = self._infos(clipped, out.events, neighbours)
        names = self._actions.agents
        observations = dict(zip(names, obs, strict=True))
        rewards = dict(zip(names, out.reward.tolist(), strict=True))
        terminations = dict(zip(names, terminated.tolist(), strict=True))
        truncations = dict.fromkeys(names, truncate)
        if truncate:
            self._set_live(rows[:0])
        elif out.any_done:
            self._set_live(rows[~terminated])
        if self.render_mode == "human":
            self.render()
        return observations, rewards, terminations, truncations, infos

    def _sense(self, rows: NDArray[np.intp]) -> tuple[NDArray[np.float32], Any]:
        """Observations of ``rows`` (with the automaton states when robots have tasks)."""
        tasks = self._tasks
        target = None if tasks is None else tasks.target
        obs, neighbours = sense(self.layout, self._fleet.state, rows, self.sensors, target)
        if tasks is not None:
            obs = np.concatenate([obs, tasks.one_hot(rows)], axis=1)
        return obs, neighbours

    def _task_weights(self) -> TaskWeights:
        """The task rewards' weights: the reward options as they are now."""
        return TaskWeights(
            progress=self.progress_reward, time=self.time_penalty, goal=self.goal_reward,
            collision=self.collision_penalty, stage=self.task_stage_reward,
            fail=self.task_fail_penalty,
        )  # fmt: skip

    def check_action(self, agent: str, action: Any) -> None:
        """Raise ActionError unless ``action`` is valid for the live ``agent``; changes nothing.

        The same checks (and messages) as :meth:`step` makes for one agent; the
        AEC form (:func:`env`) calls it at each agent's own ``step``.
        """
        if self._fleet.state is None:
            raise EnvStateError("ZonoEnv: check_action() needs reset() first")
        self._actions.check_one(agent, action)

    def _infos(
        self, clipped: NDArray[np.bool_] | None, contacts: Contacts, neighbours: Neighbours
    ) -> dict[str, dict]:
        """Infos of the live robots (see :mod:`zonoenv.infos`); ``contacts`` are this step's."""
        f = self._fleet
        if f.step_count <= f.last_start or self._active_list is None:
            self._active_list = (f.start_step <= f.step_count).tolist()
        return fleet_infos(
            f, self.possible_agents, f.step_count * self.tau, self._active_list,
            self.array_infos, self._tasks, clipped, contacts, neighbours,
        )  # fmt: skip

    # ------------------------------------------------------------------ state, render, close

    def state(self) -> NDArray[np.float32]:
        """The global state ``(8 n,)`` float32: per robot ``x, y, theta, goal_x, goal_y,
        active, reached, collided``."""
        poses, f = self._require_reset("state()").poses, self._fleet
        target = self.layout.target if self._tasks is None else self._tasks.target
        active = f.start_step <= f.step_count
        return fleet_spaces.global_state(poses, target, active, f.reached, f.collided)

    def render(self) -> NDArray[np.uint8] | None:
        """Draw the current state: an ``(H, W, 3)`` uint8 image, or ``None`` in human mode."""
        from zonoenv.render import Renderer, warn_no_mode

        if self.render_mode is None:
            warn_no_mode("ZonoEnv")
            return None
        state, f = self._require_reset("render()"), self._fleet
        if self._renderer is None:
            fps = self.metadata["render_fps"]
            self._renderer = Renderer(self.scenario, self.render_mode, fps=fps)
        return self._renderer.draw(
            state.poses, finished=f.finished, collided=f.collided, time=self.time
        )

    def close(self) -> None:
        """Close the render window, if any."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_renderer"] = None
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)


def parallel_env(
    scenario: str | Scenario = "paper", render_mode: str | None = None, **options: Any
) -> ZonoEnv:
    """The environment as a PettingZoo ParallelEnv (see :class:`ZonoEnv` for the options)."""
    return ZonoEnv(scenario, render_mode, **options)


__all__ = ["ZonoEnv", "parallel_env"]

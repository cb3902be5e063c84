"""The zonoenv PettingZoo environment: a fleet of unicycles with reach-avoid tasks.

:class:`ZonoEnv` is a :class:`pettingzoo.ParallelEnv`; :func:`parallel_env`
makes one (:mod:`zonoenv.aec` wraps it as an AEC env with PettingZoo's own
conversion). The class docstring is the manual. The simulation itself (motion,
swept contacts, rewards, sensing) is :mod:`zonoenv.sim`; this module is the
PettingZoo contract around it: options, spaces, agents, dicts.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from numpy.typing import NDArray
from pettingzoo import ParallelEnv

from zonoenv import limits
from zonoenv import spaces as fleet_spaces
from zonoenv.actions import LiveActions
from zonoenv.errors import EnvStateError, OptionError, ScenarioError, UnknownAgentError
from zonoenv.infos import array_infos, dict_infos
from zonoenv.layout_stream import LayoutStream, is_generator, reset_options
from zonoenv.scenario import Scenario, load
from zonoenv.sim.collision import CollisionWorld
from zonoenv.sim.contacts import TOL
from zonoenv.sim.fleet import Fleet
from zonoenv.sim.rewards import step_params
from zonoenv.sim.starts import noisy_starts, start_times
from zonoenv.sim.state import FleetLayout, FleetState, check_pair_memory
from zonoenv.sim.step import SensorConfig, sense
from zonoenv.tasks.runtime import TaskRuntime, TaskSpec, TaskWeights, observation_box
from zonoenv.validation import check_bool, check_float, check_int, check_noise, check_seed


class ZonoEnv(ParallelEnv):
    """A fleet of unicycle robots, each with a reach-avoid task, in a shared 2-D workspace.

    ## Description

    Robots are disks of radius ``r`` whose centres move by the unicycle
    ``dx/dt = v cos(theta), dy/dt = v sin(theta), dtheta/dt = omega`` in a
    rectangular workspace with polygon obstacles (concave allowed). Each robot
    has a start pose, a start time and a goal region, all from the
    :class:`~zonoenv.scenario.Scenario`. One ``step`` is one control period
    ``tau``: step ``k`` covers ``[k tau, (k+1) tau]`` and every robot's input
    is held over it; the motion is the exact flow of :mod:`zonoenv.dynamics`
    (:mod:`zonoenv.dynamics`, the one model shared with the controllers).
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
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise OptionError(
                f"ZonoEnv: render_mode must be None or one of {self.metadata['render_modes']}, "
                f"got {render_mode!r}"
            )
        self.render_mode = render_mode
        self.max_cycles = check_int("max_cycles", max_cycles, 1, allow_none=True)
        self.clip_actions = check_bool("clip_actions", clip_actions)
        self.terminate_on_collision = check_bool("terminate_on_collision", terminate_on_collision)
        self.n_lidar = check_int("n_lidar", n_lidar, 0)
        limits.check_option("ZonoEnv", "n_lidar", self.n_lidar, "max_lidar")
        self.lidar_range = check_float("lidar_range", lidar_range, positive=True)
        self.k_neighbors = check_int("k_neighbors", k_neighbors, 0)
        limits.check_option("ZonoEnv", "k_neighbors", self.k_neighbors, "max_neighbors")
        self.progress_reward = check_float("progress_reward", progress_reward)
        self.goal_reward = check_float("goal_reward", goal_reward)
        self.collision_penalty = check_float("collision_penalty", collision_penalty)
        self.time_penalty = check_float("time_penalty", time_penalty)
        self.start_noise = check_noise(start_noise)
        self.start_time_jitter = check_float("start_time_jitter", start_time_jitter, nonneg=True)
        if self.start_time_jitter > self.scenario.max_time:  # (uniform draws overflow at 1e308)
            raise OptionError(
                f"ZonoEnv: start_time_jitter must be <= the scenario's max_time "
                f"{self.scenario.max_time:g} s, got {start_time_jitter!r}"
            )
        self.array_infos = check_bool("array_infos", array_infos)
        self.task_stage_reward = check_float("task_stage_reward", task_stage_reward)
        self.task_fail_penalty = check_float("task_fail_penalty", task_fail_penalty)
        self.task_obs_states = check_int("task_obs_states", task_obs_states, 1)
        limits.check_option("ZonoEnv", "task_obs_states", self.task_obs_states, "max_task_states")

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
        self._space_set: tuple[dict, dict, spaces.Box] | None = None  # built on first use
        self._use(s)
        self.np_random: np.random.Generator | None = None
        self.np_random_seed: int | None = None
        self._renderer = None

    @property
    def _action_spaces(self) -> dict[str, spaces.Box]:
        return self._first_spaces()[0]

    @property
    def _observation_spaces(self) -> dict[str, spaces.Box]:
        return self._first_spaces()[1]

    @property
    def state_space(self) -> spaces.Box:
        """The global state's ``Box(float32)`` ``(8 n,)`` (see :meth:`state`)."""
        return self._first_spaces()[2]

    def _first_spaces(self) -> tuple[dict, dict, spaces.Box]:
        """The spaces of the first layout, built on first use (a vector env's layouts
        never need theirs)."""
        if self._space_set is None:
            self._space_set = self._spaces(self._space_scenario)
        return self._space_set

    def _spaces(self, s: Scenario) -> tuple[dict, dict, spaces.Box]:
        act, obs, state = fleet_spaces.build(
            s, self.possible_agents, self.k_neighbors, self.n_lidar, self.lidar_range,
            self.terminate_on_collision, self.max_cycles,
        )  # fmt: skip
        if s.has_tasks:  # LTLf tasks (zonoenv.tasks): the automaton state one-hot at the end
            obs = {a: observation_box(box, self.task_obs_states) for a, box in obs.items()}
        return act, obs, state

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
        if seed is not None or self._layouts.rng is None:
            self._layouts.seed(seed)
        s, episode_seed = self._layouts.next(layout_seed)
        if s.n_robots != len(self.possible_agents) or s.tau != self.tau:
            raise ScenarioError(
                "<layout>", s.name, f"has {s.n_robots} robots and tau {s.tau} s, the env "
                f"{len(self.possible_agents)} and {self.tau} s: use fixed_layout=True or a "
                "vector env",
            )  # fmt: skip
        act, obs, state = self._spaces(s)
        inside = all(_within(obs[a], self._observation_spaces[a]) for a in obs)
        if act != self._action_spaces or not (inside and _within(state, self.state_space)):
            raise ScenarioError(
                "<layout>", s.name, "leaves the spaces of the first layout (other robot "
                "bounds, a larger workspace, or with terminate_on_collision=False a longer "
                "max_time): give max_cycles, or use fixed_layout=True or a vector env",
            )  # fmt: skip
        self._use(s)
        if self._renderer is not None:  # drawn for the old map
            self._renderer.close()
            self._renderer = None
        self.np_random, self.np_random_seed = seeding.np_random(episode_seed)

    # ------------------------------------------------------------------ spaces

    def observation_space(self, agent: str) -> spaces.Box:
        """The agent's observation space (the same object on every call).

        Raises:
            UnknownAgentError: not one of ``possible_agents`` (a ``KeyError`` too).
        """
        try:
            return self._observation_spaces[agent]
        except (KeyError, TypeError):
            raise self._unknown(agent) from None

    def action_space(self, agent: str) -> spaces.Box:
        """The agent's action space (the same object on every call).

        Raises:
            UnknownAgentError: not one of ``possible_agents`` (a ``KeyError`` too).
        """
        try:
            return self._action_spaces[agent]
        except (KeyError, TypeError):
            raise self._unknown(agent) from None

    def _unknown(self, agent: object) -> UnknownAgentError:
        n = len(self.possible_agents)
        return UnknownAgentError(
            f"ZonoEnv: unknown agent {agent!r} (the agents are robot_0 ... robot_{n - 1})"
        )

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
                warned about (see the class docstring).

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
        layout = self.layout
        self._world.reset()
        poses = layout.nominal_starts.copy()
        if self.start_noise.any():
            poses = noisy_starts(layout, self._world, self.np_random, self.start_noise)
        times = start_times(layout, self.np_random, self.start_time_jitter)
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
            u,
            terminate=self.terminate_on_collision,
            collision_penalty=self.collision_penalty,
            goal_reward=self.goal_reward,
        )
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
        return TaskWeights(
            progress=self.progress_reward,
            time=self.time_penalty,
            goal=self.goal_reward,
            collision=self.collision_penalty,
            stage=self.task_stage_reward,
            fail=self.task_fail_penalty,
        )

    def check_action(self, agent: str, action: Any) -> None:
        """Raise ActionError unless ``action`` is valid for the live ``agent``; changes nothing.

        The same checks (and messages) as :meth:`step` makes for one agent; the
        AEC form (:func:`env`) calls it at each agent's own ``step``.
        """
        if self._fleet.state is None:
            raise EnvStateError("ZonoEnv: check_action() needs reset() first")
        self._actions.check_one(agent, action)

    def _infos(
        self,
        clipped: NDArray[np.bool_] | None,
        contacts: list[tuple[int, int, float]],
        neighbours: tuple[list[int], NDArray[np.intp]] | None,
    ) -> dict[str, dict]:
        """Infos of the live robots (see :mod:`zonoenv.infos`); ``contacts`` are this step's."""
        f = self._fleet
        if f.step_count <= f.last_start or self._active_list is None:
            self._active_list = (f.start_step <= f.step_count).tolist()
        build = array_infos if self.array_infos else dict_infos
        infos = build(
            self.possible_agents, f.rows, f.state.poses, f.step_count * self.tau,
            self._active_list, f.reached, f.collided, f.finished, clipped, neighbours, contacts,
        )  # fmt: skip
        if self._tasks is not None:
            self._tasks.add_infos(infos, self.possible_agents, f.rows, f.reached)
        return infos

    # ------------------------------------------------------------------ state, render, close

    def state(self) -> NDArray[np.float32]:
        """The global state ``(8 n,)`` float32: per robot ``x, y, theta, goal_x, goal_y,
        active, reached, collided``."""
        p = self._require_reset("state()").poses
        n = len(p)
        out = np.empty((n, 8), dtype=np.float32)
        out[:, :3] = p
        out[:, 3:5] = self.layout.target if self._tasks is None else self._tasks.target
        f = self._fleet
        out[:, 5] = f.start_step <= f.step_count
        out[:, 6] = f.reached
        out[:, 7] = f.collided
        return out.reshape(-1)

    def render(self) -> NDArray[np.uint8] | None:
        """Draw the current state: an ``(H, W, 3)`` uint8 image, or ``None`` in human mode."""
        if self.render_mode is None:
            import gymnasium

            gymnasium.logger.warn(
                "ZonoEnv.render() called without a render_mode; "
                'make the env with render_mode="rgb_array" or "human"'
            )
            return None
        state = self._require_reset("render()")
        if self._renderer is None:
            from zonoenv.render import Renderer

            self._renderer = Renderer(
                self.scenario, self.render_mode, fps=self.metadata["render_fps"]
            )
        return self._renderer.draw(
            state.poses,
            finished=self._fleet.finished,
            collided=self._fleet.collided,
            time=self.time,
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


# ---------------------------------------------------------------------- constructors


def _within(inner: spaces.Box, outer: spaces.Box) -> bool:
    """Whether every point of ``inner`` lies in ``outer`` (same shape and dtype)."""
    return (
        inner.shape == outer.shape
        and inner.dtype == outer.dtype
        and bool(np.all(inner.low >= outer.low) and np.all(inner.high <= outer.high))
    )


def parallel_env(
    scenario: str | Scenario = "paper", render_mode: str | None = None, **options: Any
) -> ZonoEnv:
    """The environment as a PettingZoo ParallelEnv (see :class:`ZonoEnv` for the options)."""
    return ZonoEnv(scenario, render_mode, **options)


__all__ = ["ZonoEnv", "parallel_env"]

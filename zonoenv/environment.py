"""The zonoenv PettingZoo environment: a fleet of unicycles with reach-avoid tasks.

:class:`ZonoEnv` is a :class:`pettingzoo.ParallelEnv`; :func:`parallel_env`
makes one and :func:`env` wraps it as an AEC env with PettingZoo's own
conversion. The class docstring is the manual.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from numpy.typing import NDArray
from pettingzoo import AECEnv, ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec_wrapper
from pettingzoo.utils.wrappers import OrderEnforcingWrapper

from zonoenv import limits
from zonoenv.collision import TOL, CollisionWorld
from zonoenv.errors import ActionError, EnvStateError, OptionError, ScenarioError
from zonoenv.infos import array_infos, dict_infos
from zonoenv.kernels import FLAG_NEAR, FLAG_PAIRS, FLAG_REACHED, advance, in_bounds, sense
from zonoenv.scenario import Scenario, load
from zonoenv.sensors import Goals, StaticScene
from zonoenv.validation import (
    check_action_value,
    check_bool,
    check_bounds,
    check_float,
    check_int,
    check_noise,
)

_TWO_PI = 2.0 * math.pi
_PAIR_BYTES = 40  # [bytes] per robot pair in the env's (n, n) arrays (distances, indices)
_START_EPS = 1e-9  # [s] a robot starts at step k iff k tau >= start_time - _START_EPS
_TOL = TOL  # [m] contact tolerance of zonoenv.collision
_MAX_START_TRIES = 100  # rounds of start-noise resampling before falling back to nominal starts


def _wrap(theta: NDArray) -> NDArray:
    """Wrap to ``[-pi, pi)``, leaving angles already there bit-for-bit unchanged."""
    out_mask = np.abs(theta) >= math.pi  # (-pi itself maps to itself)
    if np.count_nonzero(out_mask):
        theta = np.where(out_mask, (theta + math.pi) % _TWO_PI - math.pi, theta)
    return theta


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
    :mod:`zonoenv.collision`: no tunnelling at any speed; a contact is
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
    times), for tensor-based libraries: see :mod:`zonoenv.infos`.

    ## Rewards

    Per step, for a robot that has started: ``progress_reward * (d_before -
    d_after)`` where ``d`` is the centre's distance to the goal region [m];
    ``+ goal_reward`` when it reaches the goal; ``- collision_penalty`` in a
    step with a contact; ``- time_penalty``. A robot not yet started gets 0.

    ## Starting State

    The scenario's start poses and start times, optionally perturbed at reset
    from the seed: ``start_noise`` (std of Gaussian noise on ``x, y, theta``;
    a noisy start that overlaps an obstacle, the boundary or another robot is
    redrawn, and after 100 rounds the nominal starts are used) and
    ``start_time_jitter`` (each start time moves by a uniform draw in
    ``[-J, J]``, clipped at 0). A robot is active at step ``k`` iff
    ``k tau >= start_time - 1e-9``.

    ## Episode End

    A robot *terminates* when its centre is in its goal region (closed) at the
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
      inline parameters such as ``"circle_swap:n=6"``), a path, or a Scenario.
    * ``render_mode``: ``None``, ``"human"`` (pygame window) or ``"rgb_array"``.
    * ``max_cycles`` (int or None): truncate after this many steps.
    * ``clip_actions`` (False): clip out-of-bound actions instead of raising.
    * ``terminate_on_collision`` (True): a contact terminates the robot.
    * ``n_lidar`` (16) L, ``lidar_range`` (3.0 m), ``k_neighbors`` (4) K.
    * ``progress_reward`` (1.0), ``goal_reward`` (10.0),
      ``collision_penalty`` (10.0), ``time_penalty`` (0.01).
    * ``start_noise`` (0.0: a number or ``[std_x, std_y, std_theta]``),
      ``start_time_jitter`` (0.0 s).
    * ``array_infos`` (False): ``infos`` holds only numbers and fixed-shape arrays
      (no names, no lists of dicts), for TorchRL, SuperSuit and other tensor-based
      libraries; the keys and shapes are in :mod:`zonoenv.infos`.

    Unknown options raise ``TypeError``; bad values :class:`~zonoenv.errors.OptionError`
    (a ``ValueError``) naming the option. A scenario whose ``(n, n)`` arrays would
    exceed ``max_env_bytes`` of :mod:`zonoenv.limits` (about 40 n^2 bytes, 4 GiB by
    default: some 10,000 robots) raises :class:`~zonoenv.errors.ScenarioError`
    before anything is allocated.
    ``reset(options=...)`` accepts a dict for API compatibility and ignores it.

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
    ) -> None:
        self.scenario: Scenario = load(scenario)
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
        self.lidar_range = check_float("lidar_range", lidar_range, positive=True)
        self.k_neighbors = check_int("k_neighbors", k_neighbors, 0)
        self.progress_reward = check_float("progress_reward", progress_reward)
        self.goal_reward = check_float("goal_reward", goal_reward)
        self.collision_penalty = check_float("collision_penalty", collision_penalty)
        self.time_penalty = check_float("time_penalty", time_penalty)
        self.start_noise = check_noise(start_noise)
        self.start_time_jitter = check_float("start_time_jitter", start_time_jitter, nonneg=True)
        self.array_infos = check_bool("array_infos", array_infos)

        s = self.scenario
        n = s.n_robots
        lim = limits.current()
        if _PAIR_BYTES * n * n > lim.max_env_bytes:
            raise ScenarioError(
                "robots",
                f"<{n} robots>",
                f"need about {_PAIR_BYTES * n * n / 2**30:.3g} GiB of pairwise arrays in the "
                f"env, more than the limit of {lim.max_env_bytes / 2**30:.3g} GiB "
                "(zonoenv.limits max_env_bytes)",
            )
        self.tau = float(s.tau)
        self.possible_agents = [f"robot_{i}" for i in range(n)]
        self.agent_name_mapping = {a: i for i, a in enumerate(self.possible_agents)}
        self.agents: list[str] = []
        self.metadata = {**self.metadata, "render_fps": 1.0 / self.tau}
        self._n = n
        self._max_steps = max(1, math.ceil(s.max_time / self.tau - 1e-9))
        self._nominal_starts = np.array([r.start for r in s.robots], dtype=np.float64)
        self._nominal_starts[:, 2] = _wrap(self._nominal_starts[:, 2])
        self._nominal_start_times = np.array([r.start_time for r in s.robots], dtype=np.float64)
        self._u_low = np.array([[r.v_range[0], r.omega_range[0]] for r in s.robots])
        self._u_high = np.array([[r.v_range[1], r.omega_range[1]] for r in s.robots])
        low32 = self._u_low.astype(np.float32).astype(np.float64)
        high32 = self._u_high.astype(np.float32).astype(np.float64)
        self._u_check_low = np.minimum(self._u_low, low32)
        self._u_check_high = np.maximum(self._u_high, high32)

        self._world = CollisionWorld(s)
        self._radii = self._world.radii
        self._goals = Goals(s.robots)
        scene = StaticScene(self._world.edges, s.bounds)
        self._edges = np.ascontiguousarray(  # (5, e) normal form, see zonoenv.kernels
            np.stack(
                [
                    scene.conj_normal.real,
                    scene.conj_normal.imag,
                    scene.offset,
                    scene.mid,
                    scene.half,
                ]
            ),
            dtype=np.float64,
        )
        self._n_obs_edges = scene.n_obstacle_edges
        g = self._goals
        self._goal_box = np.ascontiguousarray(np.stack([g.xlo, g.xhi, g.ylo, g.yhi], axis=1))
        self._target_xy = np.ascontiguousarray(np.stack([g.target.real, g.target.imag], axis=1))
        self._bounds4 = np.array(s.bounds, dtype=np.float64).reshape(4)
        self._small_turns = all(
            max(abs(r.omega_range[0]), abs(r.omega_range[1])) * self.tau <= math.pi
            for r in s.robots
        )
        ray_angles = 2.0 * np.pi * np.arange(self.n_lidar) / max(self.n_lidar, 1)
        self._ray_c, self._ray_s = np.cos(ray_angles), np.sin(ray_angles)
        self._t_full = np.full(n, self.tau)
        self._t_zero = np.zeros(n)
        self._no_touch = np.zeros(n, dtype=bool)
        self._no_touch.flags.writeable = False
        self._obs_dim = 5 + 4 * self.k_neighbors + self.n_lidar
        self._action_spaces = {
            a: spaces.Box(
                low=self._u_low[i].astype(np.float32),
                high=self._u_high[i].astype(np.float32),
                dtype=np.float32,
            )
            for i, a in enumerate(self.possible_agents)
        }
        self._observation_spaces = {
            a: self._make_observation_space(i) for i, a in enumerate(self.possible_agents)
        }
        self.state_space = self._make_state_space()
        self.np_random: np.random.Generator | None = None
        self.np_random_seed: int | None = None
        self._renderer = None
        self._poses: NDArray[np.float64] | None = None
        self.step_count = 0

    # ------------------------------------------------------------------ spaces

    def observation_space(self, agent: str) -> spaces.Box:
        """The agent's observation space (the same object on every call)."""
        return self._observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Box:
        """The agent's action space (the same object on every call)."""
        return self._action_spaces[agent]

    def _pose_box(self, i: int) -> tuple[float, float, float, float]:
        (x0, x1), (y0, y1) = self.scenario.bounds
        if not self.terminate_on_collision:
            r = self.scenario.robots[i]
            m = max(abs(r.v_range[0]), abs(r.v_range[1])) * self.scenario.max_time
            x0, x1, y0, y1 = x0 - m, x1 + m, y0 - m, y1 + m
        return x0, x1, y0, y1

    def _make_observation_space(self, i: int) -> spaces.Box:
        x0, x1, y0, y1 = self._pose_box(i)
        diag = math.hypot(x1 - x0, y1 - y0) * (1.0 + 1e-6) + 1e-6
        big_r = self.scenario.sensing_radius * (1.0 + 1e-6) + 1e-6
        low = [x0, y0, -math.pi, -diag, -diag]
        high = [x1, y1, math.pi, diag, diag]
        low += [-big_r, -big_r, -math.pi, 0.0] * self.k_neighbors
        high += [big_r, big_r, math.pi, 1.0] * self.k_neighbors
        low += [0.0] * self.n_lidar
        high += [self.lidar_range] * self.n_lidar
        return spaces.Box(np.array(low, np.float32), np.array(high, np.float32), dtype=np.float32)

    def _make_state_space(self) -> spaces.Box:
        low, high = [], []
        (gx0, gx1), (gy0, gy1) = self.scenario.bounds
        for i in range(self.scenario.n_robots):
            x0, x1, y0, y1 = self._pose_box(i)
            low += [x0, y0, -math.pi, gx0, gy0, 0.0, 0.0, 0.0]
            high += [x1, y1, math.pi, gx1, gy1, 1.0, 1.0, 1.0]
        return spaces.Box(np.array(low, np.float32), np.array(high, np.float32), dtype=np.float32)

    # ------------------------------------------------------------------ read-only views

    @property
    def poses(self) -> NDArray[np.float64]:
        """``(n, 3)`` exact poses ``(x, y, theta)`` of every robot, like ``possible_agents``.

        A read-only array; each step makes a new one, so a reference kept by the
        caller is a snapshot.
        """
        self._require_reset("poses")
        return self._poses  # type: ignore[return-value]

    @property
    def time(self) -> float:
        """Current time [s]: ``step_count * tau``."""
        return self.step_count * self.tau

    @property
    def start_times(self) -> NDArray[np.float64]:
        """``(n,)`` this episode's start times [s] (after ``start_time_jitter``)."""
        self._require_reset("start_times")
        return self._start_times.copy()

    def _require_reset(self, what: str) -> None:
        if self._poses is None:
            raise EnvStateError(f"ZonoEnv: {what} needs reset() first")

    # ------------------------------------------------------------------ reset

    def reset(
        self, seed: int | None = None, options: dict | None = None
    ) -> tuple[dict[str, NDArray[np.float32]], dict[str, dict]]:
        """Start an episode.

        Args:
            seed: seeds ``self.np_random`` (the only source of randomness, used by
                ``start_noise`` and ``start_time_jitter``); ``None`` continues the
                current stream (or seeds from entropy on the first reset).
            options: accepted for API compatibility and ignored.

        Returns:
            ``(observations, infos)`` for every agent.
        """
        if options is not None and not isinstance(options, dict):
            raise TypeError(f"ZonoEnv.reset: options must be a dict or None, got {options!r}")
        if seed is not None or self.np_random is None:
            self.np_random, self.np_random_seed = seeding.np_random(seed)
        n = self.scenario.n_robots
        self._world.reset()
        poses = self._nominal_starts.copy()
        if self.start_noise.any():
            poses = self._noisy_starts()
        start_times = self._nominal_start_times.copy()
        if self.start_time_jitter > 0.0:
            jitter = self.np_random.uniform(-self.start_time_jitter, self.start_time_jitter, n)
            start_times = np.maximum(start_times + jitter, 0.0)
        self._start_times = start_times
        # A start after the episode's end is "never" (max_steps + 1): no int64 overflow.
        steps = np.ceil((start_times - _START_EPS) / self.tau)
        self._start_step = np.clip(steps, 0.0, self._max_steps + 1.0).astype(np.int64)
        self._last_start = int(self._start_step.max())
        self._active_list = None
        self.step_count = 0
        self._params = np.array(  # read by the step kernel; the reward weights as of reset
            [self.tau, _TOL, self.progress_reward, self.time_penalty, self.goal_reward]
        )
        self._finished = np.zeros(n, dtype=bool)
        self._reached = np.zeros(n, dtype=bool)
        self._collided = np.zeros(n, dtype=bool)
        self._touch_obstacle = np.zeros(n, dtype=bool)
        self._touch_boundary = np.zeros(n, dtype=bool)
        self._set_live(np.arange(n))
        self._poses = poses  # the geometry below starts from here
        self._free_obstacle = np.full(n, np.inf)
        self._free_wall = np.full(n, np.inf)
        self._dist = np.full((n, n), np.inf)
        self._goal_dist = np.zeros(n)
        zero_u = np.zeros((n, 2))
        poses, self._goal_dist = self._advance(zero_u, self._t_zero, check=False)[:2]
        self._set_poses(poses)
        self._install_geometry()
        obs = self._sense(self._rows)
        infos = self._infos(self._rows, None, [])
        observations = dict(zip(self._row_names, obs, strict=True))
        if self.render_mode == "human":
            self.render()
        return observations, infos

    def _set_poses(self, poses: NDArray[np.float64]) -> None:
        """Install a new ``(n, 3)`` pose array (read-only from now on)."""
        poses.flags.writeable = False
        self._poses = poses

    def _set_live(self, rows: NDArray[np.intp]) -> None:
        """Cache what depends on the set of live robots."""
        n = self.scenario.n_robots
        self._rows = rows
        self._all_live = len(rows) == n
        self._live_mask = np.zeros(n, dtype=bool)
        self._live_mask[rows] = True
        names = self.possible_agents
        self._row_names = [names[i] for i in rows.tolist()]
        self.agents = list(self._row_names)
        self._agent_set = set(self.agents)
        self._lo, self._hi = self._u_low[rows], self._u_high[rows]
        self._check_lo, self._check_hi = self._u_check_low[rows], self._u_check_high[rows]

    def _noisy_starts(self) -> NDArray[np.float64]:
        """Nominal starts plus Gaussian noise, redrawn where invalid (see Starting State)."""
        rng = self.np_random
        nominal = self._nominal_starts
        n = len(nominal)
        poses = nominal.copy()
        redraw = np.ones(n, dtype=bool)
        radii = self._radii
        (x0, x1), (y0, y1) = self.scenario.bounds
        for _ in range(_MAX_START_TRIES):
            k = np.flatnonzero(redraw)
            poses[k] = nominal[k] + rng.normal(size=(len(k), 3)) * self.start_noise
            poses[k, 2] = _wrap(poses[k, 2])
            x, y = poses[:, 0], poses[:, 1]
            bad = (x - radii < x0) | (x + radii > x1) | (y - radii < y0) | (y + radii > y1)
            for i in k.tolist():
                if not bad[i]:
                    d = self._world.obstacle_distance(float(x[i]), float(y[i]), float(radii[i]))
                    bad[i] = d < radii[i]
            dist = np.hypot(x[:, None] - x[None, :], y[:, None] - y[None, :])
            overlap = np.triu(dist < radii[:, None] + radii[None, :], 1)
            bad[np.nonzero(overlap)[1]] = True
            if not bad.any():
                return poses
            redraw = bad
        return nominal.copy()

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
        if self._poses is None:
            raise EnvStateError("ZonoEnv: step() called before reset()")
        if not self.agents:
            raise EnvStateError("ZonoEnv: step() called with no live agents; call reset()")
        u, clipped = self._parse_actions(actions)
        # ---- nothing above this line changes the env
        k = self.step_count
        rows = self._rows
        n = self._n
        out = self._advance(u, self._t_full, check=True)
        poses, d_goal, flags, big_u, near_wall, near_obs, reward, reached = out
        contacts: tuple = ()
        if flags & (FLAG_NEAR | FLAG_PAIRS):
            sweep = self._world.sweep(
                self._poses,
                big_u,
                self.tau,
                near_wall=near_wall,
                near_obstacle=near_obs,
                centre_distance=self._dist,
                check_mask=self._live_mask,
                stop_on_contact=self.terminate_on_collision,
                pairs_possible=bool(flags & FLAG_PAIRS),
            )
            contacts = sweep.contacts
            if not self.terminate_on_collision:  # robots in contact are checked next step too
                self._touch_obstacle = sweep.obstacle_mask
                self._touch_boundary = sweep.boundary_mask
            elif contacts:  # some robots stopped early
                stop = np.ascontiguousarray(np.broadcast_to(sweep.stop_time, (n,)), dtype=float)
                out = self._advance(u, stop, check=False)
                poses, d_goal, flags, reward, reached = out[0], out[1], out[2], out[6], out[7]
        elif not self.terminate_on_collision:
            self._touch_obstacle = self._touch_boundary = self._no_touch
        self._set_poses(poses)
        self._install_geometry()
        self._goal_dist = d_goal
        self.step_count = k + 1

        terminated = reached
        n_done = 1 if flags & FLAG_REACHED else 0
        events: list[tuple[int, int, float]] = []
        if contacts:
            collided = np.zeros(n, dtype=bool)
            t0 = k * self.tau
            live = self._live_mask
            for c in contacts:
                if live[c.robot]:
                    events.append((c.robot, c.other, t0 + c.time))
                    collided[c.robot] = True
            self._collided |= collided
            collided = collided[rows]
            reward -= self.collision_penalty * collided
            if self.terminate_on_collision:
                reward -= self.goal_reward * (reached & collided)  # no goal after a contact
                reached &= ~collided
                terminated = reached | collided
            n_done = np.count_nonzero(terminated)
        if n_done:
            self._reached[rows[reached]] = True
            self._finished[rows[terminated]] = True
        truncate = self.step_count >= self._max_steps or (
            self.max_cycles is not None and self.step_count >= self.max_cycles
        )

        obs = self._sense(rows)
        infos = self._infos(rows, clipped, events)
        names = self._row_names
        observations = dict(zip(names, obs, strict=True))
        rewards = dict(zip(names, reward.tolist(), strict=True))
        terminations = dict(zip(names, terminated.tolist(), strict=True))
        truncations = dict.fromkeys(names, truncate)
        if truncate:
            self._set_live(rows[:0])
        elif n_done:
            self._set_live(rows[~terminated])
        if self.render_mode == "human":
            self.render()
        return observations, rewards, terminations, truncations, infos

    def _parse_actions(self, actions: Any) -> tuple[NDArray[np.float64], NDArray[np.bool_] | None]:
        """Check the actions; return them ``(m, 2)`` in live order and the clipped mask."""
        if not isinstance(actions, dict):
            raise ActionError(
                f"ZonoEnv.step: actions must be a dict {{agent: (v, omega)}}, "
                f"got {type(actions).__name__}"
            )
        if actions.keys() != self._agent_set:
            self._explain_keys(actions)
        agents = self.agents
        values = [actions[a] for a in agents]
        for a, val in zip(agents, values, strict=True):
            if type(val) is not np.ndarray or val.shape != (2,) or val.dtype.kind not in "fiu":
                check_action_value(a, val)
        u = np.array(values, dtype=np.float64)
        lo, hi = self._lo, self._hi
        if in_bounds(u, lo, hi):  # also rejects NaN
            return u, None
        clipped = check_bounds(agents, u, lo, hi, self._check_lo, self._check_hi, self.clip_actions)
        np.minimum(np.maximum(u, lo, out=u), hi, out=u)
        return u, clipped

    def check_action(self, agent: str, action: Any) -> None:
        """Raise ActionError unless ``action`` is valid for the live ``agent``; changes nothing.

        The same checks (and messages) as :meth:`step` makes for one agent; the
        AEC form (:func:`env`) calls it at each agent's own ``step``.
        """
        if self._poses is None:
            raise EnvStateError("ZonoEnv: check_action() needs reset() first")
        if agent not in self._agent_set:
            self._explain_keys({agent: action})
        check_action_value(agent, action)
        u = np.array(action, dtype=np.float64).reshape(1, 2)
        i = self.agent_name_mapping[agent]
        check_bounds(
            [agent],
            u,
            self._u_low[i : i + 1],
            self._u_high[i : i + 1],
            self._u_check_low[i : i + 1],
            self._u_check_high[i : i + 1],
            self.clip_actions,
        )

    def _explain_keys(self, actions: dict) -> None:
        for a in actions:
            if a not in self.agent_name_mapping:
                raise ActionError(f"ZonoEnv.step: unknown agent {a!r} (agents: {self.agents})")
            if a not in self._agent_set:
                raise ActionError(f"ZonoEnv.step: agent {a!r} is finished and takes no action")
        missing = [a for a in self.agents if a not in actions]
        raise ActionError(f"ZonoEnv.step: missing action for live agent(s) {missing}")

    # ------------------------------------------------------------------ sensing

    def _advance(
        self, u: NDArray[np.float64], t: NDArray[np.float64], *, check: bool
    ) -> tuple[NDArray, NDArray, int, NDArray, NDArray, NDArray, NDArray, NDArray]:
        """Move the live robots from the current poses by ``u`` for ``t`` (see :func:`advance`).

        Keeps the new centre distances and clearances in ``self._next`` for
        :meth:`_install_geometry`; changes nothing else.

        Args:
            u: ``(m, 2)`` inputs of the live robots (``self._rows``); robots not
                started yet stand still.
            t: ``(n,)`` how long each robot moves [s].
            check: run the broad phase of the swept collision test.

        Returns:
            ``(poses, goal_distance, flags, u_all, near_wall, near_obstacle, reward,
            reached)``: the new ``(n, 3)`` poses, ``(n,)`` distances to the goals
            [m], the kernel's flags (``FLAG_NEAR | FLAG_PAIRS``: run the narrow phase;
            the masks say for which robots), the ``(n, 2)`` inputs applied, and per
            row the reward before collision terms and whether it is in its goal.
        """
        n, m = self._n, len(u)
        poses = np.empty((n, 3))
        dist = np.empty((n, n))
        free_obs, free_wall, d_goal = np.empty(n), np.empty(n), np.empty(n)
        u_all = np.empty((n, 2))
        near_wall, near_obs = np.empty(n, dtype=bool), np.empty(n, dtype=bool)
        reward, reached = np.empty(m), np.empty(m, dtype=bool)
        flags = advance(
            self._poses,
            u,
            self._rows,
            t,
            self._live_mask,
            self._start_step,
            self.step_count,
            self._radii,
            self._edges,
            self._n_obs_edges,
            self._goal_box,
            self._goal_dist,
            self._free_obstacle,
            self._free_wall,
            self._dist,
            self._params,
            self._small_turns,
            check,
            u_all,
            poses,
            dist,
            free_obs,
            free_wall,
            d_goal,
            near_wall,
            near_obs,
            reward,
            reached,
        )
        if self._goals.poly_idx.size:
            flags = self._polygon_goals(poses, d_goal, reward, reached, flags)
        self._next = (dist, free_obs, free_wall)
        return poses, d_goal, flags, u_all, near_wall, near_obs, reward, reached

    def _polygon_goals(
        self, poses: NDArray, d_goal: NDArray, reward: NDArray, reached: NDArray, flags: int
    ) -> int:
        """Exact distances (shapely) and rewards for robots with polygon goals, in place."""
        idx = self._goals.poly_idx
        d_goal[idx] = self._goals.distance(poses[idx, :2].view(np.complex128)[:, 0], idx)
        rows = self._rows
        pos = np.flatnonzero(np.isin(rows, idx))
        if not len(pos):
            return flags
        i = rows[pos]
        active = self._start_step[i] <= self.step_count
        hit = (d_goal[i] == 0.0) & active
        gain = self.progress_reward * (self._goal_dist[i] - d_goal[i]) - self.time_penalty
        reward[pos] = np.where(active, gain + self.goal_reward * hit, 0.0)
        reached[pos] = hit
        reached_any = bool(np.count_nonzero(reached))
        return (flags & ~FLAG_REACHED) | (FLAG_REACHED if reached_any else 0)

    def _install_geometry(self) -> None:
        """Keep the geometry of the new poses for the observations and the next step."""
        self._dist, self._free_obstacle, self._free_wall = self._next
        if not self.terminate_on_collision:
            self._free_obstacle[self._touch_obstacle] = -np.inf
            self._free_wall[self._touch_boundary] = -np.inf

    def _sense(self, rows: NDArray[np.intp]) -> NDArray[np.float32]:
        """Observations of ``rows`` at the current poses (geometry already installed).

        Also keeps the neighbour lists for :meth:`_infos`.
        """
        m, n = len(rows), self._n
        obs = np.zeros((m, self._obs_dim), dtype=np.float32)
        count = np.empty(m, dtype=np.intp)
        index = np.empty((m, n), dtype=np.intp)
        total = sense(
            self._poses,
            rows,
            self._dist,
            self._radii,
            self._target_xy,
            self._edges,
            self._ray_c,
            self._ray_s,
            self.scenario.sensing_radius,
            self.lidar_range,
            self.k_neighbors,
            not self.terminate_on_collision,
            self._bounds4,
            obs,
            count,
            index,
        )
        self._neighbours = (count.tolist(), index) if total else None
        return obs

    def _infos(
        self,
        rows: NDArray[np.intp],
        clipped: NDArray[np.bool_] | None,
        contacts: list[tuple[int, int, float]],
    ) -> dict[str, dict]:
        """Infos of ``rows`` (see :mod:`zonoenv.infos`); ``contacts`` are this step's."""
        if self.step_count <= self._last_start or self._active_list is None:
            self._active_list = (self._start_step <= self.step_count).tolist()
        build = array_infos if self.array_infos else dict_infos
        return build(
            self.possible_agents,
            rows,
            self._poses,
            self.step_count * self.tau,
            self._active_list,
            self._reached,
            self._collided,
            self._finished,
            clipped,
            self._neighbours,
            contacts,
        )

    # ------------------------------------------------------------------ state, render, close

    def state(self) -> NDArray[np.float32]:
        """The global state ``(8 n,)`` float32: per robot ``x, y, theta, goal_x, goal_y,
        active, reached, collided``."""
        self._require_reset("state()")
        p = self._poses
        n = len(p)
        out = np.empty((n, 8), dtype=np.float32)
        out[:, :3] = p
        out[:, 3] = self._goals.target.real
        out[:, 4] = self._goals.target.imag
        out[:, 5] = self._start_step <= self.step_count
        out[:, 6] = self._reached
        out[:, 7] = self._collided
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
        self._require_reset("render()")
        if self._renderer is None:
            from zonoenv.render import Renderer

            self._renderer = Renderer(
                self.scenario, self.render_mode, fps=self.metadata["render_fps"]
            )
        return self._renderer.draw(
            self._poses, finished=self._finished, collided=self._collided, time=self.time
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


def parallel_env(
    scenario: str | Scenario = "paper", render_mode: str | None = None, **options: Any
) -> ZonoEnv:
    """The environment as a PettingZoo ParallelEnv (see :class:`ZonoEnv` for the options)."""
    return ZonoEnv(scenario, render_mode, **options)


class ZonoAECEnv(parallel_to_aec_wrapper):
    """PettingZoo's ``parallel_to_aec`` conversion of :class:`ZonoEnv`, checking each
    agent's action at its own ``step``.

    A bad action raises :class:`~zonoenv.errors.ActionError` at once, for the
    agent that gave it, and is not stored: the env is unchanged and the same
    agent may retry. A finished agent's action must be ``None``.
    """

    def step(self, action: Any) -> None:
        agent = self.agent_selection
        if self.terminations.get(agent) or self.truncations.get(agent):
            if action is not None:
                raise ActionError(f"{agent}: is finished; its action must be None, got {action!r}")
        else:
            self.env.check_action(agent, action)
        super().step(action)


def env(
    scenario: str | Scenario = "paper", render_mode: str | None = None, **options: Any
) -> AECEnv:
    """The environment as a PettingZoo AEC env (:class:`ZonoAECEnv` of :class:`ZonoEnv`)."""
    return OrderEnforcingWrapper(ZonoAECEnv(ZonoEnv(scenario, render_mode, **options)))


__all__ = ["ZonoAECEnv", "ZonoEnv", "env", "parallel_env"]

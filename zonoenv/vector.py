"""``vector_env``: many copies of a zonoenv scenario stepped together, arrays in and out.

:class:`VectorZonoEnv` holds ``num_envs`` independent copies ("envs", index
``c``) of a scenario, or of a generator (a new layout per copy and per reset,
``"random:n_robots=10"``), or one scenario per copy. Copies may differ in
their number of robots: arrays are padded to ``N = max_robots`` robots, robot
``i`` of copy ``c`` at ``[c, i]``. One compiled call advances every robot of
every copy (motion, broad phase, rewards) and one senses them all
(neighbours, lidar); the swept pymunk narrow phase runs only for the copies
whose broad phase flags a possible contact. Dynamics, collisions, rewards and
observations are those of :class:`zonoenv.environment.ZonoEnv`, bit for bit: copy
``c`` seeded ``s`` follows ``parallel_env(scenario, **options)`` reset with
``seed=s`` (then ``reset()`` after each episode), given the same actions.

``step(actions)`` takes ``(num_envs, N, 2)`` inputs ``(v, omega)`` and returns
``(obs, rewards, terminations, truncations, infos)``: observations
``(num_envs, N, obs_dim)`` float32, rewards ``(num_envs, N)`` float64,
terminations and truncations ``(num_envs, N)`` bool. The ParallelEnv's dicts
become masks: ``infos["mask"]`` ``(num_envs, N)`` is True where the
ParallelEnv would have returned the robot (it was live before the step);
entries outside the mask are zero. ``infos`` holds arrays only:

=====================  ==========================================================
key                    content
=====================  ==========================================================
``mask``               ``(C, N)`` bool, the robot has an entry this step
``live``               ``(C, N)`` bool, the robot needs an action next step
``started``            ``(C, N)`` bool, its start time has come (ZonoEnv's "active")
``pose``               ``(C, N, 3)`` float64 exact poses (zero for padding)
``time``               ``(C,)`` [s] time of each copy after the step
``reached``            ``(C, N)`` bool, reached its goal (this episode)
``collided``           ``(C, N)`` bool, had a contact (this episode)
``contacts``           ``(C, N)`` int, this step's contacts of the robot
``contact_other``      ``(C, N)`` int, its first contact's other robot, -1 obstacle,
                       -2 boundary, -3 none
``contact_time``       ``(C, N)`` [s] time of that contact (NaN: none)
``clipped``            ``(C, N)`` bool, its action was clipped (``clip_actions``)
``neighbor_count``     ``(C, N)`` int, robots within the sensing radius
``neighbor_index``     ``(C, N, N)`` int, their indices nearest first, -1 after
``n_robots``           ``(C,)`` int, robots of each copy's current layout
``autoreset``          ``(C,)`` bool, the copy was reset by this call
=====================  ==========================================================

Actions: entries of robots that are not live (finished, padding, copies
being reset) are ignored and never checked. Live entries are checked as the
ParallelEnv checks them, once per batch: a numeric array of shape exactly
``(num_envs, N, 2)``, finite, inside each robot's ``U`` (within float32
rounding), unless ``clip_actions=True``; otherwise
:class:`~zonoenv.errors.ActionError` names the copy, the robot, the field and
the value, and the env is unchanged.

Autoreset (``autoreset_mode``): ``"next_step"`` (Gymnasium's
``AutoresetMode.NEXT_STEP``, the default): when every robot of a copy is done,
the step returns its final observations; the *next* ``step`` ignores that
copy's actions, resets it and returns its first observations with zero
rewards, no termination or truncation and ``infos["autoreset"]`` True.
``"disabled"``: the caller resets finished copies with
``reset(options={"reset_mask": mask})``; stepping one raises
:class:`~zonoenv.errors.EnvStateError`.

Options: every :func:`zonoenv.parallel_env` option, plus ``max_robots``
(default: the largest copy's robot count), ``autoreset_mode``, ``per_copy``
(False: rewards, terminations and truncations ``(num_envs,)`` per copy, as
Gymnasium's vector wrappers such as ``RecordEpisodeStatistics`` want them; see
:mod:`zonoenv.vector_api`) and ``render_copy`` (0: the copy that ``render()``
draws with ``render_mode="rgb_array"`` or ``"human"``; the attribute may be
changed at any time). A generator layout with more than ``max_robots`` robots
raises :class:`~zonoenv.errors.ScenarioError`. ``reset(options=...)`` takes
``reset_mask`` and nothing else (another key raises
:class:`~zonoenv.errors.OptionError`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from numpy.typing import NDArray

from zonoenv.errors import EnvStateError, OptionError, ScenarioError
from zonoenv.validation import check_bool, check_seed
from zonoenv.vector_api import RENDER_MODES, CopyRenderer, check_render, per_copy
from zonoenv.vector_kernels import sense_copies, settle, update_live
from zonoenv.vector_layouts import Layouts, check_sizes
from zonoenv.vector_state import CopyArrays, check_actions, new_buffers
from zonoenv.vector_sweep import no_contacts, sweep_copies

_MODES = {"next_step": AutoresetMode.NEXT_STEP, "disabled": AutoresetMode.DISABLED}


class VectorZonoEnv(VectorEnv):
    """``num_envs`` copies of a zonoenv scenario as one batched env (see the module docstring).

    Args:
        scenario: a scenario spec (name, generator, path or Scenario) for every
            copy, or a sequence of ``num_envs`` specs.
        num_envs: number of copies.
        max_robots: ``N``, the padded robot count (default: the largest copy's).
        autoreset_mode: ``"next_step"`` or ``"disabled"``.
        per_copy: outcomes per copy (Gymnasium's shapes; see :mod:`zonoenv.vector_api`).
        render_mode: ``None``, ``"rgb_array"`` or ``"human"``.
        render_copy: the copy that :meth:`render` draws.
        **options: :func:`zonoenv.parallel_env` options, shared by every copy.
    """

    def __init__(
        self,
        scenario: Any = "paper",
        num_envs: int = 1,
        *,
        max_robots: int | None = None,
        autoreset_mode: str = "next_step",
        per_copy: bool = False,
        render_mode: str | None = None,
        render_copy: int = 0,
        **options: Any,
    ) -> None:
        self.per_copy = check_bool("per_copy", per_copy)
        if autoreset_mode not in _MODES:
            raise OptionError(
                f"vector_env: autoreset_mode must be one of {sorted(_MODES)}, "
                f"got {autoreset_mode!r}"
            )
        check_sizes(num_envs, max_robots)  # before any copy or array is made
        self.layouts = Layouts(scenario, num_envs, options)
        first = self.layouts.envs[0]
        counts = [e.layout.n for e in self.layouts.envs]
        n_max = max(counts) if max_robots is None else int(max_robots)
        check_sizes(num_envs, n_max)
        if n_max < max(counts):
            raise OptionError(
                f"vector_env: max_robots={max_robots!r} < a copy's {max(counts)} robots"
            )
        self.num_envs = int(num_envs)
        self.max_robots = n_max
        self.autoreset_mode = autoreset_mode
        check_render(render_mode, render_copy, self.num_envs)
        self.metadata = {
            "autoreset_mode": _MODES[autoreset_mode],
            "render_modes": list(RENDER_MODES),
            "render_fps": 1.0 / first.tau,
        }
        self.render_mode, self.render_copy = render_mode, int(render_copy)
        self._renderer = None if render_mode is None else CopyRenderer(render_mode)
        self.terminate_on_collision = first.terminate_on_collision
        self.clip_actions = first.clip_actions
        self.max_cycles = first.max_cycles
        self.k_neighbors, self.n_lidar = first.k_neighbors, first.n_lidar
        self.lidar_range = first.lidar_range
        self.obs_dim = first.sensors.obs_dim
        self.collision_penalty, self.goal_reward = first.collision_penalty, first.goal_reward
        self.start_noise, self.start_time_jitter = first.start_noise, first.start_time_jitter
        self._sensors = first.sensors
        self.a = CopyArrays(self.num_envs, n_max, self.obs_dim)
        for c, env in enumerate(self.layouts.envs):
            self.a.install(c, env)
        self._rngs: list[np.random.Generator | None] = [None] * self.num_envs
        self._pending = np.zeros(self.num_envs, dtype=bool)
        self._ready = False
        self._make_spaces()

    # ------------------------------------------------------------------ spaces

    def _make_spaces(self) -> None:
        envs = self.layouts.envs
        n = self.max_robots
        obs_low = np.full((n, self.obs_dim), np.inf, dtype=np.float32)
        obs_high = np.full((n, self.obs_dim), -np.inf, dtype=np.float32)
        act_low = np.full((n, 2), np.inf, dtype=np.float32)
        act_high = np.full((n, 2), -np.inf, dtype=np.float32)
        for env in envs:
            for i, agent in enumerate(env.possible_agents):
                o, u = env.observation_space(agent), env.action_space(agent)
                obs_low[i] = np.minimum(obs_low[i], o.low)
                obs_high[i] = np.maximum(obs_high[i], o.high)
                act_low[i] = np.minimum(act_low[i], u.low)
                act_high[i] = np.maximum(act_high[i], u.high)
        pad = ~np.isfinite(act_low[:, 0])  # robots no copy has yet
        obs_low[pad], obs_high[pad], act_low[pad], act_high[pad] = 0.0, 0.0, 0.0, 0.0
        self.single_observation_space = spaces.Box(obs_low, obs_high, dtype=np.float32)
        self.single_action_space = spaces.Box(act_low, act_high, dtype=np.float32)
        self.observation_space = spaces.Box(
            np.broadcast_to(obs_low, (self.num_envs, *obs_low.shape)),
            np.broadcast_to(obs_high, (self.num_envs, *obs_high.shape)),
            dtype=np.float32,
        )
        self.action_space = spaces.Box(
            np.broadcast_to(act_low, (self.num_envs, n, 2)),
            np.broadcast_to(act_high, (self.num_envs, n, 2)),
            dtype=np.float32,
        )

    # ------------------------------------------------------------------ reset

    def reset(
        self, *, seed: int | Sequence[int | None] | None = None, options: dict | None = None
    ) -> tuple[NDArray[np.float32], dict[str, NDArray]]:
        """Start an episode in every copy (or in those of ``options["reset_mask"]``).

        Args:
            seed: None (continue each copy's stream, or seed from entropy the first
                time), an int ``s`` (copy ``c`` is seeded ``s + c``), or one seed
                (or None) per copy.
            options: ``{"reset_mask": (num_envs,) bool}`` resets only those copies;
                the others keep their state (their entries are then zero and
                masked out).

        Returns:
            ``(obs, infos)`` as for :meth:`step` (rewards are zero).
        """
        c_all = self.num_envs
        mask = np.ones(c_all, dtype=bool)
        if options is not None:
            if not isinstance(options, dict):
                raise TypeError(f"VectorZonoEnv.reset: options must be a dict, got {options!r}")
            unknown = sorted(str(k) for k in options if k != "reset_mask")
            if unknown:
                raise OptionError(
                    f"VectorZonoEnv.reset: unknown options {unknown}; the one reset option "
                    "is 'reset_mask'"
                )
            if "reset_mask" in options:
                mask = np.asarray(options["reset_mask"])
                if mask.dtype != bool or mask.shape != (c_all,):
                    raise OptionError(
                        f"VectorZonoEnv.reset: reset_mask must be a ({c_all},) bool array, "
                        f"got {mask.dtype} {mask.shape}"
                    )
        if not self._ready and not mask.all():
            raise EnvStateError("VectorZonoEnv: the first reset() must reset every copy")
        if seed is None or isinstance(seed, (int, np.integer, float)):
            first = check_seed("VectorZonoEnv.reset", seed)
            seeds = [None if first is None else first + c for c in range(c_all)]
        else:
            seeds = [check_seed("VectorZonoEnv.reset", s) for s in seed]
            if len(seeds) != c_all:
                raise OptionError(f"VectorZonoEnv.reset: got {len(seeds)} seeds for {c_all} copies")
        copies = np.flatnonzero(mask)
        for c in copies.tolist():
            if self.layouts.generator[c] and (seeds[c] is not None or self._rngs[c] is None):
                self.layouts.seed_generator(c, seeds[c])
            elif seeds[c] is not None or self._rngs[c] is None:
                self._rngs[c] = seeding.np_random(seeds[c])[0]
        obs = np.zeros((c_all, self.max_robots, self.obs_dim), dtype=np.float32)
        out = self._new_buffers()
        self._reset_copies(copies, obs, out)
        self._install(out, copies)
        self._ready = True
        self._pending[copies] = False
        return obs, self._info(out, copies, copies, np.zeros((c_all, self.max_robots), bool))

    def _reset_copies(self, copies: NDArray[np.intp], obs: NDArray, out: dict) -> None:
        """Start an episode in ``copies`` (as ``ZonoEnv.reset``), writing ``out`` and ``obs``."""
        a = self.a
        for c in copies.tolist():
            if self.layouts.generator[c]:
                episode_seed = self.layouts.next_layout(c)
                env = self.layouts.envs[c]
                if env.layout.n > self.max_robots:
                    raise ScenarioError(
                        "<n_robots>",
                        env.layout.n,
                        f"copy {c}'s layout exceeds max_robots={self.max_robots}",
                    )
                self._rngs[c] = seeding.np_random(episode_seed)[0]
                a.install(c, env)
        envs = self.layouts.envs
        a.start_episodes(copies, envs, self._rngs, self.start_noise, self.start_time_jitter)
        self._advance(copies, out, a.t_zero, np.zeros_like(a.lo), check=False, reset=True)
        self._sense(copies, out, obs)

    # ------------------------------------------------------------------ step

    def step(
        self, actions: Any
    ) -> tuple[NDArray[np.float32], NDArray, NDArray, NDArray, dict[str, NDArray]]:
        """Advance every copy by one control period (see the module docstring).

        Raises:
            EnvStateError: before ``reset``, or a finished copy with autoreset disabled.
            ActionError: bad actions (the env is left unchanged).
        """
        if not self._ready:
            raise EnvStateError("VectorZonoEnv: step() called before reset()")
        a = self.a
        resetting = self._pending.copy()
        stepping = ~resetting
        if self.autoreset_mode == "disabled" and (a.n_rows[stepping] == 0).any():
            bad = np.flatnonzero(stepping & (a.n_rows == 0)).tolist()
            raise EnvStateError(f"VectorZonoEnv.step: copies {bad} are done; reset them first")
        u, clipped = check_actions(self.a, actions, stepping, self.clip_actions)
        # ---- nothing above this line changes the env
        c_all, n = self.num_envs, self.max_robots
        out = self._new_buffers()
        obs = np.zeros((c_all, n, self.obs_dim), dtype=np.float32)
        steps = np.flatnonzero(stepping)
        resets = np.flatnonzero(resetting)
        live_before = a.live.copy()
        live_before[resetting] = False
        contacts = self._advance(steps, out, a.t_full, u, check=True, reset=False)
        reward = out["reward"]
        terminated = np.zeros((c_all, n), dtype=bool)
        truncated = np.zeros((c_all, n), dtype=bool)
        max_cycles = -1 if self.max_cycles is None else self.max_cycles
        settle(
            steps, reward, out["reached"], contacts["hit"], a.live, a.n, a.step_count,
            a.max_steps, max_cycles, self.terminate_on_collision, self.collision_penalty,
            self.goal_reward, a.collided, a.reached, a.finished, terminated, truncated,
        )  # fmt: skip
        self._sense(steps, out, obs)
        if len(resets):
            self._reset_copies(resets, obs, out)
        self._install(out, None)
        update_live(steps, a.live, terminated, truncated, a.n, a.rows, a.n_rows)
        if self.autoreset_mode == "next_step":
            self._pending = stepping & (a.n_rows == 0)
        info = self._info(out, steps, resets, clipped)
        info.update(contacts=contacts["count"], contact_other=contacts["other"])
        info["contact_time"] = contacts["time"]
        info["mask"] = live_before.copy()
        info["mask"][resets] = a.exists[resets]
        obs[~info["mask"]] = 0.0
        reward[~live_before] = 0.0
        if self.render_mode == "human":
            self.render()
        if self.per_copy:
            ended = stepping & (a.n_rows == 0)
            return obs, *per_copy(reward, terminated, truncated, ended, info), info
        return obs, reward, terminated, truncated, info

    # ------------------------------------------------------------------ internals

    def _new_buffers(self) -> dict[str, NDArray]:
        return new_buffers(self.num_envs, self.max_robots)

    def _advance(
        self,
        copies: NDArray[np.intp],
        out: dict,
        t: NDArray,
        u: NDArray,
        *,
        check: bool,
        reset: bool,
    ) -> dict[str, NDArray]:
        """Move ``copies`` (a step, or a reset's zero-length move) and run the narrow phase."""
        a, envs = self.a, self.layouts.envs
        a.move(copies, envs, out, t, u, check=check, reset=reset)
        if not check:
            return no_contacts(self.num_envs, self.max_robots)
        sweeps = sweep_copies(copies, a, envs, out, self.terminate_on_collision)
        if sweeps.stopped:  # move those copies again, each robot until its stop time
            again = np.array(sweeps.stopped, dtype=np.intp)
            a.move(again, envs, out, sweeps.stop_time, u, check=False, reset=False)
        return sweeps.contacts

    def _install(self, out: dict, copies: NDArray[np.intp] | None) -> None:
        """Make ``out``'s geometry the current one for ``copies`` (None: every copy).

        Robots touching an obstacle or the boundary (``terminate_on_collision=False``)
        get clearance ``-inf``, so that the next step checks them again (as ZonoEnv).
        """
        a = self.a
        if not self.terminate_on_collision:
            out["free_obs"][a.touch_obs] = -np.inf
            out["free_wall"][a.touch_wall] = -np.inf
        for k in ("poses", "dist", "free_obs", "free_wall", "goal_dist"):
            if copies is None:
                np.copyto(getattr(a, k), out[k])
            else:
                getattr(a, k)[copies] = out[k][copies]

    def _sense(self, copies: NDArray[np.intp], out: dict, obs: NDArray[np.float32]) -> None:
        a, sens = self.a, self._sensors
        sense_copies(
            copies, out["poses"], a.rows, a.n_rows, a.n, out["dist"], a.radii, a.target,
            a.edges, a.n_obs_edges, sens.ray_cos, sens.ray_sin, a.sensing_radius,
            sens.lidar_range, sens.k_neighbors, sens.inside_only, a.bounds4, obs,
            out["nb_count"], out["nb_idx"],
        )  # fmt: skip

    def _info(
        self, out: dict, steps: NDArray, resets: NDArray, clipped: NDArray[np.bool_]
    ) -> dict[str, NDArray]:
        a = self.a
        auto = np.zeros(self.num_envs, dtype=bool)
        auto[resets] = True
        started = (a.start_step <= a.step_count[:, None]) & a.exists
        return {
            "mask": a.exists & auto[:, None],
            "live": a.live.copy(),
            "started": started,
            "pose": a.poses.copy(),
            "time": a.step_count * a.tau,
            "reached": a.reached.copy(),
            "collided": a.collided.copy(),
            "clipped": clipped,
            "neighbor_count": out["nb_count"],
            "neighbor_index": out["nb_idx"],
            "n_robots": a.n.copy(),
            "autoreset": auto,
        }

    def render(self) -> NDArray[np.uint8] | None:
        """Draw copy ``render_copy``: an ``(H, W, 3)`` uint8 image (``None`` in human mode)."""
        if self._renderer is None:
            import gymnasium

            gymnasium.logger.warn(
                "VectorZonoEnv.render() called without a render_mode; make the vector env "
                'with render_mode="rgb_array" or "human"'
            )
            return None
        if not self._ready:
            raise EnvStateError("VectorZonoEnv: render() needs reset() first")
        check_render(self.render_mode, self.render_copy, self.num_envs)
        c, a = self.render_copy, self.a
        n = int(a.n[c])
        return self._renderer.draw(
            self.layouts.envs[c].scenario,
            self.metadata["render_fps"],
            a.poses[c, :n],
            a.finished[c, :n],
            a.collided[c, :n],
            float(a.step_count[c] * a.tau[c]),
        )

    def close(self, **kwargs: Any) -> None:
        """Close the render window, if any."""
        if self._renderer is not None:
            self._renderer.close()
        self.closed = True


def vector_env(scenario: Any = "paper", num_envs: int = 1, **options: Any) -> VectorZonoEnv:
    """``num_envs`` copies of ``scenario`` stepped together (see :mod:`zonoenv.vector`)."""
    return VectorZonoEnv(scenario, num_envs, **options)


__all__ = ["VectorZonoEnv", "vector_env"]

"""The padded per-copy arrays of the vector env (:mod:`zonoenv.vector`) and their upkeep.

Layout data (radii, goals, edges, input bounds) is copied in from the
:class:`~zonoenv.environment.ZonoEnv` that holds a copy's layout (its ``layout``); episode state
(poses, geometry, live robots, flags) is kept here. Shapes: ``C`` copies,
``N`` robots (padding after each copy's ``n``), ``E`` edges (see
:mod:`zonoenv.vector_kernels` for the edge padding).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from zonoenv.environment import ZonoEnv
from zonoenv.errors import ActionError
from zonoenv.sim.contacts import TOL
from zonoenv.sim.rewards import motion_rewards, step_params
from zonoenv.sim.starts import noisy_starts, start_steps, start_times
from zonoenv.validation import FIELD, UNIT
from zonoenv.vector_kernels import advance_copies, first_bad_action

_NEVER = np.iinfo(np.int64).max // 4  # start step of padding robots


def _inert_edges(c: int, e: int) -> NDArray[np.float64]:
    out = np.zeros((c, 5, e))
    out[:, 2, :] = np.inf  # line offset inf: never a minimum, never in lidar range
    return out


class CopyArrays:
    """Every array of ``C`` copies of up to ``N`` robots (see the module docstring)."""

    def __init__(self, c: int, n: int, obs_dim: int) -> None:
        self.c, self.n_max = c, n
        f = lambda *s: np.zeros((c, *s))  # noqa: E731
        b = lambda *s: np.zeros((c, *s), dtype=bool)  # noqa: E731
        self.n = np.zeros(c, dtype=np.int64)
        self.exists = b(n)
        self.radii, self.goal_box, self.target = f(n), f(n, 4), f(n, 2)
        self.edges = _inert_edges(c, 4)
        self.n_obs_edges = np.zeros(c, dtype=np.int64)
        self.small_turns = np.zeros(c, dtype=bool)
        self.bounds4, self.params = f(4), f(5)
        self.sensing_radius, self.tau = np.zeros(c), np.zeros(c)
        self.max_steps = np.zeros(c, dtype=np.int64)
        self.t_full, self.t_zero = f(n), f(n)
        self.lo, self.hi, self.check_lo, self.check_hi = f(n, 2), f(n, 2), f(n, 2), f(n, 2)
        self.has_poly = np.zeros(c, dtype=bool)
        # the narrow phase's obstacle boundary segments (padded) and workspace box
        self.seg, self.n_seg = np.zeros((c, 0, 4)), np.zeros(c, dtype=np.int64)
        self.seg_bounds = f(4)
        # episode state
        self.start_poses, self.poses = f(n, 3), f(n, 3)
        self.dist = np.full((c, n * n), np.inf)
        self.free_obs, self.free_wall, self.goal_dist = f(n), f(n), f(n)
        self.start_step = np.full((c, n), _NEVER, dtype=np.int64)
        self.step_count = np.zeros(c, dtype=np.int64)
        self.live, self.finished, self.reached, self.collided = b(n), b(n), b(n), b(n)
        self.touch_obs, self.touch_wall = b(n), b(n)
        self.rows = np.zeros((c, n), dtype=np.intp)
        self.n_rows = np.zeros(c, dtype=np.int64)
        # constant inputs of a reset's zero-length move
        self.zeros_n, self.inf_n = f(n), np.full((c, n), np.inf)
        self.inf_nn = np.full((c, n * n), np.inf)

    def install(self, c: int, env: ZonoEnv) -> None:
        """Copy the layout of ``env`` into copy ``c`` (growing the edge arrays if needed)."""
        lay = env.layout
        n = lay.n
        self.n[c] = n
        self.exists[c] = np.arange(self.n_max) < n
        for name in ("radii", "goal_box", "target", "t_full", "lo", "hi", "check_lo", "check_hi"):
            getattr(self, name)[c] = 0.0
        self.radii[c, :n] = lay.radii
        self.goal_box[c, :n] = lay.goal_box
        self.target[c, :n] = lay.target
        self.t_full[c, :n] = lay.tau
        self.lo[c, :n], self.hi[c, :n] = lay.u_low, lay.u_high
        self.check_lo[c, :n], self.check_hi[c, :n] = lay.u_check_low, lay.u_check_high
        e5, k = lay.edges, lay.n_obstacle_edges
        if k + 4 > self.edges.shape[2]:
            grown = _inert_edges(self.c, k + 4)
            old = self.edges.shape[2]
            grown[:, :, : old - 4] = self.edges[:, :, : old - 4]
            grown[:, :, -4:] = self.edges[:, :, -4:]
            self.edges = grown
        self.edges[c] = _inert_edges(1, self.edges.shape[2])[0]
        self.edges[c, :, :k] = e5[:, :k]
        self.edges[c, :, -4:] = e5[:, k:]
        self.n_obs_edges[c] = k
        self.small_turns[c] = lay.small_turns
        self.bounds4[c] = lay.bounds
        self.sensing_radius[c] = lay.sensing_radius
        self.tau[c] = lay.tau
        self.max_steps[c] = lay.max_steps
        self.has_poly[c] = lay.has_polygon_goals
        seg = env.world.segments
        if len(seg) > self.seg.shape[1]:
            grown = np.zeros((self.c, len(seg), 4))
            grown[:, : self.seg.shape[1]] = self.seg
            self.seg = grown
        self.seg[c] = 0.0
        self.seg[c, : len(seg)] = seg
        self.n_seg[c] = len(seg)
        self.seg_bounds[c] = env.world.bounds4

    def start_episodes(
        self,
        copies: NDArray[np.intp],
        envs: Sequence[ZonoEnv],
        rngs: Sequence[np.random.Generator | None],
        noise: NDArray,
        jitter: float,
    ) -> None:
        """Draw the start poses and times of ``copies`` (as ``ZonoEnv.reset``).

        Copy ``c`` draws from ``rngs[c]`` (start noise, then time jitter) with the
        layout of ``envs[c]``. Without noise and jitter nothing is drawn, and the
        copies sharing a layout get its nominal starts in one write.
        """
        drawn = bool(noise.any()) or jitter > 0.0
        groups: dict[int, list[int]] = {}
        for c in copies.tolist():
            groups.setdefault(c if drawn else id(envs[c]), []).append(c)
        self.start_poses[copies] = 0.0
        self.start_step[copies] = _NEVER
        for group in groups.values():
            c = group[0]
            env = envs[c]
            lay = env.layout
            n = lay.n
            poses = lay.nominal_starts
            if noise.any():
                if env.world.space is None:  # a generator's layout: built on first need
                    env.world.reset()
                poses = noisy_starts(lay, env.world, rngs[c], noise)
            step = start_steps(lay, start_times(lay, rngs[c], jitter))
            params = step_params(
                env.tau, TOL, env.progress_reward, env.time_penalty, env.goal_reward
            )
            idx = group[0] if len(group) == 1 else np.array(group, dtype=np.intp)
            self.start_poses[idx, :n] = poses
            self.start_step[idx, :n] = step
            self.params[idx] = params
        self.step_count[copies] = 0
        for name in ("finished", "reached", "collided", "touch_obs", "touch_wall"):
            getattr(self, name)[copies] = False
        self.live[copies] = self.exists[copies]
        self.rows[copies] = np.arange(self.n_max)  # rows[c, :n]: every robot, in order
        self.n_rows[copies] = self.n[copies]

    def polygon_goals(self, c: int, env: ZonoEnv, out: dict, goal0: NDArray) -> None:
        """Exact distances and motion rewards of copy ``c``'s polygon goals (as ``ZonoEnv``)."""
        goals = env.layout.goals
        idx = goals.poly_idx
        n = int(self.n[c])
        poses, d_goal = out["poses"][c, :n], out["goal_dist"][c, :n]
        d_goal[idx] = goals.distance(poses[idx, :2].view(np.complex128)[:, 0], idx)
        rows = self.rows[c, : self.n_rows[c]]
        pos = np.flatnonzero(np.isin(rows, idx))
        if not len(pos):
            return
        i = rows[pos]
        started = self.start_step[c, i] <= self.step_count[c]
        rew, hit = np.empty(len(i)), np.empty(len(i), dtype=bool)
        motion_rewards(self.params[c], goal0[c, i], d_goal[i], started, rew, hit)
        out["reward"][c, i], out["reached"][c, i] = rew, hit

    def move(
        self,
        copies: NDArray[np.intp],
        envs: Sequence[ZonoEnv],
        out: dict[str, NDArray],
        t: NDArray[np.float64],
        u: NDArray[np.float64],
        *,
        check: bool,
        reset: bool,
    ) -> None:
        """Advance ``copies`` by ``u`` for ``t`` ``(C, N)`` into ``out`` (the one kernel call).

        ``reset``: the zero-length move of a reset, from the start poses with no
        geometry known yet; ``check``: run the broad phase. Polygon goals get their
        exact distances and rewards after the kernel (``envs``: each copy's layout).
        """
        if reset:
            poses0, goal0, free_o, free_w, dist0 = (
                self.start_poses, self.zeros_n, self.inf_n, self.inf_n, self.inf_nn,
            )  # fmt: skip
        else:
            poses0, goal0, free_o, free_w, dist0 = (
                self.poses, self.goal_dist, self.free_obs, self.free_wall, self.dist,
            )  # fmt: skip
        advance_copies(
            copies, poses0, u, self.rows, self.n_rows, self.n, t, self.live, self.start_step,
            self.step_count, self.radii, self.edges, self.n_obs_edges, self.goal_box, goal0,
            free_o, free_w, dist0, self.params, self.small_turns, check,
            out["u"], out["poses"], out["dist"], out["free_obs"], out["free_wall"],
            out["goal_dist"], out["near_wall"], out["near_obs"], out["reward"], out["reached"],
            out["flags"],
        )  # fmt: skip
        for c in copies[self.has_poly[copies]].tolist():
            self.polygon_goals(c, envs[c], out, goal0)


def check_actions(
    a: CopyArrays, actions: Any, stepping: NDArray[np.bool_], clip: bool
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Check the actions of the live robots of ``stepping`` copies, as ``ZonoEnv`` does.

    Args:
        a: the copies' arrays (live robots, input bounds).
        actions: ``(C, N, 2)`` numeric; entries of robots that are not live are ignored.
        stepping: ``(C,)`` the copies being stepped.
        clip: clip out-of-bound values (``clip_actions``) instead of raising.

    Returns:
        ``(u, clipped)``: float64 ``(C, N, 2)`` inputs clamped into the bounds, and
        ``(C, N)`` whether each was clipped.

    Raises:
        ActionError: naming the copy, the robot, the field and the value.
    """
    shape = (a.c, a.n_max, 2)
    if not isinstance(actions, np.ndarray):
        try:
            actions = np.asarray(actions)
        except (TypeError, ValueError):
            raise ActionError(
                f"VectorZonoEnv.step: actions must be an array of shape {shape}, "
                f"got {type(actions).__name__}"
            ) from None
    if actions.dtype.kind not in "fiu":
        raise ActionError(f"VectorZonoEnv.step: actions must be numeric, got {actions.dtype}")
    if actions.shape != shape:
        raise ActionError(
            f"VectorZonoEnv.step: actions must have shape {shape} (copy, robot, (v, omega)), "
            f"got {actions.shape}"
        )
    u = np.array(actions, dtype=np.float64)
    check = a.live & stepping[:, None]
    clipped = np.zeros(shape[:2], dtype=bool)
    if first_bad_action(u, check, a.lo, a.hi) < 0:
        return u, clipped
    bad = ~np.isfinite(u) & check[:, :, None]
    if bad.any():
        c, i, k = (int(q[0]) for q in np.nonzero(bad))
        value = float(u[c, i, k])
        raise ActionError(
            f"copy {c} robot_{i}: action[{k}] ({FIELD[k]}) must be finite, got {value!r}"
        )
    outside = ((u < a.check_lo) | (u > a.check_hi)) & check[:, :, None]
    if outside.any():
        if not clip:
            c, i, k = (int(q[0]) for q in np.nonzero(outside))
            value = float(u[c, i, k])
            raise ActionError(
                f"copy {c} robot_{i}: action[{k}] ({FIELD[k]}) = {value!r} is outside "
                f"[{float(a.lo[c, i, k])!r}, {float(a.hi[c, i, k])!r}] {UNIT[k]} "
                "(make the env with clip_actions=True to clip)"
            )
        clipped = outside.any(axis=2)
    np.minimum(np.maximum(u, a.lo, out=u), a.hi, out=u)
    return u, clipped


def new_buffers(c: int, n: int) -> dict[str, NDArray]:
    """Fresh output arrays of one step of ``c`` copies of up to ``n`` robots."""
    return {
        "poses": np.zeros((c, n, 3)),
        "dist": np.full((c, n * n), np.inf),
        "free_obs": np.zeros((c, n)),
        "free_wall": np.zeros((c, n)),
        "goal_dist": np.zeros((c, n)),
        "u": np.zeros((c, n, 2)),
        "near_wall": np.zeros((c, n), dtype=bool),
        "near_obs": np.zeros((c, n), dtype=bool),
        "reward": np.zeros((c, n)),
        "reached": np.zeros((c, n), dtype=bool),
        "flags": np.zeros(c, dtype=np.int64),
        "nb_count": np.zeros((c, n), dtype=np.intp),
        "nb_idx": np.full((c, n, n), -1, dtype=np.intp),
    }


__all__ = ["CopyArrays", "check_actions", "new_buffers"]

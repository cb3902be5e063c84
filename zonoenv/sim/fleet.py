"""One fleet's episode: its state, who is live, when each robot starts, and its step.

:class:`Fleet` is the simulator under :class:`zonoenv.environment.ZonoEnv`
(which adds the PettingZoo contract: agent names, dicts, spaces, rendering):
:meth:`Fleet.start` begins an episode from given start poses and times,
:meth:`Fleet.step` moves the live robots for one period with the swept narrow
phase and returns the step's :class:`~zonoenv.sim.outcome.Outcome`. Robots are
indices ``0 .. n-1``; ``rows`` are the live ones, increasing.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from zonoenv.sim.collision import CollisionWorld
from zonoenv.sim.contacts import Contact
from zonoenv.sim.outcome import Outcome, settle
from zonoenv.sim.starts import start_steps
from zonoenv.sim.state import FleetLayout, FleetState
from zonoenv.sim.step import Motion, Schedule, advance


class Fleet:
    """The episode state of the robots of ``layout``, whose obstacles ``world`` holds.

    Attributes (read them, do not assign):
        state: the geometry at the current poses (None before :meth:`start`).
        step_count: steps taken in this episode.
        start_times: ``(n,)`` [s] this episode's start times; start_step ``(n,)``
            the first step each robot moves in.
        rows: ``(m,)`` the live robots; live_mask ``(n,)`` the same as a mask.
        reached, collided, finished: ``(n,)`` flags of this episode.
    """

    def __init__(self, layout: FleetLayout, world: CollisionWorld) -> None:
        self.layout = layout
        self.world = world
        self.state: FleetState | None = None
        self.step_count = 0
        self.tasks = None  # a zonoenv.tasks.runtime.TaskRuntime when some robot has a task
        self._t_full = np.full(layout.n, layout.tau)

    def start(
        self, poses: NDArray[np.float64], start_times: NDArray[np.float64], params: NDArray
    ) -> None:
        """Begin an episode at ``poses`` ``(n, 3)`` with ``start_times`` ``(n,)`` [s].

        ``params``: the step parameters of the episode
        (:func:`zonoenv.sim.rewards.step_params`, the reward weights as of now).
        """
        n = self.layout.n
        self.start_times = start_times
        self.start_step = start_steps(self.layout, start_times)
        self.last_start = int(self.start_step.max())
        self.step_count = 0
        self.params = params
        self.finished = np.zeros(n, dtype=bool)
        self.reached = np.zeros(n, dtype=bool)
        self.collided = np.zeros(n, dtype=bool)
        self.set_live(np.arange(n))
        motion = advance(
            self.layout, FleetState.unknown(poses), np.zeros((n, 2)), np.zeros(n),
            self.schedule(), params, check=False,
        )  # fmt: skip
        self._install(motion.state)
        if self.tasks is not None:
            self.tasks.start(self.state.poses)

    def set_live(self, rows: NDArray[np.intp]) -> None:
        """Make ``rows`` the live robots."""
        self.rows = rows
        self.live_mask = np.zeros(self.layout.n, dtype=bool)
        self.live_mask[rows] = True

    def schedule(self) -> Schedule:
        """Who moves in the next step."""
        return Schedule(self.rows, self.live_mask, self.start_step, self.step_count)

    def step(
        self,
        u: NDArray[np.float64],
        *,
        terminate: bool,
        collision_penalty: float,
        goal_reward: float,
    ) -> Outcome:
        """Move the live robots by ``u`` ``(m, 2)`` for one period; return what happened.

        ``terminate``: a contact stops a robot at its first contact (and ends it);
        otherwise robots move on and contacts are only reported.
        """
        k = self.step_count
        schedule = self.schedule()
        motion, contacts = self._move(u, schedule, terminate)
        self._install(motion.state)
        self.step_count = k + 1
        out = settle(
            motion, contacts, self.rows, schedule.live_mask, k * self.layout.tau,
            terminate=terminate, collision_penalty=collision_penalty, goal_reward=goal_reward,
        )  # fmt: skip
        if self.tasks is not None:  # robots with tasks: the automaton ends them and rewards
            started = schedule.start_step[self.rows] <= k
            out = self.tasks.settle(out, self.rows, started, self.state.poses, terminate)
        if out.collided is not None:
            self.collided |= out.collided
        if out.any_done:
            self.reached[self.rows[out.reached]] = True
            self.finished[self.rows[out.terminated]] = True
        return out

    def _install(self, state: FleetState) -> None:
        """Make ``state`` the current one (its poses read-only from now on)."""
        state.poses.flags.writeable = False
        self.state = state

    def _move(
        self, u: NDArray[np.float64], schedule: Schedule, terminate: bool
    ) -> tuple[Motion, tuple[Contact, ...]]:
        """The step's motion with its swept contacts (robots stopped at a first contact).

        Returns the final motion (its state holds ``-inf`` clearances for robots in
        contact when contacts do not terminate) and this step's contacts.
        """
        state, layout = self.state, self.layout
        motion = advance(layout, state, u, self._t_full, schedule, self.params, check=True)
        if not motion.needs_narrow_phase:
            return motion, ()
        sweep = self.world.sweep(
            state.poses,
            motion.u,
            layout.tau,
            near_wall=motion.near_wall,
            near_obstacle=motion.near_obstacle,
            centre_distance=state.dist,
            check_mask=schedule.live_mask,
            stop_on_contact=terminate,
            pairs_possible=motion.pairs_possible,
        )
        if not terminate:  # robots in contact are checked next step too
            motion.state.mark_touching(sweep.obstacle_mask, sweep.boundary_mask)
        elif sweep.contacts:  # some robots stopped early: move them again, up to the contact
            stop = np.ascontiguousarray(np.broadcast_to(sweep.stop_time, (layout.n,)), dtype=float)
            motion = advance(layout, state, u, stop, schedule, self.params, check=False)
        return motion, sweep.contacts


__all__ = ["Fleet"]

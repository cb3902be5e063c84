"""The end of a step: contacts become events, the contact part of the rewards, terminations.

:func:`settle` is the ParallelEnv's form (one fleet, rows of live robots); the
vector env's compiled form is :func:`zonoenv.vector_kernels.settle`. Both use
:func:`zonoenv.sim.rewards.contact_reward`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from zonoenv.sim.contacts import Contact
from zonoenv.sim.rewards import contact_rewards
from zonoenv.sim.step import Motion


@dataclass(slots=True, eq=False)  # made every step: slots, not frozen (cheaper)
class Outcome:
    """What a step did to the live robots ``rows``.

    Attributes:
        reward: ``(m,)`` the step's rewards.
        reached: ``(m,)`` in the goal after the step (not after a terminating contact).
        terminated: ``(m,)`` reached, or (contacts terminate) had a contact.
        collided: ``(n,)`` robots with a contact in this step (live ones only).
        events: ``(robot, other, time [s])`` per contact of a live robot, time from 0.
        any_done: whether some row terminated.
    """

    reward: NDArray[np.float64]
    reached: NDArray[np.bool_]
    terminated: NDArray[np.bool_]
    collided: NDArray[np.bool_] | None
    events: list[tuple[int, int, float]]
    any_done: bool


def settle(
    motion: Motion,
    contacts: tuple[Contact, ...],
    rows: NDArray[np.intp],
    live_mask: NDArray[np.bool_],
    t0: float,
    *,
    terminate: bool,
    collision_penalty: float,
    goal_reward: float,
) -> Outcome:
    """The outcome of ``motion`` with this step's ``contacts`` (changes ``motion``'s rewards).

    Args:
        motion: the final motion of the step (its ``reward``/``reached`` are updated).
        contacts: the swept check's contacts.
        rows: ``(m,)`` the live robots; live_mask ``(n,)`` the same as a mask.
        t0: time at the start of the step [s].
        terminate: contacts terminate robots (``terminate_on_collision``).
        collision_penalty, goal_reward: the reward weights of the contact part.
    """
    reward, reached = motion.reward, motion.reached
    if not contacts:
        return Outcome(reward, reached, reached, None, [], motion.any_reached)
    collided = np.zeros(len(live_mask), dtype=bool)
    events: list[tuple[int, int, float]] = []
    for c in contacts:
        if live_mask[c.robot]:
            events.append((c.robot, c.other, t0 + c.time))
            collided[c.robot] = True
    hit = collided[rows]
    contact_rewards(reward, reached, hit, terminate, collision_penalty, goal_reward)
    terminated = (reached | hit) if terminate else reached
    any_done = bool(np.count_nonzero(terminated))
    return Outcome(reward, reached, terminated, collided, events, any_done)


__all__ = ["Outcome", "settle"]

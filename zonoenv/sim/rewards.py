"""The reward of one robot-step: the one formula of the env, the vector env and the kernels.

Per step, for a robot that has started (see the Rewards section of the env's manual,
:mod:`zonoenv`)::

    progress_reward * (d_before - d_after) - time_penalty
        + goal_reward        if it is in its goal after the step
        - collision_penalty  if it had a contact in the step
        - goal_reward        if it had a contact and reached its goal, and contacts
                             terminate (no goal after a contact)

``d`` is the centre's distance to the goal region [m]; a robot not started yet
gets 0. The motion part (:func:`motion_reward`) is computed inside the compiled
step (:func:`zonoenv.sim.kernels.advance`) and, for polygon goals, by
:func:`motion_rewards`; the contact part (:func:`contact_reward`) once the swept
check has found the contacts. All are compiled, so the arithmetic is the same
bit for bit wherever they run.

The weights travel as one ``(5,)`` float64 array (:func:`step_params`), which
the kernels read: ``tau`` [s], contact tolerance [m], ``progress_reward``,
``time_penalty``, ``goal_reward``.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

PROGRESS, TIME, GOAL = 2, 3, 4  # positions of the weights in the step parameters


def step_params(
    tau: float, tol: float, progress_reward: float, time_penalty: float, goal_reward: float
) -> NDArray[np.float64]:
    """The ``(5,)`` parameter array of a step (see the module docstring)."""
    return np.array([tau, tol, progress_reward, time_penalty, goal_reward])


@njit(cache=True, error_model="numpy", inline="always")
def motion_reward(params, d_before, d_after, reached):  # pragma: no cover - compiled
    """The reward of a started robot before contacts: progress, time, goal."""
    r = params[PROGRESS] * (d_before - d_after) - params[TIME]
    if reached:
        r += params[GOAL]
    return r


@njit(cache=True, error_model="numpy")
def motion_rewards(params, d_before, d_after, started, reward, reached):  # pragma: no cover
    """:func:`motion_reward` over ``(m,)`` robots, in place.

    Args:
        params: ``(5,)`` step parameters; d_before, d_after: ``(m,)`` goal distances [m].
        started: ``(m,)`` whether each robot's start time has come.
        reward: ``(m,)`` output; reached: ``(m,)`` output, in the goal (``d_after == 0``).

    Returns:
        Whether some robot reached its goal.
    """
    any_reached = False
    for a in range(reward.shape[0]):
        hit = started[a] and d_after[a] == 0.0
        reward[a] = motion_reward(params, d_before[a], d_after[a], hit) if started[a] else 0.0
        reached[a] = hit
        any_reached |= hit
    return any_reached


@njit(cache=True, error_model="numpy", inline="always")
def contact_reward(reward, reached, hit, terminate, penalty, goal):  # pragma: no cover
    """One robot's reward and goal flag after its contacts: ``(reward, reached)``.

    ``hit``: it had a contact this step; ``terminate``: contacts terminate robots
    (then a contact cancels the goal and its reward).
    """
    r = reward - penalty * (1.0 if hit else 0.0)
    if terminate:
        r = r - goal * (1.0 if (reached and hit) else 0.0)
        reached = reached and not hit
    return r, reached


@njit(cache=True, error_model="numpy")
def contact_rewards(reward, reached, hit, terminate, penalty, goal):  # pragma: no cover
    """:func:`contact_reward` over ``(m,)`` robots, in place."""
    for a in range(reward.shape[0]):
        reward[a], reached[a] = contact_reward(
            reward[a], reached[a], hit[a], terminate, penalty, goal
        )


__all__ = ["contact_reward", "contact_rewards", "motion_reward", "motion_rewards", "step_params"]

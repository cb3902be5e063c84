"""The vector env as Gymnasium's vector wrappers want it: per-copy outcomes, and rendering.

Gymnasium's ``VectorEnv`` contract has rewards, terminations and truncations of
shape ``(num_envs,)``; its wrappers (``RecordEpisodeStatistics``,
``NormalizeReward``, ...) add them to per-copy accumulators. The fleet env's are
per robot, ``(num_envs, N)``. With ``per_copy=True``
(:func:`zonoenv.vector_env`) :func:`per_copy` folds them: a copy's reward is the
sum of its robots' rewards in the step, and its episode ends in the step its last
live robot finishes, *terminated* if no robot was truncated then, *truncated*
otherwise (the time limit, ``max_cycles``). The per-robot arrays stay in
``infos`` (``robot_reward``, ``robot_terminated``, ``robot_truncated``).

:class:`CopyRenderer` draws one copy (``render_copy``) with the ParallelEnv's
renderer.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from zonoenv.errors import OptionError

RENDER_MODES = ("rgb_array", "human")


def per_copy(
    reward: NDArray[np.float64],
    terminated: NDArray[np.bool_],
    truncated: NDArray[np.bool_],
    ended: NDArray[np.bool_],
    info: dict[str, Any],
) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_]]:
    """``(num_envs,)`` reward, termination and truncation of every copy.

    Args:
        reward: ``(C, N)`` the robots' rewards of the step (zero outside the mask).
        terminated: ``(C, N)`` robots terminated in the step.
        truncated: ``(C, N)`` robots truncated in the step.
        ended: ``(C,)`` copies whose last live robot finished in the step.
        info: the step's infos; the three per-robot arrays are added to it.
    """
    info["robot_reward"] = reward
    info["robot_terminated"] = terminated
    info["robot_truncated"] = truncated
    cut = truncated.any(axis=1)
    return reward.sum(axis=1), ended & ~cut, ended & cut


def check_render(render_mode: Any, render_copy: Any, num_envs: int) -> None:
    """Raise OptionError unless ``render_mode`` and ``render_copy`` are valid."""
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise OptionError(
            f"vector_env: render_mode must be None or one of {list(RENDER_MODES)}, "
            f"got {render_mode!r}"
        )
    if isinstance(render_copy, bool) or not isinstance(render_copy, (int, np.integer)):
        raise OptionError(f"vector_env: render_copy must be an int, got {render_copy!r}")
    if not 0 <= render_copy < num_envs:
        raise OptionError(
            f"vector_env: render_copy must be in [0, {num_envs}), got {render_copy!r}"
        )


class CopyRenderer:
    """Draws copy ``c`` of a vector env (a new renderer when the copy's layout changes)."""

    def __init__(self, mode: str) -> None:
        self.mode = mode
        self._renderer = None
        self._scenario = None

    def draw(
        self,
        scenario: Any,
        fps: float,
        poses: NDArray[np.float64],
        finished: NDArray[np.bool_],
        collided: NDArray[np.bool_],
        time: float,
    ) -> NDArray[np.uint8] | None:
        """The copy's image ``(H, W, 3)`` (``None`` in human mode)."""
        if self._renderer is None or self._scenario is not scenario:
            self.close()
            from zonoenv.render import Renderer

            self._renderer = Renderer(scenario, self.mode, fps=fps)
            self._scenario = scenario
        return self._renderer.draw(poses, finished=finished, collided=collided, time=time)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
            self._scenario = None


__all__ = ["RENDER_MODES", "CopyRenderer", "check_render", "per_copy"]

"""Rendering with pygame: ``rgb_array`` frames and a ``human`` window, headless-safe.

pygame is imported when a :class:`Renderer` is made, never at package import;
a missing install raises :class:`~zonoenv.errors.DependencyNotInstalled` with
the command to run. ``rgb_array`` draws on an off-screen surface and works
without a display; ``human`` opens a window, which also works headless with
``SDL_VIDEODRIVER=dummy``.
"""

from __future__ import annotations

import math
import os
from typing import Any

import numpy as np
from numpy.typing import NDArray

from zonoenv.errors import DependencyNotInstalled
from zonoenv.scenario import Scenario

MAX_SIDE = 800  # [px] longer side of the picture
MARGIN = 10  # [px]
_BACKGROUND = (250, 250, 250)
_WORKSPACE = (255, 255, 255)
_OBSTACLE = (60, 60, 60)
_BORDER = (0, 0, 0)


def robot_rgb(n: int) -> list[tuple[int, int, int]]:
    """``n`` distinct colours (0-255 RGB), the same as :func:`zonoenv.plotting.robot_colors`."""
    from zonoenv.plotting import robot_color_values

    return [tuple(round(255 * c) for c in rgb) for rgb in robot_color_values(n)]


def warn_no_mode(owner: str) -> None:
    """Gymnasium's warning for ``render()`` on an env made without a render_mode (issued
    from the caller's line, as the env's own call would be)."""
    import gymnasium

    gymnasium.logger.warn(
        f"{owner}.render() called without a render_mode; "
        'make the env with render_mode="rgb_array" or "human"',
        stacklevel=2,
    )


def _import_pygame() -> Any:
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    try:
        import pygame
    except ImportError as err:
        raise DependencyNotInstalled(
            "pygame is needed for rendering; install it with: pip install 'zonoenv[render]' "
            "(or pip install pygame)"
        ) from err
    return pygame


class Renderer:
    """Draws a scenario and the robots' poses with pygame.

    Args:
        scenario: the scenario (workspace, obstacles, goals).
        mode: ``"rgb_array"`` or ``"human"``.
        fps: frame rate of the human window [1/s].
    """

    def __init__(self, scenario: Scenario, mode: str, fps: float = 10.0) -> None:
        if mode not in ("rgb_array", "human"):
            raise ValueError(f"Renderer: mode must be 'rgb_array' or 'human', got {mode!r}")
        self.pygame = _import_pygame()
        self.scenario = scenario
        self.mode = mode
        self.fps = float(fps)
        (x0, x1), (y0, y1) = scenario.bounds
        self.scale = (MAX_SIDE - 2 * MARGIN) / max(x1 - x0, y1 - y0)  # [px/m]
        self.size = (
            math.ceil((x1 - x0) * self.scale) + 2 * MARGIN,
            math.ceil((y1 - y0) * self.scale) + 2 * MARGIN,
        )
        self.colors = robot_rgb(scenario.n_robots)
        self.window = None
        self.clock = None
        self._background = None

    def _px(self, x: float, y: float) -> tuple[int, int]:
        (x0, _), (_, y1) = self.scenario.bounds
        return (
            round(MARGIN + (x - x0) * self.scale),
            round(MARGIN + (y1 - y) * self.scale),
        )

    def _static_layer(self) -> Any:
        """Workspace, obstacles and goals (drawn once)."""
        pg = self.pygame
        surf = pg.Surface(self.size)
        surf.fill(_BACKGROUND)
        (x0, x1), (y0, y1) = self.scenario.bounds
        corners = [self._px(x0, y0), self._px(x1, y0), self._px(x1, y1), self._px(x0, y1)]
        pg.draw.polygon(surf, _WORKSPACE, corners)
        for obs in self.scenario.obstacles:
            pts = [self._px(px, py) for px, py in obs.polygon.exterior.coords[:-1]]
            pg.draw.polygon(surf, _OBSTACLE, pts)
        for nr in self.scenario.regions:  # LTLf task regions: outlined
            pts = [self._px(px, py) for px, py in nr.region.polygon.exterior.coords[:-1]]
            pg.draw.polygon(surf, (160, 120, 0), pts, width=1)
        for robot, color in zip(self.scenario.robots, self.colors, strict=True):
            if robot.goal is None:  # a robot with an LTLf task
                continue
            pts = [self._px(px, py) for px, py in robot.goal.polygon.exterior.coords[:-1]]
            light = tuple(int(c + 0.7 * (255 - c)) for c in color)
            pg.draw.polygon(surf, light, pts)
            pg.draw.polygon(surf, color, pts, width=2)
        pg.draw.polygon(surf, _BORDER, corners, width=2)
        return surf

    def draw(
        self,
        poses: NDArray[np.float64],
        *,
        finished: NDArray[np.bool_],
        collided: NDArray[np.bool_],
        time: float,
    ) -> NDArray[np.uint8] | None:
        """Draw one frame.

        Args:
            poses: ``(n, 3)`` robot poses.
            finished: ``(n,)`` finished robots (drawn hollow).
            collided: ``(n,)`` robots that collided (drawn with a red cross).
            time: current time [s] (shown in the window title).

        Returns:
            ``(H, W, 3)`` uint8 in ``rgb_array`` mode, ``None`` in ``human`` mode.
        """
        pg = self.pygame
        if self._background is None:
            if self.mode == "human":
                pg.display.init()
                self.window = pg.display.set_mode(self.size)
                self.clock = pg.time.Clock()
            self._background = self._static_layer()
        canvas = self._background.copy()
        for i, (x, y, th) in enumerate(np.asarray(poses, dtype=float).tolist()):
            color = self.colors[i]
            c = self._px(x, y)
            rad = max(2, round(self.scenario.robots[i].radius * self.scale))
            pg.draw.circle(canvas, color, c, rad, width=2 if finished[i] else 0)
            tip = self._px(
                x + 1.6 * self.scenario.robots[i].radius * math.cos(th),
                y + 1.6 * self.scenario.robots[i].radius * math.sin(th),
            )
            pg.draw.line(canvas, _BORDER, c, tip, width=2)
            if collided[i]:
                d = rad + 2
                pg.draw.line(canvas, (220, 0, 0), (c[0] - d, c[1] - d), (c[0] + d, c[1] + d), 2)
                pg.draw.line(canvas, (220, 0, 0), (c[0] - d, c[1] + d), (c[0] + d, c[1] - d), 2)
        if self.mode == "rgb_array":
            return np.ascontiguousarray(
                np.transpose(np.asarray(pg.surfarray.pixels3d(canvas)), (1, 0, 2)), dtype=np.uint8
            )
        pg.event.pump()
        self.window.blit(canvas, (0, 0))
        pg.display.set_caption(f"zonoenv {self.scenario.name}  t = {time:.1f} s")
        pg.display.flip()
        self.clock.tick(self.fps)
        return None

    def close(self) -> None:
        """Close the window (if any)."""
        if self.window is not None:
            self.pygame.display.quit()
            self.window = None
        self._background = None


__all__ = ["Renderer", "robot_rgb", "warn_no_mode"]

"""Matplotlib helpers: a scenario's map, and trajectories on it.

matplotlib is imported inside the functions that need it (``pip install
'zonoenv[render]'``). These are meant for figures (``zonoenv show``, the
demo, the paper's Fig. 1): they draw on an ``Axes`` the caller owns, so that
several panels and extra layers can be combined.
"""

from __future__ import annotations

import colorsys
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from zonoenv.errors import DependencyNotInstalled
from zonoenv.scenario import Scenario

# The first colours: matplotlib's tab10 cycle, then evenly spaced hues.
_TAB10 = (
    (0.122, 0.467, 0.706),
    (1.000, 0.498, 0.055),
    (0.173, 0.627, 0.173),
    (0.839, 0.153, 0.157),
    (0.580, 0.404, 0.741),
    (0.549, 0.337, 0.294),
    (0.890, 0.467, 0.761),
    (0.498, 0.498, 0.498),
    (0.737, 0.741, 0.133),
    (0.090, 0.745, 0.812),
)


def robot_color_values(n: int) -> list[tuple[float, float, float]]:
    """``n`` distinct RGB colours in ``[0, 1]`` (no matplotlib needed).

    Robot ``i`` has the same colour whatever ``n``: tab10 for the first ten,
    then hues spaced by the golden angle.
    """
    golden = 0.618033988749895
    return [
        _TAB10[k] if k < len(_TAB10) else colorsys.hsv_to_rgb((k * golden) % 1.0, 0.75, 0.85)
        for k in range(n)
    ]


def robot_colors(n: int) -> list[tuple[float, float, float]]:
    """The colour of each of ``n`` robots, as matplotlib RGB tuples (and the renderer's)."""
    return robot_color_values(n)


def require_matplotlib() -> Any:
    """The ``matplotlib`` module, or DependencyNotInstalled with the pip command to run."""
    try:
        import matplotlib
    except ImportError as err:
        raise DependencyNotInstalled(
            "matplotlib is needed for figures; install it with: pip install 'zonoenv[render]' "
            "(or pip install matplotlib)"
        ) from err
    return matplotlib


def new_figure(scenario: Scenario, width: float = 8.0) -> tuple[Any, Any]:
    """A ``(Figure, Axes)`` sized to the workspace, without pyplot (no global backend)."""
    require_matplotlib()
    from matplotlib.figure import Figure

    (x0, x1), (y0, y1) = scenario.bounds
    height = max(3.0, width * (y1 - y0) / (x1 - x0) + 0.6)
    fig = Figure(figsize=(width, height))
    return fig, fig.subplots()


def draw_scenario(
    ax: Any,
    scenario: Scenario,
    *,
    starts: bool = True,
    goals: bool = True,
    labels: bool = True,
    colors: list | None = None,
) -> None:
    """Draw the workspace, the obstacles, and optionally the starts and goals.

    Args:
        ax: a matplotlib ``Axes``.
        scenario: the scenario.
        starts: mark each start (a dot and a heading tick).
        goals: draw each goal region, shaded in the robot's colour.
        labels: name the robots (``R0, R1, ...``) at their starts and goals,
            and the obstacles (``O1, O2, ...``).
        colors: one colour per robot (default :func:`robot_colors`).
    """
    require_matplotlib()
    from matplotlib.patches import Polygon as MplPolygon
    from matplotlib.patches import Rectangle

    colors = colors or robot_colors(scenario.n_robots)
    (x0, x1), (y0, y1) = scenario.bounds
    ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, edgecolor="black", lw=1.5))
    for k, obs in enumerate(scenario.obstacles):
        pts = np.asarray(obs.polygon.exterior.coords)
        ax.add_patch(MplPolygon(pts, closed=True, facecolor="0.25", edgecolor="0.1", lw=0.8))
        if labels:
            c = obs.polygon.representative_point()
            ax.text(c.x, c.y, f"O{k + 1}", color="white", ha="center", va="center", fontsize=8)
    draw_regions(ax, scenario, labels=labels)
    for i, robot in enumerate(scenario.robots):
        color = colors[i]
        if goals and robot.goal is not None:  # (a robot with an LTLf task has regions)
            pts = np.asarray(robot.goal.polygon.exterior.coords)
            ax.add_patch(
                MplPolygon(pts, closed=True, facecolor=color, alpha=0.25, edgecolor=color, lw=1.2)
            )
            if labels:
                c = robot.goal.polygon.representative_point()
                ax.text(c.x, c.y, f"G{i}", color=color, ha="center", va="center", fontsize=8)
        if starts:
            x, y, th = robot.start
            ax.plot([x], [y], "o", color=color, ms=5)
            tick = 3.0 * robot.radius
            ax.plot([x, x + tick * np.cos(th)], [y, y + tick * np.sin(th)], "-", color=color, lw=1)
            if labels:
                ax.annotate(
                    f"R{i}",
                    (x, y),
                    xytext=(4, 4),
                    textcoords="offset points",
                    color=color,
                    fontsize=8,
                )
    ax.set_xlim(x0 - 0.02 * (x1 - x0), x1 + 0.02 * (x1 - x0))
    ax.set_ylim(y0 - 0.02 * (y1 - y0), y1 + 0.02 * (y1 - y0))
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def draw_regions(ax: Any, scenario: Scenario, *, labels: bool = True) -> None:
    """Draw the named ``[[regions]]`` of LTLf tasks: dashed outlines, lightly filled, named."""
    require_matplotlib()
    from matplotlib.patches import Polygon as MplPolygon

    for nr in scenario.regions:
        pts = np.asarray(nr.region.polygon.exterior.coords)
        ax.add_patch(
            MplPolygon(pts, closed=True, facecolor="#f3d36b", alpha=0.35, edgecolor="#a07800",
                       lw=1.0, ls="--")
        )  # fmt: skip
        if labels:
            c = nr.region.polygon.representative_point()
            ax.text(c.x, c.y, nr.name, color="#5a4300", ha="center", va="center", fontsize=7)


def draw_visits(
    ax: Any, poses: ArrayLike, visits: list[tuple[int, int]], *, colors: list | None = None
) -> None:
    """Number the automaton's state changes along the paths: ``visits`` holds
    ``(step, robot)`` pairs in time order; each gets a ringed marker at the robot's pose
    after that step and its rank among that robot's visits (1, 2, ...)."""
    require_matplotlib()
    poses = np.asarray(poses, dtype=float)
    colors = colors or robot_colors(poses.shape[1])
    rank: dict[int, int] = {}
    for step, robot in visits:
        rank[robot] = rank.get(robot, 0) + 1
        x, y = poses[step, robot, :2]
        ax.plot([x], [y], "o", ms=9, mfc="white", mec=colors[robot], mew=1.5)
        ax.text(x, y, str(rank[robot]), ha="center", va="center", fontsize=6, color=colors[robot])


def draw_trajectories(
    ax: Any,
    poses: ArrayLike,
    *,
    colors: list | None = None,
    radii: ArrayLike | None = None,
    lw: float = 1.2,
) -> None:
    """Draw robot paths and their final disks.

    Args:
        ax: a matplotlib ``Axes``.
        poses: ``(T + 1, n, 3)`` poses over time (NaN rows are skipped).
        colors: one colour per robot (default :func:`robot_colors`).
        radii: ``(n,)`` robot radii [m] for the final disks (none drawn if None).
        lw: line width.
    """
    require_matplotlib()
    from matplotlib.patches import Circle

    poses = np.asarray(poses, dtype=float)
    n = poses.shape[1]
    colors = colors or robot_colors(n)
    for i in range(n):
        path = poses[:, i, :2]
        path = path[np.all(np.isfinite(path), axis=1)]
        if len(path) == 0:
            continue
        ax.plot(path[:, 0], path[:, 1], "-", color=colors[i], lw=lw)
        if radii is not None:
            r = float(np.asarray(radii)[i])
            ax.add_patch(Circle(tuple(path[-1]), r, facecolor=colors[i], edgecolor="black", lw=0.5))


__all__ = [
    "draw_regions",
    "draw_scenario",
    "draw_trajectories",
    "draw_visits",
    "new_figure",
    "require_matplotlib",
    "robot_color_values",
    "robot_colors",
]

"""The paper's Fig. 1, for any scenario: covering, trajectories, control inputs.

(a) the workspace covered by the zonotopes of Alg. 1; (b) each robot's
trajectory under the offline controller (dotted) and under the online
controller (solid), starts as points and goals as stars, online events
marked (DET resolutions, stops, deadlock re-routes), and the places where the
offline robots collide; (c) the control inputs over time, offline dotted and
online solid. Optionally an animation of the online run (GIF).

matplotlib is imported lazily, with the object API (no pyplot, no global
backend), so this works headless.
"""

from __future__ import annotations

import io
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from zonoenv.fileio import atomic_write, read_bounded
from zonoenv.plotting import draw_scenario, require_matplotlib, robot_colors
from zonoenv.scenario import Scenario

_EVENT_STYLE = {
    "resolve": ("^", "DET resolution"),
    "stop": ("s", "stop / wait"),
    "reroute": ("D", "re-route"),
    "refuge": ("P", "refuge"),
}


def draw_covering(ax: Any, scenario: Scenario, polygons: list, *, label: bool = False) -> None:
    """Panel (a): the expanded zonotope cells over the map."""
    from matplotlib.patches import Polygon as MplPolygon

    draw_scenario(ax, scenario, starts=False, goals=False, labels=False)
    for k, poly in enumerate(polygons):
        pts = np.asarray(poly.exterior.coords)
        ax.add_patch(
            MplPolygon(pts, closed=True, fill=False, edgecolor="tab:blue", lw=0.6, alpha=0.7)
        )
        if label:
            c = poly.centroid
            ax.text(c.x, c.y, str(k), fontsize=5, color="tab:blue", ha="center", va="center")
    ax.set_title(f"(a) covering: {len(polygons)} zonotopes (Alg. 1)")


def _path(poses: NDArray[np.float64], i: int) -> NDArray[np.float64]:
    p = poses[:, i, :2]
    return p[np.all(np.isfinite(p), axis=1)]


def draw_runs(
    ax: Any,
    scenario: Scenario,
    offline: dict,
    online: dict,
    events: list[dict] | None = None,
) -> None:
    """Panel (b): offline trajectories dotted, online solid, starts, goal stars, events."""
    colors = robot_colors(scenario.n_robots)
    draw_scenario(ax, scenario, starts=False, goals=True, labels=False, colors=colors)
    tau = scenario.tau
    for i, robot in enumerate(scenario.robots):
        c = colors[i]
        off, on = _path(offline["poses"], i), _path(online["poses"], i)
        ax.plot(off[:, 0], off[:, 1], ":", color=c, lw=1.4)
        ax.plot(on[:, 0], on[:, 1], "-", color=c, lw=1.4, label=f"robot {i}")
        ax.plot(*robot.start[:2], "o", color=c, ms=6, mec="black", mew=0.5)
        g = robot.goal.polygon.centroid
        ax.plot(g.x, g.y, "*", color=c, ms=13, mec="black", mew=0.5)
    seen = set()
    for ev in events or []:
        style = _EVENT_STYLE.get(ev["kind"])
        if style is None or ev["robot"] == "-":
            continue
        i = int(ev["robot"].rsplit("_", 1)[1])
        k = min(round(ev["time"] / tau), len(online["poses"]) - 1)
        x, y = online["poses"][k, i, :2]
        marker, name = style
        ax.plot(
            x,
            y,
            marker,
            color=colors[i],
            ms=7,
            mec="black",
            mew=0.6,
            label=name if name not in seen else None,
        )
        seen.add(name)
    hits = [
        c for c in offline.get("collisions", []) if c.get("other") not in ("obstacle", "boundary")
    ]
    if hits:
        pts = []
        for c in hits:
            i = int(c["agent"].rsplit("_", 1)[1])
            k = min(int(c["time"] // tau) + 1, len(offline["poses"]) - 1)
            pts.append(offline["poses"][k, i, :2])
        pts = np.asarray(pts)
        ax.plot(pts[:, 0], pts[:, 1], "x", color="red", ms=9, mew=2, label="offline collision")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=4, fontsize=7, frameon=False)
    ax.set_title("(b) trajectories: offline (dotted) vs online (solid)")


def draw_inputs(axes: tuple[Any, Any], scenario: Scenario, offline: dict, online: dict) -> None:
    """Panel (c): v(t) and omega(t) of every robot, offline dotted, online solid."""
    colors = robot_colors(scenario.n_robots)
    tau = scenario.tau
    for row, (ax, name, unit) in enumerate(
        zip(axes, ("v", "omega"), ("m/s", "rad/s"), strict=True)
    ):
        for i in range(scenario.n_robots):
            for rec, style in ((offline, ":"), (online, "-")):
                u = rec["actions"][:, i, row]
                t = np.arange(len(u)) * tau
                ok = np.isfinite(u)
                ax.step(t[ok], u[ok], style, where="post", color=colors[i], lw=1.0)
        ax.set_ylabel(f"{name} [{unit}]")
        ax.grid(alpha=0.3)
    axes[0].set_title("(c) control inputs: offline (dotted) vs online (solid)")
    axes[1].set_xlabel("time [s]")


def figure1(
    scenario: Scenario,
    polygons: list,
    offline: dict,
    online: dict,
    events: list[dict] | None,
    path: str | Path,
    dpi: int = 130,
) -> Path:
    """Draw the three panels into one PNG at ``path``; returns the path."""
    require_matplotlib()
    from matplotlib.figure import Figure

    (x0, x1), (y0, y1) = scenario.bounds
    aspect = (y1 - y0) / (x1 - x0)
    fig = Figure(figsize=(13, 4.2 + 5.6 * aspect))
    grid = fig.add_gridspec(2, 2, height_ratios=[5.6 * aspect + 0.8, 3.2], hspace=0.45, wspace=0.15)
    draw_covering(fig.add_subplot(grid[0, 0]), scenario, polygons)
    draw_runs(fig.add_subplot(grid[0, 1]), scenario, offline, online, events)
    sub = grid[1, :].subgridspec(1, 2, wspace=0.2)
    draw_inputs((fig.add_subplot(sub[0, 0]), fig.add_subplot(sub[0, 1])), scenario, offline, online)
    fig.suptitle(
        f"{scenario.name}: abstraction-based motion coordination (cf. Fig. 1 of the paper)"
    )
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    return atomic_write(path, buf.getvalue())


MAX_GIF_BYTES = 2**30  # [B] an animation larger than this is not kept


def animate(scenario: Scenario, online: dict, path: str | Path, fps: int = 10) -> Path:
    """A GIF of the online run: robots as disks with their trails."""
    require_matplotlib()
    from matplotlib.animation import FuncAnimation, PillowWriter
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle

    poses = online["poses"]
    colors = robot_colors(scenario.n_robots)
    (x0, x1), (y0, y1) = scenario.bounds
    fig = Figure(figsize=(7, max(3.0, 7 * (y1 - y0) / (x1 - x0))))
    ax = fig.subplots()
    draw_scenario(ax, scenario, starts=True, goals=True, labels=False, colors=colors)
    disks = [
        ax.add_patch(Circle(tuple(poses[0, i, :2]), r.radius, color=colors[i]))
        for i, r in enumerate(scenario.robots)
    ]
    trails = [ax.plot([], [], "-", color=colors[i], lw=1)[0] for i in range(scenario.n_robots)]
    clock = ax.text(0.01, 0.99, "", transform=ax.transAxes, va="top", fontsize=8)

    def frame(k: int) -> list:
        for i, (d, tr) in enumerate(zip(disks, trails, strict=True)):
            d.center = tuple(poses[k, i, :2])
            tr.set_data(poses[: k + 1, i, 0], poses[: k + 1, i, 1])
        clock.set_text(f"t = {k * scenario.tau:.1f} s")
        return [*disks, *trails, clock]

    anim = FuncAnimation(fig, frame, frames=len(poses), blit=False)
    with tempfile.TemporaryDirectory() as scratch:  # PillowWriter wants a file name
        gif = Path(scratch) / "run.gif"
        anim.save(gif, writer=PillowWriter(fps=fps))
        data = read_bounded(gif, MAX_GIF_BYTES)
    return atomic_write(path, data)

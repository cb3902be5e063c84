"""Draw a scenario's zonotope covering (Alg. 1), its graph (Alg. 2) and the robots' routes.

python examples/covering.py                      # the paper's Fig. 1(a), to covering.png
python examples/covering.py scots_vehicle maze.png

Needs: pip install 'zonoenv[render]' (tests/test_extras.py checks that it is enough).
"""

from __future__ import annotations

import sys
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import shapely

from controllers.abstraction.covering import cover_scenario
from controllers.abstraction.graph import RouteGraph
from zonoenv.scenario import load


def _fill(ax: plt.Axes, geom: shapely.Geometry, **kw: object) -> None:
    for part in shapely.get_parts(geom):
        if part.geom_type == "Polygon":
            ax.fill(*part.exterior.xy, **kw)


def main(name: str = "paper", out: str = "covering.png") -> None:
    scenario = load(name)
    t0 = time.perf_counter()
    covering = cover_scenario(scenario)
    graph = RouteGraph(scenario, covering)
    routes = [graph.route(r) for r in range(scenario.n_robots)]
    elapsed = time.perf_counter() - t0
    fig, ax = plt.subplots(figsize=(10, 10 * _aspect(scenario.bounds)))
    for poly in covering.polygons:
        ax.plot(*poly.exterior.xy, color="0.6", lw=0.6)
    for obstacle in scenario.obstacles:
        _fill(ax, obstacle.polygon, color="black")
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for route in routes:
        c = colours[route.robot % len(colours)]
        for region in route.regions:
            _fill(ax, region, color=c, alpha=0.12)
        for exit_ in route.exits:
            _fill(ax, exit_, color=c, alpha=0.35)
        goal = scenario.robots[route.robot].goal.polygon
        ax.plot(*goal.exterior.xy, color=c, lw=1.5)
        ax.plot(route.path[:, 0], route.path[:, 1], "-", color=c, lw=1.2)
        ax.plot(route.waypoints[:, 0], route.waypoints[:, 1], "o", color=c, ms=3)
        ax.plot(
            *route.start, "o", color=c, ms=8, label=f"robot {route.robot}: {route.length:.1f} m"
        )
    ax.set_aspect("equal")
    (x0, x1), (y0, y1) = scenario.bounds
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_title(
        f"{name}: {covering.m} zonotopes, {graph.graph.number_of_edges()} edges, "
        f"shared cells {sorted(graph.shared_cells(routes))} ({elapsed * 1e3:.0f} ms)"
    )
    ax.legend(loc="upper right", fontsize=8)
    fig.savefig(out, dpi=120, bbox_inches="tight")
    print(f"wrote {out}")


def _aspect(bounds: tuple[tuple[float, float], tuple[float, float]]) -> float:
    (x0, x1), (y0, y1) = bounds
    return (y1 - y0) / (x1 - x0)


if __name__ == "__main__":
    main(*sys.argv[1:])

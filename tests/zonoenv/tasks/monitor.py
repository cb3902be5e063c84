"""An independent task monitor: labels from recorded poses (shapely, from the scenario's
coordinates) and the verdict of ``ltlf_oracle``; shares nothing with ``zonoenv.tasks``.

The trace of a robot is its label at the start, then one label after every step in
which it was active (its start time had come), as the env's task semantics say.
"""

from __future__ import annotations

import numpy as np
import shapely

from tests.zonoenv.tasks import ltlf_oracle as oracle


def region_shapes(scenario) -> dict[str, shapely.Geometry]:
    out = {}
    for nr in scenario.regions:
        c = nr.region.coords
        if nr.region.kind == "box":
            out[nr.name] = shapely.box(c[0], c[2], c[1], c[3])
        else:
            out[nr.name] = shapely.Polygon(c)
    return out


def label(shapes: dict[str, shapely.Geometry], xy) -> set[str]:
    p = shapely.Point(float(xy[0]), float(xy[1]))
    return {name for name, g in shapes.items() if g.covers(p)}


def verdicts(scenario, robot: int, poses: np.ndarray, active: np.ndarray) -> list[bool]:
    """Per recorded step ``k`` (0 = the start), whether the robot's trace up to ``k``
    satisfies its task; ``poses`` ``(T + 1, n, 3)``, ``active`` ``(T,)`` whether it was
    active in step ``k + 1``."""
    shapes = region_shapes(scenario)
    formula = scenario.robots[robot].task
    node = oracle.parse(formula)
    trace = [label(shapes, poses[0, robot])]
    out = [oracle.truth(node, trace)[0]]
    for k in range(1, len(poses)):
        if active[k - 1]:
            trace.append(label(shapes, poses[k, robot]))
        out.append(oracle.truth(node, trace)[0])
    return out

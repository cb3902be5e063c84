"""Why a robot's task is refused at reset: the reason, the place and the least change that works.

The planner (:mod:`.planner`) tries the coarse layer, then the fine one
(:mod:`.refine`). When both fail, :func:`diagnose` names what stands in the way,
with the geometry the graph and the local problems use: the robot's centre must
stay ``m = radius + eps_f`` clear of obstacles and the boundary (mitre growth,
as :mod:`.graph.free_space` grows them; ``eps`` without a fine layer), and every
region it passes, the start's surroundings and the goal must hold a square of
side ``w``, the fine layer's narrowest overlap (three fine steps). With
``O(c)`` the free space at clearance ``c`` opened by that square, the largest
clearance ``c*`` at which each of these holds is found by bisection (each is
monotone in ``c``), and the first that fails at ``c = m`` is the reason:

* **start**: the start lies in no piece of ``O(c)``: too close to a wall;
* **goal**: the goal holds no square of side ``w`` in ``O(c)``: a docking goal
  closer to a wall than the controller's margin;
* **passage**: the start's piece of ``O(c)`` does not reach the goal: a door or
  corridor narrower than ``2 m + w``; the place is where the two pieces are
  closest, and the width of the passage is ``2 c* + w``.

In all three the least parameter that works is ``radius < c* - eps_f`` (what
moves ``m`` to ``c*``), and in words the clearance or width asked for. If all
three hold, the geometry is not the cause and the planner's own reason (an empty
local winning domain at a cell) is given, at the cell's centre.
"""

from __future__ import annotations

from dataclasses import dataclass

import shapely
from shapely.geometry.base import BaseGeometry

from controllers.abstraction.graph.free_space import MITRE_LIMIT
from controllers.errors import RealisabilityError

BISECTIONS = 30  # halvings of the clearance interval: below 1e-8 m on any map of <= 20 m
TOLERANCE = 1e-4  # [m] the checks ask this much more than the margin: a gap of exactly
# 2 m + w (or a goal reaching exactly m + w) holds only up to rounding and the graph's
# cell-wise openings refuse it, so the boundary itself counts as too narrow


@dataclass(frozen=True)
class Refusal:
    """One robot's refusal: what fails, where, and the least change that works.

    Attributes:
        robot: index in ``scenario.robots``.
        reason: what fails, in words.
        place: ``(x, y)`` [m] where.
        cell: the covering cell holding ``place`` (None if none).
        least: the least parameter (or geometry) that would work, in words.
    """

    robot: int
    reason: str
    place: tuple[float, float]
    cell: int | None
    least: str

    def __str__(self) -> str:
        where = f"at ({self.place[0]:.3f}, {self.place[1]:.3f}) m"
        if self.cell is not None:
            where += f" (covering cell {self.cell})"
        return f"robot {self.robot}: {self.reason} {where}; {self.least}"


def _free(scenario, clearance: float) -> BaseGeometry:
    """Where a centre ``clearance`` [m] off obstacles and boundary may be (mitre growth)."""
    free = scenario.workspace.buffer(-clearance, join_style="mitre")
    if not scenario.obstacle_union.is_empty:
        grown = scenario.obstacle_union.buffer(
            clearance, join_style="mitre", mitre_limit=MITRE_LIMIT
        )
        free = free.difference(grown)
    return free


def _opened(geom: BaseGeometry, width: float) -> BaseGeometry:
    """``geom`` opened by a square of side ``width``: the union of such squares inside it."""
    h = width / 2 - 1e-9
    return geom.buffer(-h, join_style="mitre").buffer(h, join_style="mitre").intersection(geom)


class _Probe:
    """The three predicates of the module docstring at one clearance."""

    def __init__(self, scenario, robot: int, width: float, clearance: float):
        spec = scenario.robots[robot]
        self.free = _opened(_free(scenario, clearance), width)
        self.start = shapely.Point(spec.start[0], spec.start[1])
        goal = _opened(self.free.intersection(spec.goal.polygon), width)
        self.goal = goal
        parts = [p for p in shapely.get_parts(self.free) if p.intersects(self.start)]
        self.piece = parts[0] if parts else None

    def start_ok(self) -> bool:
        return self.piece is not None

    def goal_ok(self) -> bool:
        return self.goal.area > 0

    def path_ok(self) -> bool:
        return self.piece is not None and self.piece.intersects(self.goal)


def _largest(scenario, robot: int, width: float, test: str, hi: float) -> tuple[float, float]:
    """``(lo, hi)``: clearances [m] at which predicate ``test`` holds and fails, ``hi - lo``
    below ``2**-BISECTIONS`` of the interval (``lo`` 0 if it fails even at 0)."""
    lo = 0.0
    if not getattr(_Probe(scenario, robot, width, lo), test)():
        return 0.0, 0.0
    for _ in range(BISECTIONS):
        mid = (lo + hi) / 2
        if getattr(_Probe(scenario, robot, width, mid), test)():
            lo = mid
        else:
            hi = mid
    return lo, hi


def _cell_at(covering, x: float, y: float) -> int | None:
    point = shapely.Point(x, y)
    return next((i for i, p in enumerate(covering.polygons) if p.covers(point)), None)


def diagnose(planner, robot: int, error: RealisabilityError) -> Refusal:
    """Why ``robot``'s task failed on ``planner`` (an :class:`~.planner.OfflinePlanner`).

    Args:
        planner: the offline stage that failed to plan the robot.
        robot: index in ``scenario.robots``.
        error: the planner's error for it (its reason when the geometry holds).
    """
    scenario = planner.scenario
    spec = scenario.robots[robot]
    fine = planner.fine
    eps = fine.eps if fine is not None else planner.params.eps
    eps_name = "eps_f" if fine is not None else "eps"
    width = fine.min_width if fine is not None else planner.graph.min_width
    margin = spec.radius + eps
    (x0, x1), (y0, y1) = scenario.bounds
    hi = min(x1 - x0, y1 - y0) / 2
    sx, sy = float(spec.start[0]), float(spec.start[1])
    how = f"radius + {eps_name} = {spec.radius:g} + {eps:.3g} = {margin:.3g} m"
    if spec.goal is None:  # a task robot: the planner's own reason
        return _planner_reason(planner, error, (sx, sy), "")
    probe = _Probe(scenario, robot, width, margin + TOLERANCE)
    if not probe.start_ok():
        c, _ = _largest(scenario, robot, width, "start_ok", hi)
        return Refusal(
            robot,
            f"the start is {c:.3f} m inside the clearance the controller keeps from "
            f"obstacles and the boundary ({how}, and room for a {width:.3g} m square)"
            if c <= 0
            else f"the start lies only {c:.3f} m clear of obstacles and the boundary (with room "
            f"for a {width:.3g} m square); the controller keeps {how}",
            (sx, sy),
            _cell_at(planner.covering, sx, sy),
            _least(c, margin, eps, eps_name, f"a start more than {margin:.3f} m clear"),
        )
    if not probe.goal_ok():
        c, _ = _largest(scenario, robot, width, "goal_ok", hi)
        gx, gy = spec.goal.polygon.representative_point().coords[0]
        if c <= 0:
            what = f"the goal region holds no {width:.3g} m square clear of obstacles"
        else:
            what = (
                f"the goal region holds a {width:.3g} m square only up to {c:.4f} m from the "
                f"nearest obstacle or boundary (it reaches {c + width:.4f} m out)"
            )
        return Refusal(
            robot,
            f"{what}; the controller keeps the centre {how} away, so the goal must reach "
            f"beyond {margin + width:.4f} m = {margin:.3g} + {width:.3g} m out (a docking goal)",
            (gx, gy),
            _cell_at(planner.covering, gx, gy),
            _least(
                c,
                margin,
                eps,
                eps_name,
                f"a goal reaching beyond {margin + width:.4f} m from the nearest obstacle "
                + (
                    f"or boundary (move or extend it {margin - c:.4f} m farther out)"
                    if c > 0
                    else f"or boundary and holding a {width:.3g} m square there"
                ),
            ),
        )
    if not probe.path_ok():
        c, c_hi = _largest(scenario, robot, width, "path_ok", hi)
        px, py = _pinch(_Probe(scenario, robot, width, c), _Probe(scenario, robot, width, c_hi))
        need = 2 * margin + width
        return Refusal(
            robot,
            f"every way from the start to the goal narrows to {2 * c + width:.3f} m (a door "
            f"or corridor); the controller needs more than {need:.3f} m "
            f"= 2 ({how}) + {width:.3g} m",
            (px, py),
            _cell_at(planner.covering, px, py),
            _least(c, margin, eps, eps_name, f"passages wider than {need:.3f} m"),
        )
    return _planner_reason(
        planner,
        error,
        (sx, sy),
        f" (the clearances and widths hold: start, goal and a way between them all keep {how})",
    )


def _planner_reason(planner, error: RealisabilityError, start, note: str) -> Refusal:
    """The planner's own reason, at the failing cell's centre (else the start)."""
    cell = error.cell
    cx, cy = (float(v) for v in planner.covering.centers[cell]) if cell is not None else start
    return Refusal(
        error.robot,
        f"{error.reason}{note}",
        (cx, cy),
        cell if cell is not None else _cell_at(planner.covering, cx, cy),
        "no geometric change is derived; a finer abstraction may work "
        "(Refinement(factor=5), a smaller abstraction.state_eta or input_eta)",
    )


def _pinch(joined: _Probe, apart: _Probe) -> tuple[float, float]:
    """Where the way closes: the largest piece of the start's piece at the last clearance
    that joins it to the goal, outside the pieces of the first clearance that does not
    (what is left elsewhere are slivers as thin as the two clearances differ)."""
    if joined.piece is None:
        return float(joined.start.x), float(joined.start.y)
    gap = joined.piece.difference(apart.free)
    parts = list(shapely.get_parts(gap))
    point = joined.start if not parts else max(parts, key=lambda g: g.area).representative_point()
    return float(point.x), float(point.y)


def _least(c: float, margin: float, eps: float, eps_name: str, geometry: str) -> str:
    """The least parameter in words: the geometry asked for, and the radius that fits."""
    radius = c - eps
    if radius > 0:
        fit = f"or a robot radius below {radius:.4f} m ({eps_name} {eps:.3g} m)"
    else:
        fit = "no robot radius fits"
    return f"least that works: {geometry}, {fit}"


__all__ = ["BISECTIONS", "Refusal", "diagnose"]

"""The parts of a scenario: :class:`Region`, :class:`RobotDefaults`, :class:`RobotSpec`
and :class:`AbstractionParams` (the whole is :class:`zonoenv.scenario.model.Scenario`;
the manual and the file schema are in :mod:`zonoenv.scenario`, which re-exports them).

Each dataclass normalises what it is given (ints, numpy values and lists become
floats and tuples) and never raises; the validation of the scenario that holds
them (:mod:`zonoenv.scenario.validate`) rejects what does not convert.
"""

from __future__ import annotations

import numbers
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any, Literal, Protocol

import numpy as np
from numpy.typing import NDArray
from shapely.geometry import Point, Polygon
from shapely.geometry.base import BaseGeometry

from zonoenv.geometry import box_polygon, convex_pieces

# --------------------------------------------------------------------------- normalisation
# The dataclasses convert what they are given into one canonical form (floats,
# tuples) so that a scenario built in code with ints, lists or numpy arrays
# equals, hashes and dumps like the same scenario loaded from its file. They never
# raise: anything that does not convert is left as it is, and the validation of
# :class:`Scenario` rejects it with the field's path.


def _num(v: Any) -> Any:
    """A real number (not a bool) as a plain float; anything else unchanged."""
    if type(v) is float:  # the common case, without the ABC check (float(v) is v)
        return v
    if isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_)):
        return float(v)
    return v


def _vec(v: Any) -> Any:
    """A sequence of numbers as a tuple of floats; anything else unchanged."""
    if type(v) is tuple and all(type(x) is float for x in v):
        return v  # already canonical: the tuple of floats the general path would rebuild
    if isinstance(v, np.ndarray):
        v = v.tolist()
    if isinstance(v, (list, tuple)):
        return tuple(_num(x) for x in v)
    return v


def _mat(v: Any) -> Any:
    """A sequence of sequences of numbers as a tuple of tuples of floats."""
    if isinstance(v, np.ndarray):
        v = v.tolist()
    if isinstance(v, (list, tuple)):
        return tuple(_vec(x) for x in v)
    return v


def _int(v: Any) -> Any:
    """A numpy integer as a plain int; anything else unchanged."""
    return int(v) if isinstance(v, np.integer) else v


def _ordered_box(coords: Any) -> bool:
    """Whether box ``coords`` are four finite floats with ``xmin < xmax`` and ``ymin < ymax``
    (a box whose convex piece is itself, counter-clockwise from ``(xmin, ymin)``)."""
    if not (type(coords) is tuple and len(coords) == 4 and all(type(v) is float for v in coords)):
        return False
    x0, x1, y0, y1 = coords
    return bool(np.isfinite(coords).all()) and x0 < x1 and y0 < y1


def _set(obj: object, **values: Any) -> None:
    for k, v in values.items():
        object.__setattr__(obj, k, v)


# --------------------------------------------------------------------------- dataclasses


@dataclass(frozen=True)
class Region:
    """A box or a simple polygon in the plane.

    Attributes:
        kind: ``"box"`` or ``"polygon"``.
        coords: for a box ``(xmin, xmax, ymin, ymax)``; for a polygon a tuple of
            ``(x, y)`` vertices [m].
    """

    kind: Literal["box", "polygon"]
    coords: tuple

    def __post_init__(self) -> None:
        _set(self, coords=_mat(self.coords) if self.kind == "polygon" else _vec(self.coords))

    @staticmethod
    def box(xmin: float, xmax: float, ymin: float, ymax: float) -> Region:
        """A box region ``[xmin, xmax] x [ymin, ymax]``."""
        return Region("box", (float(xmin), float(xmax), float(ymin), float(ymax)))

    @staticmethod
    def from_polygon(vertices: Sequence[Sequence[float]]) -> Region:
        """A polygon region from its vertices ``[(x, y), ...]``."""
        return Region("polygon", tuple((float(x), float(y)) for x, y in vertices))

    @cached_property
    def polygon(self) -> Polygon:
        """The region as a shapely polygon."""
        if self.kind == "box":
            return box_polygon(self.coords)
        return Polygon(self.coords)

    @cached_property
    def convex_pieces(self) -> tuple[NDArray[np.float64], ...]:
        """:func:`zonoenv.geometry.convex_pieces` of :attr:`polygon`, made once per region
        (the generator's goal area and the collision world both split each obstacle):
        ``(k, 2)`` read-only vertex arrays, counter-clockwise."""
        if self.kind == "box" and _ordered_box(self.coords):  # what the general path gives
            x0, x1, y0, y1 = self.coords
            pieces = (np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=np.float64),)
        else:
            pieces = tuple(convex_pieces(self.polygon))
        for piece in pieces:
            piece.flags.writeable = False
        return pieces

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """Bounding box ``(xmin, xmax, ymin, ymax)``."""
        x0, y0, x1, y1 = self.polygon.bounds
        return (x0, x1, y0, y1)

    def contains(self, x: float, y: float) -> bool:
        """Whether the point ``(x, y)`` lies in the closed region."""
        if self.kind == "box":
            x0, x1, y0, y1 = self.coords
            return x0 <= x <= x1 and y0 <= y <= y1
        return bool(self.polygon.covers(Point(x, y)))

    def to_toml_value(self) -> dict[str, Any]:
        """The inline-table form used in scenario files."""
        if self.kind == "box":
            return {"box": list(self.coords)}
        return {"polygon": [list(p) for p in self.coords]}


@dataclass(frozen=True)
class NamedRegion:
    """A named region of the ``[[regions]]`` table, an atom of the robots' task formulas.

    Attributes:
        name: lowercase letters, digits and underscores, starting with a letter (not
            with ``true``, ``false`` or ``last``, which the formula parser reserves).
        region: the box or polygon; the proposition ``name`` holds at a step when the
            robot's centre lies in it (closed).
    """

    name: str
    region: Region

    def to_toml_value(self) -> dict[str, Any]:
        """The table form used in scenario files (``name`` then ``box`` or ``polygon``)."""
        return {"name": self.name, **self.region.to_toml_value()}


@dataclass(frozen=True)
class RobotDefaults:
    """The ``[robot_defaults]`` table; ``None`` where the file leaves a key out."""

    radius: float | None = None  # [m]
    v_range: tuple[float, float] | None = None  # [m/s]
    omega_range: tuple[float, float] | None = None  # [rad/s]

    def __post_init__(self) -> None:
        _set(
            self,
            radius=_num(self.radius),
            v_range=_vec(self.v_range),
            omega_range=_vec(self.omega_range),
        )


@dataclass(frozen=True)
class RobotSpec:
    """One robot and its task (defaults already resolved).

    A robot has either a ``goal`` (reach-avoid: the episode ends when its centre is in
    the region) or a ``task``: an LTLf formula over the scenario's region names
    (:mod:`zonoenv.tasks`), never both.

    Attributes:
        start: ``(x [m], y [m], theta [rad])``.
        goal: the goal region, or None for a robot with a task.
        start_time: ``[s]`` when the robot starts to move.
        radius: ``[m]`` of the robot's disk.
        v_range: ``(v_min, v_max)`` [m/s].
        omega_range: ``(omega_min, omega_max)`` [rad/s].
        task: the LTLf formula over region names, or None for a robot with a goal.
    """

    start: tuple[float, float, float]
    goal: Region | None = None
    start_time: float = 0.0
    radius: float = 0.1
    v_range: tuple[float, float] = (0.0, 1.0)
    omega_range: tuple[float, float] = (-1.5, 1.5)
    task: str | None = None

    def __post_init__(self) -> None:
        _set(
            self,
            start=_vec(self.start),
            start_time=_num(self.start_time),
            radius=_num(self.radius),
            v_range=_vec(self.v_range),
            omega_range=_vec(self.omega_range),
        )


@dataclass(frozen=True)
class AbstractionParams:
    """Controller parameters the scenario was designed with (the paper's names in brackets).

    Attributes:
        eps: precision ``[m]`` (epsilon): cell half-width for collision checks and
            obstacle growth.
        state_eta: grid steps ``(x [m], y [m], theta [rad])`` (lambda).
        input_eta: input steps ``(v [m/s], omega [rad/s])`` (theta).
        horizon: prediction horizon in steps (N).
        zonotopes: number of covering zonotopes to start from (M).
    """

    eps: float = 0.2
    state_eta: tuple[float, float, float] = (0.05, 0.05, 0.05)
    input_eta: tuple[float, float] = (0.1, 0.1)
    horizon: int = 3
    zonotopes: int = 64

    def __post_init__(self) -> None:
        _set(
            self,
            eps=_num(self.eps),
            state_eta=_vec(self.state_eta),
            input_eta=_vec(self.input_eta),
            horizon=_int(self.horizon),
            zonotopes=_int(self.zonotopes),
        )


class ScenarioFields(Protocol):
    """What validation and writing read of a :class:`~zonoenv.scenario.model.Scenario`.

    (Both run inside the Scenario's own construction and methods, so they take this
    view rather than import the model.)
    """

    name: str
    description: str
    tau: float
    max_time: float
    sensing_radius: float
    bounds: tuple[tuple[float, float], tuple[float, float]]
    robots: tuple[RobotSpec, ...]
    obstacles: tuple[Region, ...]
    regions: tuple[NamedRegion, ...]
    robot_defaults: RobotDefaults | None
    abstraction: AbstractionParams | None

    @property
    def workspace(self) -> Polygon: ...

    @property
    def obstacle_union(self) -> BaseGeometry: ...

    def free_space(self, margin: float) -> BaseGeometry: ...


__all__ = [
    "AbstractionParams",
    "NamedRegion",
    "Region",
    "RobotDefaults",
    "RobotSpec",
    "ScenarioFields",
]

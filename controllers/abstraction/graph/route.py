"""A robot's route through the covering: cells, regions, overlaps, waypoints and path."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from shapely.geometry import Polygon
from shapely.geometry.base import BaseGeometry


@dataclass(frozen=True, eq=False)
class Route:
    """A robot's route through the covering, with what its local controllers need.

    Attributes:
        robot: index in ``scenario.robots``.
        cells: ``(n,)`` cell ids; the first contains the start, the last meets the goal.
        regions: ``n`` connected free subregions, one per cell (Lemma 1 (ii)).
        entries: ``n`` entry overlaps ``I^{k-1,k}``; for the first cell the start's
            eps-box (L-infinity ball of radius eps) within its region.
        exits: ``n`` exit overlaps ``I^{k,k+1}``; for the last cell goal ∩ region.
            ``exits[k] is entries[k + 1]``. Entries and exits may be multi-part.
        waypoints: ``(n + 1, 2)`` [m]: the start, then one point in each exit, at
            least ``max(min_width / 2, half the exit's inscribed radius)`` inside
            it and placed to keep the polyline short; the last is in the goal.
        path: ``(p, 2)`` [m]: the waypoints with detours inserted where the straight
            segment between two waypoints leaves the cell's region (a U-turn around a
            wall's end inside one cell): the shortest polyline in the region (kept
            ``min_width / 2`` inside it where possible). A baseline that follows
            points should follow this. Defaults to the waypoints.
    """

    robot: int
    cells: tuple[int, ...]
    regions: tuple[Polygon, ...]
    entries: tuple[BaseGeometry, ...]
    exits: tuple[BaseGeometry, ...]
    waypoints: NDArray[np.float64]
    path: NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        n = len(self.cells)
        if n == 0:
            raise ValueError("Route: cells must not be empty")
        for name in ("regions", "entries", "exits"):
            if len(getattr(self, name)) != n:
                got = len(getattr(self, name))
                raise ValueError(f"Route: {name} needs one entry per cell ({n}), got {got}")
        wp = np.array(self.waypoints, dtype=np.float64)
        if wp.shape != (n + 1, 2) or not np.all(np.isfinite(wp)):
            raise ValueError(f"Route: waypoints must be finite, shape ({n + 1}, 2), got {wp.shape}")
        path = wp.copy() if self.path is None else np.array(self.path, dtype=np.float64)
        if path.ndim != 2 or path.shape[1] != 2 or len(path) < 2 or not np.all(np.isfinite(path)):
            raise ValueError(f"Route: path must be finite, shape (p >= 2, 2), got {path.shape}")
        wp.flags.writeable = False
        path.flags.writeable = False
        object.__setattr__(self, "waypoints", wp)
        object.__setattr__(self, "path", path)
        object.__setattr__(self, "cells", tuple(int(c) for c in self.cells))

    @property
    def start(self) -> NDArray[np.float64]:
        """``(2,)`` the start point [m] (``waypoints[0]``)."""
        return self.waypoints[0]

    @property
    def length(self) -> float:
        """Length [m] of the waypoint polyline (the route's cost, less the hop costs)."""
        return float(np.linalg.norm(np.diff(self.waypoints, axis=0), axis=1).sum())

"""Which named regions hold at a point: the labels of a trace, vectorised.

:class:`RegionSet` holds a scenario's ``[[regions]]``; :meth:`RegionSet.holding`
answers, for ``m`` points at once, which regions contain each (closed sets: a
point on the boundary is inside). Boxes are tested in closed form, polygons with
``shapely.covers`` on arrays. :meth:`RegionSet.weights` turns that ``(m, k)``
mask into the letters of one automaton (bit ``j`` for its ``atoms[j]``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import shapely
from numpy.typing import NDArray

from zonoenv.scenario.parts import NamedRegion


@dataclass(frozen=True, eq=False)
class RegionSet:
    """The named regions of a scenario, in file order.

    Attributes:
        names: ``(k,)`` region names.
        polygons: ``(k,)`` shapely polygons.
    """

    names: tuple[str, ...]
    polygons: NDArray[np.object_]
    _box: NDArray[np.float64] = field(repr=False)  # (b, 4) xmin, xmax, ymin, ymax
    _box_idx: NDArray[np.intp] = field(repr=False)
    _poly_idx: NDArray[np.intp] = field(repr=False)

    @classmethod
    def build(cls, regions: Sequence[NamedRegion]) -> RegionSet:
        """The set of ``regions`` (``NamedRegion`` s of a scenario)."""
        kinds = [nr.region.kind for nr in regions]
        box_idx = np.array([k for k, kind in enumerate(kinds) if kind == "box"], dtype=np.intp)
        poly_idx = np.array([k for k, kind in enumerate(kinds) if kind != "box"], dtype=np.intp)
        boxes = np.array([regions[k].region.coords for k in box_idx.tolist()], dtype=np.float64)
        return cls(
            names=tuple(nr.name for nr in regions),
            polygons=np.array([nr.region.polygon for nr in regions], dtype=object),
            _box=boxes.reshape(-1, 4),
            _box_idx=box_idx,
            _poly_idx=poly_idx,
        )

    def __len__(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        """The position of region ``name``."""
        return self.names.index(name)

    def holding(self, xy: NDArray[np.float64]) -> NDArray[np.bool_]:
        """``(m, k)``: whether region ``k`` contains point ``m`` of ``xy`` ``(m, 2)`` [m]."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        out = np.zeros((len(xy), len(self.names)), dtype=bool)
        if len(self._box_idx):
            x, y = xy[:, 0:1], xy[:, 1:2]
            b = self._box
            out[:, self._box_idx] = (
                (b[:, 0] <= x) & (x <= b[:, 1]) & (b[:, 2] <= y) & (y <= b[:, 3])
            )
        if len(self._poly_idx):
            points = shapely.points(xy)
            polys = self.polygons[self._poly_idx]
            out[:, self._poly_idx] = shapely.covers(polys[None, :], points[:, None])
        return out

    def weights(self, atoms: Sequence[str]) -> NDArray[np.int64]:
        """``(k,)``: the letter bit of each region for an automaton over ``atoms``
        (``1 << j`` for ``atoms[j]``, 0 for a region the formula does not name)."""
        w = np.zeros(len(self.names), dtype=np.int64)
        for j, a in enumerate(atoms):
            w[self.names.index(a)] = 1 << j
        return w

    def letters(self, xy: NDArray[np.float64], atoms: Sequence[str]) -> NDArray[np.int64]:
        """``(m,)`` the letters of the points ``xy`` ``(m, 2)`` for an automaton over ``atoms``."""
        return self.holding(xy).astype(np.int64) @ self.weights(atoms)


__all__ = ["RegionSet"]

"""The free space cut by the named regions into faces of one label each.

A *face* is a connected part of the free space (robot centres at a clearance)
on which the set of regions holding is constant: the regions split the free
space, each piece inside or outside each region, and the pieces come apart into
their connected components. Two faces are *adjacent* when their closures meet:
a centre can pass from one to the other without entering a third. This is the
finite abstraction of where a robot can be, as far as its task can tell, that
:mod:`zonoenv.tasks.product` searches together with an automaton.

A face's label counts the regions that contain it; a point on the boundary of a
region also lies in that region (closed sets), which this abstraction leaves out:
a path that runs along a boundary sees the labels of both sides. Planners keep a
margin from the regions they must not enter.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry.base import BaseGeometry

from zonoenv.tasks.labels import RegionSet

MIN_FACE_AREA = 1e-10  # [m^2] smaller pieces (slivers of the overlay) are dropped
MAX_FACES = 4096
"""Most faces built for one clearance (a guard on overlays of many overlapping regions)."""


class TooManyFacesError(ValueError):
    """The regions cut the free space into more than :data:`MAX_FACES` faces."""


@dataclass(frozen=True, eq=False)
class Faces:
    """The faces of the free space at one clearance.

    Attributes:
        polygons: ``(f,)`` shapely polygons.
        labels: ``(f, k)`` bool, region ``k`` holds on face ``f``.
        points: ``(f, 2)`` a point inside each face [m] (shapely's representative point).
        adjacent: per face, the indices of the adjacent faces (sorted, itself excluded).
    """

    polygons: NDArray[np.object_]
    labels: NDArray[np.bool_]
    points: NDArray[np.float64]
    adjacent: tuple[NDArray[np.intp], ...]
    _tree: shapely.STRtree = field(repr=False)

    @classmethod
    def build(cls, free: BaseGeometry, regions: RegionSet) -> Faces:
        """The faces of ``free`` (the free space of centres) cut by ``regions``.

        Raises:
            TooManyFacesError: more than :data:`MAX_FACES` pieces.
        """
        k = len(regions)
        pieces: list[tuple[BaseGeometry, NDArray[np.bool_]]] = [(free, np.zeros(k, dtype=bool))]
        for r in range(k):
            poly = regions.polygons[r]
            nxt: list[tuple[BaseGeometry, NDArray[np.bool_]]] = []
            for geom, lab in pieces:
                if not geom.intersects(poly):
                    nxt.append((geom, lab))
                    continue
                inside = geom.intersection(poly)
                outside = geom.difference(poly)
                if inside.area > MIN_FACE_AREA:
                    lab_in = lab.copy()
                    lab_in[r] = True
                    nxt.append((inside, lab_in))
                if outside.area > MIN_FACE_AREA:
                    nxt.append((outside, lab))
            pieces = nxt
            if len(pieces) > MAX_FACES:
                raise TooManyFacesError(f"the regions cut the free space into > {MAX_FACES} parts")
        polys, labels = [], []
        for geom, lab in pieces:
            for part in shapely.get_parts(geom).tolist():
                if part.geom_type == "Polygon" and part.area > MIN_FACE_AREA:
                    polys.append(part)
                    labels.append(lab)
        if len(polys) > MAX_FACES:
            raise TooManyFacesError(f"the regions cut the free space into > {MAX_FACES} faces")
        polygons = np.array(polys, dtype=object).reshape(-1)
        tree = shapely.STRtree(polygons)
        a, b = tree.query(polygons, predicate="intersects")
        keep = a != b
        a, b = a[keep], b[keep]
        order = np.lexsort((b, a))
        a, b = a[order], b[order]
        bounds = np.searchsorted(a, np.arange(len(polygons) + 1))
        adjacent = tuple(
            np.unique(b[bounds[f] : bounds[f + 1]]).astype(np.intp) for f in range(len(polygons))
        )
        points = np.array(
            [[p.x, p.y] for p in shapely.point_on_surface(polygons).tolist()], dtype=np.float64
        ).reshape(-1, 2)
        return cls(
            polygons=polygons,
            labels=np.array(labels, dtype=bool).reshape(-1, k),
            points=points,
            adjacent=adjacent,
            _tree=tree,
        )

    def __len__(self) -> int:
        return len(self.polygons)

    def locate(self, xy: NDArray[np.float64]) -> NDArray[np.intp]:
        """``(m,)`` a face that covers each point of ``xy`` ``(m, 2)``, else the nearest
        face (a centre a hair outside the free space, as after a contact); -1 if no faces."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        out = np.full(len(xy), -1, dtype=np.intp)
        if not len(self.polygons):
            return out
        points = shapely.points(xy)
        q, f = self._tree.query(points, predicate="covered_by")
        # the first (lowest) face index per point, for determinism
        order = np.lexsort((f, q))
        q, f = q[order], f[order]
        first = np.ones(len(q), dtype=bool)
        first[1:] = q[1:] != q[:-1]
        out[q[first]] = f[first]
        missing = np.flatnonzero(out < 0)
        if len(missing):
            out[missing] = self._tree.query_nearest(points[missing], all_matches=False)[1]
        return out

    def letters(self, weights: NDArray[np.int64]) -> NDArray[np.int64]:
        """``(f,)`` each face's letter for an automaton whose region bits are ``weights``."""
        return self.labels.astype(np.int64) @ weights


__all__ = ["MAX_FACES", "Faces", "TooManyFacesError"]

"""Alg. 1 of the paper: cover the workspace with zonotopes ("cells").

The paper (Sec. III-A) chooses ``M > n1`` centres ``c_i`` in the workspace,
connects each to at least ``n1 = 2`` neighbour centres so that the generator
matrix ``G_i = (c_k1 - c_i, ..., c_kj - c_i)`` of eq. (4) has full rank, builds
``Z_i = {c_i, 0.5 G_i}`` (eq. (5)), grows ``M`` until the union covers the
workspace, and expands every cell to ``Zbar_i = {c_i, 0.5 (1 + eps) G_i}``
(eq. (6)). It leaves the centres and the connections open; our choice:

* **Centres**: a rectangular ``nx x ny`` lattice with ``nx * ny = M`` and
  ``nx, ny >= 2``, centres at the middles of the lattice rectangles,
  ``c = (xmin + (ix + 1/2) dx, ymin + (iy + 1/2) dy)`` with ``dx = W / nx``,
  ``dy = H / ny``. Of the factorisations of ``M`` we take the one whose
  rectangles are closest to square, and accept it if their aspect ratio is at
  most :data:`MAX_ASPECT`; a cell id is ``iy * nx + ix`` (x runs fastest).
* **Neighbours**: each centre connects to two lattice neighbours, the next
  centre in x and the next in y (the previous one on the last column or row),
  so ``G_i = diag(+-dx, +-dy)`` is full rank and ``Z_i`` is exactly its
  lattice rectangle: the unexpanded cells tile the workspace, and the expanded
  ones overlap their 8 neighbours by ``eps * dx`` and ``eps * dy``.
* **Growing M**: an ``M`` without such a lattice (a prime, or only elongated
  factorisations) cannot give full-rank, well-shaped cells; like a covering
  that misses part of the workspace, it makes Alg. 1 try ``M + 1``. The
  covering test itself is done with shapely (``X minus the union`` must have
  zero area, up to :data:`COVER_TOL` of the workspace area); with this lattice
  it always passes, and ``M`` only grows for the lattice's sake. The paper's
  ``M = 64`` on 16 x 10 m gives an 8 x 8 lattice of 2 x 1.25 m cells.

Eq. (6) scales the generators by ``1 + eps`` (it is not the Minkowski
eps-expansion, whatever the ``E_eps`` in front of it suggests); we follow the
equation, as the paper's text and figure do.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import Polygon

from controllers.abstraction.zonotope import zonotope_polygon

if TYPE_CHECKING:
    from zonoenv.scenario import Scenario

MAX_ASPECT = 2.0  # largest accepted ratio of a lattice rectangle's long to short side
COVER_TOL = 1e-9  # uncovered area allowed, as a fraction of the workspace area

Bounds = tuple[tuple[float, float], tuple[float, float]]  # ((xmin, xmax), (ymin, ymax)) [m]


@dataclass(frozen=True, eq=False)
class Covering:
    """The output of Alg. 1: ``M`` zonotopes ``{c_i, 0.5 G_i}`` and their expansion by eps.

    Attributes:
        centers: ``(M, 2)`` cell centres ``c_i`` [m].
        generators: ``M`` generator matrices ``G_i`` of eq. (4), each ``(2, k_i)``,
            ``k_i >= 2``, full rank [m].
        eps: the expansion of eq. (6) (``Zbar_i = {c_i, 0.5 (1 + eps) G_i}``).
        bounds: ``((xmin, xmax), (ymin, ymax))`` of the covered workspace [m].
        lattice: ``(nx, ny)`` of the centre lattice, or ``None`` for a covering
            built from arbitrary centres.
        neighbours: ``(M, k)`` ids of the centres each ``G_i`` connects to, or ``None``.
    """

    centers: NDArray[np.float64]
    generators: tuple[NDArray[np.float64], ...]
    eps: float
    bounds: Bounds
    lattice: tuple[int, int] | None = None
    neighbours: NDArray[np.int64] | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        centers = np.array(self.centers, dtype=np.float64)
        if centers.ndim != 2 or centers.shape[1] != 2 or len(centers) <= 2:
            raise ValueError(
                f"Covering: centers must have shape (M, 2) with M > 2, got {centers.shape}"
            )
        if not np.all(np.isfinite(centers)):
            raise ValueError("Covering: centers must be finite")
        gens = []
        for i, g in enumerate(self.generators):
            g = np.array(g, dtype=np.float64)
            if g.ndim != 2 or g.shape[0] != 2 or g.shape[1] < 2:
                raise ValueError(f"Covering: generators[{i}] must be (2, k), k >= 2, got {g.shape}")
            if not np.all(np.isfinite(g)) or np.linalg.matrix_rank(g) < 2:
                raise ValueError(f"Covering: generators[{i}] must be finite and full rank, got {g}")
            g.flags.writeable = False
            gens.append(g)
        if len(gens) != len(centers):
            raise ValueError(
                f"Covering: need one generator matrix per centre, got {len(gens)} "
                f"for {len(centers)} centres"
            )
        if not (math.isfinite(self.eps) and self.eps >= 0):
            raise ValueError(f"Covering: eps must be finite and >= 0, got {self.eps!r}")
        centers.flags.writeable = False
        object.__setattr__(self, "centers", centers)
        object.__setattr__(self, "generators", tuple(gens))
        if self.neighbours is not None:
            nb = np.array(self.neighbours, dtype=np.int64)
            nb.flags.writeable = False
            object.__setattr__(self, "neighbours", nb)

    @property
    def m(self) -> int:
        """Number of cells ``M``."""
        return len(self.centers)

    def zonotope(self, i: int, expanded: bool = True) -> Polygon:
        """Cell ``i`` as a polygon: ``Zbar_i`` of eq. (6), or ``Z_i`` of eq. (5) if not expanded.

        Raises:
            IndexError: if ``i`` is not a cell id.
        """
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)) or not 0 <= i < self.m:
            raise IndexError(f"Covering.zonotope: i must be a cell id in [0, {self.m}), got {i!r}")
        scale = 0.5 * (1.0 + self.eps) if expanded else 0.5
        return zonotope_polygon(self.centers[i], scale * self.generators[i])

    @cached_property
    def polygons(self) -> list[Polygon]:
        """The expanded cells ``Zbar_i``; the list index is the cell id."""
        return [self.zonotope(i) for i in range(self.m)]

    @cached_property
    def unexpanded(self) -> list[Polygon]:
        """The cells ``Z_i`` of eq. (5) before the expansion."""
        return [self.zonotope(i, expanded=False) for i in range(self.m)]

    @property
    def workspace(self) -> Polygon:
        """The covered workspace rectangle."""
        (x0, x1), (y0, y1) = self.bounds
        return shapely.box(x0, y0, x1, y1)

    def uncovered(self) -> float:
        """Area [m^2] of the workspace not covered by the unexpanded cells ``Z_i``."""
        return float(self.workspace.difference(shapely.union_all(self.unexpanded)).area)


def cover(bounds: Bounds, m: int, eps: float, *, max_m: int = 10_000) -> Covering:
    """Alg. 1: cover the rectangle ``bounds`` with at least ``m`` zonotopes, expanded by ``eps``.

    Args:
        bounds: ``((xmin, xmax), (ymin, ymax))`` of the workspace [m].
        m: the ``M`` to start from (``> 2``); the result has the smallest
            ``M' >= m`` whose lattice is valid and covers (see the module docstring).
        eps: expansion of eq. (6), ``>= 0``.
        max_m: give up beyond this many cells.

    Returns:
        The covering; deterministic for given arguments.

    Raises:
        ValueError: for a bad argument (the message names it), or if no
            ``M <= max_m`` gives a covering.
    """
    (x0, x1), (y0, y1) = _check_bounds(bounds)
    if isinstance(m, bool) or not isinstance(m, (int, np.integer)) or m <= 2:
        raise ValueError(f"cover: m must be an integer > 2 (M > n1 = 2), got {m!r}")
    if isinstance(eps, bool) or not isinstance(eps, (int, float)) or not math.isfinite(eps):
        raise ValueError(f"cover: eps must be a finite number, got {eps!r}")
    if eps < 0:
        raise ValueError(f"cover: eps must be >= 0, got {eps!r}")
    if isinstance(max_m, bool) or not isinstance(max_m, (int, np.integer)) or max_m < m:
        raise ValueError(f"cover: max_m must be an integer >= m = {m}, got {max_m!r}")
    width, height = x1 - x0, y1 - y0
    for n in range(int(m), int(max_m) + 1):
        shape = lattice_shape(n, width, height)
        if shape is None:
            continue  # no full-rank, well-shaped lattice of n centres: choose a larger M
        covering = _lattice_covering(((x0, x1), (y0, y1)), shape, float(eps))
        if covering.uncovered() <= COVER_TOL * width * height:
            return covering
    raise ValueError(
        f"cover: no lattice covering of {width:g} x {height:g} m with m in [{m}, {max_m}] "
        f"(cells of aspect ratio <= {MAX_ASPECT}); raise max_m"
    )


def cover_scenario(scenario: Scenario) -> Covering:
    """Alg. 1 for a scenario, with its ``[abstraction]`` M and eps (the defaults if absent)."""
    from zonoenv.scenario import AbstractionParams

    params = scenario.abstraction or AbstractionParams()
    return cover(scenario.bounds, params.zonotopes, params.eps)


def lattice_shape(m: int, width: float, height: float) -> tuple[int, int] | None:
    """The ``(nx, ny)``, ``nx * ny = m``, ``nx, ny >= 2``, with the squarest cells, or ``None``.

    ``None`` when every such lattice has cells more elongated than :data:`MAX_ASPECT`
    (or ``m`` has no such factorisation, e.g. a prime).
    """
    best: tuple[float, int, int] | None = None
    for nx in range(2, m // 2 + 1):
        if m % nx:
            continue
        ny = m // nx
        badness = abs(math.log((width / nx) / (height / ny)))
        if best is None or badness < best[0] - 1e-12:
            best = (badness, nx, ny)
    if best is None or best[0] > math.log(MAX_ASPECT) + 1e-12:
        return None
    return best[1], best[2]


def _lattice_covering(bounds: Bounds, shape: tuple[int, int], eps: float) -> Covering:
    (x0, x1), (y0, y1) = bounds
    nx, ny = shape
    dx, dy = (x1 - x0) / nx, (y1 - y0) / ny
    ix, iy = np.meshgrid(np.arange(nx), np.arange(ny))  # (ny, nx): id = iy * nx + ix
    ix, iy = ix.ravel(), iy.ravel()
    centers = np.stack([x0 + (ix + 0.5) * dx, y0 + (iy + 0.5) * dy], axis=1)
    jx = np.where(ix < nx - 1, ix + 1, ix - 1)  # x neighbour: next, or previous on the last column
    jy = np.where(iy < ny - 1, iy + 1, iy - 1)
    neighbours = np.stack([iy * nx + jx, jy * nx + ix], axis=1)  # (M, 2)
    diffs = centers[neighbours] - centers[:, None, :]  # (M, 2 neighbours, 2 coords)
    generators = tuple(d.T for d in diffs)  # G_i: one column per neighbour, eq. (4)
    return Covering(centers, generators, eps, bounds, lattice=shape, neighbours=neighbours)


def _check_bounds(bounds: object) -> Bounds:
    try:
        (x0, x1), (y0, y1) = bounds  # type: ignore[misc]
        vals = [float(v) for v in (x0, x1, y0, y1)]
    except (TypeError, ValueError):
        raise ValueError(
            f"cover: bounds must be ((xmin, xmax), (ymin, ymax)), got {bounds!r}"
        ) from None
    if not all(math.isfinite(v) for v in vals) or not (vals[0] < vals[1] and vals[2] < vals[3]):
        raise ValueError(f"cover: bounds must be finite with min < max, got {bounds!r}")
    return (vals[0], vals[1]), (vals[2], vals[3])

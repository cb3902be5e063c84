"""Sensors, vectorised with numpy: static clearance, lidar, neighbours, goal geometry.

The environment's step uses the compiled kernels of :mod:`zonoenv.sim.kernels`
for the same quantities; these numpy versions are the reference they are
tested against (and what other code may call on whole arrays).

Everything works on whole fleets at once: arrays over robots, rays and edges,
no per-ray Python loop and no per-ray pymunk query. Positions are complex
numbers ``x + i y`` [m] and headings unit complex numbers ``exp(i theta)``:
a rotation is one multiplication, which keeps the number of numpy calls per
step small (at fleet sizes of a few robots the per-call overhead, not the
arithmetic, is what costs).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import shapely
from numpy.typing import NDArray

from zonoenv.scenario import RobotSpec

# Above this many (edge, robot) pairs the lidar gathers only the edges within range.
DENSE_LIMIT = 320


class StaticScene:
    """The obstacle edges and the four workspace walls, in normal form.

    Edge ``e`` runs from ``a`` to ``b``; with unit normal ``n_e`` (any side) and
    tangent ``i n_e``, a point ``p`` has line offset ``c_e - n_e . p`` and
    tangent coordinate ``(i n_e) . p``; the edge covers tangent coordinates
    ``um_e +- uh_e``. Walls are the last four edges, counter-clockwise, so that
    their line offsets are the signed distances to the inside.

    Args:
        edges: ``(e, 2, 2)`` obstacle boundary segments [m].
        bounds: ``((xmin, xmax), (ymin, ymax))`` of the workspace [m].
    """

    def __init__(self, edges: NDArray, bounds: Sequence) -> None:
        (x0, x1), (y0, y1) = bounds
        walls = np.array(
            [
                [[x0, y0], [x1, y0]],
                [[x1, y0], [x1, y1]],
                [[x1, y1], [x0, y1]],
                [[x0, y1], [x0, y0]],
            ],
            dtype=np.float64,
        )
        segs = np.concatenate([np.asarray(edges, dtype=np.float64).reshape(-1, 2, 2), walls])
        a = segs[:, 0, 0] + 1j * segs[:, 0, 1]
        b = segs[:, 1, 0] + 1j * segs[:, 1, 1]
        tangent = (b - a) / np.abs(b - a)
        normal = -1j * tangent
        self.conj_normal = np.conj(normal)
        self.offset = (a * self.conj_normal).real  # n . a
        ua, ub = (a * self.conj_normal).imag, (b * self.conj_normal).imag
        self.mid = 0.5 * (ua + ub)
        self.half = 0.5 * np.abs(ub - ua)
        self.n_edges = len(segs)
        self.n_obstacle_edges = len(segs) - 4

    def prelude(self, z: NDArray[np.complex128]) -> tuple[NDArray, NDArray]:
        """Line offsets and centred tangent coordinates of points ``z`` ``(m,)``.

        Returns:
            ``(dl, du)``, each ``(e, m)``: ``c_e - n_e . z`` and ``(i n_e) . z - um_e``.
        """
        w = self.conj_normal[:, None] * z
        return self.offset[:, None] - w.real, w.imag - self.mid[:, None]

    def clearance(self, dl: NDArray, du: NDArray) -> tuple[NDArray, NDArray]:
        """Clearances [m] of the points: to the obstacle edges, and to the walls.

        Returns:
            ``(obstacles, walls)``, each ``(m,)``. ``obstacles`` is the distance to
            the nearest obstacle edge (unsigned; ``inf`` without obstacles);
            ``walls`` the *signed* distance to the nearest wall line, negative
            outside the workspace (the walls run counter-clockwise, so their
            line offsets are the inside distances).
        """
        k = self.n_obstacle_edges
        walls = dl[k:].min(axis=0)
        if k == 0:
            return np.full(dl.shape[1], np.inf), walls
        d = np.hypot(dl[:k], np.maximum(np.abs(du[:k]) - self.half[:k, None], 0.0))
        return d.min(axis=0), walls

    def ray_ranges(
        self,
        dirs: NDArray[np.complex128],
        dl: NDArray,
        du: NDArray,
        cap: float,
        dense_limit: int = DENSE_LIMIT,
    ) -> NDArray[np.float64]:
        """Distance along each ray to the first edge or wall, capped at ``cap``.

        Args:
            dirs: ``(m, L)`` unit ray directions.
            dl, du: the points' :meth:`prelude`.
            cap: range cap [m].
            dense_limit: above this many (edge, point) pairs only the edges within
                range are gathered (the same ranges, less memory).

        Returns:
            ``(m, L)`` ranges in ``[0, cap]``.
        """
        if dl.shape[0] * dl.shape[1] <= dense_limit:
            q = self.conj_normal[:, None, None] * dirs  # (e, m, L): n . d + i (i n) . d
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                t = dl[:, :, None] / q.real
                u = du[:, :, None] + t * q.imag
            hit = (t >= 0.0) & (np.abs(u) <= self.half[:, None, None])
            out = np.where(hit, t, np.inf).min(axis=0)
            return np.minimum(out, cap, out=out)
        # Many robots: only (robot, edge) pairs within range.
        near = np.hypot(dl, np.maximum(np.abs(du) - self.half[:, None], 0.0)) <= cap
        mi, ei = np.nonzero(near.T)
        out = np.full(dirs.shape, cap)
        if len(mi) == 0:
            return out
        q = self.conj_normal[ei, None] * dirs[mi]  # (p, L)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            t = dl[ei, mi][:, None] / q.real
            u = du[ei, mi][:, None] + t * q.imag
        hit = (t >= 0.0) & (np.abs(u) <= self.half[ei, None])
        reduce_rows_min(out, mi, np.where(hit, t, np.inf))
        return out


def disk_ray_ranges(
    out: NDArray,
    z_rows: NDArray[np.complex128],
    dirs: NDArray[np.complex128],
    mi: NDArray[np.intp],
    zj: NDArray[np.complex128],
    rj: NDArray,
) -> None:
    """Lower ``out[mi]`` ``(m, L)`` to the ray distances of disks ``zj`` (radii ``rj``).

    A ray that starts inside a disk reads 0. ``mi`` must be sorted.
    """
    q = (zj - z_rows[mi])[:, None] * np.conj(dirs[mi])  # disk centre in the ray frame
    proj, perp = q.real, q.imag
    disc = (rj * rj)[:, None] - perp * perp
    root = np.sqrt(np.maximum(disc, 0.0))
    hit = (disc > 0.0) & (proj + root > 0.0)
    reduce_rows_min(out, mi, np.where(hit, np.maximum(proj - root, 0.0), np.inf))


def reduce_rows_min(out: NDArray, rows: NDArray[np.intp], values: NDArray) -> None:
    """``out[r] = min(out[r], min(values[rows == r]))`` row-wise; ``rows`` sorted."""
    if len(rows) <= 32:  # few entries: one unbuffered ufunc call is cheapest
        np.minimum.at(out, rows, values)
        return
    first = np.empty(len(rows), dtype=bool)
    first[0] = True
    np.not_equal(rows[1:], rows[:-1], out=first[1:])
    starts = np.flatnonzero(first)
    red = np.minimum.reduceat(values, starts, axis=0)
    at = rows[starts]
    out[at] = np.minimum(out[at], red)


class Neighbours:
    """Robots within the sensing radius of each robot, nearest first.

    Built from the ``(m, n)`` centre distances of the sensing robots to every
    robot (``inf`` for a robot to itself): a robot counts when its centre
    distance is ``<= radius``, parked ones included; ties keep index order.

    Attributes:
        starts: ``(m + 1,)``; row ``a``'s neighbours are ``cols[starts[a]:starts[a + 1]]``.
        cols: neighbour indices, grouped by row, nearest first.
        owner: row (``0 .. m-1``) of each entry.
        rank: position of each entry within its row.
    """

    def __init__(self, dist_rows: NDArray, radius: float) -> None:
        owner, cols = np.nonzero(dist_rows <= radius)
        m = dist_rows.shape[0]
        if len(owner) > 1:
            order = np.lexsort((dist_rows[owner, cols], owner))
            owner, cols = owner[order], cols[order]
        starts = np.zeros(m + 1, dtype=np.intp)
        np.cumsum(np.bincount(owner, minlength=m), out=starts[1:])
        self.owner, self.cols, self.starts = owner, cols, starts
        self.rank = np.arange(len(owner)) - starts[owner]


class Goals:
    """The robots' goal regions: distances, membership, target points.

    Boxes are handled in closed form; polygon goals through shapely's
    vectorised functions. A robot is in its (closed) goal iff the distance is 0.

    Args:
        robots: the scenario's robots.

    Attributes:
        target: ``(n,)`` complex, a point in each goal [m]: the box centre, or the
            polygon's centroid (its representative point if the centroid lies
            outside a concave goal).
    """

    def __init__(self, robots: Sequence[RobotSpec]) -> None:
        n = len(robots)
        box = np.array([r.goal.kind == "box" for r in robots], dtype=bool)
        bounds = np.array([r.goal.bounds for r in robots], dtype=np.float64).reshape(n, 4)
        self.xlo, self.xhi, self.ylo, self.yhi = (bounds[:, k].copy() for k in range(4))
        self.lo = np.stack([self.xlo, self.ylo], axis=1)  # (n, 2)
        self.hi = np.stack([self.xhi, self.yhi], axis=1)
        self.poly_idx = np.flatnonzero(~box)
        self.polys = np.array([robots[i].goal.polygon for i in self.poly_idx], dtype=object)
        target = []
        for r in robots:
            poly = r.goal.polygon
            c = poly.centroid
            if not poly.covers(c):
                c = poly.representative_point()
            target.append(complex(c.x, c.y))
        self.target = np.array(target, dtype=np.complex128)

    def distance(self, z: NDArray[np.complex128], idx: NDArray[np.intp] | None = None) -> NDArray:
        """Distance [m] from positions ``z`` to the goal regions of robots ``idx`` (all if None)."""
        x, y = z.real, z.imag
        if idx is None:
            xlo, xhi, ylo, yhi = self.xlo, self.xhi, self.ylo, self.yhi
        else:
            xlo, xhi, ylo, yhi = self.xlo[idx], self.xhi[idx], self.ylo[idx], self.yhi[idx]
        d = np.hypot(
            x - np.minimum(np.maximum(x, xlo), xhi), y - np.minimum(np.maximum(y, ylo), yhi)
        )
        if len(self.poly_idx):
            rows = np.arange(len(self.xlo)) if idx is None else idx
            k = np.flatnonzero(np.isin(rows, self.poly_idx))
            if len(k):
                polys = self.polys[np.searchsorted(self.poly_idx, rows[k])]
                d[k] = shapely.distance(polys, shapely.points(x[k], y[k]))
        return d


__all__ = [
    "Goals",
    "Neighbours",
    "StaticScene",
    "disk_ray_ranges",
    "reduce_rows_min",
]

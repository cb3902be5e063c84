"""The refined controller ``C(x) = C_a(F(x))`` of a value function.

Only the value function is stored. At run time the quantisation map ``F``
takes a concrete state to the cell that contains it (its nearest grid point;
the cell radius ``eta/2`` is within the precision of Lemma 2), and ``C_a``
picks, among the inputs allowed there, one whose post has the smallest
worst-case value. Ties are broken by the smallest mean value over the post
(the post that lies deepest inside the lower levels), then by the largest
forward speed, then by the smallest turn rate, then by input index, so the
choice is deterministic (:mod:`controllers.abstraction.choice` says why the
mean and not the sum). The chosen input of each visited cell is cached.

Soundness: the post of a cell contains the flow of every state of the cell
(growth bound), and the chosen post's worst value is ``V(cell) - 1``, so from
any state of a winning cell the value drops by at least one per step.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controllers.abstraction.posts import UnicyclePosts
from controllers.errors import NotWinningError

_BIG = np.int32(2**30)

# Relative gather tables of (posts, orientation): every stage controller of a plan is
# a window of the common grid on the same posts, so they share these instead of each
# building its own; each controller only applies its strides (``_offsets``).
_OFFSETS: dict[tuple, tuple[NDArray[np.int64], tuple]] = {}


_EXTENTS: dict[int, tuple[weakref.ref, tuple[int, tuple[int, int, int]]]] = {}
"""Extents by ``id(posts.lo)``, with a weak reference to ``lo`` that tells a live entry
from one whose id was reused: the table must not keep posts alive (a controller loaded
from disk has posts of its own, and a strong reference here held every one of them)."""


def _post_extent(posts: UnicyclePosts) -> tuple[int, tuple[int, int, int]]:
    """``(pad, (m_x, m_y, m_t))``: the padding the gathers need (the largest x/y offset
    plus one) and the most cells a post spans per dimension; per posts object, since
    every stage controller of a plan shares its robot's posts."""
    key = id(posts.lo)
    hit = _EXTENTS.get(key)
    if hit is not None and hit[0]() is posts.lo:
        return hit[1]
    lo, hi = posts.lo, posts.hi
    pad = int(max(np.abs(lo[..., :2]).max(), np.abs(hi[..., :2]).max())) + 1
    m = tuple(int(e) + 1 for e in (hi - lo).max(axis=(0, 1)))
    if len(_EXTENTS) > 4096:
        _EXTENTS.clear()
    _EXTENTS[key] = (weakref.ref(posts.lo), (pad, m))
    return pad, m


@dataclass(eq=False)
class StaticController:
    """A reach-avoid controller on a uniform grid.

    Attributes:
        posts: the abstraction (grid, inputs, offset boxes).
        value_tyx: ``(n_theta, n_y, n_x)`` int32 value function, -1 where losing.
        meta: free-form description (what produced it; saved with the file).
    """

    posts: UnicyclePosts
    value_tyx: NDArray[np.int32]
    meta: dict = field(default_factory=dict)
    _cache: dict[int, int] = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self) -> None:
        nx, ny, nt = self.posts.grid.shape
        if self.value_tyx.shape != (nt, ny, nx):
            raise ValueError(
                f"StaticController: value_tyx must have shape {(nt, ny, nx)}, "
                f"got {self.value_tyx.shape}"
            )
        self.value_tyx = np.ascontiguousarray(self.value_tyx, dtype=np.int32)
        self._pad, self._m = _post_extent(self.posts)
        self._padded: NDArray[np.int32] | None = None  # built on the first control query
        self._flat: dict[int, tuple[NDArray[np.int32], NDArray[np.bool_]]] = {}
        g = self.posts.grid
        self._first = tuple(float(v) for v in g.first)
        self._step = tuple(float(v) for v in g.step)
        self._shape = g.shape
        self._periodic = bool(g.periodic[2])
        self._all_allowed = np.ones(len(self.posts.u), dtype=bool)

    def held_bytes(self) -> int:
        """Bytes this controller holds, an upper bound for the caches' budgets.

        Its values, their padded copy (built on first use: counted whether built or
        not) and its posts' tables (``(n_theta, n_u, 3)`` int64 ``lo`` and ``hi``, often
        larger than a local controller's values; posts shared with other controllers
        are counted for each).
        """
        nt, ny, nx = self.value_tyx.shape
        pad = self._pad
        padded = nt * (ny + 2 * pad) * (nx + 2 * pad) * 4  # int32
        p = self.posts
        posts = sum(int(a.nbytes) for a in (p.lo, p.hi, p.theta_ok, p.u, p.center, p.radius))
        return int(self.value_tyx.nbytes) + padded + posts

    @property
    def _vpad(self) -> NDArray[np.int32]:
        """``(n_theta, n_y + 2 pad, n_x + 2 pad)`` the values, losing cells and the border
        set to a large number: what the input choice gathers from. Built on first use, as
        most controllers of an offline stage are never queried before they are needed
        (and some never: a route's stages are chained through their values alone)."""
        if self._padded is None:
            pad = self._pad
            vinf = np.where(self.value_tyx < 0, _BIG, self.value_tyx).astype(np.int32)
            self._padded = np.pad(vinf, ((0, 0), (pad, pad), (pad, pad)), constant_values=_BIG)
        return self._padded

    @property
    def _vflat(self) -> NDArray[np.int32]:
        """:attr:`_vpad` flattened (a view)."""
        return self._vpad.ravel()

    # -- views --------------------------------------------------------------------------

    @property
    def grid(self):
        """The state grid."""
        return self.posts.grid

    @property
    def value(self) -> NDArray[np.int32]:
        """``(n_x, n_y, n_theta)`` value function indexed ``[x, y, theta]``, -1 where losing."""
        return self.value_tyx.transpose(2, 1, 0)

    @property
    def winning(self) -> NDArray[np.bool_]:
        """``(n_x, n_y, n_theta)`` the winning domain."""
        return self.value >= 0

    def cell(self, x: ArrayLike) -> tuple[int, int, int] | None:
        """``F(x)``: the index ``(i, j, k)`` of the cell containing state ``x``, or None outside.

        Scalar arithmetic (this is on the per-step path of every robot); the same
        rounding as :meth:`UniformGrid.index`.
        """
        f0, f1, f2 = self._first
        s0, s1, s2 = self._step
        i = math.floor((float(x[0]) - f0) / s0 + 0.5)
        j = math.floor((float(x[1]) - f1) / s1 + 0.5)
        k = math.floor((float(x[2]) - f2) / s2 + 0.5)
        nx, ny, nt = self._shape
        if self._periodic:
            k %= nt
        if 0 <= i < nx and 0 <= j < ny and 0 <= k < nt:
            return i, j, k
        return None

    def value_at(self, x: ArrayLike) -> int:
        """The value of the cell containing ``x`` (-1 if losing or outside the grid)."""
        idx = self.cell(x)
        if idx is None:
            return -1
        return int(self.value_tyx[idx[2], idx[1], idx[0]])

    def values_at(self, states: ArrayLike) -> NDArray[np.int32]:
        """Vectorised :meth:`value_at` for states ``(n, 3)``; returns ``(n,)``."""
        idx = self.grid.index(np.asarray(states, dtype=np.float64)[..., :3])
        inside = self.grid.contains_index(idx)
        safe = np.where(inside[..., None], idx, 0)
        vals = self.value_tyx[safe[..., 2], safe[..., 1], safe[..., 0]]
        return np.where(inside, vals, -1).astype(np.int32)

    def in_domain(self, x: ArrayLike) -> bool:
        """Whether ``x`` lies in the winning domain."""
        return self.value_at(x) >= 0

    # -- control ------------------------------------------------------------------------

    def _offsets(self, k: int) -> tuple[NDArray[np.int32], NDArray[np.bool_]]:
        """Flat offsets ``(U, M)`` of orientation ``k``'s posts into this controller's
        padded values, and a mask that counts every cell once (offsets are padded by
        repetition)."""
        cached = self._flat.get(k)
        if cached is not None:
            return cached
        t, y, x, once, _ = self._relative(k)
        _, nyp, nxp = self._vpad.shape
        flat = ((t * nyp + y) * nxp + x).astype(np.int32)
        self._flat[k] = (flat, once)
        return flat, once

    def _relative(
        self, k: int
    ) -> tuple[NDArray, NDArray, NDArray, NDArray[np.bool_], NDArray[np.int64]]:
        """Per-input ``(t, y, x)`` cell offsets ``(U, M)`` of orientation ``k``'s posts
        (t absolute), the mask ``once`` ``(U, M)`` that counts each post cell once and
        the cells per post ``(U,)``, shared by every controller on the same posts
        (windows of the common grid differ only in their strides)."""
        key = (id(self.posts.lo), k, self._periodic)
        hit = _OFFSETS.get(key)
        if hit is not None and hit[0] is self.posts.lo:
            return hit[1]
        lo, hi = self.posts.lo[k], self.posts.hi[k]  # (U, 3)
        mx, my, mt = self._m
        ax, ay, at = np.arange(mx), np.arange(my), np.arange(mt)
        xs = np.minimum(lo[:, 0:1] + ax, hi[:, 0:1])  # (U, mx) relative
        ys = np.minimum(lo[:, 1:2] + ay, hi[:, 1:2])
        ts = np.minimum(lo[:, 2:3] + at, hi[:, 2:3])
        nt = self.grid.shape[2]
        if self._periodic:
            ts = (k + ts) % nt
        ts = np.clip(ts, 0, nt - 1)
        u = len(lo)
        shape = (u, mt, my, mx)
        t = np.broadcast_to(ts[:, :, None, None], shape).reshape(u, -1).astype(np.int32)
        y = np.broadcast_to(ys[:, None, :, None], shape).reshape(u, -1).astype(np.int32)
        x = np.broadcast_to(xs[:, None, None, :], shape).reshape(u, -1).astype(np.int32)
        once = (
            (at[None, :, None, None] <= (hi[:, 2] - lo[:, 2])[:, None, None, None])
            & (ay[None, None, :, None] <= (hi[:, 1] - lo[:, 1])[:, None, None, None])
            & (ax[None, None, None, :] <= (hi[:, 0] - lo[:, 0])[:, None, None, None])
        ).reshape(u, -1)
        count = once.sum(axis=1, dtype=np.int64)
        if len(_OFFSETS) > 4096:
            _OFFSETS.clear()
        _OFFSETS[key] = (self.posts.lo, (t, y, x, once, count))  # lo keeps its id unique
        return t, y, x, once, count

    def post_values(self, idx: ArrayLike) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """Worst and summed value over the post of cell ``idx`` for every input.

        Returns:
            ``(worst, total)``, each ``(n_u,)``; ``worst >= 2**30`` marks inputs
            that are not allowed or whose post meets a losing cell.
        """
        vals, k = self._post_gather(idx)
        worst = vals.max(axis=1).astype(np.int64)
        _, once = self._offsets(k)
        total = np.where(once, vals, 0).sum(axis=1, dtype=np.int64)
        if not self._periodic:
            worst[~self.posts.theta_ok[k]] = int(_BIG)
        return worst, total

    def input_order(self, idx: ArrayLike, pool: ArrayLike | None = None) -> NDArray[np.int64]:
        """The inputs of ``pool`` (indices into ``posts.u``; default all) in the order of
        the input choice at cell ``idx``: least worst post value, then least mean post
        value, then largest ``|v|``, then least ``|omega|``, then index (numpy, full
        posts; what :meth:`input_index` computes compiled, for the first allowed input
        of value ``V - 1``).

        The mean is ``total / cells`` in float64: two different means of posts of at most
        a few thousand cells and values below ``2**30`` differ by far more than a rounding,
        and equal ones round alike, so the order is the exact one.
        """
        worst, total = self.post_values(idx)
        _, _, _, _, count = self._relative(int(idx[2]))
        pool = np.arange(len(worst)) if pool is None else np.asarray(pool, dtype=np.int64)
        u = self.posts.u[pool]
        mean = total[pool] / count[pool]
        keys = (pool, np.abs(u[:, 1]), -np.abs(u[:, 0]), mean, worst[pool])
        return pool[np.lexsort(keys)]

    def _post_gather(self, idx: ArrayLike) -> tuple[NDArray[np.int32], int]:
        """Values ``(U, M)`` over every input's post of cell ``idx`` (padded by repetition)."""
        i, j, k = (int(v) for v in idx)
        flat, _ = self._offsets(k)
        nxp = self._vpad.shape[2]
        base = (j + self._pad) * nxp + (i + self._pad)  # theta is inside the offsets
        return self._vflat[base + flat], k

    def input_index(self, idx: ArrayLike) -> int | None:
        """Index (into ``posts.u``) of the input chosen at cell ``idx``, None if losing."""
        i, j, k = (int(v) for v in idx)
        nx, ny, _ = self.grid.shape
        flat = (k * ny + j) * nx + i
        hit = self._cache.get(flat)
        if hit is not None:
            return hit
        v = int(self.value_tyx[k, j, i])
        if v < 0:
            return None
        if v == 0:
            choice = -1  # target reached: no input needed
        else:
            from controllers.abstraction.choice import choose_input  # numba: load when used

            t, y, x, once, count = self._relative(k)  # shared by the controllers on these posts
            _, nyp, nxp = self._vpad.shape
            base = (j + self._pad) * nxp + (i + self._pad)
            allowed = self._all_allowed if self._periodic else self.posts.theta_ok[k]
            u = self.posts.u
            choice, _ = choose_input(
                self._vflat, base, t, y, x, nyp, nxp, once, count, u, allowed, v - 1
            )
            if choice < 0:  # pragma: no cover - would mean an unsound value
                raise RuntimeError(f"StaticController: no input realises V={v} at cell {idx}")
        self._cache[flat] = choice
        return choice

    def peek_control(self, x: ArrayLike) -> NDArray[np.float64] | None:
        """The input ``(v, omega)`` for state ``x``, or None outside the winning domain.

        In a target cell (value 0) the controller's job is done; it returns the
        zero-speed input ``(0, 0)`` if that is an input, else the input of
        smallest speed.
        """
        idx = self.cell(x)
        if idx is None:
            return None
        choice = self.input_index(idx)
        if choice is None:
            return None
        if choice < 0:
            return self._rest_input().copy()
        return self.posts.u[choice].copy()

    def get_control(self, x: ArrayLike) -> NDArray[np.float64]:
        """The input ``(v, omega)`` for state ``x``.

        Raises:
            NotWinningError: ``x`` lies outside the winning domain (or the grid).
        """
        u = self.peek_control(x)
        if u is None:
            raise NotWinningError(
                f"StaticController.get_control: state {np.asarray(x).tolist()} is outside "
                f"the winning domain (value {self.value_at(x)})"
            )
        return u

    def _rest_input(self) -> NDArray[np.float64]:
        u = self.posts.u
        return u[np.argmin(np.abs(u[:, 0]) * 1e3 + np.abs(u[:, 1]))]

    @property
    def n_winning(self) -> int:
        """Number of cells in the winning domain."""
        return int((self.value_tyx >= 0).sum())

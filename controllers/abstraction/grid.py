"""Uniform grids over the state space (x, y, theta) and the input space (v, omega).

Grid points lie at integer multiples of ``eta`` inside ``[lower, upper]``, as
SCOTS places them: dimension ``d`` has points ``first_d + i eta_d`` for
``i = 0 .. n_d - 1`` with ``first_d = ceil(lower_d / eta_d) eta_d``. A grid
point is the centre of a cell of width ``eta`` in every dimension.

A *periodic* dimension (theta in the controllers) wraps: its interval
``[lower, upper)`` must be one period, the number of cells is
``n = ceil((upper - lower) / eta)`` and the step is shrunk to
``(upper - lower) / n`` so that the cells tile the circle exactly (a finer step
than asked, never a coarser one). Points are then multiples of that step.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

_SNAP = 1e-9  # relative slack when deciding whether a bound is itself a grid point
MAX_POINTS_PER_DIM = 1e12  # a size check, far above any memory (sizes stay exact integers)


def _points(lower: float, upper: float, eta: float) -> tuple[float, int]:
    k0 = math.ceil(lower / eta - _SNAP)
    k1 = math.floor(upper / eta + _SNAP)
    return k0 * eta, k1 - k0 + 1


def quantise(x: ArrayLike, first: ArrayLike, step: ArrayLike) -> NDArray[np.int64]:
    """Cell indices of coordinates: the nearest grid point ``first + i step``.

    Args:
        x: ``(..., d)`` coordinates (or any shape broadcasting with ``first``).
        first: ``(d,)`` the first grid point per dimension.
        step: ``(d,)`` the grid step per dimension.

    Returns:
        ``(..., d)`` int64 indices (not wrapped, not clipped to the grid).
    """
    return np.floor((np.asarray(x) - first) / step + 0.5).astype(np.int64)


def quantise_one(x: float, first: float, step: float) -> int:
    """:func:`quantise` of one coordinate, in scalar arithmetic."""
    return math.floor((x - first) / step + 0.5)


@dataclass(frozen=True)
class UniformGrid:
    """A uniform grid over a box; the abstraction's state or input set.

    Attributes:
        lower: ``(d,)`` lower bounds.
        upper: ``(d,)`` upper bounds.
        eta: ``(d,)`` requested steps (for periodic dimensions see :attr:`step`).
        periodic: ``(d,)`` which dimensions wrap.
    """

    lower: tuple[float, ...]
    upper: tuple[float, ...]
    eta: tuple[float, ...]
    periodic: tuple[bool, ...] = ()
    first: NDArray[np.float64] = field(init=False, repr=False, compare=False)
    step: NDArray[np.float64] = field(init=False, repr=False, compare=False)
    shape: tuple[int, ...] = field(init=False, compare=False)

    def __post_init__(self) -> None:
        name = type(self).__name__
        d = len(self.lower)
        periodic = tuple(self.periodic) if self.periodic else (False,) * d
        if not (len(self.upper) == len(self.eta) == len(periodic) == d) or d == 0:
            raise ValueError(
                f"{name}: lower, upper, eta and periodic must have one entry per dimension, "
                f"got {len(self.lower)}, {len(self.upper)}, {len(self.eta)}, {len(periodic)}"
            )
        lower = np.asarray(self.lower, dtype=np.float64)
        upper = np.asarray(self.upper, dtype=np.float64)
        eta = np.asarray(self.eta, dtype=np.float64)
        for label, arr in (("lower", lower), ("upper", upper), ("eta", eta)):
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"{name}: {label} must be finite, got {arr}")
        if not np.all(eta > 0):
            raise ValueError(f"{name}: eta must be positive, got {eta}")
        if not np.all(lower < upper):
            raise ValueError(f"{name}: need lower < upper, got lower {lower}, upper {upper}")
        if not np.all((upper - lower) / eta < MAX_POINTS_PER_DIM):
            raise ValueError(
                f"{name}: eta {eta} gives more than {MAX_POINTS_PER_DIM:.0e} points in a "
                f"dimension of [{lower}, {upper}]"
            )
        first = np.empty(d)
        step = eta.copy()
        shape = []
        for i in range(d):
            if periodic[i]:
                n = math.ceil((upper[i] - lower[i]) / eta[i] - _SNAP)
                step[i] = (upper[i] - lower[i]) / n
                first[i] = math.ceil(lower[i] / step[i] - _SNAP) * step[i]
            else:
                first[i], n = _points(lower[i], upper[i], eta[i])
                if n < 1:
                    raise ValueError(
                        f"{name}: no grid point in [{lower[i]}, {upper[i]}] with eta {eta[i]}"
                    )
            shape.append(int(n))
        object.__setattr__(self, "lower", tuple(float(x) for x in lower))
        object.__setattr__(self, "upper", tuple(float(x) for x in upper))
        object.__setattr__(self, "eta", tuple(float(x) for x in eta))
        object.__setattr__(self, "periodic", tuple(bool(p) for p in periodic))
        object.__setattr__(self, "first", first)
        object.__setattr__(self, "step", step)
        object.__setattr__(self, "shape", tuple(shape))

    @property
    def ndim(self) -> int:
        """Number of dimensions."""
        return len(self.shape)

    @property
    def size(self) -> int:
        """Number of grid points (cells)."""
        return math.prod(self.shape)  # exact (np.prod would wrap around at 2**63)

    @property
    def last(self) -> NDArray[np.float64]:
        """``(d,)`` the last grid point of each dimension."""
        return self.first + (np.asarray(self.shape) - 1) * self.step

    def axis(self, d: int) -> NDArray[np.float64]:
        """The grid points of dimension ``d``, ``(n_d,)``."""
        return self.first[d] + np.arange(self.shape[d]) * self.step[d]

    def points(self) -> NDArray[np.float64]:
        """All grid points, ``(size, d)``, in C order of :attr:`shape`."""
        mesh = np.meshgrid(*(self.axis(d) for d in range(self.ndim)), indexing="ij")
        return np.stack([m.ravel() for m in mesh], axis=1)

    def index(self, x: ArrayLike) -> NDArray[np.int64]:
        """Index of the cell containing ``x`` (nearest grid point), ``(..., d)``.

        Periodic dimensions are wrapped. Indices outside ``[0, n_d)`` mean the
        point is outside the grid (see :meth:`contains_index`).
        """
        x = np.asarray(x, dtype=np.float64)
        idx = quantise(x, self.first, self.step)
        for d in range(self.ndim):
            if self.periodic[d]:
                idx[..., d] %= self.shape[d]
        return idx

    def contains_index(self, idx: ArrayLike) -> NDArray[np.bool_]:
        """Whether indices ``(..., d)`` lie inside the grid."""
        idx = np.asarray(idx)
        return np.all((idx >= 0) & (idx < np.asarray(self.shape)), axis=-1)

    def center(self, idx: ArrayLike) -> NDArray[np.float64]:
        """Grid points (cell centres) of indices ``(..., d)``."""
        return self.first + np.asarray(idx, dtype=np.float64) * self.step

    def to_dict(self) -> dict:
        """JSON-able description (for file headers and hashes)."""
        return {
            "lower": list(self.lower),
            "upper": list(self.upper),
            "eta": list(self.eta),
            "periodic": list(self.periodic),
        }


def state_grid(
    lower: Sequence[float],
    upper: Sequence[float],
    eta: Sequence[float],
    periodic_theta: bool = True,
) -> UniformGrid:
    """The (x, y, theta) grid; theta periodic unless asked otherwise (the SCOTS mode)."""
    return UniformGrid(tuple(lower), tuple(upper), tuple(eta), (False, False, periodic_theta))


def input_grid(lower: Sequence[float], upper: Sequence[float], eta: Sequence[float]) -> UniformGrid:
    """The (v, omega) input grid."""
    return UniformGrid(tuple(lower), tuple(upper), tuple(eta), (False, False))


def window_over(
    grid: UniformGrid, bounds: tuple[float, float, float, float]
) -> tuple[UniformGrid, tuple[int, int]]:
    """The window of an (x, y, theta) ``grid`` over a box, and the index of its first cell.

    Args:
        grid: the common grid.
        bounds: ``(xmin, ymin, xmax, ymax)`` [m], e.g. a cell's ``polygon.bounds``.

    Returns:
        ``(window, (i0, j0))``: the grid of the cells of ``grid`` whose centres cover
        the box (clipped to ``grid``), every orientation, and the (x, y) index of its
        first cell in ``grid``.
    """
    xmin, ymin, xmax, ymax = bounds
    nx, ny, _ = grid.shape
    i0 = max(0, math.floor((xmin - grid.first[0]) / grid.step[0]))
    i1 = min(nx - 1, math.ceil((xmax - grid.first[0]) / grid.step[0]))
    j0 = max(0, math.floor((ymin - grid.first[1]) / grid.step[1]))
    j1 = min(ny - 1, math.ceil((ymax - grid.first[1]) / grid.step[1]))
    lower = (grid.first[0] + i0 * grid.step[0], grid.first[1] + j0 * grid.step[1], grid.lower[2])
    upper = (grid.first[0] + i1 * grid.step[0], grid.first[1] + j1 * grid.step[1], grid.upper[2])
    window = UniformGrid(lower, upper, tuple(grid.eta), grid.periodic)
    if window.shape != (i1 - i0 + 1, j1 - j0 + 1, grid.shape[2]):  # pragma: no cover - guard
        raise RuntimeError(f"window_over: window over {bounds} misaligned: {window.shape}")
    return window, (i0, j0)

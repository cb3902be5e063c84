"""Posts of the unicycle abstraction: one flow per (orientation cell, input).

The unicycle's flow from a cell does not depend on the cell's position, only
on its orientation, so the post of cell ``(i, j, k)`` under input ``u`` is the
box of cells ``[i + lo_x, i + hi_x] x [j + lo_y, j + hi_y] x [lo_t, hi_t]``
whose offsets depend only on ``(k, u)``. This module computes those offset
boxes once, with the exact flow and the sound growth bound of the unicycle;
nothing per cell is ever stored.

Growth bound (the rule of ``tests/data/reference/README.md``): with the cell radius
``r0 = eta / 2 + eta 1e-10``, the attainable set of a cell under ``u`` over one
step ``tau`` lies in the box centred at ``flow(centre, u)`` with radius::

    r_x = r0_x + r0_th |v| tau,  r_y = r0_y + r0_th |v| tau,  r_th = r0_th

(the Jacobian bound of the unicycle has ``|v|`` in its (x, th) and (y, th)
entries and squares to zero), widened by ``z = eta 1e-10`` on each side.
It is sound because ``|d x(tau) / d theta_0| = |v/w (cos(th0 + w tau) - cos th0)|
<= |v| tau``. A successor index box is ``floor((left - first + eta/2) / eta)``
to ``floor((right - first + eta/2) / eta)``; if the box leaves the grid in any
dimension the input is not allowed at that cell (for x and y this depends on
the cell and is enforced by the solver; for a non-periodic theta it depends
only on ``k`` and is recorded in :attr:`UnicyclePosts.theta_ok`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from controllers.abstraction.grid import UniformGrid

MARGIN = 1e-10  # relative widening of cell radii and post boxes (as SCOTS does)


@dataclass(frozen=True)
class UnicyclePosts:
    """Offset boxes of every (orientation cell, input) pair.

    Attributes:
        grid: the (x, y, theta) state grid.
        inputs: the (v, omega) input grid.
        tau: sampling time [s].
        growth: factor on the growth term ``r0_th |v| tau`` (1 is the sound
            bound; anything smaller is unsound and exists only so that tests
            can show that the soundness checks catch it).
        lo: ``(n_theta, n_u, 3)`` int64 lower offsets in x and y (relative to
            the cell's index) and theta (absolute index, or relative offset
            for a periodic theta).
        hi: ``(n_theta, n_u, 3)`` int64 upper offsets, same convention.
        theta_ok: ``(n_theta, n_u)`` bool; False where the theta range of the
            post leaves a non-periodic grid (the input is then never allowed).
        u: ``(n_u, 2)`` the input values ``(v, omega)``.
        center: ``(n_theta, n_u, 3)`` displacement of the flow of the cell centre.
        radius: ``(n_u, 3)`` post radius (growth bound, without ``z``).
    """

    grid: UniformGrid
    inputs: UniformGrid
    tau: float
    growth: float
    lo: NDArray[np.int64]
    hi: NDArray[np.int64]
    theta_ok: NDArray[np.bool_]
    u: NDArray[np.float64]
    center: NDArray[np.float64]
    radius: NDArray[np.float64]
    exact_rest: bool = False

    @property
    def n_inputs(self) -> int:
        """Number of inputs."""
        return int(self.u.shape[0])

    @property
    def max_extent(self) -> NDArray[np.int64]:
        """``(3,)`` largest number of cells a post spans per dimension."""
        return (self.hi - self.lo + 1).max(axis=(0, 1))

    def to_dict(self) -> dict:
        """JSON-able description (for file headers and hashes)."""
        return {
            "grid": self.grid.to_dict(),
            "inputs": self.inputs.to_dict(),
            "tau": self.tau,
            "growth": self.growth,
            "exact_rest": self.exact_rest,
            "model": "unicycle",
        }


def unicycle_posts(
    grid: UniformGrid,
    inputs: UniformGrid,
    tau: float,
    growth: float = 1.0,
    exact_rest: bool = False,
) -> UnicyclePosts:
    """Compute the offset boxes of the unicycle's posts on ``grid`` under ``inputs``.

    Args:
        grid: 3-D state grid (x, y, theta); x and y must not be periodic.
        inputs: 2-D input grid (v, omega).
        tau: sampling time [s], positive.
        growth: growth-bound factor; keep 1.0 (see :class:`UnicyclePosts`).
        exact_rest: use the exact post for inputs with ``v = 0`` (the controllers'
            mode; off in the SCOTS-compatible mode). With ``v = 0`` the position
            does not move at all (the flow gives exactly 0 in floating point), so
            the x and y offsets are 0 instead of the growth bound's -1..1, and the
            orientation cell ``[th_k - eta/2, th_k + eta/2)`` shifted by ``w tau``
            meets cells ``floor(a) .. ceil(a)`` with ``a = w tau / eta`` (widened
            by one cell when ``a`` is within 1e-6 of an integer but not 0). It
            lets a robot turn in place next to an avoided cell, which the
            growth-bound post (which touches all eight neighbours) never does.

    Returns:
        The posts; computing them costs ``n_theta * n_u`` flows.
    """
    if grid.ndim != 3 or inputs.ndim != 2:
        raise ValueError(
            f"unicycle_posts: need a 3-D state grid and a 2-D input grid, "
            f"got {grid.ndim}-D and {inputs.ndim}-D"
        )
    if grid.periodic[0] or grid.periodic[1]:
        raise ValueError(f"unicycle_posts: x and y cannot be periodic, got {grid.periodic}")
    if not (np.isfinite(tau) and tau > 0):
        raise ValueError(f"unicycle_posts: tau must be positive, got {tau}")
    # Inputs are rounded to 12 decimals so that e.g. 15 * 0.1 is exactly the bound 1.5
    # that the environment checks actions against.
    u = np.round(inputs.points(), 12)  # (n_u, 2)
    theta = grid.axis(2)  # (n_t,)
    eta = grid.step
    r0 = eta / 2.0 + eta * MARGIN
    z = eta * MARGIN
    v, w = u[:, 0], u[:, 1]
    # (imported here: a synthesis worker, which only unpickles posts, need not load zonoenv)
    from zonoenv.dynamics import displacement

    dx, dy, dth = displacement(theta[:, None], v[None, :], w[None, :], tau)  # (n_t, n_u)
    grow = growth * r0[2] * np.abs(v) * tau
    radius = np.stack([r0[0] + grow, r0[1] + grow, np.full_like(v, r0[2])], axis=1)  # (n_u, 3)
    lo = np.empty((len(theta), len(u), 3), dtype=np.int64)
    hi = np.empty_like(lo)
    # x and y: offsets relative to the cell's own index (the centre is at i * eta from first).
    for d, disp in ((0, dx), (1, dy)):
        lo[..., d] = np.floor((disp - radius[None, :, d] - z[d] + eta[d] / 2) / eta[d])
        hi[..., d] = np.floor((disp + radius[None, :, d] + z[d] + eta[d] / 2) / eta[d])
    nt = grid.shape[2]
    if grid.periodic[2]:
        lo[..., 2] = np.floor((dth - radius[None, :, 2] - z[2] + eta[2] / 2) / eta[2])
        hi[..., 2] = np.floor((dth + radius[None, :, 2] + z[2] + eta[2] / 2) / eta[2])
        theta_ok = (hi[..., 2] - lo[..., 2]) < nt
    else:
        th1 = theta[:, None] + dth
        left = th1 - radius[None, :, 2] - z[2]
        right = th1 + radius[None, :, 2] + z[2]
        first = grid.first[2]
        lo[..., 2] = np.floor((left - first + eta[2] / 2) / eta[2])
        hi[..., 2] = np.floor((right - first + eta[2] / 2) / eta[2])
        theta_ok = (left > first - eta[2] / 2) & (right < grid.last[2] + eta[2] / 2)
    if exact_rest:
        rest = np.abs(v) == 0.0  # (n_u,)
        lo[:, rest, 0:2] = 0
        hi[:, rest, 0:2] = 0
        a = w[rest] * tau / eta[2]
        near = np.abs(a - np.round(a)) < 1e-6
        zero = a == 0.0
        lo_t = np.where(near & ~zero, np.floor(a - 1e-6), np.floor(a))
        hi_t = np.where(near & ~zero, np.floor(a + 1e-6) + 1, np.ceil(a))
        if grid.periodic[2]:
            lo[:, rest, 2] = lo_t
            hi[:, rest, 2] = hi_t
        else:
            k = np.arange(len(theta))[:, None]
            lo[:, rest, 2] = k + lo_t
            hi[:, rest, 2] = k + hi_t
            theta_ok[:, rest] = (lo[:, rest, 2] >= 0) & (hi[:, rest, 2] <= nt - 1)
    center = np.stack([dx, dy, dth], axis=-1)
    return UnicyclePosts(
        grid=grid,
        inputs=inputs,
        tau=float(tau),
        growth=float(growth),
        lo=lo,
        hi=hi,
        theta_ok=theta_ok,
        u=u,
        center=center,
        radius=radius,
        exact_rest=bool(exact_rest),
    )

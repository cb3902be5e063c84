"""The CBF filter's QPs: ``min |W^(1/2) (u - u0)|^2  s.t.  A u >= c`` in two variables.

Every QP of the CBF filter has two variables ``(v, omega)``, a diagonal cost and a
few tens of half-plane constraints, one QP per robot per step.
:func:`solve_qp2` solves them with ``quadprog`` (Goldfarb-Idnani's dual active-set
method), one call per robot. :func:`solve_qp2_enumerate` is the exact method for two
variables: in ``z = W^(1/2) u`` the problem is the Euclidean projection of ``z0`` onto
a convex polygon, whose minimiser is ``z0`` itself, its projection onto one
constraint line, or the intersection of two; enumerating those ``1 + m + m (m - 1) / 2``
candidates for every QP of the batch at once in numpy, keeping the feasible ones and
taking the nearest, is exact and detects infeasibility exactly.

Which one the filter uses is measured, not argued: ``benchmarks/qp_solvers.py``
records the QPs the CBF filter solves on ``circle_swap``, ``random`` and ``packed``
at 10 and 20 robots and times both methods on the same inputs (the docs' benchmark
page has the figures). The enumeration's fixed cost (some forty numpy calls) and its
``m^3`` growth lose to quadprog's per-call cost wherever few robots are filtered at
once, which is most steps; it wins only when a whole crowd of 20 is constrained in
the same step. Over every recorded batch quadprog takes less CPU time, and the two
give the same feasibility on every batch and answers within ``1e-8``, so the filter
uses quadprog. The enumeration stays as the exact reference the tests check
quadprog against.
"""

from __future__ import annotations

import numpy as np
import quadprog
from numpy.typing import ArrayLike, NDArray

FEAS_TOL = 1e-9  # slack on a constraint (rows scaled to unit normals, so in units of z)
SHORT_ROW = 1e-3  # rows shorter than this reach quadprog scaled to unit normals


def _checked(
    target: ArrayLike, a: ArrayLike, c: ArrayLike, weight: ArrayLike, who: str
) -> tuple[NDArray[np.float64], ...]:
    """``(u0, a, c, w)`` as float arrays of shapes ``(b, 2)``, ``(b, m, 2)``, ``(b, m)``,
    ``(b, 2)``; ValueError naming ``who`` otherwise."""
    u0 = np.asarray(target, dtype=np.float64)
    a = np.asarray(a, dtype=np.float64)
    c = np.asarray(c, dtype=np.float64)
    if u0.ndim != 2 or u0.shape[1] != 2:
        raise ValueError(f"{who}: target must have shape (b, 2), got {u0.shape}")
    b = u0.shape[0]
    if a.ndim != 3 or a.shape[0] != b or a.shape[2] != 2:
        raise ValueError(f"{who}: a must have shape ({b}, m, 2), got {a.shape}")
    m = a.shape[1]
    if c.shape != (b, m):
        raise ValueError(f"{who}: c must have shape ({b}, {m}), got {c.shape}")
    w = np.broadcast_to(np.asarray(weight, dtype=np.float64), (b, 2))
    if not (np.all(np.isfinite(u0)) and np.all(np.isfinite(a)) and np.all(np.isfinite(c))):
        raise ValueError(f"{who}: target, a and c must be finite")
    if not (np.all(np.isfinite(w)) and np.all(w > 0)):
        raise ValueError(f"{who}: weight must be positive and finite, got {weight!r}")
    return u0, a, c, w


def solve_qp2(
    target: ArrayLike, a: ArrayLike, c: ArrayLike, weight: ArrayLike = (1.0, 1.0)
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Solve ``b`` independent QPs ``min sum_k w_k (u_k - u0_k)^2 s.t. a u >= c`` (quadprog).

    Args:
        target: ``(b, 2)`` the unconstrained minimisers ``u0``.
        a: ``(b, m, 2)`` constraint rows. A zero row with ``c <= 0`` is always met
            (use it to pad batches to one ``m``); a zero row with ``c > 0`` is never met.
        c: ``(b, m)`` right-hand sides.
        weight: ``(2,)`` or ``(b, 2)`` positive cost weights ``w``.

    Returns:
        ``(u, feasible)``: ``(b, 2)`` the minimisers (``u0`` where infeasible) and
        ``(b,)`` whether each QP has a feasible point.

    Raises:
        ValueError: for wrong shapes, non-finite values or non-positive weights.
    """
    u0, a, c, w = _checked(target, a, c, weight, "solve_qp2")
    b = len(u0)
    out = u0.copy()
    ok = np.ones(b, dtype=bool)
    rows_mask = np.any(a != 0.0, axis=2)  # (b, m); the others are met iff c <= 0
    ok &= ~np.any(~rows_mask & (c > 0.0), axis=1)
    # Short rows to unit normals (the same half-planes): quadprog's tolerances are
    # absolute, so it read 1e-7 u_0 >= 0 as inconsistent with u_0 <= 1. Rows of unit
    # size, as the CBF filter's are, are passed as they are.
    norm = np.hypot(a[..., 0], a[..., 1])
    short = rows_mask & (norm < SHORT_ROW)
    if short.any():
        scale = np.where(short, norm, 1.0)
        with np.errstate(over="ignore"):
            a, c = a / scale[..., None], c / scale
        ok &= ~np.any(c == np.inf, axis=1)  # a bound beyond every float: never met
        rows_mask &= c != -np.inf  # always met
        c = np.where(np.isfinite(c), c, 0.0)
    ct = np.ascontiguousarray(a.transpose(0, 2, 1))  # (b, 2, m): quadprog's C
    lin = w * u0  # quadprog minimises x G x / 2 - lin x, with G = diag(w)
    g = np.zeros((b, 2, 2))
    g[:, 0, 0], g[:, 1, 1] = w[:, 0], w[:, 1]
    for k in np.flatnonzero(ok).tolist():  # one call per QP (see the module docstring)
        keep = rows_mask[k]
        try:
            if keep.all():
                out[k] = quadprog.solve_qp(g[k], lin[k], ct[k], c[k], 0)[0]
            elif keep.any():
                out[k] = quadprog.solve_qp(g[k], lin[k], ct[k][:, keep], c[k][keep], 0)[0]
        except ValueError:  # "constraints are inconsistent, no solution"
            ok[k] = False
        if not np.all(np.isfinite(out[k])):  # a bound near the float limit overflowed
            ok[k], out[k] = False, u0[k]
    return out, ok


def solve_qp2_enumerate(
    target: ArrayLike, a: ArrayLike, c: ArrayLike, weight: ArrayLike = (1.0, 1.0)
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """:func:`solve_qp2` by exact enumeration, every QP of the batch at once (the reference).

    Args:
        target: ``(b, 2)`` the unconstrained minimisers ``u0``.
        a: ``(b, m, 2)`` constraint rows. A zero row with ``c <= 0`` is always met
            (use it to pad batches to one ``m``); a zero row with ``c > 0`` is never met.
        c: ``(b, m)`` right-hand sides.
        weight: ``(2,)`` or ``(b, 2)`` positive cost weights ``w``.

    Returns:
        ``(u, feasible)``: ``(b, 2)`` the minimisers (``u0`` where infeasible) and
        ``(b,)`` whether each QP has a feasible point.

    Raises:
        ValueError: for wrong shapes, non-finite values or non-positive weights.
    """
    u0, a, c, w = _checked(target, a, c, weight, "solve_qp2_enumerate")
    b = len(u0)
    if b == 0:
        return np.zeros((0, 2)), np.zeros(0, dtype=bool)
    trivial = np.all(a == 0.0, axis=2) & (c <= 0.0)  # (b, m) rows met by every u
    if trivial.any():
        keep = ~trivial.all(axis=0)
        a, c = a[:, keep], c[:, keep]
    root = np.sqrt(w)
    z0 = u0 * root
    az = a / root[:, None, :]  # rows in z: a u = (a / root) z
    norm = np.hypot(az[..., 0], az[..., 1])
    real = norm > 1e-12
    safe = np.where(real, norm, 1.0)
    n = az / safe[..., None]  # unit normals (zero rows stay zero)
    r = np.where(real, c / safe, c)

    gap = r - np.einsum("bmd,bd->bm", n, z0)  # (b, m): > 0 where z0 violates the row
    tol = FEAS_TOL * (1.0 + np.abs(r))
    # z0 meets every row: it is the minimiser (cost 0), as the enumeration would find
    free = np.all(gap <= tol, axis=1)
    z = z0.copy()
    feasible = np.ones(b, dtype=bool)
    hard = np.flatnonzero(~free)
    if len(hard):
        z[hard], feasible[hard] = _enumerate(z0[hard], n[hard], r[hard], gap[hard], real[hard])
    return z / root, feasible


def _enumerate(
    z0: NDArray[np.float64],
    n: NDArray[np.float64],
    r: NDArray[np.float64],
    gap: NDArray[np.float64],
    real: NDArray[np.bool_],
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """The nearest feasible candidate of each QP in z (``z0`` where none is feasible).

    Candidates: z0, its projections onto each line, the intersections of each pair of
    lines. ``n`` ``(b, m, 2)`` unit normals (zero rows zero), ``r`` ``(b, m)`` offsets,
    ``gap`` ``(b, m)`` = ``r - n z0``, ``real`` ``(b, m)`` the non-zero rows.
    """
    b, m = r.shape
    proj = z0[:, None, :] + gap[..., None] * n  # (b, m, 2)
    i, j = np.triu_indices(m, k=1)
    ni, nj = n[:, i], n[:, j]  # (b, q, 2)
    det = ni[..., 0] * nj[..., 1] - ni[..., 1] * nj[..., 0]
    ok_det = np.abs(det) > 1e-12
    sd = np.where(ok_det, det, 1.0)
    ri, rj = r[:, i], r[:, j]
    vx = (ri * nj[..., 1] - rj * ni[..., 1]) / sd
    vy = (ni[..., 0] * rj - nj[..., 0] * ri) / sd
    vert = np.stack([vx, vy], axis=-1)
    cand = np.concatenate([z0[:, None, :], proj, vert], axis=1)  # (b, K, 2)
    valid = np.concatenate([np.ones((b, 1), dtype=bool), real, ok_det], axis=1)
    slack = np.einsum("bmd,bkd->bkm", n, cand) - r[:, None, :]  # (b, K, m)
    feasible_k = valid & np.all(slack >= -FEAS_TOL * (1.0 + np.abs(r))[:, None, :], axis=2)
    cost = np.where(feasible_k, np.sum((cand - z0[:, None, :]) ** 2, axis=2), np.inf)
    best = np.argmin(cost, axis=1)
    feasible = np.isfinite(cost[np.arange(b), best])
    z = np.where(feasible[:, None], cand[np.arange(b), best], z0)
    return z, feasible


def box_rows(low: ArrayLike, high: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The bounds ``low <= u <= high`` as constraint rows for :func:`solve_qp2`.

    Args:
        low: ``(b, 2)`` lower bounds.
        high: ``(b, 2)`` upper bounds.

    Returns:
        ``(a, c)`` of shapes ``(b, 4, 2)`` and ``(b, 4)``.
    """
    low = np.asarray(low, dtype=np.float64)
    high = np.asarray(high, dtype=np.float64)
    b = len(low)
    eye = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
    a = np.broadcast_to(eye, (b, 4, 2)).copy()
    c = np.concatenate([low, -high], axis=1)
    return a, c

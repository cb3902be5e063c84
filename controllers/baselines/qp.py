"""An exact solver for a batch of two-variable QPs: ``min |W^(1/2) (u - u0)|^2  s.t.  A u >= c``.

Why our own and not a QP package: every QP of the CBF filter has two variables
``(v, omega)``, a diagonal cost and a few tens of half-plane constraints, and
there is one per robot per step. Two variables make the exact method small: in
the scaled variable ``z = W^(1/2) u`` the problem is the Euclidean projection
of ``z0`` onto a convex polygon, whose minimiser is ``z0`` itself, the
projection of ``z0`` onto one constraint line, or the intersection of two
constraint lines. Enumerating those ``1 + m + m (m - 1) / 2`` candidates, keeping
the feasible ones and taking the nearest is exact (no iterations, no solver
tolerances beyond one feasibility slack), detects infeasibility exactly (no
candidate is feasible), is deterministic, and runs for all robots at once as a
few numpy array operations, which a call into quadprog, OSQP or Clarabel per
robot would not (their per-call Python overhead alone exceeds this solve at the
sizes here), and it adds no dependency. Its cost grows as ``m^3`` per QP, which
is fine for ``m`` up to a few dozen, the filter's size.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FEAS_TOL = 1e-9  # slack on a constraint (rows scaled to unit normals, so in units of z)


def solve_qp2(
    target: ArrayLike, a: ArrayLike, c: ArrayLike, weight: ArrayLike = (1.0, 1.0)
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """quadprog, one call per QP."""
    import quadprog

    u0 = np.asarray(target, dtype=np.float64)
    a = np.asarray(a, dtype=np.float64)
    c = np.asarray(c, dtype=np.float64)
    b = len(u0)
    w = np.broadcast_to(np.asarray(weight, dtype=np.float64), (b, 2))
    out = u0.copy()
    ok = np.ones(b, dtype=bool)
    for k in range(b):
        keep = np.any(a[k] != 0.0, axis=1)
        if np.any(~keep & (c[k] > 0.0)):
            ok[k] = False
            continue
        g = np.diag(2.0 * w[k])
        try:
            out[k] = quadprog.solve_qp(g, 2.0 * w[k] * u0[k], a[k][keep].T.copy(), c[k][keep], 0)[0]
        except ValueError:
            ok[k] = False
    return out, ok


def solve_qp2_enumerate(
    target: ArrayLike, a: ArrayLike, c: ArrayLike, weight: ArrayLike = (1.0, 1.0)
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Solve ``b`` independent QPs ``min sum_k w_k (u_k - u0_k)^2 s.t. a u >= c`` exactly.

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
    u0 = np.asarray(target, dtype=np.float64)
    a = np.asarray(a, dtype=np.float64)
    c = np.asarray(c, dtype=np.float64)
    if u0.ndim != 2 or u0.shape[1] != 2:
        raise ValueError(f"solve_qp2: target must have shape (b, 2), got {u0.shape}")
    b = u0.shape[0]
    if a.ndim != 3 or a.shape[0] != b or a.shape[2] != 2:
        raise ValueError(f"solve_qp2: a must have shape ({b}, m, 2), got {a.shape}")
    m = a.shape[1]
    if c.shape != (b, m):
        raise ValueError(f"solve_qp2: c must have shape ({b}, {m}), got {c.shape}")
    w = np.broadcast_to(np.asarray(weight, dtype=np.float64), (b, 2))
    if not (np.all(np.isfinite(u0)) and np.all(np.isfinite(a)) and np.all(np.isfinite(c))):
        raise ValueError("solve_qp2: target, a and c must be finite")
    if not (np.all(np.isfinite(w)) and np.all(w > 0)):
        raise ValueError(f"solve_qp2: weight must be positive and finite, got {weight!r}")
    if b == 0:
        return np.zeros((0, 2)), np.zeros(0, dtype=bool)
    trivial = np.all(a == 0.0, axis=2) & (c <= 0.0)  # (b, m) rows met by every u
    if trivial.any():
        keep = ~trivial.all(axis=0)
        a, c = a[:, keep], c[:, keep]
        m = a.shape[1]
    root = np.sqrt(w)
    z0 = u0 * root
    az = a / root[:, None, :]  # rows in z: a u = (a / root) z
    norm = np.hypot(az[..., 0], az[..., 1])
    real = norm > 1e-12
    safe = np.where(real, norm, 1.0)
    n = az / safe[..., None]  # unit normals (zero rows stay zero)
    r = np.where(real, c / safe, c)

    # Candidates: z0, projections onto each line, intersections of each pair of lines.
    gap = r - np.einsum("bmd,bd->bm", n, z0)  # (b, m): > 0 where z0 violates the row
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
    return z / root, feasible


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

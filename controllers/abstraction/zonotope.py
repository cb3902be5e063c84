"""Zonotopes of the covering (Alg. 1 of the paper): ``{c + G xi : ||xi||_inf <= 1}`` in 2-D.

A 2-D zonotope is a centrally symmetric convex polygon; :func:`zonotope_polygon`
builds it exactly from its centre and generators.
"""

from __future__ import annotations

import numpy as np
import shapely
from numpy.typing import ArrayLike
from shapely.geometry import Polygon


def zonotope_polygon(center: ArrayLike, generators: ArrayLike) -> Polygon:
    """The 2-D zonotope ``{c + G xi : ||xi||_inf <= 1}`` as a convex polygon.

    Args:
        center: ``(2,)`` centre ``c`` [m].
        generators: ``(2, k)`` generator matrix ``G`` (one generator per column).

    Returns:
        The zonotope, a centrally symmetric convex polygon with up to ``2k`` vertices.

    Raises:
        ValueError: the generators do not span the plane (the zonotope would be a
            segment or a point, which is not a usable cell; eq. (4) asks for full rank).
    """
    c = np.asarray(center, dtype=np.float64).reshape(2)
    g = np.asarray(generators, dtype=np.float64).reshape(2, -1)
    if g.shape[1] == 0 or np.linalg.matrix_rank(g) < 2:
        raise ValueError(f"zonotope_polygon: generators must have full rank 2, got {g.tolist()}")
    # Orient every generator into the upper half plane and sort by angle: the
    # boundary walks the generators once forward and once backward.
    g = np.where((g[1] < 0) | ((g[1] == 0) & (g[0] < 0)), -g, g)
    g = g[:, np.argsort(np.arctan2(g[1], g[0]))]
    start = c - g.sum(axis=1)
    steps = np.concatenate([2.0 * g, -2.0 * g], axis=1).T
    verts = start + np.cumsum(np.vstack([np.zeros((1, 2)), steps[:-1]]), axis=0)
    return shapely.convex_hull(shapely.MultiPoint(verts))


__all__ = ["zonotope_polygon"]

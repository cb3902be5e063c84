"""Alg. 2: the graph of the covering's cells joined by admissible intersections.

Cells ``i != j`` are joined iff ``Psi = Zbar_i ∩ Zbar_j`` has positive area,
``(Zbar_i ∪ Zbar_j) minus (Psi ∩ blocked)`` is one polygon (connected; touching
at a point does not count), and the free overlap ``I_ij`` (free part of ``i`` ∩
free part of ``j``, opened as in :mod:`.free_space`) is not empty. Candidate
pairs come from ``STRtree.query(..., predicate="intersects")`` and the tests run
on shapely arrays, not in a Python loop over pairs. Swallowed cells are no nodes.

Edge attributes: ``overlap`` (``I_ij``), ``weight`` (``|c_i - c_j|`` [m]) and
``hops`` (1 for a face neighbour, whose unexpanded zonotopes share an edge; 2
for a corner one). The hops price a crossing in the route search
(:mod:`.crossings`).
"""

from __future__ import annotations

import networkx as nx
import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry.base import BaseGeometry

from controllers.abstraction.covering import Covering
from controllers.abstraction.graph.free_space import (
    MIN_AREA,
    count_pieces,
    holds_squares,
    opening,
)


def intersection_graph(
    covering: Covering,
    cells: NDArray[np.object_],
    blocked: BaseGeometry,
    opened: NDArray[np.object_],
    live: NDArray[np.bool_],
    r: float,
) -> nx.Graph:
    """Alg. 2's graph: nodes are the live cells, edges the admissible intersections.

    Args:
        covering: the covering (its unexpanded zonotopes and centres).
        cells: ``(M,)`` the expanded cells ``Zbar_i``.
        blocked: what the robot centre may not enter (:func:`.free_space.free_space`).
        opened: ``(M,)`` each cell's free part, opened.
        live: ``(M,)`` whether each cell has a free component (is not swallowed).
        r: [m] half the minimum width of a free overlap.
    """
    a, b = shapely.STRtree(cells).query(cells, predicate="intersects")
    keep = (a < b) & live[a] & live[b]
    i, j = a[keep], b[keep]
    psi = shapely.intersection(cells[i], cells[j])
    keep = shapely.area(psi) > MIN_AREA
    rest = shapely.difference(shapely.union(cells[i], cells[j]), shapely.intersection(psi, blocked))
    keep &= count_pieces(rest) == 1
    overlap = opening(shapely.intersection(opened[i], opened[j]), r)
    keep &= holds_squares(overlap, r)
    i, j, overlap = i[keep], j[keep], overlap[keep]
    unexpanded = np.array(covering.unexpanded, dtype=object)
    face = shapely.length(shapely.intersection(unexpanded[i], unexpanded[j])) > 1e-9
    graph = nx.Graph()
    graph.add_nodes_from(int(k) for k in np.flatnonzero(live))
    centers = covering.centers
    for ii, jj, ov, f in zip(i, j, overlap, face, strict=True):
        w = float(np.linalg.norm(centers[ii] - centers[jj]))
        graph.add_edge(int(ii), int(jj), overlap=ov, weight=w, hops=1 if f else 2)
    return graph

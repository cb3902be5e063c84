"""The reach-avoid problem of one route cell: eqs. (7)-(8) on a window of the common grid.

The local abstraction of cell ``Z_k`` is the window of the common grid over the
cell's bounding box, with the unicycle's posts of that grid (one flow per
orientation cell and input, the same for every window). Its sets:

* avoid (OUTER): every (x, y) cell that touches an obstacle or the boundary grown
  by the robot's radius plus eps, and every cell whose centre lies outside ``Z_k``
  (the state space ``A(Z_k x Gamma, lambda)``), lifted over every orientation;
* target (INNER): the cells inside the exit overlap ``Z_k ∩ Z_{k+1}`` (the goal
  region for the last cell) and not avoided, cut to the next cell's winning
  domain, so that reaching the target lands in the next controller's domain.

The *producer* is the JSON-able description of exactly what determines the
controller (grid window, inputs, tau, the masks' digests): the planner keys its
memory and disk caches by its hash.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from shapely.geometry.base import BaseGeometry

from controllers.abstraction.posts import UnicyclePosts
from controllers.abstraction.regions import avoid_mask, centres_in, inner, lift


@dataclass(frozen=True, eq=False)
class LocalProblem:
    """One cell's reach-avoid problem.

    Attributes:
        posts: the posts on the cell's window (``posts.grid`` is the window).
        target: ``(nx, ny, nt)`` bool, the cells to reach (INNER).
        avoid_cells: ``(nx, ny, nt)`` bool, the cells never to enter (OUTER).
        producer: what determines the controller (hashed into the cache key).
    """

    posts: UnicyclePosts
    target: NDArray[np.bool_]
    avoid_cells: NDArray[np.bool_]
    producer: dict[str, Any]


def local_problem(
    posts: UnicyclePosts,
    obstacles: BaseGeometry,
    workspace: BaseGeometry,
    margin: float,
    cell: BaseGeometry,
    exit_region: BaseGeometry,
    next_winning: NDArray[np.bool_] | None,
) -> LocalProblem:
    """The reach-avoid problem of ``cell`` toward ``exit_region``.

    Args:
        posts: the posts on the cell's window of the common grid.
        obstacles: the obstacle union to avoid.
        workspace: the workspace polygon.
        margin: [m] growth of obstacles and boundary (radius plus eps).
        cell: the covering cell ``Z_k``.
        exit_region: the exit overlap, or the goal region for the last cell.
        next_winning: ``(nx, ny, nt)`` bool, the next stage's winning domain on this
            window (None for the last cell).
    """
    window = posts.grid
    nt = window.shape[2]
    blocked_xy = avoid_mask(window, obstacles, workspace, margin)
    blocked_xy |= ~centres_in(window, cell)
    target = lift(inner(window, exit_region) & ~blocked_xy, nt)
    if next_winning is not None:
        target &= next_winning
    avoid_cells = lift(blocked_xy, nt)
    producer = {
        "kind": "local reach-avoid",
        "grid": window.to_dict(),
        "inputs": posts.inputs.to_dict(),
        "tau": posts.tau,
        "exact_rest": posts.exact_rest,
        "target": mask_digest(target),
        "avoid": mask_digest(avoid_cells),
    }
    return LocalProblem(posts, target, avoid_cells, producer)


def mask_digest(mask: NDArray[np.bool_]) -> str:
    """SHA-256 of a boolean mask and its shape (hex)."""
    return hashlib.sha256(np.packbits(mask).tobytes() + str(mask.shape).encode()).hexdigest()


__all__ = ["LocalProblem", "local_problem", "mask_digest"]

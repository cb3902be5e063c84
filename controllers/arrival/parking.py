"""Goal cells held once a robot parks: a robot may not park where it would wall another in.

A robot that reaches a final goal is ended by the env and stays there for good. Before
it parks, the layer asks whether its goal, held for good, would cut a robot still to
come from that robot's own goal: on the common grid's safe cells of robot B (centres at
least B's radius plus eps from obstacles and boundary, :func:`~controllers.abstraction.
regions.avoid_mask`), with the cells within B's margin of every parked robot removed, B's
position and B's goal cells are connected (4-neighbour components, ``scipy.ndimage.label``);
robot A *cuts* B when they are, and are not once the cells within B's margin of A's
body are removed too, A standing where its prediction first enters its goal (or
anywhere in its goal, grown by its radius, when it is about to enter the passage its
route ends in: where it will stop there is not known yet).

This is exact on the grid and conservative (a robot is taken to need a whole cell), and
cheap: one labelling per candidate and set of parked robots, kept
until someone else parks (``LABEL_CACHE``). Where it says "cut", A waits for B
(:mod:`.layer`): B goes first, which is goal depth first in a dead end. On a family map
(:mod:`zonoenv.scenarios.families`) no robot ever cuts another: the generator checks the
same condition at the same margin, for a robot anywhere in its goal.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from controllers.abstraction.grid import UniformGrid
from zonoenv.scenario import Region

LABEL_CACHE = 256  # labellings kept, keyed by (margin, parked robots, candidate)
NEAR_CELLS = 4  # a robot counts as in the components of the cells this close to it


@dataclass(frozen=True)
class Body:
    """A robot as the parking test sees it: its position and radius [m]."""

    x: float
    y: float
    radius: float


@dataclass(eq=False)
class ParkingMap:
    """Connectivity of the safe cells with parked robots removed, per robot margin.

    Args:
        grid: the common grid (its x and y axes are used).
        safe: margin [m] -> ``(n_x, n_y)`` the safe cells of robots with that margin.
    """

    grid: UniformGrid
    safe: Mapping[float, NDArray[np.bool_]]
    _labels: dict[tuple, NDArray[np.int32]] = field(default_factory=dict, repr=False)
    _goal_cells: dict[tuple, NDArray[np.int64]] = field(default_factory=dict, repr=False)

    def _near(self, x0: float, x1: float, y0: float, y1: float, reach: float) -> tuple:
        """Index windows and the mask of cells whose centre lies within ``reach`` of the
        box ``[x0, x1] x [y0, y1]``: ``(i0, j0, mask)``."""
        g = self.grid
        xs = g.first[0] + np.arange(g.shape[0]) * g.step[0]
        ys = g.first[1] + np.arange(g.shape[1]) * g.step[1]
        i0, i1 = np.searchsorted(xs, [x0 - reach, x1 + reach])
        j0, j1 = np.searchsorted(ys, [y0 - reach, y1 + reach])
        dx = np.maximum(np.maximum(x0 - xs[i0:i1], xs[i0:i1] - x1), 0.0)
        dy = np.maximum(np.maximum(y0 - ys[j0:j1], ys[j0:j1] - y1), 0.0)
        mask = dx[:, None] ** 2 + dy[None, :] ** 2 <= reach * reach
        return int(i0), int(j0), mask

    def labels(
        self, margin: float, parked: Iterable[Body], extra: tuple | None = None
    ) -> NDArray[np.int32]:
        """``(n_x, n_y)`` component labels of the safe cells at ``margin`` without the
        cells within ``margin`` of the parked bodies and of ``extra`` (a box ``(x0, x1,
        y0, y1, radius)``: a goal region grown by a radius), 0 where blocked."""
        bodies = tuple(sorted((round(b.x, 4), round(b.y, 4), b.radius) for b in parked))
        key = (margin, bodies, extra)
        got = self._labels.get(key)
        if got is not None:
            return got
        free = self.safe[margin].copy()
        boxes = [(x, x, y, y, r) for x, y, r in bodies] + ([extra] if extra else [])
        for x0, x1, y0, y1, r in boxes:
            i0, j0, mask = self._near(x0, x1, y0, y1, r + margin)
            free[i0 : i0 + mask.shape[0], j0 : j0 + mask.shape[1]] &= ~mask
        lab = _label(free)
        if len(self._labels) >= LABEL_CACHE:
            self._labels.pop(next(iter(self._labels)))
        self._labels[key] = lab
        return lab

    def goal_cells(self, region: Region, margin: float) -> NDArray[np.int64]:
        """``(k, 2)`` the safe cells (at ``margin``) whose centre lies in ``region``."""
        key = (region.kind, region.coords, margin)
        got = self._goal_cells.get(key)
        if got is None:
            x0, x1, y0, y1 = region.bounds
            i0, j0, mask = self._near(x0, x1, y0, y1, 0.0)
            cells = np.argwhere(mask) + np.array([i0, j0])
            if region.kind != "box" and len(cells):
                g = self.grid
                pts = g.first[:2] + cells * g.step[:2]
                keep = np.array([region.contains(float(x), float(y)) for x, y in pts], bool)
                cells = cells[keep]
            safe = self.safe[margin]
            got = cells[safe[cells[:, 0], cells[:, 1]]] if len(cells) else cells
            self._goal_cells[key] = got
        return got

    def connected(self, lab: NDArray[np.int32], x: float, y: float, cells: NDArray) -> bool:
        """Whether a cell within ``NEAR_CELLS`` of ``(x, y)`` has a label (not 0) that one
        of ``cells`` has too (a robot in DET may stand a little off the safe cells)."""
        g = self.grid
        i = int(np.floor((x - g.first[0]) / g.step[0] + 0.5))
        j = int(np.floor((y - g.first[1]) / g.step[1] + 0.5))
        k = NEAR_CELLS
        window = lab[max(i - k, 0) : max(i + k + 1, 0), max(j - k, 0) : max(j + k + 1, 0)]
        here = np.unique(window[window > 0])
        if not len(here) or not len(cells):
            return False
        return bool(np.isin(lab[cells[:, 0], cells[:, 1]], here).any())

    def cuts(
        self,
        spot: tuple[float, float, float, float],
        radius: float,
        parked: Iterable[Body],
        others: Iterable[tuple[str, float, float, Region, float]],
    ) -> list[str]:
        """The robots that a robot of ``radius`` parked anywhere in the box ``spot``
        ``(x0, x1, y0, y1)`` [m] would cut (a point, where it is seen to enter its goal;
        its whole goal region, when it is about to enter the passage it parks in).

        Args:
            spot: where it parks.
            radius: its radius [m].
            parked: the robots parked for good.
            others: ``(name, x, y, goal, margin)`` of the robots still to come.
        """
        parked = tuple(parked)
        extra = (*(round(float(v), 4) for v in spot), radius)
        out = []
        for name, x, y, their_goal, margin in others:
            cells = self.goal_cells(their_goal, margin)
            if not self.connected(self.labels(margin, parked), x, y, cells):
                continue  # cut already (or off the safe cells): our parking changes nothing
            if not self.connected(self.labels(margin, parked, extra), x, y, cells):
                out.append(name)
        return out


def _label(free: NDArray[np.bool_]) -> NDArray[np.int32]:
    """``(n_x, n_y)`` 4-neighbour component labels of ``free`` (0 where not free).

    ``scipy.ndimage`` is imported here, at the first labelling, not with the module: its
    import (~0.3 s, numpy's array-API and f2py modules with it) is most of what importing
    the arrival layer cost a cold process before its first action (issue 21's cold
    start); :func:`warm_up` imports it beside the first steps."""
    from scipy import ndimage

    lab, _ = ndimage.label(free)
    return lab


def warm_up() -> None:
    """Import what the first labelling needs, off the path to the first action (the
    compile thread of the first reset calls this once the offline stage is planned)."""
    from scipy import ndimage  # noqa: F401


__all__ = ["LABEL_CACHE", "NEAR_CELLS", "Body", "ParkingMap", "warm_up"]

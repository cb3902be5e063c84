"""A robot's view of the passage claims: its narrow passages as a list, and whom it
waits for before one (:meth:`PassageView.holder`; the claims are
:class:`~controllers.coordination.passages.PassageBoard`'s, see :mod:`passages`)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import shapely
from numpy.typing import NDArray

if TYPE_CHECKING:
    from controllers.coordination.passages import PassageBoard


class PassageView(list):
    """A robot's narrow passages (a list, as ``agent.zones`` was) that also knows the
    robot's claims: :func:`~controllers.coordination.reservations.passage_holder`
    asks :meth:`holder` instead of the heard-robots rule."""

    def __init__(self, zones: list, board: PassageBoard, name: str):
        super().__init__(zones)
        self.board = board
        self.name = name
        self.last: int | None = None  # the passage of the last hold

    def uncapped(self) -> bool:
        """Whether the robot's hold has no ``HOLD_STEPS`` cap: before a corridor (two
        mouths) it never enters without a grant (with the cap, a robot that had waited
        30 s stepped into the mouth and met the robots coming the other way); before a
        junction the cap stays (without it ``junction:n_robots=10`` lost an episode)."""
        k = self.last
        return k is not None and len(self.board.mouths[k]) == 2

    def holder(self, states: NDArray[np.float64]) -> str | None:
        """Who the robot waits for if its prediction ``(N + 1, 3)`` enters a passage (or
        its apron, from farther out) that it holds no grant for (``"passage"`` if it
        knows no one), else None."""
        pts = np.asarray(states)[:, :2]
        mine = self.board.own(self.name)
        for k, zone in enumerate(self):
            inside = shapely.contains_xy(zone, pts[:, 0], pts[:, 1])
            if inside[0]:
                continue  # already inside: never holds
            apron = self.board.aprons[k]
            near = shapely.contains_xy(apron, pts[:, 0], pts[:, 1])
            if not (inside[1:].any() or (not near[0] and near[1:].any())):
                continue  # not entering this one (nor its apron from outside)
            if mine is not None and mine.passage == k and mine.state == "inside":
                continue
            if mine is not None and mine.passage == k and mine.state == "granted":
                if inside[1:].any() and (ahead := self.board.ahead(self.name, mine)):
                    self.last = k
                    return ahead  # one at a time through the mouth: the one before goes in
                continue
            if mine is not None and mine.passage == k:
                self.last = k
                return self.board.blocker(self.name, mine) or "passage"
            if not inside[1:].any():
                continue  # crossing the apron only: no claim needed
            # no claim on it (a detour skims it): wait only for a known claim coming out
            # at the mouth nearest to where the prediction enters
            m = self.board.mouths[k]
            if not len(m):
                continue
            at = pts[int(np.argmax(inside))]
            entry = int(np.argmin(np.hypot(*(m - at).T)))
            for who, c in self.board.tables.get(self.name, {}).items():
                if who != self.name and c.passage == k and c.exit == entry and c.state:
                    self.last = k
                    return who
        return None


__all__ = ["PassageView"]

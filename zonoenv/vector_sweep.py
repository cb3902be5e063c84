"""The swept narrow phase of the vector env: pymunk checks of the copies the broad phase flags.

Each flagged copy is checked by its own layout's
:meth:`zonoenv.sim.collision.CollisionWorld.sweep`, exactly as the ParallelEnv
does; the contacts come back as ``(C, N)`` arrays (see the ``contacts`` keys of
:mod:`zonoenv.vector`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from zonoenv.environment import ZonoEnv
from zonoenv.sim.kernels import FLAG_NEAR, FLAG_PAIRS
from zonoenv.vector_state import CopyArrays

NO_CONTACT = -3  # ``contact_other`` of a robot without contact


def no_contacts(c: int, n: int) -> dict[str, NDArray]:
    """The contact arrays of a step without contacts: ``hit``, ``count``, ``other``, ``time``."""
    return {
        "hit": np.zeros((c, n), dtype=bool),
        "count": np.zeros((c, n), dtype=np.int64),
        "other": np.full((c, n), NO_CONTACT, dtype=np.int64),
        "time": np.full((c, n), np.nan),
    }


@dataclass(frozen=True, eq=False)
class CopySweeps:
    """What :func:`sweep_copies` found.

    Attributes:
        contacts: the arrays of :func:`no_contacts`, filled in.
        stopped: copies where a contact stopped some robot early (contacts terminate).
        stop_time: ``(C, N)`` how long each robot moves [s] (None if no copy stopped).
    """

    contacts: dict[str, NDArray]
    stopped: list[int]
    stop_time: NDArray[np.float64] | None


def sweep_copies(
    copies: NDArray[np.intp],
    a: CopyArrays,
    envs: Sequence[ZonoEnv],
    out: dict[str, NDArray],
    terminate: bool,
) -> CopySweeps:
    """Run the narrow phase of ``copies`` after the broad phase wrote ``out``.

    With ``terminate`` False, also records which robots touch an obstacle or the
    boundary (``a.touch_obs``, ``a.touch_wall``), so that the next step checks them.
    """
    result = no_contacts(a.c, a.n_max)
    hit, count, other, when = result["hit"], result["count"], result["other"], result["time"]
    flagged = copies[(out["flags"][copies] & (FLAG_NEAR | FLAG_PAIRS)) != 0]
    if not terminate:
        a.touch_obs[copies] = False
        a.touch_wall[copies] = False
    stop_t = a.t_full.copy() if terminate and len(flagged) else None
    stopped: list[int] = []
    for c in flagged.tolist():
        n = int(a.n[c])
        sl = slice(0, n)
        sweep = envs[c].world.sweep(
            a.poses[c, sl],
            out["u"][c, sl],
            float(a.params[c, 0]),
            near_wall=out["near_wall"][c, sl],
            near_obstacle=out["near_obs"][c, sl],
            centre_distance=a.dist[c, : n * n].reshape(n, n),
            check_mask=a.live[c, sl],
            stop_on_contact=terminate,
            pairs_possible=bool(out["flags"][c] & FLAG_PAIRS),
        )
        if not terminate:
            a.touch_obs[c, sl] = sweep.obstacle_mask
            a.touch_wall[c, sl] = sweep.boundary_mask
        elif sweep.contacts:
            stop_t[c, sl] = sweep.stop_time
            stopped.append(c)
        t0 = float(a.step_count[c]) * float(a.params[c, 0])
        for ct in sweep.contacts:
            i = ct.robot
            if a.live[c, i]:
                if count[c, i] == 0:
                    other[c, i] = ct.other
                    when[c, i] = t0 + ct.time
                count[c, i] += 1
                hit[c, i] = True
    return CopySweeps(result, stopped, stop_t if stopped else None)


__all__ = ["NO_CONTACT", "CopySweeps", "no_contacts", "sweep_copies"]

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
from zonoenv.sim.sweep_kernel import sweep_copies as kernel_sweep_copies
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
    flagged = copies[(out["flags"][copies] & (FLAG_NEAR | FLAG_PAIRS)) != 0]
    if not terminate:
        a.touch_obs[copies] = False
        a.touch_wall[copies] = False
    stop_t = a.t_full.copy() if terminate and len(flagged) else None
    if not len(flagged):
        return CopySweeps(result, [], None)
    stopped = np.zeros(a.c, dtype=bool)
    pairs_flag = (out["flags"] & FLAG_PAIRS) != 0
    stalls = kernel_sweep_copies(
        flagged, a.n, a.poses, out["u"], a.params, a.radii, out["near_wall"], out["near_obs"],
        a.dist, a.live, terminate, pairs_flag, a.seg_bounds, a.seg, a.n_seg, a.step_count,
        result["hit"], result["count"], result["other"], result["time"],
        stop_t if stop_t is not None else a.t_full, stopped, a.touch_obs, a.touch_wall,
    )  # fmt: skip
    for c in flagged[stalls[flagged] > 0].tolist():  # the ParallelEnv's world counts them too
        envs[c].world._stalls += int(stalls[c])
    hit_copies = np.flatnonzero(stopped).tolist()
    return CopySweeps(result, hit_copies, stop_t if hit_copies else None)


__all__ = ["NO_CONTACT", "CopySweeps", "no_contacts", "sweep_copies"]

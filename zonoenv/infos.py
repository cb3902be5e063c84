"""The ``infos`` dicts of :class:`~zonoenv.environment.ZonoEnv`, in two forms.

The default form suits model-based policies: agent names, variable-length
neighbour arrays and a list of this step's contacts as dicts. With
``array_infos=True`` every value is a number or a numpy array whose shape is the
same for every agent and every step, so tensor-based libraries (TorchRL,
SuperSuit's vector envs) can stack them:

=======================  ====================  ============================================
key                      shape, dtype          content
=======================  ====================  ============================================
``pose``                 ``(3,)`` float64      exact pose ``x, y`` [m], ``theta`` [rad] (a copy)
``time``                 float                 [s]
``active``, ``reached``  bool                  as in the default form
``collided``, ``clipped``
``neighbors``            ``(n - 1,)`` int64    indices of the robots within R, nearest
                                               first, padded with ``-1``
``neighbor_count``       int                   how many entries of ``neighbors`` are real
``neighbor_poses``       ``(n - 1, 3)`` f64    their poses, zero past ``neighbor_count``
``neighbor_finished``    ``(n - 1,)`` bool     whether each is finished (False past it)
``collisions``           ``(n + 2,)`` bool     what the robot touched in this step: robot
                                               ``j`` at index ``j``, an obstacle at ``n``,
                                               the boundary at ``n + 1``
``collision_times``      ``(n + 2,)`` f64      [s] time of that first contact, NaN where
                                               none
=======================  ====================  ============================================

:func:`fleet_infos` builds either form for the live robots of an episode, with the task
keys of robots with LTLf tasks (:meth:`zonoenv.tasks.runtime.TaskRuntime.add_infos`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from zonoenv.sim.contacts import BOUNDARY, OBSTACLE

if TYPE_CHECKING:
    from zonoenv.sim.fleet import Fleet
    from zonoenv.tasks.runtime import TaskRuntime

_OTHER = {OBSTACLE: "obstacle", BOUNDARY: "boundary"}
_EMPTY_POSES = np.zeros((0, 3))
_EMPTY_POSES.flags.writeable = False
_EMPTY_BOOL = np.zeros(0, dtype=bool)
_EMPTY_BOOL.flags.writeable = False

Contacts = list[tuple[int, int, float]]  # (robot, other index or OBSTACLE/BOUNDARY, time [s])
Neighbours = tuple[list[int], NDArray[np.intp]] | None  # (count per row, (m, n) indices)


def dict_infos(
    names: list[str],
    rows: NDArray[np.intp],
    poses: NDArray[np.float64],
    now: float,
    active: list[bool],
    reached: NDArray[np.bool_],
    collided: NDArray[np.bool_],
    finished: NDArray[np.bool_],
    clipped: NDArray[np.bool_] | None,
    neighbours: Neighbours,
    contacts: Contacts,
) -> dict[str, dict]:
    """The default infos of the robots ``rows`` (see the env's manual, :mod:`zonoenv`).

    ``poses`` ``(n, 3)``, ``reached``/``collided``/``finished`` ``(n,)`` over every
    robot; ``clipped`` ``(m,)`` per row; ``neighbours`` from the sensing kernel.
    """
    events: dict[int, list[dict]] = {}
    for robot, other, t in contacts:
        name = names[other] if other >= 0 else _OTHER[other]
        events.setdefault(robot, []).append({"other": name, "time": t})
    reached_l, collided_l = reached.tolist(), collided.tolist()
    clip = [False] * len(rows) if clipped is None else clipped.tolist()
    if neighbours is not None:
        count, index = neighbours
    infos: dict[str, dict] = {}
    for a, i in enumerate(rows.tolist()):
        if neighbours is None or not count[a]:
            nb_names: tuple[str, ...] = ()
            nb_poses, nb_done = _EMPTY_POSES, _EMPTY_BOOL
        else:
            sel = index[a, : count[a]]
            nb_names = tuple([names[j] for j in sel.tolist()])
            nb_poses, nb_done = poses[sel], finished[sel]
        infos[names[i]] = {
            "pose": poses[i],
            "time": now,
            "active": active[i],
            "reached": reached_l[i],
            "collided": collided_l[i],
            "neighbors": nb_names,
            "neighbor_poses": nb_poses,
            "neighbor_finished": nb_done,
            "collisions": events.get(i, []),
            "clipped": clip[a],
        }
    return infos


def array_infos(
    names: list[str],
    rows: NDArray[np.intp],
    poses: NDArray[np.float64],
    now: float,
    active: list[bool],
    reached: NDArray[np.bool_],
    collided: NDArray[np.bool_],
    finished: NDArray[np.bool_],
    clipped: NDArray[np.bool_] | None,
    neighbours: Neighbours,
    contacts: Contacts,
) -> dict[str, dict]:
    """The array-only infos of the robots ``rows`` (table in the module docstring).

    Same arguments as :func:`dict_infos`; every value has a fixed shape.
    """
    n, m = len(poses), len(rows)
    k = max(n - 1, 0)
    nb_idx = np.full((m, k), -1, dtype=np.int64)
    nb_count = np.zeros(m, dtype=np.int64)
    if neighbours is not None and k:
        count, index = neighbours
        nb_count[:] = count
        valid = np.arange(k)[None, :] < nb_count[:, None]  # (m, k)
        nb_idx[valid] = index[:, :k][valid]
    safe = np.maximum(nb_idx, 0)
    valid = nb_idx >= 0
    nb_poses = np.where(valid[..., None], poses[safe], 0.0)  # (m, k, 3)
    nb_done = finished[safe] & valid  # (m, k)
    hit = np.zeros((m, n + 2), dtype=bool)
    times = np.full((m, n + 2), np.nan)
    if contacts:
        pos = np.full(n, -1, dtype=np.intp)
        pos[rows] = np.arange(m)
        for robot, other, t in contacts:
            row, col = pos[robot], (other if other >= 0 else n - 1 - other)
            if row >= 0 and not hit[row, col]:  # the first contact of this step
                hit[row, col], times[row, col] = True, t
    clip = np.zeros(m, dtype=bool) if clipped is None else clipped
    reached_l, collided_l, clip_l = reached.tolist(), collided.tolist(), clip.tolist()
    counts = nb_count.tolist()
    own = poses[rows]  # (m, 3) a writable copy (tensor libraries warn on read-only arrays)
    infos: dict[str, dict] = {}
    for a, i in enumerate(rows.tolist()):
        infos[names[i]] = {
            "pose": own[a],
            "time": now,
            "active": active[i],
            "reached": reached_l[i],
            "collided": collided_l[i],
            "neighbors": nb_idx[a],
            "neighbor_count": counts[a],
            "neighbor_poses": nb_poses[a],
            "neighbor_finished": nb_done[a],
            "collisions": hit[a],
            "collision_times": times[a],
            "clipped": clip_l[a],
        }
    return infos


def fleet_infos(
    fleet: Fleet,
    names: list[str],
    now: float,
    active: list[bool],
    as_arrays: bool,
    tasks: TaskRuntime | None,
    clipped: NDArray[np.bool_] | None,
    contacts: Contacts,
    neighbours: Neighbours,
) -> dict[str, dict]:
    """The infos of ``fleet``'s live robots: :func:`array_infos` if ``as_arrays``, else
    :func:`dict_infos`, then the task keys when robots have LTLf tasks (``tasks``).

    Args:
        fleet: the episode (live rows, ``(n, 3)`` poses, ``(n,)`` flags).
        names: every robot's agent name.
        now: the time [s].
        active: ``(n,)`` whether each robot's next action is applied.
        as_arrays: the array-only form (``array_infos=True``).
        tasks: the episode's task runtime, or None.
        clipped, contacts, neighbours: as for :func:`dict_infos` (``contacts``: this step's).
    """
    build = array_infos if as_arrays else dict_infos
    infos = build(
        names, fleet.rows, fleet.state.poses, now, active, fleet.reached, fleet.collided,
        fleet.finished, clipped, neighbours, contacts,
    )  # fmt: skip
    if tasks is not None:
        tasks.add_infos(infos, names, fleet.rows, fleet.reached)
    return infos


__all__ = ["Contacts", "Neighbours", "array_infos", "dict_infos", "fleet_infos"]

"""An independent safety oracle: every contact of an episode, from its poses and actions alone.

It does not trust the env's collision flags, nor ``zonoenv.dynamics``: it
re-integrates each recorded step with its own closed form of the unicycle flow
(the textbook ``(v / omega)`` form, with a Taylor branch for small ``omega t``),
samples ``substeps`` points along it, and measures with shapely and plain
numpy:

* robot-robot: two disks overlap (centre distance below the sum of the radii);
* robot-obstacle: a disk overlaps an obstacle polygon of the scenario;
* robot-boundary: a disk leaves the workspace rectangle.

Touching (distance equal to the sum, up to ``tol``) is not a contact, as in the
env's rules. A robot moves in step ``k`` iff it is active (``k tau >=
start_time``, the env's documented rule) and has a finite action; otherwise it
stands where it is (not yet started, arrived and parked, or stopped). The
re-integrated end of every step is compared with the recorded next pose: a
difference is a *mismatch* (the env moved a robot otherwise than the flow says,
or stopped it at a collision), reported separately.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import shapely

SMALL_TURN = 1e-4  # [rad] below this |omega t| the Taylor form is used (error < 1e-16 m)
MISMATCH_TOL = 1e-6  # [m], [rad]


@dataclass(frozen=True)
class Contact:
    """The start of one contact (a run of consecutive samples in contact).

    Attributes:
        time: [s] the first sample in contact.
        kind: ``"robot-robot"``, ``"robot-obstacle"`` or ``"robot-boundary"``.
        a: the robot's name.
        b: the other robot's name, ``"obstacles[k]"`` or ``"boundary"``.
        depth: [m] the deepest overlap over the run.
    """

    time: float
    kind: str
    a: str
    b: str
    depth: float


@dataclass
class Report:
    """What the oracle found in one episode."""

    contacts: list[Contact] = field(default_factory=list)
    mismatches: list[tuple[int, str, float]] = field(default_factory=list)  # (step, robot, err)

    @property
    def safe(self) -> bool:
        """No contact of any kind."""
        return not self.contacts


def unicycle_flow(
    x: np.ndarray, y: np.ndarray, th: np.ndarray, v: np.ndarray, w: np.ndarray, t: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The exact flow of ``x' = v cos th, y' = v sin th, th' = w`` from ``(x, y, th)``.

    ``x(t) = x + (v / w) (sin(th + w t) - sin th)``,
    ``y(t) = y + (v / w) (cos th - cos(th + w t))``, and for ``|w t| < SMALL_TURN``
    its expansion to third order in ``w t``. All arguments broadcast.
    """
    x, y, th, v, w, t = np.broadcast_arrays(
        *(np.asarray(a, dtype=float) for a in (x, y, th, v, w, t))
    )
    a = w * t
    small = np.abs(a) < SMALL_TURN
    w_safe = np.where(small, 1.0, w)
    th1 = th + a
    x_arc = x + (v / w_safe) * (np.sin(th1) - np.sin(th))
    y_arc = y + (v / w_safe) * (np.cos(th) - np.cos(th1))
    s = v * t  # arc length
    c0, s0 = np.cos(th), np.sin(th)
    x_line = x + s * (c0 - s0 * a / 2 - c0 * a * a / 6)
    y_line = y + s * (s0 + c0 * a / 2 - s0 * a * a / 6)
    return np.where(small, x_line, x_arc), np.where(small, y_line, y_arc), th1


def sample_positions(
    poses: np.ndarray,
    actions: np.ndarray,
    moving: np.ndarray,
    tau: float,
    substeps: int,
) -> tuple[np.ndarray, list[tuple[int, int, float]]]:
    """Positions along every step, and where the flow disagrees with the recording.

    Args:
        poses: ``(T + 1, n, 3)`` recorded poses.
        actions: ``(T, n, 2)`` recorded actions ``(v, omega)``.
        moving: ``(T, n)`` bool, whether robot ``i`` moves in step ``k``.
        tau: [s] step length.
        substeps: samples per step.

    Returns:
        ``(T * substeps + 1, n, 2)`` positions [m] at times ``0, tau / substeps, ...``,
        and ``(step, robot, error)`` for every step whose end differs from the
        next recorded pose by more than :data:`MISMATCH_TOL`.
    """
    steps, n = actions.shape[:2]
    frac = np.arange(substeps) / substeps * tau  # (S,)
    p0 = poses[:-1]  # (T, n, 3)
    u = np.where(moving[..., None], np.nan_to_num(actions), 0.0)
    x, y, th = (p0[None, ..., k] for k in range(3))
    v, w = u[None, ..., 0], u[None, ..., 1]
    xs, ys, _ = unicycle_flow(x, y, th, v, w, frac[:, None, None])  # (S, T, n)
    pos = np.stack([xs, ys], axis=-1).transpose(1, 0, 2, 3).reshape(steps * substeps, n, 2)
    pos = np.concatenate([pos, poses[-1:, :, :2]], axis=0)
    xe, ye, te = unicycle_flow(p0[..., 0], p0[..., 1], p0[..., 2], u[..., 0], u[..., 1], tau)
    nxt = poses[1:]
    dth = np.abs((te - nxt[..., 2] + math.pi) % (2 * math.pi) - math.pi)
    err = np.maximum(np.hypot(xe - nxt[..., 0], ye - nxt[..., 1]), dth)
    bad = np.argwhere(err > MISMATCH_TOL)
    return pos, [(int(k), int(i), float(err[k, i])) for k, i in bad]


def _runs(hit: np.ndarray) -> np.ndarray:
    """Indices where a boolean series ``(S,)`` turns True (the start of each run)."""
    return np.flatnonzero(hit & ~np.concatenate([[False], hit[:-1]]))


def find_contacts(
    scenario,
    poses: np.ndarray,
    actions: np.ndarray,
    start_times: np.ndarray,
    substeps: int = 20,
    tol: float = 1e-9,
    names: list[str] | None = None,
) -> Report:
    """Every contact of an episode of ``scenario`` (see the module docstring).

    Args:
        scenario: the :class:`zonoenv.scenario.Scenario` (its obstacles, bounds, radii, tau).
        poses: ``(T + 1, n, 3)`` recorded poses (``run_episode``'s ``"poses"``).
        actions: ``(T, n, 2)`` recorded actions, NaN where a robot was not live.
        start_times: ``(n,)`` [s] the episode's start times (``env.start_times``).
        substeps: samples per step (20: ``v_max tau / 20`` = 1.5 cm apart at 1 m/s).
        tol: [m] overlap below this is touching, not contact.
        names: robot names (default ``robot_0 ...``).
    """
    poses = np.asarray(poses, dtype=float)
    actions = np.asarray(actions, dtype=float).reshape(-1, poses.shape[1], 2)
    tau = float(scenario.tau)
    steps, n = actions.shape[:2]
    names = names or [f"robot_{i}" for i in range(n)]
    first_step = np.ceil((np.asarray(start_times, dtype=float) - 1e-9) / tau)
    moving = (np.arange(steps)[:, None] >= first_step[None]) & np.isfinite(actions).all(axis=2)
    pos, bad = sample_positions(poses, actions, moving, tau, substeps)
    times = np.arange(len(pos)) * (tau / substeps)
    radius = np.array([r.radius for r in scenario.robots])
    report = Report(mismatches=[(k, names[i], e) for k, i, e in bad])

    def add(hit: np.ndarray, depth: np.ndarray, kind: str, a: str, b: str) -> None:
        for s in _runs(hit):
            end = s + np.argmin(hit[s:]) if not hit[s:].all() else len(hit)
            report.contacts.append(Contact(float(times[s]), kind, a, b, float(depth[s:end].max())))

    # robot-robot: exact disk distances at every sample
    for i in range(n):
        for j in range(i + 1, n):
            d = np.hypot(*(pos[:, i] - pos[:, j]).T)
            depth = radius[i] + radius[j] - d
            if (depth > tol).any():
                add(depth > tol, depth, "robot-robot", names[i], names[j])
    # robot-boundary
    (x0, x1), (y0, y1) = scenario.bounds
    for i in range(n):
        x, y = pos[:, i, 0], pos[:, i, 1]
        out = np.max(
            [
                x0 - (x - radius[i]),
                (x + radius[i]) - x1,
                y0 - (y - radius[i]),
                (y + radius[i]) - y1,
            ],
            axis=0,
        )
        if (out > tol).any():
            add(out > tol, out, "robot-boundary", names[i], "boundary")
    # robot-obstacle: shapely distance from each centre to each obstacle polygon
    if scenario.obstacles:
        polys = [o.polygon for o in scenario.obstacles]
        tree = shapely.STRtree(polys)
        for i in range(n):
            pts = shapely.points(pos[:, i])
            idx_pt, idx_ob = tree.query(pts, predicate="dwithin", distance=radius[i])
            for k in np.unique(idx_ob):
                depth = np.full(len(pos), -np.inf)
                sel = idx_pt[idx_ob == k]
                depth[sel] = radius[i] - shapely.distance(polys[k], pts[sel])
                if (depth > tol).any():
                    add(depth > tol, depth, "robot-obstacle", names[i], f"obstacles[{k}]")
    report.contacts.sort(key=lambda c: (c.time, c.kind, c.a, c.b))
    return report


__all__ = ["Contact", "Report", "find_contacts", "sample_positions", "unicycle_flow"]

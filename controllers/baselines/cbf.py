"""``CBFController``: :class:`GoToGoal` through a control-barrier-function safety filter.

The look-ahead trick. A unicycle's centre has relative degree two for a
distance barrier (``omega`` does not enter its first derivative), so each
robot is represented by the point ``p = c + l (cos theta, sin theta)`` a
distance ``l`` ahead of its centre ``c``, whose velocity is linear in the input::

    dp/dt = J(theta) u,   J = [[cos theta, -l sin theta], [sin theta, l cos theta]],
    u = (v, omega).

Barriers (``h >= 0`` is safe), each a distance of ``p`` minus a clearance ``D``:

* **Obstacles**: one barrier per polygon edge, ``h = dist(p, edge) - D_o``, for
  the edges of the union of the scenario's obstacles (a point is ``D_o`` from a
  polygon iff it is ``D_o`` from each edge, so the edge barriers together are
  exact, concave corners included). Only the ``max_edges`` nearest edges that
  could become active within a step are kept; the distances to all edges are
  one vectorised array operation.
* **Workspace boundary**: four half-plane barriers, ``h = x_p - x_min - D_o``, ...
* **Robots**: ``h = |p_i - p_j| - D_ij`` for each neighbour ``j`` in
  ``infos[agent]["neighbors"]`` (within R, nearest ``max_neighbors``). A
  neighbour that moves (live and active) is assumed to run the same filter,
  so each robot takes half of the allowed decrease (``grad h . dp_i >= -gamma h /
  2``, the reciprocal split); a finished (parked) robot or one that has not
  started is static and the robot takes all of it.

With ``c`` the centre, ``dist(c, X) >= dist(p, X) - l``, so ``D_o = r + l + e``
and ``D_ij = r_i + r_j + 2 l + e_i + e_j`` keep the disks apart, where ``e =
tau^2 / 2 * |omega|_max * sqrt(v_max^2 + l^2 omega_max^2)`` bounds how far
``p`` leaves the straight line ``p + t J u`` within a step (plus ``margin``).
Every distance above is convex in ``p``, so ``h`` along that line is at least its
linearisation: the constraint ``grad h . J u >= -gamma h`` with ``gamma tau <= 1``
keeps ``h`` non-negative along the whole step, not only at its end
(discrete-time forward invariance up to ``e``, which ``D`` absorbs).

The QP per robot: ``min (v - v_nom)^2 + l^2 (omega - omega_nom)^2`` subject to
the barrier rows and ``u`` in U, solved exactly by
:func:`~controllers.baselines.qp.solve_qp2` for all robots at once (see its
module for why that method). The ``l^2`` weight measures the change in the
look-ahead point's velocity (``|dp/dt - dp_nom/dt|^2``), so steering and braking
cost the same per metre per second; an unweighted norm in ``(v, omega)`` would
almost never steer.

Infeasible QPs. A QP is infeasible only when some barrier is already negative
(the sensing radius R is shorter than two robots close in a step, so a
neighbour can appear inside ``D``; or a neighbour did not yield). The robot then
takes the *safest input* near its nominal: the same QP with those barriers
only forbidden to decrease (``c`` clipped at 0), which stopping (zero clipped
into U: ``p`` still, every ``h`` constant) always satisfies; the step is
counted in :attr:`CBFController.infeasible`.

Deadlocks and the keep-right rule. A CBF filter alone stops two robots that
meet head-on (the barrier's gradient is parallel to both headings, so only
braking helps) and stalls a ring of robots that all aim at one point. The
standard remedy is a perturbation: here, when a moving robot is in front, the
nominal controller's direction to its carrot turns clockwise by up to
``keep_right`` rad (scaled by how close that robot's barrier is to 0), so both
veer to their right and pass. With ``keep_right=0`` the filter is the plain
CBF-QP. Two robots in a corridor too narrow to pass still deadlock (both
stop), and a neighbour's velocity is not known (the infos carry poses only),
so the reciprocal split is an assumption about the others; the benchmark
measures both.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from controllers.baselines.gotogoal import GoToGoal
from controllers.baselines.qp import box_rows, solve_qp2
from zonoenv.geometry import polygon_edges
from zonoenv.scenario import Scenario


class CBFController:
    """A :class:`~controllers.base.Policy`: GoToGoal inputs through a CBF-QP safety filter.

    Args:
        nominal: the nominal controller (a :class:`GoToGoal` with default settings
            if None).
        offset: [m] ``l``, distance of the look-ahead point ahead of the centre.
        gamma: [1/s] class-K gain of the barrier condition; ``gamma * tau`` must be
            at most 1 (checked at ``reset``); default ``0.6 / tau`` (2 at 0.3 s).
        margin: [m] extra clearance added to every ``D``.
        max_edges: obstacle edges per robot in the QP (nearest first).
        max_neighbors: robot neighbours per robot in the QP (nearest first).
        keep_right: [rad] the keep-right rule: when a moving robot is in front, the
            nominal controller's direction to its carrot turns clockwise by this
            angle times a closeness from 0 (that robot's barrier at ``alert``) to 1
            (at 0); 0 disables it. It breaks the symmetry of head-on meetings.
        alert: [m] barrier value below which ``keep_right`` starts to act.

    Attributes:
        infeasible: ``(n,)`` per robot, the steps whose QP was infeasible (it then
            took the relaxed QP's input, see the module docstring).
        interventions: ``(n,)`` per robot, the steps where the filter changed the
            nominal input (by more than 1e-9).
        last_feasible: ``(m,)`` whether each QP of the last ``act`` was feasible.
    """

    def __init__(
        self,
        nominal: GoToGoal | None = None,
        offset: float = 0.1,
        gamma: float | None = None,
        margin: float = 0.02,
        max_edges: int = 8,
        max_neighbors: int = 8,
        keep_right: float = 1.5,
        alert: float = 0.5,
    ):
        self.nominal = nominal if nominal is not None else GoToGoal()
        self.offset = _number("offset", offset, positive=True)
        self._gamma = None if gamma is None else _number("gamma", gamma, positive=True)
        self.gamma = self._gamma
        self.margin = _number("margin", margin)
        if self.margin < 0:
            raise ValueError(f"CBFController: margin must be >= 0, got {margin!r}")
        self.max_edges = _count("max_edges", max_edges)
        self.max_neighbors = _count("max_neighbors", max_neighbors)
        self.keep_right = _number("keep_right", keep_right)
        self.alert = _number("alert", alert, positive=True)
        self.infeasible = np.zeros(0, dtype=np.int64)
        self.interventions = np.zeros(0, dtype=np.int64)
        self.last_feasible = np.zeros(0, dtype=bool)
        self._scenario: Scenario | None = None

    # ------------------------------------------------------------------ Policy

    def reset(self, env: Any, seed: int | None = None) -> None:
        """Reset the nominal controller and precompute the scenario's geometry."""
        self.nominal.reset(env, seed)
        scenario = env.scenario
        self.tau = float(env.tau)
        self.gamma = 0.6 / self.tau if self._gamma is None else self._gamma
        if self.gamma * self.tau > 1.0 + 1e-12:
            raise ValueError(
                f"CBFController: gamma * tau must be <= 1, got gamma={self.gamma} and "
                f"tau={self.tau}"
            )
        if self._scenario is None or scenario != self._scenario:
            self._prepare(scenario)
        n = scenario.n_robots
        self._index = {a: i for i, a in enumerate(env.possible_agents)}
        self.infeasible = np.zeros(n, dtype=np.int64)
        self.interventions = np.zeros(n, dtype=np.int64)

    def act(self, observations: dict, infos: dict) -> dict[str, np.ndarray]:
        """Filtered inputs ``(2,)`` float64 ``[v m/s, omega rad/s]`` for every live agent."""
        agents = self.nominal.live(observations)
        rows, poses, active = self.nominal.gather(agents, infos)
        live = np.flatnonzero(active)
        self.last_feasible = np.ones(len(agents), dtype=bool)
        if not len(live):
            return dict(zip(agents, self.nominal.nominal(rows, poses, active), strict=True))
        r = rows[live]
        a, c, ahead = self.constraints(r, poses[live], [agents[k] for k in live], infos)
        turn = np.zeros(len(agents))
        turn[live] = -self.keep_right * ahead
        u_nom = self.nominal.nominal(rows, poses, active, turn if self.keep_right else None)
        u = u_nom.copy()
        sol, ok = self.filter(r, u_nom[live], a, c)
        u[live] = sol
        self.last_feasible[live] = ok
        np.add.at(self.infeasible, r, ~ok)
        changed = np.abs(sol - u_nom[live]).max(axis=1) > 1e-9
        np.add.at(self.interventions, r, changed)
        return dict(zip(agents, u, strict=True))

    def episode_stats(self) -> dict[str, int]:
        """This episode's filter counts, for the benchmark's per-episode rows."""
        return {
            "infeasible_steps": int(self.infeasible.sum()),
            "interventions": int(self.interventions.sum()),
        }

    def filter(
        self,
        rows: NDArray[np.intp],
        target: NDArray[np.float64],
        a: NDArray[np.float64],
        c: NDArray[np.float64],
    ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """Solve the robots' QPs; where one is infeasible, solve its relaxed form.

        Args:
            rows: ``(m,)`` robot indices.
            target: ``(m, 2)`` nominal inputs.
            a: ``(m, k, 2)`` barrier rows; c: ``(m, k)`` right-hand sides.

        Returns:
            ``(u, feasible)``: ``(m, 2)`` inputs inside U and ``(m,)`` whether the
            full QP was feasible. The relaxed QP lets no barrier decrease
            (``c`` clipped at 0), which stopping always satisfies; if even that
            is infeasible (0 is not in U), the input is zero clipped into U.
        """
        lo, hi = self._low[rows], self._high[rows]
        ab, cb = box_rows(lo, hi)
        a = np.concatenate([ab, a], axis=1)
        full = np.concatenate([cb, c], axis=1)
        weight = np.array([1.0, self.offset * self.offset])
        sol, ok = solve_qp2(target, a, full, weight)
        if not ok.all():
            bad = np.flatnonzero(~ok)
            relaxed = np.concatenate([cb[bad], np.minimum(c[bad], 0.0)], axis=1)
            sol_bad, ok_bad = solve_qp2(target[bad], a[bad], relaxed, weight)
            stop = np.minimum(np.maximum(0.0, lo[bad]), hi[bad])
            sol[bad] = np.where(ok_bad[:, None], sol_bad, stop)
        return np.minimum(np.maximum(sol, lo), hi), ok

    # ------------------------------------------------------------------ barriers

    def constraints(
        self,
        rows: NDArray[np.intp],
        poses: NDArray[np.float64],
        agents: list[str],
        infos: dict,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """The barrier rows ``a u >= c`` of robots ``rows`` ``(m,)`` at ``poses`` ``(m, 3)``.

        Returns:
            ``a`` ``(m, k, 2)`` and ``c`` ``(m, k)``, padded with always-met zero rows,
            ``k = 4 + max_edges + max_neighbors``; and ``ahead`` ``(m,)`` in ``[0, 1]``,
            how close the nearest moving robot in front is (1 at ``h = 0``, 0 from
            ``h >= alert`` or when none is in front), which scales ``keep_right``.
        """
        m = len(rows)
        ell = self.offset
        ahead = np.zeros(m)
        th = poses[:, 2]
        head = np.stack([np.cos(th), np.sin(th)], axis=1)  # (m, 2)
        side = np.stack([-head[:, 1], head[:, 0]], axis=1)
        p = poses[:, :2] + ell * head  # (m, 2) look-ahead points
        grads, h, share = [], [], []

        # Workspace boundary: x - x0, x1 - x, y - y0, y1 - y, each minus D_o.
        d_o = self._d_obstacle[rows]
        (x0, x1), (y0, y1) = self._bounds
        wall_g = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
        wall_h = np.stack([p[:, 0] - x0, x1 - p[:, 0], p[:, 1] - y0, y1 - p[:, 1]], axis=1)
        grads.append(np.broadcast_to(wall_g, (m, 4, 2)))
        h.append(wall_h - d_o[:, None])
        share.append(np.ones((m, 4)))

        if len(self._edges) and self.max_edges:
            g, hh, keep = self._edge_barriers(p, d_o, self._reach[rows])
            grads.append(g)
            h.append(np.where(keep, hh, np.inf))
            share.append(np.ones(hh.shape))
        if self.max_neighbors:
            g, hh, sh = self._robot_barriers(rows, p, agents, infos)
            front = (np.einsum("mkd,md->mk", g, head) < 0) & (sh < 1.0)
            close = np.clip(1.0 - np.where(front, hh, np.inf) / self.alert, 0.0, 1.0)
            ahead = close.max(axis=1, initial=0.0)
            grads.append(g)
            h.append(hh)
            share.append(sh)

        grad = np.concatenate(grads, axis=1)  # (m, k, 2)
        hv = np.concatenate(h, axis=1)
        sv = np.concatenate(share, axis=1)
        # grad . J u = (grad . head) v + l (grad . side) omega >= -gamma * share * h
        a = np.stack(
            [np.einsum("mkd,md->mk", grad, head), ell * np.einsum("mkd,md->mk", grad, side)],
            axis=2,
        )
        # A row binds only if gamma * share * h < |dp/dt| is possible; drop the others.
        reach = self._reach[rows][:, None]
        pad = ~np.isfinite(hv) | (self.gamma * sv * hv >= reach + 1e-9)
        a[pad] = 0.0
        c = np.where(pad, -1.0, -self.gamma * sv * np.where(pad, 0.0, hv))
        return a, c, ahead

    def _edge_barriers(
        self, p: NDArray[np.float64], d_o: NDArray[np.float64], reach: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
        """Nearest-edge barriers: gradients ``(m, E', 2)``, values ``(m, E')``, kept mask.

        An edge is kept only if its row can bind within the step: ``gamma h`` below
        the fastest look-ahead speed ``reach`` ``(m,)`` [m/s].
        """
        a, ab, len2 = self._edges[:, 0], self._edge_vec, self._edge_len2
        rel = p[:, None, :] - a[None]  # (m, E, 2)
        t = np.clip(np.einsum("med,ed->me", rel, ab) / len2, 0.0, 1.0)
        diff = rel - t[..., None] * ab[None]
        dist = np.hypot(diff[..., 0], diff[..., 1])  # (m, E)
        k = min(self.max_edges, dist.shape[1])
        if k < dist.shape[1]:
            idx = np.argpartition(dist, k - 1, axis=1)[:, :k]
        else:
            idx = np.broadcast_to(np.arange(k), (len(p), k))
        d = np.take_along_axis(dist, idx, axis=1)
        vec = np.take_along_axis(diff, idx[..., None], axis=1)
        g = vec / np.maximum(d, 1e-12)[..., None]
        g[d <= 1e-12] = 0.0  # p on an edge: no direction; the row becomes 0 >= gamma D > 0
        hh = d - d_o[:, None]
        keep = self.gamma * hh < reach[:, None] + 1e-9
        return g, hh, keep

    def _robot_barriers(
        self, rows: NDArray[np.intp], p: NDArray[np.float64], agents: list[str], infos: dict
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Neighbour barriers: gradients ``(m, K, 2)``, values ``(m, K)`` (inf: none), shares."""
        m, k_max = len(rows), self.max_neighbors
        g = np.zeros((m, k_max, 2))
        hh = np.full((m, k_max), np.inf)
        sh = np.ones((m, k_max))
        ell = self.offset
        index = self._index
        for q, agent in enumerate(agents):
            info = infos[agent]
            names = info["neighbors"][:k_max]
            if not names:
                continue
            k = len(names)
            nb = np.asarray(info["neighbor_poses"], dtype=np.float64)[:k]
            done = np.asarray(info["neighbor_finished"], dtype=bool)[:k]
            j = np.array([index[s] for s in names], dtype=np.intp)
            moving = np.array(
                [
                    not f and bool(infos.get(s, {}).get("active", False))
                    for s, f in zip(names, done, strict=True)
                ],
                dtype=bool,
            )
            pj = nb[:, :2] + ell * np.stack([np.cos(nb[:, 2]), np.sin(nb[:, 2])], axis=1)
            diff = p[q] - pj
            dist = np.hypot(diff[:, 0], diff[:, 1])
            g[q, :k] = np.where(dist[:, None] > 1e-12, diff / np.maximum(dist, 1e-12)[:, None], 0.0)
            i = rows[q]
            hh[q, :k] = dist - (self._d_pair_base[i] + self._d_pair_base[j] + self.margin)
            sh[q, :k] = np.where(moving, 0.5, 1.0)
        return g, hh, sh

    # ------------------------------------------------------------------ geometry

    def _prepare(self, scenario: Scenario) -> None:
        robots = scenario.robots
        ell, tau = self.offset, self.tau
        self._low = np.array([[r.v_range[0], r.omega_range[0]] for r in robots])
        self._high = np.array([[r.v_range[1], r.omega_range[1]] for r in robots])
        v_max = np.abs(self._low[:, 0]).clip(min=np.abs(self._high[:, 0]))
        w_max = np.abs(self._low[:, 1]).clip(min=np.abs(self._high[:, 1]))
        drift = 0.5 * tau * tau * w_max * np.hypot(v_max, ell * w_max)  # e [m]
        radius = np.array([r.radius for r in robots])
        self._d_obstacle = radius + ell + drift + self.margin
        self._d_pair_base = radius + ell + drift  # D_ij = base_i + base_j + margin
        self._reach = np.hypot(v_max, ell * w_max)  # [m/s] the fastest |dp/dt|
        self._bounds = scenario.bounds
        edges = (
            polygon_edges(scenario.obstacle_union)
            if not scenario.obstacle_union.is_empty
            else np.zeros((0, 2, 2))
        )
        self._edges = edges
        self._edge_vec = edges[:, 1] - edges[:, 0]
        self._edge_len2 = np.maximum(np.einsum("ed,ed->e", self._edge_vec, self._edge_vec), 1e-18)
        self._scenario = scenario


def _number(name: str, value: object, positive: bool = False) -> float:
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
    if not ok or not math.isfinite(float(value)) or (positive and float(value) <= 0):  # type: ignore[arg-type]
        what = "a positive number" if positive else "a finite number"
        raise ValueError(f"CBFController: {name} must be {what}, got {value!r}")
    return float(value)  # type: ignore[arg-type]


def _count(name: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ValueError(f"CBFController: {name} must be an integer >= 0, got {value!r}")
    return int(value)

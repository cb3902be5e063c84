"""The env's side of tasks: automaton states, termination, rewards and targets, per episode.

:class:`TaskSpec` is what a scenario's tasks fix for an env (automata padded into one
table, the faces and products of each robot); :class:`TaskRuntime` is one episode:
each robot with a task reads its start's letter at :meth:`~TaskRuntime.start`, then one
letter per step in which it is active (its centre's regions after the step), and
:meth:`~TaskRuntime.settle` turns what the automaton did into the step's termination
and reward for those robots (the Rewards section of the env's manual, :mod:`zonoenv`):

* satisfied (an accepting state): terminated, reported ``reached`` and ``task_done``,
  ``+ goal_reward``; a contact in the same step cancels it, as at a goal;
* failed (a state from which no continuation is accepted): terminated,
  ``task_failed``, ``- task_fail_penalty``;
* else ``progress_reward * (d_before - d_after)`` toward the next target (the face the
  cheapest product path enters next, :meth:`~zonoenv.tasks.product.ProductGraph.next_target`)
  plus ``task_stage_reward * (events_left(q) - events_left(q'))``: a potential-based
  term in the spirit of reward machines, ``events_left`` being the least number of
  automaton transitions to acceptance over the letters the robot's free space offers;
* and for every started robot ``- time_penalty``, ``- collision_penalty`` at a contact.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
import shapely
from gymnasium import spaces
from numpy.typing import NDArray

from zonoenv.errors import OptionError
from zonoenv.scenario.parts import ScenarioFields as Scenario
from zonoenv.tasks.automaton import TaskAutomaton
from zonoenv.tasks.cache import automaton
from zonoenv.tasks.faces import Faces
from zonoenv.tasks.labels import RegionSet
from zonoenv.tasks.product import ProductGraph


def events_left(a: TaskAutomaton, letters: NDArray[np.int64]) -> NDArray[np.int64]:
    """``(n_states,)`` least number of state changes to an accepting state using only
    ``letters`` (0 when accepting, -1 when none)."""
    succ = [np.unique(a.delta[q, letters]) for q in range(a.n_states)]
    preds: list[list[int]] = [[] for _ in range(a.n_states)]
    for q, nxt in enumerate(succ):
        for p in nxt.tolist():
            if p != q:
                preds[p].append(q)
    out = np.full(a.n_states, -1, dtype=np.int64)
    queue = deque(np.flatnonzero(a.accepting).tolist())
    out[list(queue)] = 0
    while queue:
        p = queue.popleft()
        for q in preds[p]:
            if out[q] < 0:
                out[q] = out[p] + 1
                queue.append(q)
    return out


@dataclass(frozen=True, eq=False)
class TaskSpec:
    """What a scenario's tasks fix for an env (``t`` robots with tasks).

    Attributes:
        rows: ``(t,)`` the robots with tasks.
        slot: ``(n,)`` each robot's position in ``rows``, -1 for robots with goals.
        automata: per task robot its automaton.
        regions: the scenario's named regions.
        weights: ``(t, k)`` letter bits of the regions per task robot.
        delta: ``(t, S, L)`` the automata padded into one table.
        accepting, live: ``(t, S)``.
        events: ``(t, S)`` :func:`events_left` over each robot's face letters.
        products: per task robot its automaton x faces.
        obs_states: ``S_obs``, the size of the observation's one-hot state.
    """

    rows: NDArray[np.intp]
    slot: NDArray[np.intp]
    automata: tuple[TaskAutomaton, ...]
    regions: RegionSet
    weights: NDArray[np.int64]
    delta: NDArray[np.int32]
    accepting: NDArray[np.bool_]
    live: NDArray[np.bool_]
    events: NDArray[np.int64]
    products: tuple[ProductGraph, ...]
    obs_states: int

    @classmethod
    def build(cls, s: Scenario, obs_states: int) -> TaskSpec | None:
        """The tasks of ``s`` (None if no robot has one).

        Raises:
            OptionError: an automaton has more states than ``obs_states``.
        """
        rows = np.array([i for i, r in enumerate(s.robots) if r.task is not None], dtype=np.intp)
        if not len(rows):
            return None
        regions = RegionSet.build(s.regions)
        automata = tuple(automaton(s.robots[i].task) for i in rows.tolist())
        for i, a in zip(rows.tolist(), automata, strict=True):
            if a.n_states > obs_states:
                raise OptionError(
                    f"ZonoEnv: task_obs_states must be at least the automaton's {a.n_states} "
                    f"states of robots[{i}].task {a.formula!r}, got {obs_states}"
                )
        faces: dict[float, Faces] = {}
        products, events = [], []
        weights = np.stack([regions.weights(a.atoms) for a in automata])
        n_states = max(a.n_states for a in automata)
        n_letters = max(a.n_letters for a in automata)
        delta = np.zeros((len(rows), n_states, n_letters), dtype=np.int32)
        accepting = np.zeros((len(rows), n_states), dtype=bool)
        live = np.zeros((len(rows), n_states), dtype=bool)
        ev = np.full((len(rows), n_states), -1, dtype=np.int64)
        for t, (i, a) in enumerate(zip(rows.tolist(), automata, strict=True)):
            radius = s.robots[i].radius
            if radius not in faces:
                faces[radius] = Faces.build(s.free_space(radius), regions)
            product = ProductGraph(a, faces[radius], weights[t])
            products.append(product)
            delta[t, : a.n_states, : a.n_letters] = a.delta
            accepting[t, : a.n_states] = a.accepting
            live[t, : a.n_states] = a.live
            ev[t, : a.n_states] = events_left(a, np.unique(product.face_letters))
            events.append(ev[t])
        slot = np.full(s.n_robots, -1, dtype=np.intp)
        slot[rows] = np.arange(len(rows))
        return cls(rows, slot, automata, regions, weights, delta, accepting, live, ev,
                   tuple(products), obs_states)  # fmt: skip


@dataclass(frozen=True)
class TaskWeights:
    """The reward weights the task rewards use (the env's options)."""

    progress: float
    time: float
    goal: float
    collision: float
    stage: float
    fail: float


class TaskRuntime:
    """One episode of the task robots of a :class:`TaskSpec`.

    Attributes (read them, do not assign):
        state: ``(t,)`` automaton states.
        done, failed: ``(t,)`` satisfied / failed so far.
        target_face: ``(t,)`` the next target's face (-1: none).
        target: ``(n, 2)`` [m] every robot's target point (the goal robots' from the
            layout), what the observation's goal entries show.
    """

    def __init__(
        self, spec: TaskSpec, goal_targets: NDArray[np.float64], weights: TaskWeights
    ) -> None:
        self.spec = spec
        self.weights = weights
        self._goal_targets = goal_targets

    # ------------------------------------------------------------------ episode

    def start(self, poses: NDArray[np.float64]) -> None:
        """Read the start letters at ``poses`` ``(n, 3)``."""
        sp = self.spec
        t = len(sp.rows)
        xy = poses[sp.rows, :2]
        letters = (sp.regions.holding(xy).astype(np.int64) * sp.weights).sum(axis=1)
        initial = np.array([a.initial for a in sp.automata], dtype=np.intp)
        self.state = sp.delta[np.arange(t), initial, letters].astype(np.int64)
        self.done = sp.accepting[np.arange(t), self.state].copy()
        self.failed = ~sp.live[np.arange(t), self.state]
        self.face = self._locate(np.arange(t), xy)
        self.target = self._goal_targets.copy()
        self.target_face = np.full(t, -1, dtype=np.intp)
        self.dist = np.zeros(t)
        self._retarget(np.arange(t), xy)

    def settle(
        self,
        out,
        rows: NDArray[np.intp],
        started: NDArray[np.bool_],
        poses: NDArray[np.float64],
        terminate: bool,
    ):
        """Replace the task rows' reward, reached and terminated in ``out`` (in place).

        Args:
            out: the step's :class:`~zonoenv.sim.outcome.Outcome`.
            rows: ``(m,)`` the live robots of the step.
            started: ``(m,)`` whether each row's start time has come.
            poses: ``(n, 3)`` poses after the step.
            terminate: contacts terminate robots.

        Returns:
            ``out``, with ``any_done`` updated.
        """
        sp, w = self.spec, self.weights
        slot = sp.slot[rows]
        pos = np.flatnonzero((slot >= 0) & started)  # (robots not started keep the kernel's
        if len(pos):  # reward: 0, less a contact's penalty; their goal is never "reached")
            t = slot[pos]
            xy = poses[rows[pos], :2]
            hit = (
                np.zeros(len(pos), dtype=bool) if out.collided is None else out.collided[rows[pos]]
            )
            d_mid = self._distance(t, xy)
            progress = np.where(self.target_face[t] >= 0, self.dist[t] - d_mid, 0.0)
            letters = (sp.regions.holding(xy).astype(np.int64) * sp.weights[t]).sum(axis=1)
            q0 = self.state[t]
            q1 = sp.delta[t, q0, letters].astype(np.int64)
            self.state[t] = q1
            accepted = sp.accepting[t, q1] & ~(hit & terminate)
            dead = ~sp.live[t, q1]
            e0, e1 = sp.events[t, q0], sp.events[t, q1]
            stage = np.where((e0 >= 0) & (e1 >= 0), e0 - e1, 0)
            reward = (
                w.progress * progress
                - w.time
                + w.stage * stage
                + w.goal * accepted
                - w.fail * dead
                - w.collision * hit
            )
            self.done[t] |= accepted
            self.failed[t] |= dead
            self.face[t] = self._locate(t, xy)
            self._retarget(t, xy)
            out.reward[pos] = reward
            out.reached[pos] = accepted
            ended = accepted | dead | (hit & terminate)
            out.terminated[pos] = ended
        out.any_done = bool(np.count_nonzero(out.terminated))
        return out

    # ------------------------------------------------------------------ views

    def one_hot(self, rows: NDArray[np.intp]) -> NDArray[np.float32]:
        """``(m, S_obs)`` the automaton state of each row, one-hot (zero for goal robots)."""
        sp = self.spec
        out = np.zeros((len(rows), sp.obs_states), dtype=np.float32)
        slot = sp.slot[rows]
        has = np.flatnonzero(slot >= 0)
        out[has, self.state[slot[has]]] = 1.0
        return out

    def add_infos(
        self, infos: dict[str, dict], names: list[str], rows: NDArray[np.intp], reached
    ) -> None:
        """Add ``task_state``, ``task_done``, ``task_failed``, ``task_target`` to ``infos``."""
        sp = self.spec
        for i in rows.tolist():
            t = int(sp.slot[i])
            info = infos[names[i]]
            if t < 0:
                info["task_state"] = -1
                info["task_done"] = bool(reached[i])
                info["task_failed"] = False
            else:
                info["task_state"] = int(self.state[t])
                info["task_done"] = bool(self.done[t])
                info["task_failed"] = bool(self.failed[t])
            info["task_target"] = self.target[i].copy()

    # ------------------------------------------------------------------ helpers

    def _locate(self, t: NDArray[np.intp], xy: NDArray[np.float64]) -> NDArray[np.intp]:
        """``(len(t),)`` the face of each task robot ``t`` at ``xy`` (robots sharing a
        radius share their faces: one query per group)."""
        out = np.empty(len(t), dtype=np.intp)
        groups: dict[int, list[int]] = {}
        for k, tt in enumerate(t.tolist()):
            groups.setdefault(id(self.spec.products[tt].faces), []).append(k)
        for ks in groups.values():
            faces = self.spec.products[int(t[ks[0]])].faces
            out[ks] = faces.locate(xy[ks])
        return out

    def _distance(self, t: NDArray[np.intp], xy: NDArray[np.float64]) -> NDArray[np.float64]:
        """``(len(t),)`` [m] from ``xy`` to each robot's target face (0 where none)."""
        d = np.zeros(len(t))
        f = self.target_face[t]
        has = np.flatnonzero(f >= 0)
        if len(has):
            polys = np.array([self.spec.products[t[k]].faces.polygons[f[k]] for k in has.tolist()])
            d[has] = shapely.distance(polys, shapely.points(xy[has]))
        return d

    def _retarget(self, t: NDArray[np.intp], xy: NDArray[np.float64]) -> None:
        """The next targets of task robots ``t`` at ``xy`` ``(len(t), 2)``, and the distances."""
        sp = self.spec
        for k, tt in enumerate(t.tolist()):
            product = sp.products[tt]
            v = None
            if not (self.done[tt] or self.failed[tt]):
                v = product.next_target(int(self.state[tt]), int(self.face[tt]))
            row = int(sp.rows[tt])
            if v is None:
                self.target_face[tt] = -1
                self.target[row] = xy[k]
            else:
                self.target_face[tt] = v.face
                self.target[row] = product.faces.points[v.face]
        self.dist[t] = self._distance(t, xy)


def observation_box(base: spaces.Box, n_states: int) -> spaces.Box:
    """``base`` with ``n_states`` more entries in ``[0, 1]`` (the one-hot automaton state)."""
    low = np.concatenate([base.low, np.zeros(n_states, dtype=np.float32)])
    high = np.concatenate([base.high, np.ones(n_states, dtype=np.float32)])
    return spaces.Box(low, high, dtype=np.float32)


__all__ = ["TaskRuntime", "TaskSpec", "TaskWeights", "events_left", "observation_box"]

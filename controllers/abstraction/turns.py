"""Every robot's offline stage at once, one robot's planning at a time: :class:`Turns`.

A robot's local controllers are chained (each stage's target is cut to the next
stage's winning domain), so its syntheses run one after the other; different
robots' chains are independent. :class:`Turns` runs each robot's plan in a thread
of its own and lets exactly one of them hold the *turn* (a lock) at any time: a
thread holds it for everything the planner does (routes, local problems, caches,
files) and lets it go only while its synthesis is out in the pool. So the
planner's state is only ever touched by one thread, as in a serial run, and what
runs at the same time is the syntheses, in the pool's workers.

Each plan is a pure function of its robot and the scenario (the caches the robots
share only memoise pure functions), so which thread takes the next turn changes
no plan: the plans equal the serial run's bit for bit, whatever the number of
workers. Two robots that need the same local controller at the same time share it:
the second waits for the first (:meth:`Turns.await_build`), so each is synthesised,
counted and written to the cache once.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from contextlib import contextmanager
from typing import TypeVar

import numpy as np
from numpy.typing import NDArray

from controllers.abstraction.plan import RobotPlan
from controllers.abstraction.posts import UnicyclePosts
from controllers.abstraction.synthesis import ReachAvoidResult
from controllers.abstraction.workers import SynthesisPool
from controllers.errors import RealisabilityError
from controllers.progress import Progress

T = TypeVar("T")


class Turns:
    """Threads that take turns at the planner and wait for the pool without the turn.

    Args:
        pool: where the syntheses run.
    """

    def __init__(self, pool: SynthesisPool):
        self.pool = pool
        self._turn = threading.Lock()
        self._in_flight: dict[str, Future[ReachAvoidResult]] = {}
        self._building: dict[str, threading.Event] = {}

    def run(self, tasks: Sequence[Callable[[], T]], threads: int) -> list[T | Exception]:
        """Run every task in a thread of ``threads``, each holding the turn; results in order.

        A task that raises gives its exception in its place (the caller decides which
        to raise: the first in order, as a serial run would).
        """

        def take_turns(task: Callable[[], T]) -> T | Exception:
            with self._turn:
                try:
                    return task()
                except Exception as err:
                    return err

        with ThreadPoolExecutor(max_workers=max(1, threads), thread_name_prefix="plan") as ex:
            futures = [ex.submit(take_turns, task) for task in tasks]
            return [f.result() for f in futures]

    def await_build(self, key: str) -> bool:
        """If another thread builds the stage ``key`` now, wait for it without the turn
        (and take the turn back); whether it waited. The caller holds the turn."""
        event = self._building.get(key)
        if event is None:
            return False
        self._turn.release()
        try:
            event.wait()
        finally:
            self._turn.acquire()
        return True

    @contextmanager
    def building(self, key: str) -> Iterator[None]:
        """Mark the stage ``key`` as being built by this thread (see :meth:`await_build`)."""
        event = self._building[key] = threading.Event()
        try:
            yield
        finally:
            del self._building[key]
            event.set()

    def solve(
        self,
        key: str,
        posts: UnicyclePosts,
        target: NDArray[np.bool_],
        avoid: NDArray[np.bool_],
    ) -> ReachAvoidResult:
        """Solve one local problem in the pool; the caller holds the turn, and gets it
        back with the result. ``key`` (the producer hash) names the problem: a second
        caller of the same key while the first waits shares its synthesis."""
        future = self._in_flight.get(key)
        if future is None:
            future = self._in_flight[key] = self.pool.submit(posts, target, avoid)
        self._turn.release()
        try:
            return future.result()
        finally:
            self._turn.acquire()
            self._in_flight.pop(key, None)


def plan_fleet(
    plan: Callable[[int], RobotPlan],
    n: int,
    strict: bool,
    bar: Progress,
    turns: Turns | None,
) -> tuple[list[RobotPlan | None], dict[int, RealisabilityError]]:
    """Every robot's plan, one after the other (``turns`` None) or all at once.

    Args:
        plan: the planner's ``plan(robot)``.
        n: the number of robots.
        strict: raise the first :class:`RealisabilityError` in robot order (a serial
            run stops there); else such a robot gets None and its error is returned.
        bar: the progress line (one step per robot, in robot order).
        turns: plan the robots at once, taking turns (see :class:`Turns`).

    Returns:
        ``(plans, errors)``: one plan or None per robot, and the errors by robot.

    Raises:
        RealisabilityError: with ``strict``, the first robot's; any other error of a
            robot's plan, the first in robot order.
    """
    if turns is None:
        outcomes: list[RobotPlan | Exception] = []
        for i in range(n):
            try:
                outcomes.append(plan(i))
            except RealisabilityError as err:
                outcomes.append(err)
                if strict:
                    break
            bar.update(1, postfix=_postfix(i, outcomes[-1]))
    else:
        outcomes = turns.run([lambda i=i: plan(i) for i in range(n)], min(n, 2 * turns.pool.size))
        for i, outcome in enumerate(outcomes):
            bar.update(1, postfix=_postfix(i, outcome))
    plans: list[RobotPlan | None] = []
    errors: dict[int, RealisabilityError] = {}
    for i, outcome in enumerate(outcomes):
        if isinstance(outcome, RealisabilityError) and not strict:
            errors[i] = outcome
            plans.append(None)
        elif isinstance(outcome, Exception):
            raise outcome
        else:
            plans.append(outcome)
    return plans, errors


def _postfix(robot: int, outcome: RobotPlan | Exception) -> str:
    """The progress line's note on one robot's outcome."""
    if outcome is None:  # a robot the planner's caller plans (an LTLf task's legs)
        return f"robot {robot} planned by its task"
    if isinstance(outcome, RealisabilityError):
        return f"robot {robot} not realisable"
    if isinstance(outcome, Exception):
        return f"robot {robot} failed"
    return f"{len(outcome.stages)} cells"


__all__ = ["Turns", "plan_fleet"]

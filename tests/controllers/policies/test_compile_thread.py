"""The first reset's compile thread (issue 21, cold start): the reset waits for the
input choice's kernels, which the first action needs, but not for the local search's,
which compile beside the first steps; the plans are those of a planner without it."""

from __future__ import annotations

import threading

import numpy as np
import pytest

import controllers.abstraction.choice as choice_mod
import controllers.coordination.expand as expand_mod
from controllers import OfflineController
from controllers.abstraction.planner import OfflinePlanner
from controllers.abstraction.store import ControllerCache
from controllers.policies.offline import compile_kernels
from tests.controllers.abstraction.test_workers import small_map


def _two_robots():
    """A 6 x 4 m map, two robots through one gap (a few small syntheses)."""
    scenario = small_map()
    return scenario.replace(robots=scenario.robots[:2])


def _blocking_search(monkeypatch) -> tuple[threading.Event, threading.Event]:
    """Replace the search's warm-up by one that blocks until released."""
    entered, release = threading.Event(), threading.Event()

    def blocked(wait: bool = False) -> None:
        entered.set()
        assert release.wait(60)

    monkeypatch.setattr(expand_mod, "warm_up", blocked)
    return entered, release


def _compile_threads() -> list[threading.Thread]:
    return [t for t in threading.enumerate() if t.name == "zonoenv-compile"]


@pytest.mark.parametrize("workers", [1, 2])
def test_reset_does_not_wait_for_the_search_kernels(workers, monkeypatch, tmp_path):
    entered, release = _blocking_search(monkeypatch)
    scenario = _two_robots()
    try:
        ctl = OfflineController(cache=ControllerCache(tmp_path), progress=False, workers=workers)
        planner = ctl.planner_for(scenario, search=True)
        assert entered.wait(60)  # the thread is in the search's warm-up, and we are back
        assert any(t.is_alive() for t in _compile_threads())
    finally:
        release.set()
        for t in _compile_threads():
            t.join(60)
    # the same controllers as a planner built with no compile thread at all
    alone = OfflinePlanner(scenario, cache=ControllerCache(enabled=False), progress=False)
    mine, theirs = planner.plan_all(), alone.plan_all()
    assert len(mine) == len(theirs) == scenario.n_robots
    for a, b in zip(mine, theirs, strict=True):
        assert len(a.stages) == len(b.stages) > 0
        for sa, sb in zip(a.stages, b.stages, strict=True):
            assert sa.offset == sb.offset
            assert np.array_equal(sa.controller.value_tyx, sb.controller.value_tyx)


def test_reset_waits_for_the_input_choice(monkeypatch, tmp_path):
    done = threading.Event()
    real = choice_mod.warm_up

    def slow_choice() -> None:
        threading.Event().wait(0.2)
        real()
        done.set()

    monkeypatch.setattr(choice_mod, "warm_up", slow_choice)
    ctl = OfflineController(cache=ControllerCache(tmp_path), progress=False, workers=1)
    ctl.planner_for(_two_robots())
    assert done.is_set()
    for t in _compile_threads():
        t.join(60)


def test_choice_is_signalled_when_its_warm_up_fails(monkeypatch):
    def broken() -> None:
        raise RuntimeError("no compiler")

    monkeypatch.setattr(choice_mod, "warm_up", broken)
    ready = threading.Event()
    with pytest.raises(RuntimeError, match="no compiler"):
        compile_kernels(search=True, choice=ready)
    assert ready.is_set()  # the reset waiting for it goes on (the first call compiles)


def test_search_warm_up_returns_while_another_thread_compiles(monkeypatch):
    monkeypatch.setattr(expand_mod, "_WARM", [True])  # another thread is at it
    ended = threading.Event()
    monkeypatch.setattr(expand_mod, "_WARMED", ended)
    expand_mod.warm_up()  # at once
    waiter = threading.Thread(target=expand_mod.warm_up, kwargs={"wait": True})
    waiter.start()
    waiter.join(0.2)
    assert waiter.is_alive()  # wait=True waits for that thread
    ended.set()
    waiter.join(10)
    assert not waiter.is_alive()


def test_search_warm_up_compiles_once_and_can_be_retried_after_a_failure(monkeypatch):
    monkeypatch.setattr(expand_mod, "_WARM", [False])
    monkeypatch.setattr(expand_mod, "_WARMED", threading.Event())
    calls = []

    def fail(*args):
        calls.append(1)
        raise RuntimeError("boom")

    monkeypatch.setattr(expand_mod, "expand_children", fail)
    with pytest.raises(RuntimeError, match="boom"):
        expand_mod.warm_up()
    assert expand_mod._WARM == [False] and expand_mod._WARMED.is_set()
    with pytest.raises(RuntimeError, match="boom"):
        expand_mod.warm_up()  # not marked warm: tried again
    assert len(calls) == 2


def test_search_warm_up_waits_for_the_offline_stage(monkeypatch):
    entered, release = _blocking_search(monkeypatch)
    monkeypatch.setattr(choice_mod, "warm_up", lambda: None)
    ready, planned = threading.Event(), threading.Event()
    t = threading.Thread(target=compile_kernels, args=(True, False, ready, planned))
    t.start()
    try:
        assert ready.wait(10)
        assert not entered.wait(0.2)  # not while the offline stage is planned
        planned.set()
        assert entered.wait(10)
    finally:
        planned.set()
        release.set()
        t.join(10)

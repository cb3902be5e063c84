"""The offline planner remembers the calls that failed: asked again, it raises at once."""

from __future__ import annotations

import pytest

from controllers.abstraction import planner as planner_module
from controllers.abstraction.planner import OfflinePlanner
from controllers.abstraction.store import ControllerCache
from controllers.errors import RealisabilityError
from zonoenv import load


@pytest.fixture
def planner(tmp_path):
    return OfflinePlanner(load("paper"), cache=ControllerCache(tmp_path), progress=False)


def _count_routes(planner, monkeypatch) -> list[int]:
    """Counts the graph searches (a spy around the real method)."""
    calls = []
    real = planner.graph.route

    def route(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(planner.graph, "route", route)
    return calls


def test_a_failed_plan_fails_again_without_searching(planner, monkeypatch):
    """A robot that shelters with no way home asks for the same plan every step; the
    graph and the syntheses are deterministic, so the second ask costs nothing."""
    calls = _count_routes(planner, monkeypatch)
    every = range(len(planner.covering.polygons))
    with pytest.raises(RealisabilityError) as first:
        planner.plan(0, exclude=every)
    assert len(calls) == 1
    with pytest.raises(RealisabilityError) as again:
        planner.plan(0, exclude=every)
    assert len(calls) == 1
    assert str(again.value) == str(first.value)
    # the traceback does not pile up on the remembered error
    depth = len(list(_frames(again.value)))
    for _ in range(5):
        with pytest.raises(RealisabilityError) as more:
            planner.plan(0, exclude=every)
    assert len(list(_frames(more.value))) == depth
    # other arguments are searched for
    with pytest.raises(RealisabilityError):
        planner.plan(1, exclude=every)
    assert len(calls) == 2


def test_the_memory_of_failures_is_bounded(planner, monkeypatch):
    monkeypatch.setattr(planner_module, "FAILED_PLANS", 2)
    calls = _count_routes(planner, monkeypatch)
    every = list(range(len(planner.covering.polygons)))
    for robot in (0, 1, 2):
        with pytest.raises(RealisabilityError):
            planner.plan(robot, exclude=every)
    assert len(planner._failed) == 2
    with pytest.raises(RealisabilityError):
        planner.plan(0, exclude=every)  # the oldest was forgotten: searched again
    assert len(calls) == 4


def _frames(err):
    tb = err.__traceback__
    while tb is not None:
        yield tb
        tb = tb.tb_next

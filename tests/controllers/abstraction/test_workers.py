"""Parallel synthesis of the offline stage: worker processes and Ray give the serial plans.

The map is small (6 x 4 m, 12 cells, a coarse grid), so that a whole offline stage
takes about a second; its three robots cross the map through one gap, so their
routes share cells.
"""

from __future__ import annotations

import os
import pickle

import numpy as np
import pytest
import shapely

from controllers.abstraction.planner import OfflinePlanner
from controllers.abstraction.store import ControllerCache, load
from controllers.abstraction.workers import (
    ENV_VAR,
    Backend,
    LocalPool,
    RayPool,
    Workers,
    pool_for,
    shutdown,
)
from controllers.errors import ControllerError, RealisabilityError
from zonoenv.scenario import AbstractionParams, Region, RobotSpec, Scenario

_U = {"radius": 0.1, "v_range": (0.0, 0.6), "omega_range": (-1.0, 1.0)}


def small_map(extra_robot: RobotSpec | None = None) -> Scenario:
    """Three robots through the gap between two walls (plus ``extra_robot``)."""
    robots = [
        RobotSpec(start=(0.6, 0.6, 0.0), goal=Region.box(5.0, 5.6, 3.0, 3.6), **_U),
        RobotSpec(start=(5.4, 0.6, 3.14), goal=Region.box(0.4, 1.0, 3.0, 3.6), **_U),
        RobotSpec(start=(0.6, 3.3, 0.0), goal=Region.box(5.0, 5.6, 0.4, 1.0), **_U),
    ]
    if extra_robot is not None:
        robots.insert(1, extra_robot)
    return Scenario(
        name="small",
        tau=0.3,
        max_time=60.0,
        sensing_radius=1.5,
        bounds=((0.0, 6.0), (0.0, 4.0)),
        robots=tuple(robots),
        obstacles=(Region.box(2.6, 3.4, 0.0, 1.2), Region.box(2.6, 3.4, 2.8, 4.0)),
        abstraction=AbstractionParams(
            eps=0.2, state_eta=(0.1, 0.1, 0.2), input_eta=(0.2, 0.5), zonotopes=12
        ),
    )


def offline_stage(scenario: Scenario, workers, cache=None, strict=False):
    planner = OfflinePlanner(
        scenario,
        cache=cache or ControllerCache(enabled=False),
        progress=False,
        workers=workers,
    )
    return planner, planner.plan_all(strict=strict)


def assert_same_plans(a, b) -> None:
    """Routes, exits, stage offsets, worst exits and every value, bit for bit."""
    assert len(a) == len(b)
    for pa, pb in zip(a, b, strict=True):
        assert (pa is None) == (pb is None)
        if pa is None:
            continue
        assert pa.route.cells == pb.route.cells
        assert [shapely.to_wkb(e) for e in pa.route.exits] == [
            shapely.to_wkb(e) for e in pb.route.exits
        ]
        assert len(pa.stages) == len(pb.stages)
        for sa, sb in zip(pa.stages, pb.stages, strict=True):
            assert (sa.cell, sa.offset, sa.worst_exit) == (sb.cell, sb.offset, sb.worst_exit)
            assert sa.controller.value_tyx.dtype == sb.controller.value_tyx.dtype
            assert sa.controller.value_tyx.tobytes() == sb.controller.value_tyx.tobytes()


@pytest.fixture(scope="module")
def serial():
    return offline_stage(small_map(), 1)


# -- choosing the workers ----------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("", Workers()),
        ("auto", Workers()),
        ("1", Workers(1)),
        (" 12 ", Workers(12)),
        ("ray", Workers(backend=Backend.RAY)),
        ("ray:auto", Workers(backend=Backend.RAY, address="auto")),
        ("ray:ray://head:10001", Workers(backend=Backend.RAY, address="ray://head:10001")),
    ],
)
def test_parse(text, expected):
    assert Workers.parse(text) == expected


@pytest.mark.parametrize("text", ["0", "-2", "two", "ray:", "1.5", "processes"])
def test_parse_refuses_with_the_variable_and_the_text(text):
    with pytest.raises(ControllerError, match=rf"{ENV_VAR}: .*{text!r}"):
        Workers.parse(text)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"count": 0},
        {"count": True},
        {"count": 2.0},
        {"backend": "ray"},
        {"address": "auto"},  # an address without Ray
        {"backend": Backend.RAY, "address": ""},
    ],
)
def test_bad_workers_are_refused(kwargs):
    with pytest.raises(ControllerError, match="Workers: "):
        Workers(**kwargs)


def test_the_variable_is_the_default(monkeypatch):
    monkeypatch.setenv(ENV_VAR, "3")
    assert Workers.of(None) == Workers(3)
    monkeypatch.delenv(ENV_VAR)
    assert Workers.of(None) == Workers()
    assert Workers.of(2) == Workers(2) and Workers.of("ray") == Workers(backend=Backend.RAY)
    with pytest.raises(ControllerError, match="workers must be"):
        Workers.of(1.0)


def test_a_bad_option_changes_nothing():
    from controllers import AbstractionController, OfflineController

    with pytest.raises(ControllerError, match="workers"):
        OfflineController(workers="lots")
    with pytest.raises(ControllerError, match="Workers: count"):
        AbstractionController(workers=0)


def test_one_worker_is_this_process():
    assert Workers(1).serial and pool_for(Workers(1)) is None
    assert not Workers(2).serial


# -- the same plans, bit for bit --------------------------------------------------------


@pytest.mark.parametrize("count", [2, 3])
def test_workers_give_the_serial_plans_bit_for_bit(serial, count):
    _, plans = serial
    assert all(p is not None for p in plans)
    pool = pool_for(Workers(count))
    assert isinstance(pool, LocalPool) and pool.size == count
    before = pool.solved
    _, parallel = offline_stage(small_map(), Workers(count))
    distinct = {id(st.controller) for p in plans for st in p.stages}  # shared cells: once
    assert pool.solved - before == len(distinct) < sum(len(p.stages) for p in plans)
    assert_same_plans(plans, parallel)


def test_the_cache_written_by_a_parallel_run_serves_a_serial_one(serial, tmp_path):
    n = len({id(st.controller) for p in serial[1] for st in p.stages})  # distinct problems
    cache = ControllerCache(tmp_path / "cache")
    offline_stage(small_map(), 2, cache=cache)
    assert cache.misses == n  # a controller two robots need at once is built once
    assert len(list((tmp_path / "cache").glob("*.zctl"))) == n
    assert not list((tmp_path / "cache").glob(".*.tmp"))  # written through temp files
    again = ControllerCache(tmp_path / "cache")
    _, loaded = offline_stage(small_map(), 1, cache=again)
    assert again.hits == n and again.misses == 0
    assert_same_plans(serial[1], loaded)


def test_errors_are_those_of_the_serial_run():
    walled_in = RobotSpec(start=(2.45, 0.6, 0.0), goal=Region.box(0.4, 1.0, 1.6, 2.2), **_U)
    scenario = small_map(walled_in)  # robot 1 starts closer to a wall than radius + eps
    p1, plans1 = offline_stage(scenario, 1)
    p2, plans2 = offline_stage(scenario, 2)
    assert list(p1.errors) == list(p2.errors) == [1]
    assert str(p1.errors[1]) == str(p2.errors[1])
    assert_same_plans(plans1, plans2)
    with pytest.raises(RealisabilityError) as serial_err:
        offline_stage(scenario, 1, strict=True)
    with pytest.raises(RealisabilityError) as parallel_err:
        offline_stage(scenario, 2, strict=True)
    assert str(serial_err.value) == str(parallel_err.value)


# -- the pool itself --------------------------------------------------------------------


class _ExitOnLoad:
    """Unpickling this ends the process that unpickles it (a worker that dies)."""

    def __reduce__(self):
        return (os._exit, (3,))


def test_a_worker_that_dies_fails_its_problem_and_is_replaced(serial):
    _, plans = serial
    stage = plans[0].stages[-1]
    posts = stage.controller.posts
    pool = LocalPool(1)
    try:
        with pytest.raises(ControllerError, match=r"worker process \d+ died \(exit status 3\)"):
            pool.submit(_ExitOnLoad(), None, None).result(timeout=60)
        shape = posts.grid.shape
        target = np.zeros(shape, dtype=bool)
        target[shape[0] // 2, shape[1] // 2, :] = True
        result = pool.submit(posts, target, np.zeros(shape, dtype=bool)).result(timeout=60)
        assert result.value_tyx.shape == shape[::-1] and (result.value_tyx == 0).sum() == shape[2]
        with pytest.raises(ControllerError, match=r"synthesis worker: ValueError: .*target"):
            pool.submit(posts, target[:1], target).result(timeout=60)
    finally:
        pool.close()
    with pytest.raises(ControllerError, match="shut down"):
        pool.submit(posts, target, target)


def test_shutdown_ends_the_workers():
    pool = pool_for(Workers(2))
    pool.submit(*pickle.loads(pickle.dumps(_tiny_problem()))).result(timeout=60)
    procs = [p for p in pool._procs if p is not None]
    assert procs
    shutdown()
    assert all(p.poll() is not None for p in procs)
    assert pool_for(Workers(2)) is not pool  # a new pool on the next use


def _tiny_problem():
    from controllers.abstraction.grid import input_grid, state_grid
    from controllers.abstraction.posts import unicycle_posts

    grid = state_grid((0.0, 0.0, -np.pi), (0.5, 0.5, np.pi), (0.05, 0.05, 0.2))
    posts = unicycle_posts(grid, input_grid((0.0, -1.0), (0.4, 1.0), (0.2, 0.5)), 0.3)
    target = np.zeros(grid.shape, dtype=bool)
    target[4:7, 4:7] = True
    return posts, target, np.zeros(grid.shape, dtype=bool)


def _zctl(directory) -> dict[str, tuple[dict, bytes]]:
    """The controller files of a cache folder by name (the producer hash): each one's
    producer and value bytes (the header's timing and the zip's dates differ by run)."""
    files = {}
    for path in sorted(directory.glob("*.zctl")):
        ctrl = load(path, expected_hash=path.stem)
        files[path.name] = (ctrl.meta["producer"], ctrl.value_tyx.tobytes())
    return files


@pytest.mark.slow
def test_ray_gives_the_serial_plans_and_cache_bit_for_bit(tmp_path):
    """A local Ray cluster of one CPU: the serial run's plans, and its cache files under
    the same keys with the same controllers (the planner's process writes them alone)."""
    ray = pytest.importorskip("ray")
    _, plans = offline_stage(small_map(), 1, cache=ControllerCache(tmp_path / "serial"))
    serial_files = _zctl(tmp_path / "serial")
    assert serial_files
    started = not ray.is_initialized()
    if started:
        ray.init(num_cpus=1, include_dashboard=False, logging_level="WARNING")
    try:
        workers = Workers(backend=Backend.RAY)
        pool = pool_for(workers)
        assert isinstance(pool, RayPool) and pool.size >= 1
        cache = ControllerCache(tmp_path / "ray")
        _, on_ray = offline_stage(small_map(), workers, cache=cache)
        assert_same_plans(plans, on_ray)
        assert cache.misses == len(serial_files) == pool.submitted and cache.hits == 0
        assert _zctl(tmp_path / "ray") == serial_files
    finally:
        if started:
            ray.shutdown()
        shutdown()

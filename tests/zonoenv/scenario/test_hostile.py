"""Hostile scenario files: typed errors naming the field, before any large allocation.

Every hostile file is generated here. Memory is bounded with tracemalloc (numpy
and shapely allocations are traced by numpy; the bound is far below what the
old code needed), time with a generous wall clock (the machine is shared).
"""

from __future__ import annotations

import os
import time
import tracemalloc

import numpy as np
import pytest

import zonoenv
from zonoenv import limits
from zonoenv.errors import ScenarioError, ZonoEnvError
from zonoenv.scenario import SCENARIO_DIR, RobotSpec, dumps, load, loads

PAPER = (SCENARIO_DIR / "paper.toml").read_text(encoding="utf-8")  # the shipped file


def _sub(old: str, new: str) -> str:
    assert old in PAPER, old
    return PAPER.replace(old, new, 1)


def _grid_robots(n: int) -> str:
    """A valid scenario with ``n`` robots on a unit grid, each with a goal box at its start."""
    cols = int(np.ceil(np.sqrt(n)))
    lines = [
        'name = "big"',
        "tau = 0.3",
        "max_time = 10.0",
        "sensing_radius = 1.0",
        "[workspace]",
        f"bounds = [[0.0, {cols + 1.0}], [0.0, {cols + 1.0}]]",
    ]
    for k in range(n):
        x, y = 1.0 + k % cols, 1.0 + k // cols
        lines += [
            "[[robots]]",
            f"start = [{x}, {y}, 0.0]",
            f"goal = {{ box = [{x - 0.3}, {x + 0.3}, {y - 0.3}, {y + 0.3}] }}",
        ]
    return "\n".join(lines) + "\n"


class _Peak:
    """Peak traced allocation [bytes] of the block."""

    def __enter__(self) -> _Peak:
        tracemalloc.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.bytes = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()


def test_too_many_robots_fail_fast_naming_robots_and_the_limit():
    text = _grid_robots(100_000)
    t0 = time.perf_counter()
    with _Peak() as peak, pytest.raises(ScenarioError) as info:
        loads(text, source="big.toml")
    assert time.perf_counter() - t0 < 5.0
    assert peak.bytes < 50e6
    err = info.value
    assert err.field == "robots" and "10000" in str(err) and "max_robots" in str(err)
    # the same limit for a scenario built in code
    s = load("paper")
    with _Peak() as peak, pytest.raises(ScenarioError, match="max_robots"):
        s.replace(robots=s.robots[:1] * 100_000)
    assert peak.bytes < 50e6


@pytest.mark.parametrize(
    ("n", "bound"),
    [(2_000, 40e6), pytest.param(10_000, 200e6, marks=pytest.mark.slow)],
)
def test_many_robots_validate_with_little_memory(n, bound):
    """The start-overlap check is a tree query, not (n, n, 2) and (n, n) matrices
    (96 MB at 2,000 robots, 2.4 GB at 10,000)."""
    text = _grid_robots(n)
    t0 = time.perf_counter()
    with _Peak() as peak:
        s = loads(text)
    assert s.n_robots == n
    assert peak.bytes < bound
    assert time.perf_counter() - t0 < 60.0


def test_overlapping_starts_among_many_are_found():
    text = _grid_robots(2_500).replace("start = [50.0, 50.0, 0.0]", "start = [50.0, 49.05, 0.0]")
    text = text.replace("start = [1.0, 2.0, 0.0]", "start = [1.0, 1.15, 0.0]")
    with pytest.raises(ScenarioError) as info:
        loads(text)
    assert info.value.field == "robots[50].start"
    assert "overlaps robots[0].start" in str(info.value)


def test_limits_are_overridable():
    text = _grid_robots(30)
    with limits.override(max_robots=20), pytest.raises(ScenarioError, match="20 robots"):
        loads(text)
    assert loads(text).n_robots == 30
    with pytest.raises(TypeError), limits.override(max_robot=1):
        pass


def test_limits_from_the_environment(monkeypatch):
    monkeypatch.setenv("ZONOENV_LIMIT_MAX_ROBOTS", "5")
    assert limits.current().max_robots == 5
    with pytest.raises(ScenarioError, match="max_robots"):
        loads(_grid_robots(6))
    monkeypatch.setenv("ZONOENV_LIMIT_MAX_ROBOTS", "lots")
    with pytest.raises(ScenarioError, match="ZONOENV_LIMIT_MAX_ROBOTS"):
        limits.current()


def test_too_many_polygon_vertices():
    ring = np.linspace(0, 2 * np.pi, 2_001)[:-1]
    verts = ", ".join(f"[{8 + 0.5 * np.cos(t):.6f}, {5 + 0.5 * np.sin(t):.6f}]" for t in ring)
    text = _sub("[[obstacles]]", f"[[obstacles]]\npolygon = [{verts}]\n\n[[obstacles]]")
    with limits.override(max_vertices=1_000), pytest.raises(ScenarioError) as info:
        loads(text)
    assert info.value.field == "obstacles" and "max_vertices" in str(info.value)
    assert "1000" in str(info.value)
    boxes = "".join("[[obstacles]]\nbox = [0.0, 0.1, 0.0, 0.1]\n" for _ in range(300))
    with limits.override(max_vertices=1_000), pytest.raises(ScenarioError, match="box counts 4"):
        loads(_sub("[[obstacles]]", boxes + "[[obstacles]]"))


@pytest.mark.parametrize("target", ["/dev/zero", "fifo", "folder"])
def test_only_regular_files_are_read(tmp_path, target):
    if target == "fifo":
        path = tmp_path / "x.toml"
        os.mkfifo(path)  # nobody writes: opening it must not block
    elif target == "folder":
        path = tmp_path / "d.toml"
        path.mkdir()
    else:
        path = target
    t0 = time.perf_counter()
    with pytest.raises(ScenarioError) as info:
        load(path)
    assert time.perf_counter() - t0 < 5.0
    assert "not a regular file" in str(info.value) and str(path) in str(info.value)
    with pytest.raises(ScenarioError, match="not a regular file"):
        zonoenv.parallel_env(path)


def test_file_bytes_are_capped(tmp_path):
    path = tmp_path / "big.toml"
    path.write_text(PAPER + "# " + "x" * (2**20) + "\n")
    with limits.override(max_file_bytes=2**20), pytest.raises(ScenarioError) as info:
        load(path)
    assert "max_file_bytes" in str(info.value) and str(path) in str(info.value)
    assert load(path).name == "paper"  # the default 16 MiB is enough


def test_binary_bytes_are_a_scenario_error(tmp_path):
    path = tmp_path / "bin.toml"
    path.write_bytes(b'name = "x"\n\xff\xfe\x00\x01' + os.urandom(64))
    with pytest.raises(ScenarioError) as info:
        load(path)
    assert "UTF-8" in str(info.value) and str(path) in str(info.value)


def test_nul_in_a_path_is_a_scenario_error():
    with pytest.raises(ScenarioError, match="cannot be read"):
        load("bad\0name.toml")


@pytest.mark.parametrize("opener", ["[", "{a = "])
def test_deep_nesting_is_a_scenario_error(opener):
    with pytest.raises(ScenarioError, match="nested too deeply"):
        loads("a = " + opener * 100_000)


@pytest.mark.parametrize(
    ("old", "new", "field", "range_text"),
    [
        ("max_time = 120.0", "max_time = 1e308", "max_time", "max_steps"),
        ("tau = 0.3", "tau = 5e-324", "tau", "1e-06"),
        ("tau = 0.3", "tau = 1e300", "tau", "max_tau"),
        ("bounds = [[0.0, 16.0]", "bounds = [[-1e308, 1e308]", "workspace.bounds[0]", "10000"),
        ("sensing_radius = 1.0", "sensing_radius = 1e300", "sensing_radius", "30000"),
        ("v_range = [0.0, 1.0]", "v_range = [0.0, 1e300]", "robot_defaults.v_range", "1000"),
        (
            "state_eta = [0.05, 0.05, 0.05]",
            "state_eta = [1e-6, 1e-6, 1e-6]",
            "abstraction.state_eta",
            "max_grid_cells",
        ),
    ],
)
def test_absurd_numbers_name_the_field_and_the_range(old, new, field, range_text):
    with pytest.raises(ScenarioError) as info:
        loads(_sub(old, new))
    assert info.value.field == field
    assert range_text in str(info.value)


def test_absurd_numbers_are_refused_in_code_too():
    s = load("paper")
    with pytest.raises(ScenarioError, match="max_time"):
        s.replace(max_time=1e308)
    with pytest.raises(ScenarioError, match=r"robots\[0\]\.omega_range"):
        s.replace(robots=(RobotSpec((1.0, 1.0, 0.0), s.robots[0].goal, omega_range=(-1e9, 1)),))


def test_huge_start_time_never_starts_and_does_not_overflow():
    text = _sub("start_time = 0.0", "start_time = 1e19")
    env = zonoenv.parallel_env(loads(text), max_cycles=3)
    env.reset(seed=0)
    start = env.poses[0].copy()
    assert env.start_times[0] == 1e19
    infos = env.step({a: np.array([1.0, 0.5]) for a in env.agents})[4]
    assert not infos["robot_0"]["active"]
    np.testing.assert_array_equal(env.poses[0], start)
    assert env.state().reshape(-1, 8)[0, 5] == 0.0  # not active


def test_env_refuses_more_robots_than_its_pairwise_arrays_allow():
    s = loads(_grid_robots(400))
    with limits.override(max_env_bytes=40 * 300**2), pytest.raises(ScenarioError) as info:
        zonoenv.parallel_env(s)
    assert info.value.field == "robots" and "max_env_bytes" in str(info.value)


def test_missing_radius_and_ranges_take_the_documented_defaults():
    """The schema says every key of [robot_defaults] is optional: RobotSpec's defaults apply."""
    text = "\n".join(
        [
            'name = "defaults"',
            "tau = 0.3",
            "max_time = 10.0",
            "sensing_radius = 1.0",
            "[workspace]",
            "bounds = [[0.0, 4.0], [0.0, 4.0]]",
            "[robot_defaults]",
            "v_range = [0.0, 0.5]",
            "[[robots]]",
            "start = [1.0, 1.0, 0.0]",
            "goal = { box = [3.0, 3.5, 3.0, 3.5] }",
            "[[robots]]",
            "start = [2.0, 1.0, 0.0]",
            "goal = { box = [0.5, 1.0, 3.0, 3.5] }",
            "radius = 0.2",
        ]
    )
    s = loads(text)
    assert s.robots[0].radius == 0.1 and s.robots[1].radius == 0.2
    assert s.robots[0].v_range == (0.0, 0.5)
    assert s.robots[0].omega_range == (-1.5, 1.5)
    assert loads(dumps(s)) == s
    no_table = "\n".join(line for line in text.split("\n") if "v_range" not in line)
    no_table = no_table.replace("[robot_defaults]\n", "")
    assert loads(no_table).robots[0].v_range == (0.0, 1.0)


def test_every_scenario_error_is_a_zonoenv_error_and_a_value_error():
    with pytest.raises(ZonoEnvError):
        loads(_sub("tau = 0.3", "tau = 5e-324"))
    with pytest.raises(ValueError):
        loads(_sub("tau = 0.3", "tau = 5e-324"))

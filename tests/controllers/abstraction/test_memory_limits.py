"""Memory estimates against the limit, before any large allocation (synth and the planner)."""

from __future__ import annotations

import subprocess
import sys
import tracemalloc
from dataclasses import replace
from pathlib import Path

import pytest

import controllers.abstraction as A
import zonoenv
from controllers.abstraction import limits, synth_cli
from controllers.abstraction.planner import OfflinePlanner
from controllers.abstraction.store import ControllerCache
from controllers.coordination.policy import AbstractionController
from controllers.errors import ControllerError, MemoryLimitError, ProblemError
from zonoenv.scenario import AbstractionParams

from .test_store import PROBLEM

ROOT = Path(__file__).resolve().parents[3]
EXAMPLE = ROOT / "examples" / "problems" / "scots_unicycle_1x1.toml"
SMALL = 64 * 2**20  # [bytes] tracemalloc peak allowed while refusing


def _peak(fn):
    """Run ``fn``; return (its exception or None, tracemalloc peak in bytes)."""
    tracemalloc.start()
    try:
        fn()
    except Exception as err:
        return err, tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    return None, 0


def _problem(**grid):
    data = {**PROBLEM, "grid": {**PROBLEM["grid"], **grid}}
    return A.problem_from_dict(data)


def _toml(tmp_path: Path, eta: list[float]) -> Path:
    text = EXAMPLE.read_text().replace("eta = [0.05, 0.05, 0.05]", f"eta = {eta}")
    assert f"eta = {eta}" in text
    path = tmp_path / "problem.toml"
    path.write_text(text)
    return path


# -- the limit ----------------------------------------------------------------------------


def test_limit_parsing_and_override(monkeypatch):
    assert limits.parse_bytes("512M") == 512 * 2**20
    assert limits.parse_bytes("8G") == 8 * 2**30
    assert limits.parse_bytes("1.5e9") == 1_500_000_000
    assert limits.parse_bytes("2GiB") == 2 * 2**30
    for bad in ("lots", "-1G", "0", ""):
        with pytest.raises(ValueError, match="ZONOENV_MEMORY_LIMIT"):
            limits.parse_bytes(bad)
    monkeypatch.setenv("ZONOENV_MEMORY_LIMIT", "3G")
    assert limits.memory_limit() == 3 * 2**30
    assert limits.memory_limit(1234) == 1234  # the argument wins
    monkeypatch.setenv("ZONOENV_MEMORY_LIMIT", "plenty")
    with pytest.raises(ControllerError, match="ZONOENV_MEMORY_LIMIT"):
        limits.memory_limit()
    monkeypatch.delenv("ZONOENV_MEMORY_LIMIT")
    phys = limits.physical_memory()
    assert limits.memory_limit() == (int(0.75 * phys) if phys else limits.FALLBACK_LIMIT)


def test_synthesis_estimate_is_an_upper_bound_of_the_real_peak():
    problem = A.problem_from_dict(PROBLEM)
    estimate = limits.synthesis_bytes(problem.grid.shape, problem.inputs.size)
    tracemalloc.start()
    A.synthesize(problem, progress=False)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak <= estimate, (peak, estimate)


# -- zonoenv synth ------------------------------------------------------------------------


def test_tiny_eta_problem_is_refused_naming_the_field_before_allocating():
    problem = _problem(eta=[1e-6, 1e-6, 1e-6])
    err, peak = _peak(lambda: A.synthesize(problem, progress=False))
    assert isinstance(err, ProblemError) and err.key == "grid.eta"
    assert "memory" in str(err) and "PiB" in str(err) and "ZONOENV_MEMORY_LIMIT" in str(err)
    assert peak < SMALL
    inputs = {**PROBLEM["inputs"], "eta": [1e-7, 1e-7]}
    err, peak = _peak(
        lambda: A.synthesize(A.problem_from_dict({**PROBLEM, "inputs": inputs}), progress=False)
    )
    assert isinstance(err, ProblemError) and err.key == "inputs.eta" and peak < SMALL


def test_limit_override_refuses_an_ordinary_problem(monkeypatch):
    monkeypatch.setenv("ZONOENV_MEMORY_LIMIT", "1M")
    with pytest.raises(ProblemError, match=r"grid\.eta.*limit of 1 MiB"):
        A.synthesize(A.problem_from_dict(PROBLEM), progress=False)


def _synth(path: Path, out: Path) -> int:
    args = synth_cli.build_parser().parse_args([str(path), "--out", str(out), "--quiet"])
    return synth_cli.main(args)


def test_synth_cli_tiny_eta_exits_2_with_one_line(tmp_path, capsys):
    path = _toml(tmp_path, [1e-6, 1e-6, 1e-6])
    out = tmp_path / "out" / "c.zctl"
    rc = None

    def run():
        nonlocal rc
        rc = _synth(path, out)

    _, peak = _peak(run)
    err = capsys.readouterr().err
    assert rc == 2 and peak < SMALL
    assert "grid.eta" in err and "memory" in err and err.count("\n") == 1
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["problem.toml"]


def test_synth_cli_posts_too_wide_exit_2_without_traceback(tmp_path):
    path = _toml(tmp_path, [0.002, 0.002, 0.05])
    run = subprocess.run(
        [sys.executable, "-m", "zonoenv.cli", "synth", str(path), "--out", "c.zctl"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=120,
    )
    assert run.returncode == 2
    assert "Traceback" not in run.stderr and "ValueError" not in run.stderr
    assert "grid.eta" in run.stderr and "at most 63" in run.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["problem.toml"]


def test_synth_cli_bad_limit_variable_exits_2(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("ZONOENV_MEMORY_LIMIT", "plenty")
    assert _synth(EXAMPLE, tmp_path / "c.zctl") == 2
    assert "ZONOENV_MEMORY_LIMIT" in capsys.readouterr().err


# -- the planner (AbstractionController.reset) --------------------------------------------


@pytest.fixture(scope="module")
def env():
    e = zonoenv.parallel_env("crossing")
    e.reset(seed=0)
    return e


def test_controller_reset_with_tiny_state_eta_is_refused_before_allocating(env, tmp_path):
    params = AbstractionParams(state_eta=(1e-6, 1e-6, 1e-6))
    policy = AbstractionController(params=params, cache=ControllerCache(tmp_path), progress=False)
    err, peak = _peak(lambda: policy.reset(env, seed=0))
    assert isinstance(err, MemoryLimitError), repr(err)
    assert err.field == "abstraction.state_eta" and err.estimate > err.limit
    assert "crossing" in str(err) and "ZONOENV_MEMORY_LIMIT" in str(err)
    assert peak < SMALL
    assert list(tmp_path.iterdir()) == []  # nothing synthesised or stored


def test_planner_names_input_eta_when_the_inputs_are_too_fine(env, tmp_path):
    params = AbstractionParams(input_eta=(1e-6, 1e-6))
    err, peak = _peak(lambda: OfflinePlanner(env.scenario, params, ControllerCache(tmp_path)))
    assert isinstance(err, MemoryLimitError) and err.field == "abstraction.input_eta"
    assert peak < SMALL


def test_planner_refuses_posts_wider_than_the_solver(env, tmp_path):
    params = replace(
        env.scenario.abstraction or AbstractionParams(), state_eta=(0.004,) * 2 + (0.05,)
    )
    with pytest.raises(ControllerError, match=r"abstraction\.state_eta.*at most 63"):
        OfflinePlanner(env.scenario, params, ControllerCache(tmp_path), progress=False)


def test_planner_follows_the_limit_override(env, tmp_path, monkeypatch):
    monkeypatch.setenv("ZONOENV_MEMORY_LIMIT", "4M")
    with pytest.raises(MemoryLimitError, match=r"abstraction\.state_eta.*limit of 4 MiB"):
        OfflinePlanner(env.scenario, None, ControllerCache(tmp_path), progress=False)

"""Policy specs: keyword arguments with typed errors, policies from files, folders and entry
points (no PYTHONPATH), and ``--clip-actions``."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from controllers.evaluation import BenchError, SweepConfig, run_sweep
from controllers.evaluation import policies as pol
from controllers.evaluation.policies import parse_spec, parse_value, policy_factory

# A user's policy module, written into the test's folder: nothing on sys.path knows it.
USER_MODULE = textwrap.dedent(
    """
    import numpy as np

    class Fast:
        '''Drives straight ahead at ``speed`` times the robot's top speed.'''

        def __init__(self, speed: float = 1.0, turn: bool = False):
            self.speed, self.turn = speed, turn

        def reset(self, env, seed=None):
            self.v_max = {a: r.v_range[1] for a, r in zip(env.possible_agents, env.scenario.robots)}

        def act(self, observations, infos):
            return {a: np.array([self.speed * self.v_max[a], 0.0]) for a in observations}
    """
)


@pytest.fixture
def user_module(tmp_path) -> Path:
    folder = tmp_path / "mine"
    folder.mkdir()
    path = folder / "user_policies.py"
    path.write_text(USER_MODULE)
    return path


def test_keyword_values_are_parsed_as_literals():
    assert [parse_value(v) for v in ("true", "False", "none", "3", "-2.5e-1", "'x'", "abc")] == [
        True,
        False,
        None,
        3,
        -0.25,
        "x",
        "abc",
    ]


def test_built_in_names_take_keyword_arguments():
    entry = parse_spec("cbf:gamma=2.0,margin=0.05")
    assert (entry.module, entry.attr) == ("controllers.baselines", "CBFController")
    assert entry.kwargs == {"gamma": 2.0, "margin": 0.05}
    assert parse_spec("abstraction:beam=32").kwargs == {"progress": False, "beam": 32}
    policy = policy_factory("cbf:gamma=2,margin=0.05")()
    assert (policy.gamma, policy.margin) == (2.0, 0.05)  # int 2 made a float for gamma
    assert isinstance(policy.gamma, float)


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("cbf:gama=2", "'cbf:gama=2': 'CBFController' takes no keyword 'gama' (it takes: "),
        ("cbf:gamma=abc", "'cbf:gamma=abc': gamma='abc' must be float or None"),
        ("cbf:max_edges=2.5", "max_edges=2.5 must be int"),
        ("cbf:margin=true", "margin=True must be float"),
        ("cbf:gamma=inf", "gamma=inf must be float or None"),
        ("cbf:gamma", "expected key=value items after ':', got 'gamma'"),
        ("cbf:gamma=1,gamma=2", "keyword 'gamma' given twice"),
        ("abstraction:beam=many", "beam='many' must be int"),
        ("nope:x=1", "unknown policy 'nope:x=1'"),
        ("no_such_module_xyz:Cls", "needs module 'no_such_module_xyz'"),
    ],
)
def test_bad_specs_are_bench_errors_naming_key_and_value(spec, message):
    with pytest.raises(BenchError) as caught:
        policy_factory(spec)
    assert message in str(caught.value)


def test_a_value_the_policy_refuses_is_a_bench_error_before_any_episode(tmp_path):
    config = SweepConfig(scenarios=("circle_swap:n=2",), policies=("cbf:offset=-1",), episodes=1)
    with pytest.raises(BenchError, match="'cbf:offset=-1': ValueError: CBFController: offset"):
        run_sweep(config, tmp_path, progress=False, plots=False)
    assert not (tmp_path / "episodes").exists()


def _config(policy: str, **kw) -> SweepConfig:
    return SweepConfig(
        scenarios=("circle_swap:n=2",), policies=(policy,), episodes=1, workers=1, **kw
    )


def test_a_policy_from_a_file_with_keywords_and_clip_actions(tmp_path, user_module):
    too_fast = f"{user_module}:Fast:speed=3.0"  # three times the top speed
    assert policy_factory(too_fast)().speed == 3.0
    refused = run_sweep(
        _config(too_fast, max_cycles=5), tmp_path / "a", progress=False, plots=False
    )
    assert [r["status"] for r in refused.records] == ["error"]
    assert "ActionError" in refused.records[0]["error"]
    clipped = _config(too_fast, max_cycles=5, clip_actions=True)
    assert clipped.env_options()["clip_actions"] is True
    result = run_sweep(clipped, tmp_path / "b", progress=False, plots=False)
    assert [r["status"] for r in result.records] == ["ok"]
    assert result.records[0]["policy"] == too_fast
    with pytest.raises(BenchError, match="'clip_actions': True"):  # a folder of another sweep
        run_sweep(clipped, tmp_path / "a", progress=False, plots=False)


def _cli(cwd: Path, *args: str) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", pol.POLICY_PATH_ENV)}
    return subprocess.run(
        [sys.executable, "-m", "zonoenv.cli", "bench", *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=180,
        env=env,
    )


def test_policy_path_imports_a_users_module_in_driver_and_workers(tmp_path, user_module):
    args = ["--scenarios", "circle_swap:n=2", "-k", "1", "-w", "1", "-q", "--no-plots"]
    args += ["--max-cycles", "5", "--policies", "user_policies:Fast:speed=0.5"]
    missing = _cli(tmp_path, *args, "--out", str(tmp_path / "a"))
    assert missing.returncode == 2 and "--policy-path" in missing.stderr
    res = _cli(tmp_path, *args, "--policy-path", str(user_module), "--out", str(tmp_path / "b"))
    assert res.returncode == 0, res.stderr
    assert "1 episode(s) (1 run now, 0 failed)" in res.stderr
    bad = _cli(tmp_path, *args, "--policy-path", str(tmp_path / "nowhere"), "--out", "c")
    assert bad.returncode == 2 and "--policy-path" in bad.stderr and "not a folder" in bad.stderr


def test_entry_points_name_installed_policies(tmp_path, user_module, monkeypatch):
    info = tmp_path / "zonoenv_user_policies-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: zonoenv-user-policies\n")
    (info / "entry_points.txt").write_text("[zonoenv.policies]\nfast = user_policies:Fast\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv(pol.POLICY_PATH_ENV, str(user_module.parent))
    pol._entry_points.cache_clear()
    try:
        entry = parse_spec("fast:speed=0.25")
        assert (entry.module, entry.attr, entry.kwargs) == (
            "user_policies",
            "Fast",
            {"speed": 0.25},
        )
        assert policy_factory("fast:turn=true")().turn is True
    finally:
        pol._entry_points.cache_clear()
        sys.modules.pop("user_policies", None)
        if str(user_module.parent) in sys.path:
            sys.path.remove(str(user_module.parent))

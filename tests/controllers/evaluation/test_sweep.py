"""Sweeps in-process on the process backend: failures are recorded and the sweep goes on."""

from __future__ import annotations

import pytest

from controllers.evaluation import SweepConfig, run_sweep
from controllers.evaluation.cli import build_parser, main
from controllers.evaluation.store import EpisodeStore
from controllers.evaluation.tables import read_csv
from tests.controllers.evaluation.helpers import HELPERS

SCENARIO = "circle_swap:n=2"


def _config(*policies: str, episodes: int = 2, workers: int = 1) -> SweepConfig:
    return SweepConfig(
        scenarios=(SCENARIO,),
        policies=tuple(f"{HELPERS}:{p}" for p in policies),
        episodes=episodes,
        workers=workers,
        max_cycles=40,
    )


def test_a_raising_policy_is_recorded_and_the_sweep_continues(tmp_path):
    result = run_sweep(_config("Raising", "GoStraight"), tmp_path, progress=False, plots=False)
    by_policy = {}
    for r in result.records:
        by_policy.setdefault(r["policy"].rsplit(":", 1)[1], []).append(r)
    assert [r["status"] for r in by_policy["Raising"]] == ["error", "error"]
    assert [r["status"] for r in by_policy["GoStraight"]] == ["ok", "ok"]  # ran after the errors
    assert result.errors == 2 and result.computed == 4
    assert "boom: Raising fails on purpose" in by_policy["Raising"][0]["traceback"]
    summary = (tmp_path / "summary.md").read_text()
    assert "## Errors (2)" in summary
    assert "ValueError: boom: Raising fails on purpose" in summary
    rows = read_csv(tmp_path / "episodes.csv")
    assert [row["status"] for row in rows] == ["error", "error", "ok", "ok"]
    assert rows[0]["error"] == "ValueError: boom: Raising fails on purpose"
    assert len(read_csv(tmp_path / "robots.csv")) == 4  # robots of the two good episodes

    again = run_sweep(_config("Raising", "GoStraight"), tmp_path, progress=False, plots=False)
    assert again.computed == 0  # errors are kept, not rerun ...
    retry = SweepConfig(**{**_config("Raising", "GoStraight").__dict__, "retry_errors": True})
    assert run_sweep(retry, tmp_path, progress=False, plots=False).computed == 2  # ... unless asked


def test_a_worker_that_dies_is_recorded_and_the_sweep_continues(tmp_path):
    config = _config("Crashing", "GoStraight", episodes=2, workers=2)
    result = run_sweep(config, tmp_path, progress=False, plots=False)
    status = {(r["policy"].rsplit(":", 1)[1], r["index"]): r for r in result.records}
    for i in range(2):
        assert status["Crashing", i]["status"] == "error"
        assert "worker process died" in status["Crashing", i]["error"]
        assert status["GoStraight", i]["status"] == "ok"  # innocent bystanders rerun, not blamed
    assert len(result.records) == 4


def test_cli_exit_status_and_messages(tmp_path, capsys):
    parser = build_parser("zonoenv bench")
    out = str(tmp_path)
    go = f"{HELPERS}:GoStraight"
    args = parser.parse_args(["--scenarios", SCENARIO, "--policies", go, "-k", "0", "--out", out])
    assert main(args) == 2
    assert "--episodes must be an integer >= 1, got 0" in capsys.readouterr().err
    args = parser.parse_args(["--scenarios", "atlantis", "--policies", go, "--out", out])
    assert main(args) == 2
    assert "--scenarios: 'atlantis' does not load" in capsys.readouterr().err
    args = parser.parse_args(["--scenarios", SCENARIO, "--policies", "ppo2", "--out", out])
    assert main(args) == 2
    assert "--policies: unknown policy 'ppo2'" in capsys.readouterr().err
    raising = f"{HELPERS}:Raising"
    argv = f"--scenarios {SCENARIO} --policies {raising} -k 1 -w 1 -q --max-cycles 20".split()
    args = parser.parse_args([*argv, "--out", out])
    assert main(args) == 1  # it ran, and an episode failed
    assert EpisodeStore(out).load(_config("Raising", episodes=1).specs())[0]["status"] == "error"


def test_cli_refuses_another_seed_in_the_same_folder(tmp_path, capsys):
    parser = build_parser("zonoenv bench")
    argv = f"--scenarios {SCENARIO} --policies {HELPERS}:GoStraight -k 1 -w 1 -q --no-plots"
    argv = [*argv.split(), "--max-cycles", "10", "--out", str(tmp_path)]
    assert main(parser.parse_args(argv)) == 0
    assert main(parser.parse_args([*argv, "--seed", "1"])) == 2
    assert "holds a sweep made with seed = 0, got 1" in capsys.readouterr().err


@pytest.mark.parametrize("bad", [["--start-noise", "a,b"], ["--episodes", "two"]])
def test_cli_rejects_malformed_numbers(bad):
    with pytest.raises(SystemExit):
        build_parser("zonoenv bench").parse_args(bad)

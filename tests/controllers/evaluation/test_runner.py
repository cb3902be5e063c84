"""One episode in a worker: the rollout, its record, failures, and policy reuse."""

from __future__ import annotations

import pytest

from controllers.evaluation import runner
from controllers.evaluation.config import SweepConfig
from controllers.evaluation.metrics import TIMING_COLUMNS
from tests.controllers.evaluation.helpers import HELPERS


def _spec(policy: str, scenario: str = "circle_swap:n=2", index: int = 0, **kw):
    config = SweepConfig(
        scenarios=(scenario,), policies=(f"{HELPERS}:{policy}",), episodes=index + 1, **kw
    )
    return config.specs()[index]


@pytest.fixture(autouse=True)
def _fresh_worker_caches():
    runner._POLICIES.clear()
    runner._ENVS.clear()
    yield
    runner._POLICIES.clear()
    runner._ENVS.clear()


def test_head_on_swap_collides_once_as_a_pair():
    record = runner.run_task(_spec("GoStraight"))
    assert record["status"] == "ok" and record["error"] is None
    e, robots = record["episode"], record["robots"]
    assert e["n_robots"] == 2 and not e["success"]
    assert [r["outcome"] for r in robots] == ["collided", "collided"]
    assert [r["first_contact"] for r in robots] == ["robot_1", "robot_0"]
    assert e["robot_collisions"] == 1 and e["collisions"] == 1  # both report it: one pair
    assert e["min_separation"] == pytest.approx(0.0, abs=0.05)
    assert e["deadlocks"] == e["stalled"] == 0  # no log: deadlocks are the stalled robots
    assert record["trajectory"] is not None  # the first episode keeps its trajectory
    assert len(record["trajectory"]["xy"]) == e["steps"] + 1
    assert record["trajectory"]["contacts"]
    assert set(TIMING_COLUMNS) - {"worker", "finished_at"} <= set(record["timing"])


def test_start_noise_and_jitter_vary_the_episode():
    a = runner.run_task(_spec("GoStraight", index=0))
    b = runner.run_task(_spec("GoStraight", index=1))
    assert a["seed"] != b["seed"]
    assert [r["start_time"] for r in a["robots"]] != [r["start_time"] for r in b["robots"]]
    assert a["episode"]["path_length"] != b["episode"]["path_length"]
    still = runner.run_task(
        _spec("GoStraight", index=1, start_noise=(0, 0, 0), start_time_jitter=0)
    )
    assert [r["start_time"] for r in still["robots"]] == [0.0, 0.0]


def test_standing_still_times_out_and_stalls():
    record = runner.run_task(_spec("StandStill", max_cycles=30))
    e = record["episode"]
    assert (e["steps"], e["timeouts"], e["stalled"], e["deadlocks"]) == (30, 2, 2, 2)
    assert e["truncated"] and e["path_length"] == 0.0 and e["effort"] == 0.0
    assert e["makespan"] is None


def test_a_policy_log_gives_events_and_deadlocks():
    record = runner.run_task(_spec("Logging", max_cycles=5))
    e = record["episode"]
    assert e["ev_detect"] == 2 * e["steps"] == e["det_steps"]  # two robots live in every step
    assert e["deadlocks"] == e["ev_deadlock"] == 0  # from the log, not the stall test
    assert e["off_plan_steps"] == e["steps"]
    assert [r["ev_detect"] for r in record["robots"]] == [e["steps"], e["steps"]]


def test_a_raising_policy_is_recorded_not_raised():
    record = runner.run_task(_spec("Raising"))
    assert record["status"] == "error"
    assert record["error"] == "ValueError: boom: Raising fails on purpose"
    assert "Traceback" in record["traceback"] and "helpers.py" in record["traceback"]
    assert "episode" not in record
    assert not runner._POLICIES  # the failed policy object is not reused


def test_reused_policy_gives_the_same_episodes_as_fresh_ones():
    specs = [_spec("GoStraight", "circle_swap:n=4", index=i) for i in range(3)]
    reused = [runner.run_task(s)["episode"] for s in specs]
    fresh = []
    for s in specs:
        runner._POLICIES.clear()
        runner._ENVS.clear()
        fresh.append(runner.run_task(s)["episode"])
    assert reused == fresh


def test_a_policy_object_is_never_reused_on_another_layout():
    scenario = "random:n_robots=3,n_obstacles=2,size=6"
    specs = [_spec("Sticky", scenario, index=i, max_cycles=30) for i in range(2)]
    in_a_row = [runner.run_task(s)["episode"] for s in specs]
    runner._POLICIES.clear()
    alone = runner.run_task(specs[1])["episode"]
    assert in_a_row[1] == alone
    again = runner.run_task(specs[1])["episode"]  # the same layout does reuse the object
    assert again == alone and len(runner._POLICIES) == 1


@pytest.mark.slow
def test_offline_controller_reuse_keeps_episodes_identical(tmp_path, monkeypatch):
    monkeypatch.setenv("ZONOENV_CACHE", str(tmp_path))
    config = SweepConfig(
        scenarios=("circle_swap:n=3,radius=1.0",), policies=("offline",), episodes=2
    )
    specs = config.specs()
    reused = [runner.run_task(s) for s in specs]
    assert all(r["status"] == "ok" for r in reused), [r.get("error") for r in reused]
    assert "off_plan_steps" in reused[0]["episode"]
    runner._POLICIES.clear()
    fresh = runner.run_task(specs[1])
    assert fresh["episode"] == reused[1]["episode"]
    assert fresh["timing"]["reset_s"] >= 0.0

"""The bench's training splits: what each policy trained on, and which rows are in-distribution."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from controllers.evaluation import SweepConfig, run_sweep
from controllers.evaluation.report import markdown, summarize, summary_json
from controllers.evaluation.splits import (
    HELD_OUT_FAMILY,
    HELD_OUT_SCENARIO,
    IN_FAMILY,
    IN_FAMILY_OVERLAP,
    NOT_LEARNED,
    TRAINED_ON,
    split_of,
    training_from_record,
    training_of,
)
from tests.controllers.evaluation.helpers import HELPERS

SPLIT = {
    "train_families": ["random", "maze"],
    "train_scenarios": ["crossing"],
    "held_out_families": ["doorways", "junction"],
    "train_seeds": [2**31, 2**32],
    "seed_rule": "test",
}


def _checkpoint(tmp_path: Path, record: dict) -> str:
    """A checkpoint path whose JSON record is ``record`` (the split logic reads only that)."""
    path = tmp_path / "ckpt.npz"
    path.with_suffix(".json").write_text(json.dumps(record))
    return str(path)


def test_rows_are_marked_by_family_seed_range_and_fixed_scenario() -> None:
    t = training_from_record({"split": SPLIT}, "x.npz")
    assert t.seeds_disjoint
    assert split_of("random:n_robots=10", t) == IN_FAMILY
    assert split_of("maze:n_robots=6,size=10", t) == IN_FAMILY
    assert split_of("maze:n_robots=6,seed=3", t) == IN_FAMILY  # a bench-range seed
    assert split_of(f"maze:n_robots=6,seed={2**31 + 5}", t) == IN_FAMILY_OVERLAP  # a training one
    assert split_of("doorways:n_robots=6", t) == HELD_OUT_FAMILY
    assert split_of("staggered", t) == HELD_OUT_FAMILY  # not declared, still never trained on
    assert split_of("crossing", t) == TRAINED_ON
    assert split_of("paper", t) == HELD_OUT_SCENARIO
    assert split_of("circle_swap:n=8", t) == HELD_OUT_SCENARIO
    assert split_of("random:n_robots=10", None) == NOT_LEARNED


def test_an_older_record_without_a_split_never_claims_held_out_seeds() -> None:
    """The first recipe drew its random layouts from the bench's seed range."""
    old = {"args": {"scenarios": ["paper", "circle_swap:n=4", "random:n_robots=4"]}}
    t = training_from_record(old, "old.npz")
    assert t.families == ("random",) and t.scenarios == ("paper", "circle_swap:n=4")
    assert not t.seeds_disjoint and "not disjoint" in t.describe()
    assert split_of("random:n_robots=10", t) == IN_FAMILY_OVERLAP
    assert split_of("paper", t) == TRAINED_ON and split_of("maze", t) == HELD_OUT_FAMILY


def test_learned_policies_read_their_checkpoint_and_others_are_not_learned(tmp_path) -> None:
    ckpt = _checkpoint(tmp_path, {"split": SPLIT})
    for spec in (f"ppo:checkpoint={ckpt}", f"ppo+cbf:checkpoint={ckpt}"):
        t = training_of(spec)
        assert t is not None and t.families == ("random", "maze") and t.checkpoint == ckpt
    for spec in ("gotogoal", "cbf", "orca", "abstraction", f"{HELPERS}:GoStraight", "nonsense"):
        assert training_of(spec) is None
    shipped = training_of("ppo")  # the shipped checkpoint's own record
    assert shipped is not None and shipped.families


def _record(scenario: str, policy: str, index: int, success: bool) -> dict:
    return {
        "scenario": scenario,
        "policy": policy,
        "index": index,
        "seed": index,
        "status": "ok",
        "episode": {"success": success, "robot_success": float(success)},
    }


def test_summary_says_what_each_policy_trained_on_and_bolds_in_distribution_rows(
    tmp_path,
) -> None:
    ppo = f"ppo:checkpoint={_checkpoint(tmp_path, {'split': SPLIT})}"
    scenarios = ["maze:n_robots=4", "doorways:n_robots=4", "crossing", "paper"]
    policies = [ppo, "gotogoal"]
    records = [_record(s, p, i, i == 0) for s in scenarios for p in policies for i in range(2)]
    groups = summarize(records, scenarios, policies)
    assert [g.split for g in groups] == [
        IN_FAMILY, NOT_LEARNED, HELD_OUT_FAMILY, NOT_LEARNED,
        TRAINED_ON, NOT_LEARNED, HELD_OUT_SCENARIO, NOT_LEARNED,
    ]  # fmt: skip
    text = markdown(groups, records, {})
    assert "## Training splits" in text
    assert f"- {ppo}: trained on families `random`, `maze`; scenarios `crossing`" in text
    assert "- gotogoal: not learned" in text
    outcomes = text.split("## Outcomes")[1].split("## Quality")[0]
    assert "| errors | training split |" in outcomes
    assert f"| `maze:n_robots=4` | {ppo} | 2 |" in outcomes
    rows = {"".join(line.split(" | ")[:2]): line for line in outcomes.splitlines() if " | " in line}
    assert rows[f"| `maze:n_robots=4`{ppo}"].endswith(f"| **{IN_FAMILY}** |")
    assert rows[f"| `doorways:n_robots=4`{ppo}"].endswith(f"| {HELD_OUT_FAMILY} |")
    assert rows["| `crossing`gotogoal"].endswith(f"| {NOT_LEARNED} |")
    data = json.loads(summary_json(groups, {}))
    assert data["training"][ppo]["held_out_families"] == ["doorways", "junction"]
    assert data["training"][ppo]["seeds_disjoint_from_bench"] is True
    assert "gotogoal" not in data["training"]
    assert data["groups"][0]["split"] == IN_FAMILY


@pytest.mark.slow
def test_a_real_sweep_with_the_shipped_ppo_prints_its_splits(tmp_path) -> None:
    config = SweepConfig(
        scenarios=("packed:n_robots=2", "doorways:n_robots=2"),
        policies=("ppo", f"{HELPERS}:GoStraight"),
        episodes=1,
        workers=1,
        max_cycles=20,
    )
    run_sweep(config, tmp_path, progress=False, plots=False)
    summary = (tmp_path / "summary.md").read_text()
    shipped = training_of("ppo")
    assert f"- ppo: {shipped.describe()}" in summary
    assert f"- {HELPERS}:GoStraight: not learned" in summary
    want = split_of("doorways:n_robots=2", shipped)
    assert "| `doorways:n_robots=2` | ppo | 1 |" in summary and f"| {want} |" in summary

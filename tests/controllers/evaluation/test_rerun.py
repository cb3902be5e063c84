"""A rerun into an existing folder merges: nothing stored is dropped from the tables,
summary or figures; stale figures go; every column has a unit."""

from __future__ import annotations

import json

from controllers.evaluation import SweepConfig, run_sweep
from controllers.evaluation.report import format_estimate
from controllers.evaluation.stats import Estimate, bootstrap_interval
from controllers.evaluation.tables import read_csv
from controllers.evaluation.units import COLUMNS
from tests.controllers.evaluation.helpers import HELPERS

GO, STILL = f"{HELPERS}:GoStraight", f"{HELPERS}:StandStill"
SCENARIO = "circle_swap:n=2"


def _config(policies, episodes, scenarios=(SCENARIO,)) -> SweepConfig:
    return SweepConfig(
        scenarios=scenarios, policies=policies, episodes=episodes, workers=1, max_cycles=25
    )


def test_a_rerun_with_a_subset_merges_and_keeps_every_row(tmp_path):
    run_sweep(_config((GO, STILL), 2), tmp_path, progress=False)
    figures = {p.name for p in (tmp_path / "trajectories").iterdir()}
    assert len(figures) == 2
    stale = tmp_path / "trajectories" / "gone__policy.png"
    stale.write_bytes(b"not a figure of a stored episode")

    subset = run_sweep(_config((GO,), 1), tmp_path, progress=False)  # 48 -> 2 rows, before
    assert subset.computed == 0
    rows = read_csv(tmp_path / "episodes.csv")
    assert sorted((r["policy"], r["index"]) for r in rows) == [
        (p, str(i)) for p in (GO, STILL) for i in range(2)
    ]
    assert len(read_csv(tmp_path / "robots.csv")) == 8
    groups = json.loads((tmp_path / "summary.json").read_text())["groups"]
    assert [(g["policy"], g["episodes"]) for g in groups] == [(GO, 2), (STILL, 2)]
    summary = (tmp_path / "summary.md").read_text()
    assert "4 episode(s) stored" not in summary and "3 episode(s) stored in this folder" in summary
    assert {p.name for p in (tmp_path / "trajectories").iterdir()} == figures  # stale one gone

    wider = _config((GO,), 3, scenarios=(SCENARIO, "crossing"))
    wider = run_sweep(wider, tmp_path, progress=False, plots=False)
    assert wider.computed == 4  # GoStraight's episode 2 here, and 3 on crossing
    rows = read_csv(tmp_path / "episodes.csv")
    assert len(rows) == 8 and len({(r["scenario"], r["policy"], r["index"]) for r in rows}) == 8
    assert [r["scenario"] for r in rows][:3] == [SCENARIO] * 3  # this run's groups first
    assert rows[0]["policy"] == GO and rows[-1]["scenario"] == "crossing"
    groups = json.loads((tmp_path / "summary.json").read_text())["groups"]
    pairs = [(g["scenario"], g["policy"], g["episodes"]) for g in groups]
    assert pairs == [(SCENARIO, GO, 3), (SCENARIO, STILL, 2), ("crossing", GO, 3)]  # no empty pair


def test_every_column_has_a_unit_and_meaning(tmp_path):
    run_sweep(_config((GO,), 1), tmp_path, progress=False, plots=False)
    units = {r["column"]: r for r in read_csv(tmp_path / "columns.csv")}
    for table in ("episodes.csv", "robots.csv"):
        for column in read_csv(tmp_path / table)[0]:
            assert units[column]["meaning"], column
    assert units["effort"]["unit"] == "m^2/s" and units["makespan"]["unit"] == "s"
    assert set(COLUMNS) >= {c for c in units if not c.startswith(("ev_", "policy_"))}
    summary = (tmp_path / "summary.md").read_text()
    assert "effort [m^2/s]" in summary and "makespan [s]" in summary


def test_zero_width_intervals_say_so_with_their_n():
    assert format_estimate(bootstrap_interval([1 / 3] * 3)) == "0.33 (n=3, all equal)"
    assert format_estimate(bootstrap_interval([2.0])) == "2.00 (n=1, no interval)"
    assert format_estimate(bootstrap_interval([1.0, 2.0, 3.0])) == "2.00 [1.00, 3.00]"
    assert format_estimate(Estimate(0.5, 0.2, 0.8, 2), of=4) == "0.50 [0.20, 0.80] (n=2)"
    assert format_estimate(Estimate(None, None, None, 0)) == "-"

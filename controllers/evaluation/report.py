"""The sweep's summary: mean and 95 % interval per scenario and policy, as Markdown.

Rates of episodes (success) get Wilson intervals, everything else a percentile
bootstrap interval over episodes (:mod:`controllers.evaluation.stats`), which stays
within the values measured and so within the quantity's range. Makespan and
flowtime are averaged over the successful episodes only, and their cell
says over how many when that is fewer than all. Failed episodes (errors) are
left out of every metric, counted in the ``errors`` column and listed at the
end with their messages.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

from controllers.evaluation.splits import IN_DISTRIBUTION, split_of, training_of
from controllers.evaluation.stats import (
    BOOTSTRAP_RESAMPLES,
    Estimate,
    bootstrap_interval,
    wilson_interval,
)

# (column, heading) of the three tables; each column is an episode metric or timing.
# Units in the headings (controllers/evaluation/units.py): "/ep." is per episode.
OUTCOMES = (
    ("success", "success [rate]"),
    ("robot_success", "robot success [0-1]"),
    ("robot_collisions", "robot-robot coll. [contacts/ep.]"),
    ("obstacle_collisions", "robot-obstacle coll. [contacts/ep.]"),
    ("task_violations", "task violations [robots/ep.]"),
    ("timeouts", "timeouts [robots/ep.]"),
    ("stalled", "deadlocked robots [robots/ep.]"),
)
QUALITY = (
    ("makespan", "makespan [s]"),
    ("flowtime", "flowtime [s]"),
    ("path_length", "path length [m]"),
    ("effort", "effort [m^2/s]"),
    ("min_separation", "min separation [m]"),
)
COST = (
    ("act_ms_median", "act median [ms]"),
    ("act_ms_p99", "act p99 [ms]"),
    ("reset_s", "reset [s]"),
    ("ev_detect", "DET events [/ep.]"),
    ("ev_stop", "stops [/ep.]"),
    ("ev_deadlock", "deadlock events [/ep.]"),
)
_SUCCESS_ONLY = {"makespan", "flowtime"}


@dataclass
class GroupSummary:
    """The summary of one ``(scenario, policy)``.

    Attributes:
        scenario: scenario label.
        policy: policy name.
        episodes: episodes that ran to the end.
        errors: episodes that failed.
        estimates: metric -> :class:`Estimate`.
        split: the row's training split for the policy (:func:`~.splits.split_of`:
            ``not learned``, ``in-distribution family, held-out seeds``, ``held-out
            family``, ...).
    """

    scenario: str
    policy: str
    episodes: int
    errors: int
    estimates: dict[str, Estimate] = field(default_factory=dict)
    split: str = ""


def _value(record: dict[str, Any], key: str) -> Any:
    if key in (record.get("episode") or {}):
        return record["episode"][key]
    return (record.get("timing") or {}).get(key)


def summarize(
    records: Sequence[dict[str, Any]], scenarios: Sequence[str], policies: Sequence[str]
) -> list[GroupSummary]:
    """One :class:`GroupSummary` per scenario and policy, in the given order."""
    groups = []
    metrics = [k for k, _ in OUTCOMES + QUALITY + COST if k != "success"]
    for scenario in scenarios:
        for policy in policies:
            mine = [r for r in records if r["scenario"] == scenario and r["policy"] == policy]
            ok = [r for r in mine if r.get("status") == "ok"]
            g = GroupSummary(scenario, policy, len(ok), len(mine) - len(ok))
            g.split = split_of(scenario, training_of(policy))
            g.estimates["success"] = wilson_interval(
                sum(bool(_value(r, "success")) for r in ok), len(ok)
            )
            for key in metrics:
                g.estimates[key] = bootstrap_interval(_value(r, key) for r in ok)
            groups.append(g)
    return groups


def _num(x: float) -> str:
    a = abs(x)
    if x == 0:
        return "0"
    if a >= 100:
        return f"{x:.0f}"
    if a >= 10:
        return f"{x:.1f}"
    if a >= 0.01:
        return f"{x:.2f}"
    return f"{x:.3f}" if a >= 5e-4 else "0.000"


def format_estimate(e: Estimate, of: int | None = None) -> str:
    """``mean [low, high]``; ``-`` for no value.

    An interval of zero width (every value equal) reads ``mean (n=N, all equal)``
    and a single value ``mean (n=1, no interval)``, never as a certain
    ``[x, x]``; otherwise ``(n=N)`` follows when N is less than ``of``.
    """
    if e.mean is None:
        return "-"
    text = _num(e.mean)
    if e.n == 1:
        return f"{text} (n=1, no interval)"
    if e.low is not None and e.high is not None:
        if e.low == e.high:
            return f"{text} (n={e.n}, all equal)"
        text += f" [{_num(e.low)}, {_num(e.high)}]"
    if of is not None and e.n < of:
        text += f" (n={e.n})"
    return text


def _table(
    groups: Sequence[GroupSummary], cols: Sequence[tuple[str, str]], extra: bool
) -> list[str]:
    head = ["scenario", "policy", *(["episodes"] if extra else []), *(h for _, h in cols)]
    if extra:
        head += ["errors", "training split"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for g in groups:
        cells = [f"`{g.scenario}`", g.policy]
        if extra:
            cells.append(str(g.episodes))
        for key, _ in cols:
            of = g.episodes if key in _SUCCESS_ONLY else None
            cells.append(format_estimate(g.estimates[key], of))
        if extra:
            cells.append(str(g.errors) if g.errors else "0")
            cells.append(f"**{g.split}**" if g.split in IN_DISTRIBUTION else g.split)
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def error_lines(records: Sequence[dict[str, Any]], limit: int = 50) -> list[str]:
    """One Markdown bullet per failed episode (at most ``limit``)."""
    failed = [r for r in records if r.get("status") != "ok"]
    lines = [
        f"- `{r['scenario']}` / {r['policy']} / episode {r['index']} (seed {r['seed']}): "
        f"{r.get('error') or 'unknown error'}"
        for r in failed[:limit]
    ]
    if len(failed) > limit:
        lines.append(f"- ... and {len(failed) - limit} more (see the episode files)")
    return lines


def split_lines(groups: Sequence[GroupSummary]) -> list[str]:
    """One Markdown bullet per policy: what it was trained on (``not learned`` if nothing)."""
    lines = []
    for policy in dict.fromkeys(g.policy for g in groups):
        t = training_of(policy)
        lines.append(f"- {policy}: {t.describe() if t is not None else 'not learned'}")
    return lines


def training_meta(groups: Sequence[GroupSummary]) -> dict[str, Any]:
    """Per learned policy, its training split as plain data (for ``summary.json``)."""
    out: dict[str, Any] = {}
    for policy in dict.fromkeys(g.policy for g in groups):
        t = training_of(policy)
        if t is not None:
            out[policy] = {
                "checkpoint": t.checkpoint,
                "train_families": list(t.families),
                "train_scenarios": list(t.scenarios),
                "held_out_families": list(t.held_out),
                "train_seeds": list(t.train_seeds) if t.train_seeds else None,
                "seeds_disjoint_from_bench": t.seeds_disjoint,
            }
    return out


def markdown(
    groups: Sequence[GroupSummary], records: Sequence[dict[str, Any]], meta: dict[str, Any]
) -> str:
    """The summary as a Markdown document (``summary.md``)."""
    lines = ["# zonoenv bench: summary", ""]
    for key, value in meta.items():
        lines.append(f"- {key}: {value}")
    lines += [
        "",
        "Mean and 95 % interval over episodes (success: Wilson interval; others: percentile "
        f"bootstrap, {BOOTSTRAP_RESAMPLES:,} seeded resamples, which stays within the values "
        "measured). "
        "Collisions, timeouts and deadlocked robots (timed out, standing still for their last "
        "steps: the same test for every policy) are per episode; makespan and flowtime over the "
        "successful episodes; DET, stop and deadlock events are the policy's own log "
        "(AbstractionController). An interval of zero width reads `(n=N, all equal)`: the N "
        "episodes gave the same value, which says nothing of its spread. Effort is "
        "sum (v^2 + omega^2) tau [m^2/s, 1 rad counted as 1 m]; `/ep.` is per episode. "
        "Units of every table column: `columns.csv`; definitions: "
        "`controllers/evaluation/metrics.py`.",
        "",
        "## Training splits",
        "",
        *split_lines(groups),
        "",
        "The `training split` column of the outcomes: **bold** rows are in-distribution for "
        "that policy (a family it trained on, on layout seeds it never saw, or a fixed "
        "scenario it trained on); `held-out family` / `held-out scenario` rows it never saw.",
        "",
        "## Outcomes",
        "",
        *_table(groups, OUTCOMES, extra=True),
        "",
        "## Quality",
        "",
        *_table(groups, QUALITY, extra=False),
        "",
        "## Compute and controller events",
        "",
        *_table(groups, COST, extra=False),
        "",
    ]
    errors = error_lines(records)
    if errors:
        lines += [f"## Errors ({sum(r.get('status') != 'ok' for r in records)})", "", *errors, ""]
    return "\n".join(lines)


def summary_json(groups: Sequence[GroupSummary], meta: dict[str, Any]) -> str:
    """The summary as JSON (``summary.json``), for scripts."""
    data = {
        "meta": meta,
        "training": training_meta(groups),
        "groups": [asdict(g) for g in groups],
    }
    return json.dumps(data, indent=2, allow_nan=False) + "\n"


__all__ = [
    "GroupSummary",
    "error_lines",
    "format_estimate",
    "markdown",
    "split_lines",
    "summarize",
    "summary_json",
    "training_meta",
]

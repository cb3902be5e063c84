"""The sweep's figures, with matplotlib's Agg canvas (no display, no pyplot state).

* ``rates.png``: per scenario, each policy's success rate and collision rate
  (episodes with at least one contact), with Wilson 95 % intervals;
* ``makespan.png``: per scenario, the makespan distribution of each policy
  over its successful episodes (box plots);
* ``trajectories/<scenario>__<policy>.png``: the first stored episode of each
  scenario and policy on the scenario's map, contacts marked with a red x.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from controllers.evaluation.episodes import resolve_scenario, slug
from controllers.evaluation.stats import wilson_interval


def _figure(width: float, height: float, rows: int = 1, cols: int = 1) -> tuple[Any, Any]:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    return fig, fig.subplots(rows, cols, squeeze=False)


def short_label(label: str) -> str:
    """A policy label for a figure: ``package.module:Factory`` shows as ``Factory``."""
    return label.rsplit(":", 1)[1] if ":" in label and "." in label.split(":")[0] else label


def _ok(records: Sequence[dict], scenario: str, policy: str) -> list[dict]:
    return [
        r
        for r in records
        if r["scenario"] == scenario and r["policy"] == policy and r.get("status") == "ok"
    ]


def rates_figure(
    records: Sequence[dict], scenarios: Sequence[str], policies: Sequence[str], path: Path
) -> Path:
    """Success and collision rates per scenario and policy, to ``path``."""
    fig, axes = _figure(max(6.0, 1.2 * len(scenarios) * max(1, len(policies)) / 2), 6.5, rows=2)
    width = 0.8 / max(1, len(policies))
    x = np.arange(len(scenarios))
    panels = (
        ("success rate", lambda r: bool(r["episode"]["success"])),
        ("collision rate (episodes with a contact)", lambda r: r["episode"]["collisions"] > 0),
    )
    for ax, (title, hit) in zip(axes[:, 0], panels, strict=True):
        for k, policy in enumerate(policies):
            means, lows, highs = [], [], []
            for scenario in scenarios:
                ok = _ok(records, scenario, policy)
                e = wilson_interval(sum(hit(r) for r in ok), len(ok))
                m = e.mean if e.mean is not None else np.nan
                means.append(m)
                lows.append(max(0.0, m - e.low) if e.low is not None else 0.0)
                highs.append(max(0.0, e.high - m) if e.high is not None else 0.0)
            ax.bar(
                x + (k - (len(policies) - 1) / 2) * width,
                means,
                width,
                yerr=[lows, highs],
                capsize=2,
                label=short_label(policy),
            )
        ax.set_xticks(x, scenarios, rotation=15)
        ax.set_ylim(0, 1.05)
        ax.set_title(title)
        ax.grid(axis="y", alpha=0.3)
    fig.legend(
        *axes[0, 0].get_legend_handles_labels(),
        loc="outside upper center",
        ncols=min(5, len(policies)),
        fontsize=8,
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    return path


def makespan_figure(
    records: Sequence[dict], scenarios: Sequence[str], policies: Sequence[str], path: Path
) -> Path:
    """Makespan box plots per scenario (successful episodes), to ``path``."""
    cols = min(3, len(scenarios))
    rows = -(-len(scenarios) // cols)
    fig, axes = _figure(4.2 * cols, 3.4 * rows, rows=rows, cols=cols)
    for ax in axes.flat[len(scenarios) :]:
        ax.set_visible(False)
    for ax, scenario in zip(axes.flat, scenarios, strict=False):
        data = [
            [r["episode"]["makespan"] for r in _ok(records, scenario, p) if r["episode"]["success"]]
            for p in policies
        ]
        for k, values in enumerate(data):
            if values:
                ax.boxplot([values], positions=[k], widths=0.6)
            else:
                ax.text(
                    k, 0.5, "none", ha="center", va="center", transform=ax.get_xaxis_transform()
                )
        ax.set_xticks(range(len(policies)), [short_label(p) for p in policies], rotation=15)
        ax.set_xlim(-0.6, len(policies) - 0.4)
        ax.set_title(scenario, fontsize=10)
        ax.set_ylabel("makespan [s]")
        ax.grid(axis="y", alpha=0.3)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    return path


def trajectory_figure(record: dict, path: Path) -> Path:
    """The stored trajectory of ``record`` on its scenario's map, to ``path``."""
    from zonoenv.plotting import draw_scenario, draw_trajectories, new_figure

    scenario = resolve_scenario(record["scenario"], record["seed"])
    xy = np.asarray(record["trajectory"]["xy"], dtype=np.float64)
    poses = np.concatenate([xy, np.zeros((*xy.shape[:2], 1))], axis=2)
    fig, ax = new_figure(scenario, width=7.0)
    draw_scenario(ax, scenario, labels=scenario.n_robots <= 12)
    draw_trajectories(ax, poses, radii=[r.radius for r in scenario.robots])
    for contact in record["trajectory"]["contacts"]:
        ax.plot([contact[3]], [contact[4]], "x", color="red", ms=9, mew=2)
    e = record["episode"]
    ax.set_title(
        f"{record['scenario']} / {short_label(record['policy'])} / episode {record['index']}: "
        f"{e['reached']}/{e['n_robots']} reached, {e['collisions']} collision(s), "
        f"{e['duration']:.1f} s",
        fontsize=9,
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path


def write_plots(
    records: Sequence[dict], scenarios: Sequence[str], policies: Sequence[str], out: Path
) -> list[Path]:
    """All the figures, under ``out``; returns their paths (none without matplotlib)."""
    try:
        import matplotlib  # noqa: F401  (figures draw on Agg canvases; no backend is set)
    except ImportError:
        print("zonoenv bench: no plots (pip install 'zonoenv[render]' for matplotlib)")
        return []
    jobs: list[tuple[Any, tuple]] = [
        (rates_figure, (records, scenarios, policies, out / "rates.png")),
        (makespan_figure, (records, scenarios, policies, out / "makespan.png")),
    ]
    for scenario in scenarios:
        for policy in policies:
            stored = [r for r in _ok(records, scenario, policy) if r.get("trajectory")]
            if stored:
                first = min(stored, key=lambda r: r["index"])
                name = f"{slug(scenario)}__{slug(policy)}.png"
                jobs.append((trajectory_figure, (first, out / "trajectories" / name)))
    paths = []
    for draw, args in jobs:
        try:  # a figure that fails must not lose the tables and summary already written
            paths.append(draw(*args))
        except Exception as err:
            print(f"zonoenv bench: figure {args[-1]} failed: {type(err).__name__}: {err}")
    return paths


__all__ = [
    "makespan_figure",
    "rates_figure",
    "short_label",
    "trajectory_figure",
    "write_plots",
]

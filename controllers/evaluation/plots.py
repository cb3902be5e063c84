"""The sweep's figures, with matplotlib's Agg canvas (no display, no pyplot state).

* ``rates.png``: per scenario, each policy's success rate and collision rate
  (episodes with at least one contact), with Wilson 95 % intervals; every bar
  has its value and n printed on it, a bar at 0 is drawn as an outline with a
  mark at 0, and a group without episodes reads ``no episodes``;
* ``makespan.png``: per scenario, the makespan distribution of each policy
  over its successful episodes (box plots);
* ``trajectories/<scenario>__<policy>.png``: the first stored episode of each
  scenario and policy on the scenario's map, contacts marked with a red x;
  a figure of an episode no longer stored is deleted (:func:`remove_stale_figures`).
"""

from __future__ import annotations

import io
import os
import re
import stat
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from controllers.evaluation.episodes import resolve_scenario, slug
from controllers.evaluation.errors import BenchError
from controllers.evaluation.stats import wilson_interval

_FIGURE_NAME = re.compile(r"[A-Za-z0-9_.=+@-]+__[A-Za-z0-9_.=+@-]+\.png")


def _figure(width: float, height: float, rows: int = 1, cols: int = 1) -> tuple[Any, Any]:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    return fig, fig.subplots(rows, cols, squeeze=False)


def _save(fig: Any, path: Path, dpi: int, root: Path | None) -> Path:
    """``fig`` as PNG at ``path``, written inside ``root`` (default ``path``'s folder)
    by :func:`~controllers.evaluation.store.write_inside`: no link is followed."""
    from controllers.evaluation.store import write_inside

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return write_inside(path.parent if root is None else root, path, buf.getvalue())


def short_label(label: str) -> str:
    """A policy label for a figure: ``package.module:Factory[:kw]`` shows as ``Factory[:kw]``
    (and ``path/to/file.py:Factory`` likewise); names and ``name:kw`` are kept."""
    head, sep, rest = label.partition(":")
    if not sep or not ("." in head or "/" in head or "\\" in head):
        return label
    return rest


def _ok(records: Sequence[dict], scenario: str, policy: str) -> list[dict]:
    return [
        r
        for r in records
        if r["scenario"] == scenario and r["policy"] == policy and r.get("status") == "ok"
    ]


RATES_NOTE = (
    "Bars: fraction of the episodes that ran (value and n on each bar); whiskers: Wilson 95 % "
    "interval. Success: every robot reached its goal without any contact. Collision: at least "
    "one contact (robot-robot, robot-obstacle or wall)."
)


def rates_figure(
    records: Sequence[dict],
    scenarios: Sequence[str],
    policies: Sequence[str],
    path: Path,
    root: Path | None = None,
) -> Path:
    """Success and collision rates per scenario and policy (:func:`rates_plot`), to ``path``
    (inside ``root``, default its folder)."""
    return _save(rates_plot(records, scenarios, policies), path, 120, root)


def rates_plot(records: Sequence[dict], scenarios: Sequence[str], policies: Sequence[str]) -> Any:
    """The figure of :func:`rates_figure` (a matplotlib ``Figure``, not saved)."""
    fig, axes = _figure(max(6.0, 1.2 * len(scenarios) * max(1, len(policies)) / 2), 7.0, rows=2)
    width = 0.8 / max(1, len(policies))
    x = np.arange(len(scenarios))
    panels = (
        ("success rate", lambda r: bool(r["episode"]["success"])),
        ("collision rate (episodes with a contact)", lambda r: r["episode"]["collisions"] > 0),
    )
    colors = [f"C{k % 10}" for k in range(len(policies))]
    for ax, (title, hit) in zip(axes[:, 0], panels, strict=True):
        for k, policy in enumerate(policies):
            xs = x + (k - (len(policies) - 1) / 2) * width
            means, lows, highs, labels, counts = [], [], [], [], []
            for scenario in scenarios:
                ok = _ok(records, scenario, policy)
                e = wilson_interval(sum(hit(r) for r in ok), len(ok))
                m = e.mean if e.mean is not None else 0.0
                means.append(m)
                lows.append(max(0.0, m - e.low) if e.low is not None else 0.0)
                highs.append(max(0.0, e.high - m) if e.high is not None else 0.0)
                labels.append(f"{m:.2f}\nn={e.n}" if e.n else "no\nepisodes")
                counts.append(e.n)
            bars = ax.bar(
                xs,
                means,
                width,
                yerr=[lows, highs],
                capsize=2,
                color=colors[k],
                edgecolor=colors[k],
                linewidth=1.2,
                label=short_label(policy),
            )
            for bar, m, has in zip(bars, means, counts, strict=True):
                if not has:  # no episodes: no bar, only its text
                    bar.set_edgecolor("none")
                elif m == 0:  # a bar at 0: an outline, and a thick mark at 0
                    bar.set_facecolor("none")
                    ax.hlines(0.0, bar.get_x(), bar.get_x() + width, colors=colors[k], lw=3)
            for xi, m, hi, text in zip(xs, means, highs, labels, strict=True):
                ax.text(xi, m + hi + 0.02, text, ha="center", va="bottom", fontsize=6)
        ax.set_xticks(x, scenarios, rotation=15)
        ax.set_ylim(-0.04, 1.25)  # a mark at 0 stays clear of the axis
        ax.set_yticks(np.linspace(0, 1, 6))
        ax.set_title(title)
        ax.set_ylabel("fraction of episodes")
        ax.grid(axis="y", alpha=0.3)
    axes[-1, 0].set_xlabel("scenario")
    from matplotlib.patches import Patch

    handles = [Patch(facecolor=c, edgecolor=c) for c in colors]
    fig.legend(
        handles,
        [short_label(p) for p in policies],
        loc="outside upper center",
        ncols=min(5, len(policies)),
        fontsize=8,
        title="policy",
        title_fontsize=8,
    )
    fig.text(0.5, 0.0, RATES_NOTE, ha="center", va="bottom", fontsize=7, wrap=True)
    fig.get_layout_engine().set(rect=(0, 0.05, 1, 0.95))
    return fig


def makespan_figure(
    records: Sequence[dict],
    scenarios: Sequence[str],
    policies: Sequence[str],
    path: Path,
    root: Path | None = None,
) -> Path:
    """Makespan box plots per scenario (successful episodes), to ``path`` (inside ``root``,
    default its folder)."""
    cols = min(3, len(scenarios))
    rows = -(-len(scenarios) // cols)
    fig, axes = _figure(4.2 * cols, 3.4 * rows, rows=rows, cols=cols)
    fig.suptitle(
        "Makespan (last arrival) of the successful episodes: box = quartiles, line = median, "
        "whiskers = 1.5 IQR",
        fontsize=8,
    )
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
            text = f"n={len(values)}" if values else "no successful\nepisode"
            ax.text(
                k, 0.98, text, ha="center", va="top", fontsize=7, transform=ax.get_xaxis_transform()
            )
        ax.set_xticks(range(len(policies)), [short_label(p) for p in policies], rotation=15)
        ax.set_xlim(-0.6, len(policies) - 0.4)
        ax.set_title(scenario, fontsize=10)
        ax.set_xlabel("policy")
        ax.set_ylabel("makespan [s]")
        ax.grid(axis="y", alpha=0.3)
    return _save(fig, path, 120, root)


def trajectory_figure(record: dict, path: Path, root: Path | None = None) -> Path:
    """The stored trajectory of ``record`` on its scenario's map, to ``path`` (inside
    ``root``, default its folder)."""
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
    return _save(fig, path, 110, root)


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
        (rates_figure, (records, scenarios, policies, out / "rates.png", out)),
        (makespan_figure, (records, scenarios, policies, out / "makespan.png", out)),
    ]
    for scenario in scenarios:
        for policy in policies:
            stored = [r for r in _ok(records, scenario, policy) if r.get("trajectory")]
            if stored:
                first = min(stored, key=lambda r: r["index"])
                name = f"{slug(scenario)}__{slug(policy)}.png"
                jobs.append((trajectory_figure, (first, out / "trajectories" / name, out)))
    paths = []
    for draw, args in jobs:
        try:  # a figure that fails must not lose the tables and summary already written
            paths.append(draw(*args))
        except BenchError:  # a link or folder in the way: refused, as for every file
            raise
        except Exception as err:
            print(f"zonoenv bench: figure {args[-2]} failed: {type(err).__name__}: {err}")
    return paths


def remove_stale_figures(out: Path, keep: Sequence[Path]) -> list[Path]:
    """Delete the trajectory figures under ``out`` that are not in ``keep``; returns them.

    Only regular files named as the bench names them (``<scenario>__<policy>.png``)
    in a real ``trajectories`` folder (not a link) are candidates: a file the bench
    could not have written is left alone.
    """
    folder = out / "trajectories"
    try:
        if not stat.S_ISDIR(folder.lstat().st_mode):
            return []
        entries = list(os.scandir(folder))
    except OSError:
        return []
    kept = {Path(p).name for p in keep if Path(p).parent == folder}
    removed = []
    for entry in entries:
        if entry.name in kept or _FIGURE_NAME.fullmatch(entry.name) is None:
            continue
        try:
            if entry.is_file(follow_symlinks=False):
                os.unlink(entry.path)
                removed.append(Path(entry.path))
        except OSError:
            pass
    return removed


__all__ = [
    "RATES_NOTE",
    "makespan_figure",
    "rates_figure",
    "rates_plot",
    "remove_stale_figures",
    "short_label",
    "trajectory_figure",
    "write_plots",
]

"""Write ``docs/benchmarks.md`` (tables) and ``docs/figures/*.png`` (plots) from
``benchmarks/results/``: no number on that page is typed by hand.

Run from the repository root after a benchmark has written its JSON::

    python docs/gen_benchmarks.py

Every ``benchmarks/results/*.json`` gets a section: a known file its table (the
renderers below), any other file its top-level keys, so that a new result is never
left off silently. Each section says the command, the date and the machine the file
records. ``tests/test_docs.py`` checks the page is up to date with the files.
"""

from __future__ import annotations

import io
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
DOCS = ROOT / "docs"
PAGE = DOCS / "benchmarks.md"
PLOTS = DOCS / "figures"


def _n(x: Any, digits: int = 3) -> str:
    """A number for a table: ints with thousands separators, floats to ``digits``
    significant figures (no exponent below 1e6)."""
    if isinstance(x, bool) or x is None:
        return str(x)
    if isinstance(x, int):
        return f"{x:,}"
    if isinstance(x, float):
        if x != 0 and (abs(x) >= 1e6 or abs(x) < 1e-3):
            return f"{x:.{digits}g}"
        if abs(x) >= 10**digits:
            return f"{x:,.0f}"
        return f"{x:.{digits}g}"
    return str(x)


def _table(header: list[str], rows: list[list[Any]]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + " --- |" * len(header)]
    out += ["| " + " | ".join(_n(c) for c in row) + " |" for row in rows]
    return [*out, ""]


def _meta(d: dict[str, Any]) -> list[str]:
    """The command, date and machine a result file records, as one line."""
    meta = d.get("meta", {}) if isinstance(d.get("meta"), dict) else {}
    date = d.get("date_utc") or d.get("date") or meta.get("date") or "not recorded"
    machine = d.get("machine") or meta.get("machine") or "not recorded"
    if isinstance(machine, dict):
        machine = ", ".join(f"{k} {v}" for k, v in machine.items() if not isinstance(v, list))
    load = meta.get("load")
    parts = [f"date: {date}", f"machine: {machine}"]
    if load is not None:
        parts.append(f"load average: {_n(float(load))}")
    cmd = d.get("command")
    line = [f"*{'; '.join(parts)}.*", ""]
    if cmd:
        line = [f"`{cmd.strip()}`", "", *line]
    return line


PLOT = {"on": True}  # page(plots=False) only links the images (the test's check)


def _plot_bars(name: str, labels: list[str], values: list[float], xlabel: str) -> str | None:
    """A horizontal bar chart in ``docs/figures/NAME.png``; its Markdown image, or None
    without matplotlib."""
    if not PLOT["on"]:
        return f"![{name}](figures/{name}.png)"
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:  # pragma: no cover - the docs extra brings it through render
        return None
    PLOTS.mkdir(exist_ok=True)
    fig, ax = plt.subplots(figsize=(7, 0.45 * len(labels) + 1.2))
    ax.barh(labels[::-1], values[::-1], color="#4a78b5")
    ax.set_xscale("log")
    ax.set_xlabel(xlabel)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=80, metadata={"Software": None})
    plt.close(fig)
    path = PLOTS / f"{name}.png"
    if not path.is_file() or path.read_bytes() != buf.getvalue():  # `mkdocs serve` watches
        path.write_bytes(buf.getvalue())
    return f"![{name}](figures/{name}.png)"


def env_throughput(d: dict[str, Any]) -> list[str]:
    """`benchmarks/env_throughput.py`: the ParallelEnv and the batched env."""
    rows = [[k, v["steps_per_s"], d["targets_steps_per_s"].get(k, "-"), v["mean_live_agents"]]
            for k, v in d["results"].items()]  # fmt: skip
    out = ["ParallelEnv, random in-bounds actions, resets included:", ""]
    out += _table(["case", "steps/s", "target", "mean live robots"], rows)
    batched = d["batched_one_core"]
    rows = [[k, v["robot_steps_per_s"], v.get("live_robot_steps_per_s", "-"), v.get("rss_mb", "-")]
            for k, v in batched.items()]  # fmt: skip
    out += ["Batched, one core each (`robot-steps` = robots x copies x steps):", ""]
    out += _table(["case", "robot-steps/s", "live robot-steps/s", "RSS growth [MB]"], rows)
    speeds = [v["robot_steps_per_s"] for v in batched.values()]
    img = _plot_bars("env_throughput", list(batched), speeds, "robot-steps per second (log)")
    return out + ([img, ""] if img else [])


def bench_throughput(d: dict[str, Any]) -> list[str]:
    """`benchmarks/bench_throughput.py`: episodes per minute per backend."""
    rows = [[k, r["episodes"], r["episodes_per_min"], r["efficiency_vs_1_worker"],
             r["same_rows_as_1_worker"]] for k, r in d["runs"].items()]  # fmt: skip
    return _table(["run", "episodes", "episodes/min", "efficiency", "same rows"], rows)


def rows_table(columns: list[str]) -> Callable[[dict[str, Any]], list[str]]:
    """A renderer for files with a ``rows`` list: these columns of every row."""

    def render(d: dict[str, Any]) -> list[str]:
        return _table(columns, [[r.get(c, "-") for c in columns] for r in d["rows"]])

    return render


def qp_solvers(d: dict[str, Any]) -> list[str]:
    """`benchmarks/qp_solvers.py`: the CBF filter's QPs, exact enumeration vs quadprog."""
    cols = ["scenario", "batches", "median_constraints", "enumerate_total_ms",
            "quadprog_loop_total_ms", "max_abs_difference", "feasibility_agrees"]  # fmt: skip
    out = rows_table(cols)(d)
    total = [sum(r[k] for r in d["rows"]) for k in ("enumerate_total_ms", "quadprog_loop_total_ms")]
    return [*out, f"In total: enumeration {_n(total[0])} ms, quadprog {_n(total[1])} ms.", ""]


def online_latency(d: dict[str, Any]) -> list[str]:
    """`benchmarks/online_latency.py`: the whole-fleet ``act`` CPU time [ms] of both
    policies (interleaved episode by episode) and their per-robot-step ratio."""
    cols = ["scenario", "policy", "steps", "cpu_median_ms", "cpu_p99_ms", "cpu_max_ms",
            "wall_max_ms", "cpu_per_robot_step_median_ms", "ratio", "all arrived"]  # fmt: skip
    rows = []
    for r in d["rows"]:
        for pol in ("abstraction", "cbf"):
            f = r[pol]
            ratio = r["per_robot_step_ratio"] if pol == "abstraction" else "-"
            arrived = f"{r['all_arrived'][pol]}/{r['episodes']}"
            rows.append([r["scenario"], pol, *(f[c] for c in cols[2:8]), ratio, arrived])
    return _table(cols, rows)


RENDERERS: dict[str, tuple[str, Callable[[dict[str, Any]], list[str]]]] = {
    "env_throughput": ("Environment throughput", env_throughput),
    "online_latency": ("Online latency: the whole-fleet act against CBF", online_latency),
    "synthesis": ("Synthesis", rows_table(["case", "seconds", "peak_gb"])),
    "fallback_budget": (
        "The fallback search's flow budget",
        rows_table(
            [
                "scenario",
                "episodes",
                "runs",
                "flows_median",
                "flows_p99",
                "flows_max",
                "cpu_ms_per_million_flows",
                "cpu_max_ms",
            ]
        ),
    ),
    "replan_cost": (
        "Re-planning inside act",
        rows_table(
            [
                "episode",
                "arrived",
                "steps",
                "contacts",
                "act_cpu_s",
                "graph_layer_cpu_s",
                "syntheses_of_routes",
                "max_fleet_step_s",
            ]
        ),
    ),
    "replan_cost_before": (
        "Re-planning inside act, before (b12c045)",
        rows_table(
            [
                "episode",
                "arrived",
                "steps",
                "contacts",
                "act_cpu_s",
                "graph_layer_cpu_s",
                "syntheses_of_routes",
                "max_fleet_step_s",
            ]
        ),
    ),
    "families": (
        "Families",
        rows_table(
            [
                "family",
                "n_robots",
                "policy",
                "episodes",
                "success",
                "robot_success",
                "robot_collisions",
                "obstacle_collisions",
                "makespan",
            ]
        ),
    ),
    "bench_throughput": ("Sweep throughput", bench_throughput),
    "qp_solvers": ("CBF QP solvers", qp_solvers),
    "task_translation": (
        "LTLf translation (ltlf2dfa + MONA)",
        rows_table(["formula", "states", "atoms", "cold_ms", "disk_ms", "memory_us"]),
    ),
}


def _writer(name: str, d: dict[str, Any]) -> str:
    """The script that wrote ``NAME.json``: the one its ``command`` names, else ``NAME.py``."""
    words = str(d.get("command", "")).split()
    script = next((w for w in words if w.startswith("benchmarks/") and w.endswith(".py")), None)
    return script or f"benchmarks/{name.removesuffix('_before')}.py"


def section(name: str, d: dict[str, Any]) -> list[str]:
    """The page's section for ``benchmarks/results/NAME.json``."""
    title, render = RENDERERS.get(name, (name, None))
    out = [f"## {title}", "", f"From `benchmarks/results/{name}.json`, written by "
           f"`{_writer(name, d)}`.", ""]  # fmt: skip
    out += _meta(d)
    if render is None:
        return [*out, "Keys: " + ", ".join(f"`{k}`" for k in d) + ".", ""]
    return out + render(d)


def page(plots: bool = True) -> str:
    """The whole page's Markdown (and, with ``plots``, its plots, written as a side effect)."""
    PLOT["on"] = plots
    lines = [
        "# Benchmark figures",
        "",
        "Generated by `python docs/gen_benchmarks.py` from the JSON files the scripts in",
        "`benchmarks/` write to `benchmarks/results/`; rerun a script, then the generator.",
        "Each section gives the date and machine its file records: this project's",
        "figures come from a shared 2-core VM whose speed drifts, so compare figures of",
        "one file only. Older, dated notes (with the machine load of each run) are in the",
        "[measurement log](measurement-log.md); the policy comparison tables are the",
        "`zonoenv bench` summaries in the navigation.",
        "",
    ]
    for path in sorted(RESULTS.glob("*.json")):
        data = json.loads(path.read_text(encoding="utf-8"))
        if isinstance(data, dict):
            lines += section(path.stem, data)
    for path in sorted(RESULTS.glob("*.txt")):
        lines += [f"## {path.stem}", "", f"`benchmarks/results/{path.name}`:", "", "```text",
                  path.read_text(encoding="utf-8").rstrip(), "```", ""]  # fmt: skip
    return "\n".join(lines)


def main() -> int:
    """Write the page; returns the exit status."""
    PAGE.write_text(page(), encoding="utf-8")
    print(PAGE)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

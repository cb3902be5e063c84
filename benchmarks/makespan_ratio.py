"""Makespan of the paper's controller against CBF's on the same episodes, before and after.

Reads the episode tables (``*_episodes.csv`` or ``episodes.csv``) that ``zonoenv bench``
writes and prints, per scenario, the mean makespan of ``abstraction`` and of ``cbf`` over
the episodes both policies brought every robot home in, their ratio (the issue's
measure: mean over mean), how many episodes are over ``--limit`` times CBF's, and, with
``--before``, the same for an earlier table of the same sweep (same seed, same episode
indices). CBF rows are taken from the table itself or, if it has none (a run of
``--policies abstraction`` only), from ``--before``: CBF is deterministic, so the same
seed gives the same CBF episodes.

Usage::

    zonoenv bench --scenarios paper,crossing,circle_swap:n=8,circle_swap:n=16 \\
        --policies abstraction,cbf --episodes 20 --seed 5261 --workers 1 \\
        --start-noise 0.02,0.02,0.02 --start-time-jitter 0.5 --no-plots --out DIR
    python benchmarks/makespan_ratio.py DIR/episodes.csv \\
        --before benchmarks/results/arrival/families10_makespan_seed5261_episodes.csv
"""

from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

Table = dict[tuple[str, str], dict[int, float]]


def read(path: Path) -> Table:
    """``{(scenario, policy): {episode index: makespan [s] or nan}}`` of an episode table."""
    out: Table = {}
    with path.open(newline="") as f:
        for row in csv.DictReader(f):
            ms = float(row["makespan"]) if row["makespan"] else math.nan
            out.setdefault((row["scenario"], row["policy"]), {})[int(row["index"])] = ms
    return out


def ratio(abst: dict[int, float], cbf: dict[int, float], limit: float) -> str:
    """``mean / mean = ratio (over: k of n; not home: m)`` over the common episodes."""
    both = [i for i in sorted(abst) if i in cbf]
    ok = [i for i in both if not math.isnan(abst[i]) and not math.isnan(cbf[i])]
    if not ok:
        return "no episode home for both"
    a = sum(abst[i] for i in ok) / len(ok)
    c = sum(cbf[i] for i in ok) / len(ok)
    over = sum(abst[i] > limit * cbf[i] for i in ok)
    lost = len(both) - len(ok)
    tail = f", {lost} not all home" if lost else ""
    return f"{a:.2f} / {c:.2f} s = {a / c:.3f}x ({over} of {len(ok)} over {limit}x{tail})"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("after", type=Path, help="episode table of the run to report")
    parser.add_argument("--before", type=Path, help="episode table of the same sweep, earlier")
    parser.add_argument("--limit", type=float, default=1.2, help="ratio to count episodes over")
    ns = parser.parse_args()
    after = read(ns.after)
    before = read(ns.before) if ns.before else {}
    scenarios = list(dict.fromkeys(s for s, p in after if p == "abstraction"))
    for sc in scenarios:
        abst = after[(sc, "abstraction")]
        cbf = after.get((sc, "cbf")) or before.get((sc, "cbf"), {})
        line = f"{sc}: after {ratio(abst, cbf, ns.limit)}"
        if (sc, "abstraction") in before:
            old = {i: v for i, v in before[(sc, "abstraction")].items() if i in abst}
            line += f"; before {ratio(old, cbf, ns.limit)}"
        print(line)


if __name__ == "__main__":
    main()

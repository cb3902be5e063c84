"""Per scenario, from ``zonoenv bench`` episode tables: episodes with every robot home,
robots home, contacts, and the arrival layer's refuge / resume / unresolved counts.

Reads one or more ``episodes.csv`` (a bench's ``--out`` folder holds one), each given
as ``LABEL=PATH``, and prints one Markdown row per table and scenario. It is the table
of ``docs/arrival.md``'s refuge ping-pong section (before/after on the same episodes).

Usage::

    python benchmarks/episode_outcomes.py before=out/b_before/episodes.csv \\
        after=out/b_after/episodes.csv
"""

from __future__ import annotations

import argparse
import csv
import sys
from collections import defaultdict
from pathlib import Path

COUNTS = ("ev_refuge", "ev_resume", "ev_unresolved", "ev_recover")


def summarise(path: Path, policy: str = "abstraction") -> dict[str, dict[str, int]]:
    """Per scenario label: ``episodes``, ``all_home`` (every robot reached its goal),
    ``robots``, ``home``, ``contacts`` (the env's collision count) and ``COUNTS``.

    Raises:
        ValueError: a row lacks one of the columns read, or the table has no row of
            ``policy``.
    """
    out: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))
    with path.open(newline="") as f:
        for row in csv.DictReader(f):
            if row.get("policy") != policy:
                continue
            try:
                n, reached = int(row["n_robots"]), int(row["reached"])
                s = out[row["scenario"]]
                s["episodes"] += 1
                s["all_home"] += int(reached == n)
                s["robots"] += n
                s["home"] += reached
                s["contacts"] += int(row["collisions"])
                for c in COUNTS:
                    s[c] += int(row[c])
            except (KeyError, ValueError) as err:
                raise ValueError(f"{path}: row {row.get('index')!r}: {err!r}") from err
    if not out:
        raise ValueError(f"{path}: no episode of policy {policy!r}")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("tables", nargs="+", help="LABEL=PATH of an episodes.csv")
    ap.add_argument("--policy", default="abstraction")
    args = ap.parse_args(argv)
    print("| table | scenario | all home | robots home | contacts | refuge | resume "
          "| unresolved | recover |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|")
    for spec in args.tables:
        label, sep, path = spec.partition("=")
        if not sep:
            ap.error(f"tables: {spec!r} is not LABEL=PATH")
        for sc, s in sorted(summarise(Path(path), args.policy).items()):
            print(f"| {label} | `{sc}` | {s['all_home']}/{s['episodes']} | "
                  f"{s['home']}/{s['robots']} | {s['contacts']} | "
                  + " | ".join(str(s[c]) for c in COUNTS) + " |")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""CPU time of one new layout of a generator copy of the vector env, by stage.

What is timed (``time.process_time``, this process, one thread): ``Layouts.next_layout``
of a ``vector_env`` copy of ``SCENARIO`` (default ``random:n_robots=10``), which draws the
layout and episode seeds, generates and validates the scenario and builds the ZonoEnv
that holds the layout; and, on the same layout seeds, the generator alone (the
scenario built and validated) and the validation of a finished scenario again
(``validate``, its cached geometry already made). Each figure is the best of
``--rounds`` rounds of ``--layouts`` layouts (after ``--warm`` layouts that load the
compiled kernels), in ms per layout.

Usage: ``python benchmarks/layout_cost.py [--scenario random:n_robots=10] [--layouts 60]
[--rounds 3] [--warm 15] [--out PATH]``. Prints one JSON line; ``--out`` also writes it.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np


def measure(scenario: str, layouts: int, rounds: int, warm: int) -> dict:
    """``{"next_layout_ms", "generator_ms", "validate_ms"}``: best round, ms per layout."""
    from zonoenv.layout_stream import seeded
    from zonoenv.scenario import load
    from zonoenv.scenario.validate import validate
    from zonoenv.vector_layouts import Layouts

    lay = Layouts(scenario, 1, {})
    lay.seed_generator(0, 0)
    for _ in range(warm):
        lay.next_layout(0)
    best = {"next_layout_ms": np.inf, "generator_ms": np.inf, "validate_ms": np.inf}
    for r in range(rounds):
        lay.seed_generator(0, 1000 + r)
        state = lay.rngs[0].bit_generator.state
        cpu = time.process_time()
        for _ in range(layouts):
            lay.next_layout(0)
        best["next_layout_ms"] = min(
            best["next_layout_ms"], (time.process_time() - cpu) / layouts * 1e3
        )
        rng = np.random.default_rng()
        rng.bit_generator.state = state
        specs = [seeded(scenario, int(rng.integers(0, 2**31 - 1, 2)[0])) for _ in range(layouts)]
        cpu = time.process_time()
        made = [load(s) for s in specs]
        best["generator_ms"] = min(
            best["generator_ms"], (time.process_time() - cpu) / layouts * 1e3
        )
        cpu = time.process_time()
        for s in made:
            validate(s)
        best["validate_ms"] = min(best["validate_ms"], (time.process_time() - cpu) / layouts * 1e3)
    return best


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="random:n_robots=10")
    parser.add_argument("--layouts", type=int, default=60)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--warm", type=int, default=15)
    parser.add_argument("--out", type=Path)
    a = parser.parse_args(argv)
    out = {
        "scenario": a.scenario,
        "layouts": a.layouts,
        "rounds": a.rounds,
        "when": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "load_average": os.getloadavg()[0],
        **measure(a.scenario, a.layouts, a.rounds, a.warm),
    }
    line = json.dumps(out)
    print(line)
    if a.out:
        a.out.write_text(line + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

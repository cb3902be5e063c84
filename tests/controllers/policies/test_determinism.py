"""The same bench run twice, once beside busy processes, gives identical episode records.

Every budget of the controller is a count (the complete fallback search of problem
(11) spends flows, not seconds), so machine load cannot change a decision. The bench
runs ``circle_swap:n=8`` (whose episodes run the fallback search, measured in
``benchmarks/fallback_budget.py``) with the abstraction controller, once on a quiet
machine and once beside two processes that spin on the CPU, and compares every stored
record but what is measured in wall time (``timing``), where and when it ran, and the
checksum over them.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

MEASURED = ("timing", "worker", "finished_at", "checksum")
CLI = "import sys; from zonoenv.cli import main; sys.exit(main())"
SPIN = "import time\nend = time.time() + 900\nwhile time.time() < end:\n    pass\n"


def bench(out: Path, cache: Path) -> dict[str, dict]:
    """Run the bench into ``out``; the records by path, without what is measured."""
    env = {**os.environ, "ZONOENV_CACHE": str(cache)}
    cmd = [sys.executable, "-c", CLI, "bench", "--scenarios", "circle_swap:n=8"]
    cmd += ["--policies", "abstraction", "--episodes", "2", "--workers", "1", "--seed", "7"]
    cmd += ["--trajectories", "2", "--no-plots", "--quiet", "--out", str(out)]
    subprocess.run(cmd, check=True, env=env, timeout=1500)
    records = {}
    for path in sorted((out / "episodes").glob("*/*/*.json")):
        record = json.loads(path.read_text())
        assert record["status"] == "ok", record.get("error")
        records[str(path.relative_to(out))] = {k: v for k, v in record.items() if k not in MEASURED}
    return records


@pytest.mark.slow
def test_bench_records_do_not_depend_on_machine_load(tmp_path):
    cache = tmp_path / "cache"
    quiet = bench(tmp_path / "quiet", cache)
    spinners = [subprocess.Popen([sys.executable, "-c", SPIN]) for _ in range(2)]
    try:
        busy = bench(tmp_path / "busy", cache)
    finally:
        for p in spinners:
            p.kill()
            p.wait()
    assert len(quiet) == 2 and quiet.keys() == busy.keys()
    for key in quiet:
        assert quiet[key] == busy[key], key
    assert all(r["trajectory"] for r in quiet.values())  # whole trajectories compared

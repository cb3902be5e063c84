"""``--backend ray`` on a local Ray with 2 CPUs gives the same rows as the process backend."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from controllers.evaluation.metrics import TIMING_COLUMNS
from controllers.evaluation.tables import read_csv
from tests.controllers.evaluation.helpers import HELPERS

pytest.importorskip("ray")

ROOT = Path(__file__).resolve().parents[3]


def _bench(out: Path, cache: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "zonoenv.cli", "bench", *args, "--out", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "ZONOENV_CACHE": str(cache)},
    )


def _without_timing(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in rows]


@pytest.mark.slow  # Ray's start alone takes about 7 s here
def test_ray_backend_gives_the_same_rows_as_the_process_backend(tmp_path):
    sweep = (
        "--scenarios",
        "circle_swap:n=2,circle_swap:n=3,radius=1.0",
        "--policies",
        f"offline,{HELPERS}:GoStraight,{HELPERS}:Raising",
        "-k",
        "2",
        "-w",
        "2",
        "-q",
        "--no-plots",
        "--max-cycles",
        "80",
    )
    cache = tmp_path / "cache"
    proc = _bench(tmp_path / "process", cache, *sweep, "--backend", "process")
    assert proc.returncode == 1, proc.stderr  # Raising fails, on purpose
    ray = _bench(tmp_path / "ray", cache, *sweep, "--backend", "ray")
    assert ray.returncode == 1, ray.stderr
    for table in ("episodes.csv", "robots.csv"):
        a = read_csv(tmp_path / "process" / table)
        b = read_csv(tmp_path / "ray" / table)
        assert len(a) == len(b) > 0
        assert _without_timing(a) == _without_timing(b)
    rows = read_csv(tmp_path / "ray" / "episodes.csv")
    assert len(rows) == 12 and sum(r["status"] == "error" for r in rows) == 4
    assert {r["status"] for r in rows if r["policy"] == "offline"} == {"ok"}
    assert "Ray" not in "".join(r["error"] for r in rows)  # task errors, not Ray failures

"""``zonoenv bench`` as a user runs it: a subprocess, its files, and resuming after a kill."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from controllers.evaluation.cli import build_parser, set_synth_workers
from controllers.evaluation.errors import BenchError
from controllers.evaluation.runner import worker_environment
from controllers.evaluation.tables import read_csv
from tests.controllers.evaluation.helpers import HELPERS

ROOT = Path(__file__).resolve().parents[3]
# Run like the console script, and report whether Ray was imported by the command.
_RUN = (
    "import sys, zonoenv.cli; rc = zonoenv.cli.main(sys.argv[1:]); "
    "print('RAY_IMPORTED', 'ray' in sys.modules); sys.exit(rc)"
)


def _bench(*args: str, timeout: float = 120, **kw) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", _RUN, "bench", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
        env={**os.environ, "ZONOENV_PROGRESS": "1"},
        **kw,
    )


def _popen(*args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-c", _RUN, "bench", *args],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own process group: the signal reaches the workers too
        # a test run in the background inherits SIGINT ignored; the command must see it
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )


def _episode_files(out: Path) -> dict[str, int]:
    return {str(p.relative_to(out)): p.stat().st_mtime_ns for p in out.rglob("episodes/**/*.json")}


def _wait_for_files(out: Path, n: int, proc: subprocess.Popen, timeout: float = 60) -> None:
    deadline = time.monotonic() + timeout
    while len(_episode_files(out)) < n:
        assert proc.poll() is None, proc.stderr.read()
        assert time.monotonic() < deadline, "no episodes were written"
        time.sleep(0.05)


def test_tiny_sweep_end_to_end(tmp_path):
    go, still = f"{HELPERS}:GoStraight", f"{HELPERS}:StandStill"
    scenarios = "circle_swap:n=2,random:n_robots=3,n_obstacles=2,size=6"
    res = _bench(
        *("--scenarios", scenarios, "--policies", f"{go},{still}", "-k", "2", "-w", "2"),
        *("--max-cycles", "60", "--out", str(tmp_path)),
    )
    assert res.returncode == 0, res.stderr
    assert "RAY_IMPORTED False" in res.stdout  # the process backend never imports Ray
    assert re.search(r"bench\b.*8/8", res.stderr)  # the progress bar (tqdm's or ours)
    assert "## Outcomes" in res.stdout  # the summary is printed ...
    summary = (tmp_path / "summary.md").read_text()  # ... and written
    assert "| scenario | policy | episodes | success [rate] |" in summary
    assert summary.count(f"| {go} |") == 6  # 2 scenarios x 3 tables
    assert "## Errors" not in summary
    groups = json.loads((tmp_path / "summary.json").read_text())["groups"]
    assert len(groups) == 4 and all(g["episodes"] == 2 for g in groups)

    rows = read_csv(tmp_path / "episodes.csv")
    assert len(rows) == 8 and {r["status"] for r in rows} == {"ok"}
    assert {"success", "makespan", "min_separation", "act_ms_p99", "deadlocks"} <= set(rows[0])
    seeds: dict[tuple, set] = {}
    for r in rows:
        seeds.setdefault((r["scenario"], r["index"]), set()).add(r["seed"])
    assert all(len(s) == 1 for s in seeds.values())  # the same episodes for both policies
    layouts = {r["scenario_name"] for r in rows if r["scenario"].startswith("random")}
    assert len(layouts) == 2  # a new random layout per episode, shared by the policies
    still_rows = [r for r in rows if r["policy"] == still]
    assert {r["timeouts"] for r in still_rows if r["scenario"] == "circle_swap:n=2"} == {"2"}
    robots = read_csv(tmp_path / "robots.csv")
    assert len(robots) == 2 * (2 * 2 + 2 * 3)
    assert {r["outcome"] for r in robots} <= {"reached", "collided", "timeout"}

    for name in ("rates.png", "makespan.png"):
        assert (tmp_path / name).stat().st_size > 1000
    figures = sorted(p.name for p in (tmp_path / "trajectories").iterdir())
    assert len(figures) == 4 and figures[0].endswith(".png")


def test_resume_after_interruption_gives_exactly_k_episodes(tmp_path):
    slow = f"{HELPERS}:Slow"  # about 1.3 s per episode
    args = ("--scenarios", "circle_swap:n=2", "--policies", slow, "-w", "2", "--no-plots")
    args = (*args, "--max-cycles", "50", "--start-time-jitter", "0", "--out", str(tmp_path))

    # Ctrl-C: the whole group gets SIGINT; finished episodes stay, the command says so.
    proc = _popen(*args, "-k", "6")
    _wait_for_files(tmp_path, 1, proc)
    os.killpg(proc.pid, signal.SIGINT)
    assert proc.wait(timeout=30) == 130
    assert "Run the same command again" in proc.stderr.read()
    proc.stderr.close()

    # A hard kill of the command and its workers.
    before = len(_episode_files(tmp_path))
    proc = _popen(*args, "-k", "6")
    _wait_for_files(tmp_path, before + 1, proc)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    proc.stderr.close()
    kept = _episode_files(tmp_path)
    assert 2 <= len(kept) < 6
    for path in kept:  # every file written is whole
        assert json.loads((tmp_path / path).read_text())["status"] == "ok"

    # Rerun with a larger K: only the missing episodes run (one deleted by hand among them).
    deleted = sorted(kept)[0]
    (tmp_path / deleted).unlink()
    del kept[deleted]
    res = _bench(*args, "-k", "7", "-q")
    assert res.returncode == 0, res.stderr
    assert f"({7 - len(kept)} run now, 0 failed)" in res.stderr
    files = _episode_files(tmp_path)
    assert len(files) == 7 and deleted in files
    assert all(files[p] == t for p, t in kept.items())  # finished episodes were not rerun
    rows = read_csv(tmp_path / "episodes.csv")
    assert sorted(int(r["index"]) for r in rows) == list(range(7))  # exactly K, no duplicate


def test_synth_workers_reach_the_episode_workers(monkeypatch):
    monkeypatch.setenv("ZONOENV_WORKERS", "restored after the test")
    monkeypatch.delenv("ZONOENV_WORKERS")
    assert worker_environment()["ZONOENV_WORKERS"] == "1"  # default: in the episode's worker
    with pytest.raises(BenchError, match=r"--synth-workers: .*'lots'"):
        set_synth_workers("lots")
    assert "ZONOENV_WORKERS" not in os.environ  # a refused value changes nothing
    set_synth_workers("ray:auto")
    assert worker_environment()["ZONOENV_WORKERS"] == "ray:auto"
    args = build_parser("zonoenv bench").parse_args(["--synth-workers", "3"])
    assert args.synth_workers == "3"

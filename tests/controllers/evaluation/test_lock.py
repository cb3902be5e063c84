"""One bench per output folder: a second one refuses, naming the folder and the PID."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from controllers.evaluation import BenchError, SweepConfig, run_sweep
from controllers.evaluation.lock import LOCK_NAME, PID_NAME, folder_lock
from controllers.evaluation.store import EpisodeStore
from tests.controllers.evaluation.helpers import HELPERS

ROOT = Path(__file__).resolve().parents[3]
_HOLD = (
    "import sys, time; from controllers.evaluation.lock import folder_lock\n"
    "with folder_lock(sys.argv[1]):\n"
    "    print('held', flush=True); time.sleep(60)\n"
)


def _config(**kw) -> SweepConfig:
    return SweepConfig(
        scenarios=("circle_swap:n=2",),
        policies=(f"{HELPERS}:GoStraight",),
        episodes=1,
        workers=1,
        max_cycles=10,
        **kw,
    )


def test_a_second_bench_on_a_held_folder_refuses(tmp_path):
    holder = subprocess.Popen(
        [sys.executable, "-c", _HOLD, str(tmp_path)], cwd=ROOT, stdout=subprocess.PIPE, text=True
    )
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(BenchError) as caught:
            run_sweep(_config(), tmp_path, progress=False, plots=False)
        message = str(caught.value)
        assert repr(str(tmp_path)) in message and f"PID {holder.pid}" in message
        assert "in use by another zonoenv bench" in message
        assert not (tmp_path / "episodes").exists()  # refused before anything was written
        argv = ["bench", "--scenarios", "circle_swap:n=2", "--policies", f"{HELPERS}:GoStraight"]
        res = subprocess.run(
            [sys.executable, "-m", "zonoenv.cli", *argv, "-k", "1", "-q", "--out", str(tmp_path)],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert res.returncode == 2, res.stderr
        assert f"PID {holder.pid}" in res.stderr and "Traceback" not in res.stderr
    finally:
        holder.kill()
        holder.wait()
    # the holder is gone (killed): its lock went with it, the folder is free
    assert run_sweep(_config(), tmp_path, progress=False, plots=False).computed == 1


def test_a_stale_lock_file_of_a_dead_process_is_taken_over(tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], **_out())
    (tmp_path / LOCK_NAME).write_text(dead.stdout)
    result = run_sweep(_config(), tmp_path, progress=False, plots=False)
    assert result.computed == 1 and result.errors == 0


def _out(check: bool = True) -> dict:
    return {"capture_output": True, "text": True, "check": check, "timeout": 60}


def test_the_lock_is_reentrant_in_one_process_and_exclusive_across_opens(tmp_path):
    with folder_lock(tmp_path), folder_lock(tmp_path):  # run_sweep holds it around run_episodes
        assert (tmp_path / PID_NAME).read_text().strip() == str(os.getpid())
        other = subprocess.run(  # another process is refused while this one holds it
            [sys.executable, "-c", _HOLD, str(tmp_path)], cwd=ROOT, **_out(check=False)
        )
        assert other.returncode == 1 and f"PID {os.getpid()}" in other.stderr
    assert not (tmp_path / PID_NAME).exists()  # released: no holder to name
    with folder_lock(tmp_path):  # taken again
        pass


def test_temporaries_of_a_killed_writer_are_removed_at_the_next_run(tmp_path):
    config = _config()
    store = EpisodeStore(tmp_path)
    store.check_manifest(config.manifest())  # a killed sweep wrote its sweep.json first
    folder = store.path(config.specs()[0]).parent
    folder.mkdir(parents=True)
    stale = [folder / ".00000.json.999999.tmp", tmp_path / ".episodes.csv.999999.tmp"]
    for path in stale:
        path.write_text("{")
    old = time.time() - 5
    for path in stale:
        os.utime(path, (old, old))
    run_sweep(config, tmp_path, progress=False, plots=False)
    assert not any(p.exists() for p in stale)
    assert not list(tmp_path.rglob("*.tmp"))

"""``zonoenv bench`` killed with SIGKILL leaves no process behind (workers, resource tracker)."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.controllers.evaluation.helpers import HELPERS

ROOT = Path(__file__).resolve().parents[3]

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")


def _stat(pid: int) -> tuple[int, str] | None:
    """``(parent pid, state)`` of ``pid`` from /proc, or None if it is gone."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2 :].split()  # the name may hold spaces and parentheses
    return int(fields[1]), fields[0]


def _alive(pid: int) -> bool:
    st = _stat(pid)
    return st is not None and st[1] not in ("Z", "X")  # a zombie has ended


def _descendants(root: int) -> set[int]:
    """Every live process below ``root``, walking the parent links in /proc."""
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            st = _stat(int(entry.name))
            if st is not None:
                children.setdefault(st[0], []).append(int(entry.name))
    out, todo = set(), [root]
    while todo:
        for child in children.get(todo.pop(), ()):
            if child not in out:
                out.add(child)
                todo.append(child)
    return {p for p in out if _alive(p)}


def test_sigkill_of_bench_leaves_no_process_behind(tmp_path):
    args = ["--scenarios", "circle_swap:n=2", "--policies", f"{HELPERS}:Slow", "-k", "8"]
    args += ["-w", "2", "--no-plots", "-q", "--max-cycles", "50", "--out", str(tmp_path)]
    proc = subprocess.Popen(
        [sys.executable, "-m", "zonoenv.cli", "bench", *args],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,  # the group only to clean up if the test fails
    )
    try:
        deadline = time.monotonic() + 90
        started: set[int] = set()
        while time.monotonic() < deadline:  # both workers and the resource tracker are up
            assert proc.poll() is None, "bench ended before it could be killed"
            started |= _descendants(proc.pid)
            if len(started) >= 3 and list(tmp_path.rglob("episodes/**/*.json")):
                break
            time.sleep(0.05)
        assert len(started) >= 3, started  # two workers and the resource tracker
        names = {pid: Path(f"/proc/{pid}/cmdline").read_bytes() for pid in started}
        assert any(b"resource_tracker" in c for c in names.values()), names
        os.kill(proc.pid, signal.SIGKILL)  # the driver only, not its group
        proc.wait(timeout=10)
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and any(_alive(p) for p in started):
            time.sleep(0.1)
        left = {p: names[p] for p in started if _alive(p)}
        assert not left, f"still running after the driver's SIGKILL: {left}"
    finally:
        if proc.poll() is None:
            proc.kill()
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(proc.pid, signal.SIGKILL)


def test_a_worker_whose_driver_is_already_gone_exits_at_once():
    code = (
        "import os, time; from controllers.evaluation.runner import die_with_parent\n"
        "die_with_parent(os.getppid() + 1_000_000)  # not its parent: the driver has gone\n"
        "print('still running')"
    )
    res = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert res.returncode == 1 and "still running" not in res.stdout, res.stderr

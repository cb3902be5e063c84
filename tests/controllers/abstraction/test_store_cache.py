"""The controller cache's faults: unusable folders, stale temp files, its location."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import pytest

import controllers.abstraction as A
from controllers.abstraction import store
from zonoenv import fileio

from .conftest import PROBLEM

ROOT = Path(__file__).resolve().parents[3]


def _files(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


def _read_only_folder(tmp_path: Path) -> Path:
    """A folder this process cannot write: chmod 555, or (as root) /sys/kernel."""
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(0o555)
    try:
        (d / "probe").write_bytes(b"")
    except OSError:
        return d
    (d / "probe").unlink()  # root ignores permissions: use a read-only file system
    if os.path.isdir("/sys/kernel") and not os.access("/sys/kernel", os.W_OK):
        return Path("/sys/kernel")
    try:
        open("/sys/kernel/zonoenv-probe", "wb").close()
    except OSError:
        return Path("/sys/kernel")
    pytest.skip("no read-only folder available")  # pragma: no cover


def _count_builds(ctrl):
    calls = []

    def build():
        calls.append(1)
        return ctrl

    return calls, build


def test_read_only_folder_falls_back_to_memory_with_one_warning(ctrl, tmp_path):
    folder = _read_only_folder(tmp_path)
    before = _files(tmp_path)
    cache = A.ControllerCache(folder)
    calls, build = _count_builds(ctrl)
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        for variant in (1, 2, 1, 2):
            cache.get_or_build({"problem": PROBLEM, "variant": variant}, build)
    ours = [w for w in seen if issubclass(w.category, store.ControllerCacheWarning)]
    assert len(ours) == 1 and "in memory" in str(ours[0].message)
    assert cache.in_memory and len(calls) == 2 and cache.hits == 2
    assert _files(tmp_path) == before  # nothing written anywhere
    assert not any(name.endswith(".zctl") for name in os.listdir(folder))


def test_cache_env_naming_a_file_falls_back_with_a_warning(ctrl, tmp_path, monkeypatch):
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("a file")
    monkeypatch.setenv("ZONOENV_CACHE", str(blocker))
    cache = A.ControllerCache()
    assert cache.directory == blocker
    calls, build = _count_builds(ctrl)
    with pytest.warns(store.ControllerCacheWarning, match="not a folder"):
        cache.get_or_build({"problem": PROBLEM}, build)
    cache.get_or_build({"problem": PROBLEM}, build)
    assert len(calls) == 1 and cache.hits == 1
    assert blocker.read_text() == "a file"
    # a path below a file cannot be created either
    below = A.ControllerCache(blocker / "sub")
    with pytest.warns(store.ControllerCacheWarning, match="cannot be created"):
        below.get_or_build({"problem": PROBLEM}, build)


def test_cache_entry_that_is_a_folder_is_rebuilt_in_memory(ctrl, tmp_path):
    cache = A.ControllerCache(tmp_path)
    producer = {"problem": PROBLEM}
    cache.path(store.producer_hash(producer)).mkdir()
    calls, build = _count_builds(ctrl)
    with pytest.warns(store.ControllerCacheWarning):
        cache.get_or_build(producer, build)
    assert len(calls) == 1


def test_cache_location_follows_xdg_and_zonoenv_cache(monkeypatch, tmp_path):
    monkeypatch.delenv("ZONOENV_CACHE", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    if sys.platform.startswith("linux"):
        assert store.default_cache_dir() == tmp_path / "xdg" / "zonoenv"
    monkeypatch.setenv("ZONOENV_CACHE", str(tmp_path / "mine"))
    assert store.default_cache_dir() == tmp_path / "mine"


def _orphan(folder: Path, target: str) -> Path:
    """A temp file left by a writer killed with SIGKILL (a real, dead process)."""
    code = (
        "import os, signal, sys\n"
        "from pathlib import Path\n"
        "from zonoenv.fileio import temp_path\n"
        "p = temp_path(Path(sys.argv[1]) / sys.argv[2])\n"
        "p.write_bytes(b'half a controller')\n"
        "print(p, flush=True)\n"
        "os.kill(os.getpid(), signal.SIGKILL)\n"
    )
    run = subprocess.run(
        [sys.executable, "-c", code, str(folder), target],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=60,
    )
    assert run.returncode == -signal.SIGKILL
    path = Path(run.stdout.strip())
    assert path.is_file() and path.parent == folder
    return path


def test_temp_files_of_killed_writers_are_cleaned_on_the_next_run(ctrl, tmp_path):
    cache_dir = tmp_path / "cache"
    cache_dir.mkdir()
    dead = _orphan(cache_dir, "abc.zctl")
    live = cache_dir / f".abc.zctl.{os.getppid()}.0badc0de.tmp"  # a running writer's
    live.write_bytes(b"in progress")
    old = cache_dir / f".abc.zctl.{os.getppid()}.tmp"  # a running PID, but stale by age
    old.write_bytes(b"ancient")
    stamp = time.time() - 2 * fileio.STALE_SECONDS
    os.utime(old, (stamp, stamp))
    A.ControllerCache(cache_dir).get_or_build({"problem": PROBLEM}, lambda: ctrl)
    assert not dead.exists() and not old.exists() and live.exists()


def test_temp_names_carry_the_pid_and_never_collide(tmp_path):
    names = {fileio.temp_path(tmp_path / "x.zctl").name for _ in range(100)}
    assert len(names) == 100
    assert all(f".{os.getpid()}." in n and n.endswith(".tmp") for n in names)


def test_synth_cleans_its_own_stale_temp_beside_out(tmp_path):
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    dead = _orphan(out_dir, "c.zctl")
    other = _orphan(out_dir, "other.zctl")  # another target's temp: not synth's business
    problem = ROOT / "examples" / "problems" / "scots_unicycle_1x1.toml"
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "zonoenv.cli",
            "synth",
            str(problem),
            "--out",
            str(out_dir / "c.zctl"),
            "--quiet",
        ],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=300,
    )
    assert run.returncode == 0, run.stderr
    assert not dead.exists() and other.exists()
    assert _files(tmp_path) == sorted(["out", "out/c.zctl", f"out/{other.name}"])
    A.load(out_dir / "c.zctl")


def test_failed_write_leaves_no_temp(ctrl, tmp_path, monkeypatch):
    def boom(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(fileio.os, "replace", boom)
    with pytest.raises(OSError, match="disk full"):
        A.save(ctrl, tmp_path / "c.zctl", producer={"x": 1})
    assert _files(tmp_path) == []

"""The bench writes only regular files it created inside ``--out``: no link is followed,
and a folder that is not a bench folder is refused before anything in it is touched."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from controllers.evaluation import BenchError, SweepConfig, run_sweep
from controllers.evaluation.store import BenchWarning, EpisodeStore
from tests.controllers.evaluation.helpers import HELPERS

ROOT = Path(__file__).resolve().parents[3]
GO = f"{HELPERS}:GoStraight"


def _config(**kw) -> SweepConfig:
    base = {
        "scenarios": ("circle_swap:n=2",),
        "policies": (GO,),
        "episodes": 1,
        "workers": 1,
        "max_cycles": 20,
    }
    return SweepConfig(**{**base, **kw})


def _snapshot(folder: Path) -> dict[str, bytes | str]:
    """Every entry under ``folder``: file bytes, link targets, folders."""
    out: dict[str, bytes | str] = {}
    for p in sorted(folder.rglob("*")):
        key = p.relative_to(folder).as_posix()
        if p.is_symlink():
            out[key] = "-> " + os.readlink(p)
        elif p.is_dir():
            out[key] = "dir"
        else:
            out[key] = p.read_bytes()
    return out


@pytest.fixture(scope="module")
def _finished(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    run_sweep(_config(), out, progress=False, plots=True)
    return out


@pytest.fixture
def bench(_finished, tmp_path):
    """A finished bench folder with figures (a fresh copy), and a folder outside it."""
    out = tmp_path / "out"
    shutil.copytree(_finished, out, symlinks=True)
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "theirs.png").write_bytes(b"not the bench's")
    return out, outside


def test_an_unrelated_folder_is_refused_and_left_exactly_as_it_was(tmp_path):
    folder = tmp_path / "mine"
    (folder / "episodes").mkdir(parents=True)
    (folder / "trajectories").mkdir()
    (folder / ".notes.tmp").write_text("draft")
    (folder / "episodes" / ".draft.tmp").write_text("draft")
    (folder / "trajectories" / "holiday.png").write_bytes(b"\x89PNG holiday")
    (folder / "summary.md").write_text("my summary")
    (folder / "episodes.csv").write_text("my,table\n")
    before = _snapshot(folder)
    with pytest.raises(BenchError, match=r"no sweep\.json: not a bench folder"):
        run_sweep(_config(), folder, progress=False, plots=True)
    assert _snapshot(folder) == before


def test_the_cli_refuses_an_unrelated_folder_with_exit_2(tmp_path):
    folder = tmp_path / "mine"
    folder.mkdir()
    (folder / "summary.md").write_text("my summary")
    args = ["--policies", GO, "--episodes", "1", "--out", str(folder), "--quiet"]
    run = subprocess.run(
        [sys.executable, "-m", "zonoenv.cli", "bench", "--scenarios", "circle_swap:n=2", *args],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )
    assert run.returncode == 2, run.stderr
    assert "not a bench folder" in run.stderr and "Traceback" not in run.stderr
    assert (folder / "summary.md").read_text() == "my summary"
    assert sorted(os.listdir(folder)) == ["summary.md"]


@pytest.mark.parametrize("name", ["rates.png", "makespan.png", "summary.md", "episodes.csv"])
@pytest.mark.parametrize("dangling", [False, True])
def test_a_planted_link_is_refused_and_nothing_outside_changes(bench, name, dangling):
    out, outside = bench
    (out / name).unlink()
    target = outside / ("new.png" if dangling else "theirs.png")
    (out / name).symlink_to(target)
    before = _snapshot(outside)
    with pytest.raises(BenchError, match="symbolic link"):
        run_sweep(_config(), out, progress=False, plots=True)
    assert _snapshot(outside) == before
    assert (out / name).is_symlink()


def test_an_episodes_link_puts_no_record_outside(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    outside = tmp_path / "outside"
    outside.mkdir()
    EpisodeStore(out).check_manifest(_config().manifest())
    (out / "episodes").symlink_to(outside, target_is_directory=True)
    with (
        pytest.warns(BenchWarning, match="symbolic link"),
        pytest.raises(BenchError, match="symbolic link"),
    ):
        run_sweep(_config(), out, progress=False, plots=False)
    assert _snapshot(outside) == {}


def test_a_trajectories_link_is_refused(bench):
    out, outside = bench
    shutil.rmtree(out / "trajectories")
    (out / "trajectories").symlink_to(outside, target_is_directory=True)
    before = _snapshot(outside)
    with pytest.raises(BenchError, match="symbolic link"):
        run_sweep(_config(), out, progress=False, plots=True)
    assert _snapshot(outside) == before


def test_files_the_bench_did_not_write_survive_a_rerun(bench):
    out, _ = bench
    (out / "trajectories" / "holiday.png").write_bytes(b"\x89PNG holiday")
    (out / ".notes.tmp").write_text("draft")
    (out / "episodes" / ".draft.tmp").write_text("draft")
    (out / "notes.txt").write_text("mine")
    run_sweep(_config(), out, progress=False, plots=True)
    assert (out / "trajectories" / "holiday.png").read_bytes() == b"\x89PNG holiday"
    assert (out / ".notes.tmp").read_text() == "draft"
    assert (out / "episodes" / ".draft.tmp").read_text() == "draft"
    assert (out / "notes.txt").read_text() == "mine"


def test_a_linked_lock_file_is_refused(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    victim = tmp_path / "victim"
    victim.write_text("theirs")
    EpisodeStore(out).check_manifest(_config().manifest())
    (out / ".bench.lock").symlink_to(victim)
    with pytest.raises(BenchError, match="lock"):
        run_sweep(_config(), out, progress=False, plots=False)
    assert victim.read_text() == "theirs"


def test_the_bench_driver_reads_its_records_under_a_tight_address_space_limit(bench):
    """``ulimit -v``: reading each record with ``fh.read(256 MiB + 1)`` died with
    MemoryError; a rerun (every record read, tables and summary rebuilt) now succeeds."""
    if not sys.platform.startswith("linux"):
        pytest.skip("RLIMIT_AS semantics")
    out, _ = bench
    code = (  # the limit: what the driver maps once imported, and 200 MiB to spare
        "import resource, sys\n"
        "from zonoenv.cli import main\n"
        "import controllers.evaluation.sweep, controllers.evaluation.backends\n"
        "vm = int(open('/proc/self/status').read().split('VmSize:')[1].split()[0]) * 1024\n"
        "resource.setrlimit(resource.RLIMIT_AS, (vm + 200 * 2**20, resource.RLIM_INFINITY))\n"
        "sys.exit(main(sys.argv[1:]))\n"
    )
    args = ["bench", "--scenarios", "circle_swap:n=2", "--policies", GO, "--episodes", "1"]
    args += ["--workers", "1", "--max-cycles", "20", "--out", str(out), "--quiet", "--no-plots"]
    run = subprocess.run(
        [sys.executable, "-c", code, *args], capture_output=True, text=True, cwd=ROOT, timeout=120
    )
    assert run.returncode == 0, run.stderr[-2000:]
    assert "MemoryError" not in run.stderr

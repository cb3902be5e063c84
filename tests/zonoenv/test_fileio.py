"""The one atomic write and the one bounded read (zonoenv.fileio), against hostile paths."""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from zonoenv import fileio
from zonoenv.errors import (
    FileRefusedError,
    FileTooLargeError,
    LinkRefusedError,
    NotRegularFileError,
    ZonoEnvError,
)

ROOT = Path(__file__).resolve().parents[2]


def _tree(folder: Path) -> list[str]:
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*"))


def test_atomic_write_replaces_whole_files_and_leaves_no_temp(tmp_path):
    path = tmp_path / "a" / "b" / "f.txt"
    fileio.atomic_write(path, "one")
    fileio.atomic_write(path, b"two")
    assert path.read_bytes() == b"two"
    assert _tree(tmp_path) == ["a", "a/b", "a/b/f.txt"]
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask  # not mkstemp's 0600


def test_atomic_write_syncs_the_file_and_its_folder(tmp_path, monkeypatch):
    synced: list[bool] = []
    real = os.fsync

    def spy(fd):
        synced.append(os.path.isdir(f"/proc/self/fd/{fd}") if sys.platform == "linux" else True)
        real(fd)

    monkeypatch.setattr(fileio.os, "fsync", spy)
    fileio.atomic_write(tmp_path / "f", b"x")
    assert len(synced) == 2
    if sys.platform == "linux":
        assert synced == [False, True]  # the file first, then its folder


def test_a_failed_write_keeps_the_old_file_and_no_temp(tmp_path):
    path = tmp_path / "f"
    path.write_bytes(b"old")
    with pytest.raises(RuntimeError), fileio.atomic_writer(path) as fh:
        fh.write(b"half")
        raise RuntimeError("killed")
    assert path.read_bytes() == b"old"
    assert _tree(tmp_path) == ["f"]


@pytest.mark.parametrize("target", ["outside.txt", "missing.txt"])
def test_a_link_at_the_destination_is_refused_and_nothing_is_written_through_it(tmp_path, target):
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "outside.txt").write_text("theirs")
    out = tmp_path / "out"
    out.mkdir()
    (out / "f.png").symlink_to(outside / target)
    with pytest.raises(LinkRefusedError, match="symbolic link"):
        fileio.atomic_write(out / "f.png", b"mine", root=out)
    with pytest.raises(LinkRefusedError):
        fileio.atomic_write(out / "f.png", b"mine")  # without root too
    assert _tree(outside) == ["outside.txt"]
    assert (outside / "outside.txt").read_text() == "theirs"
    assert (out / "f.png").is_symlink() and _tree(out) == ["f.png"]


def test_a_link_between_root_and_the_file_is_refused(tmp_path):
    outside = tmp_path / "outside"
    outside.mkdir()
    out = tmp_path / "out"
    out.mkdir()
    (out / "episodes").symlink_to(outside, target_is_directory=True)
    with pytest.raises(LinkRefusedError, match="episodes"):
        fileio.atomic_write(out / "episodes" / "a" / "0.json", b"{}", root=out)
    with pytest.raises(LinkRefusedError):
        fileio.read_bounded(out / "episodes" / "x", 10, root=out)
    assert _tree(outside) == []
    with pytest.raises(LinkRefusedError, match="not inside"):
        fileio.atomic_write(out / ".." / "escape", b"x", root=out)
    assert not (tmp_path / "escape").exists()


def test_a_folder_or_fifo_at_the_destination_is_refused(tmp_path):
    (tmp_path / "d").mkdir()
    with pytest.raises(NotRegularFileError, match="folder"):
        fileio.atomic_write(tmp_path / "d", b"x")
    os.mkfifo(tmp_path / "p")
    with pytest.raises(NotRegularFileError, match="FIFO"):
        fileio.atomic_write(tmp_path / "p", b"x")
    assert _tree(tmp_path) == ["d", "p"]


def test_temp_names_are_unguessable_and_a_planted_one_is_never_opened(tmp_path, monkeypatch):
    names = {fileio.temp_path(tmp_path / "x.json").name for _ in range(200)}
    assert len(names) == 200
    assert all(fileio.is_temp_name(n) and f".{os.getpid()}." in n for n in names)
    victim = tmp_path / "victim"
    victim.write_text("theirs")
    guesses = iter(["0" * 16, "1" * 16])
    monkeypatch.setattr(fileio.secrets, "token_hex", lambda n: next(guesses))
    planted = tmp_path / f".f.json.{os.getpid()}.{'0' * 16}.tmp"
    planted.symlink_to(victim)  # an attacker who guessed the first name
    fileio.atomic_write(tmp_path / "f.json", b"mine")
    assert victim.read_text() == "theirs" and planted.is_symlink()
    assert (tmp_path / "f.json").read_bytes() == b"mine"


def test_concurrent_writers_never_leave_a_torn_file(tmp_path):
    path = tmp_path / "f"
    blobs = [bytes([k]) * 200_000 for k in range(8)]
    threads = [
        threading.Thread(target=lambda b=b: [fileio.atomic_write(path, b) for _ in range(5)])
        for b in blobs
    ]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert path.read_bytes() in blobs
    assert _tree(tmp_path) == ["f"]


def test_read_bounded_refuses_what_is_not_a_small_regular_file(tmp_path):
    f = tmp_path / "f"
    f.write_bytes(b"12345")
    assert fileio.read_bounded(f, 5) == b"12345"
    with pytest.raises(FileTooLargeError) as info:
        fileio.read_bounded(f, 4)
    assert (info.value.size, info.value.limit) == (5, 4)
    assert isinstance(info.value, OSError) and isinstance(info.value, ZonoEnvError)
    with pytest.raises(NotRegularFileError, match="folder"):
        fileio.read_bounded(tmp_path, 10)
    os.mkfifo(tmp_path / "fifo")  # no writer: a blocking open would hang here
    with pytest.raises(NotRegularFileError, match="FIFO"):
        fileio.read_bounded(tmp_path / "fifo", 10)
    with pytest.raises(NotRegularFileError, match="device"):
        fileio.read_bounded("/dev/zero", 10)
    (tmp_path / "link").symlink_to(f)
    assert fileio.read_bounded(tmp_path / "link", 10) == b"12345"
    with pytest.raises(LinkRefusedError):
        fileio.read_bounded(tmp_path / "link", 10, follow_links=False)
    with pytest.raises(FileNotFoundError):
        fileio.read_bounded(tmp_path / "none", 10)
    assert issubclass(LinkRefusedError, FileRefusedError)


def test_read_bounded_allocates_for_the_real_size_under_an_address_space_limit(tmp_path):
    """A 256 MiB cap on a 1 KiB file under a 200 MiB headroom: ``fh.read(cap + 1)``
    asks for the cap and dies with MemoryError; the bounded read asks for the size."""
    small = tmp_path / "small.json"
    small.write_bytes(b"{}" * 512)
    code = (
        "import resource, sys\n"
        "from zonoenv.fileio import read_bounded\n"
        "vm = int(open('/proc/self/status').read().split('VmSize:')[1].split()[0]) * 1024\n"
        "resource.setrlimit(resource.RLIMIT_AS, (vm + 200 * 2**20, resource.RLIM_INFINITY))\n"
        "cap = 256 * 2**20\n"
        "assert len(read_bounded(sys.argv[1], cap)) == 1024\n"
        "try:\n"
        "    open(sys.argv[1], 'rb').read(cap + 1)\n"
        "    print('old read survived')\n"
        "except MemoryError:\n"
        "    print('old read: MemoryError')\n"
    )
    if not sys.platform.startswith("linux"):
        pytest.skip("reads VmSize from /proc")
    assert resource.getrlimit(resource.RLIMIT_AS)[0] == resource.RLIM_INFINITY
    run = subprocess.run(
        [sys.executable, "-c", code, str(small)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=60,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    assert run.returncode == 0, run.stderr
    assert "old read: MemoryError" in run.stdout  # the limit is tight enough to matter


def test_clean_stale_temps_removes_only_dead_writers_regular_temp_files(tmp_path):
    dead = tmp_path / ".a.json.999999999.0123456789abcdef.tmp"  # no such PID
    dead.write_bytes(b"")
    mine = fileio.temp_path(tmp_path / "a.json")
    mine.write_bytes(b"")
    other = tmp_path / ".notes.tmp"  # not our pattern
    other.write_bytes(b"")
    link = tmp_path / ".b.json.999999999.0123456789abcdef.tmp"
    link.symlink_to(other)
    removed = fileio.clean_stale_temps(tmp_path)
    assert removed == [dead]
    assert mine.exists() and other.exists() and link.is_symlink()


def test_a_random_token_of_decimal_digits_is_not_read_as_the_pid(tmp_path):
    """The token of a temp name is hex and may happen to be all decimal digits (about one
    name in 2,000); the running writer's file stays, and a huge number is no process."""
    live = tmp_path / f".abc.zctl.{os.getppid()}.6951924347257046.tmp"
    live.write_bytes(b"in progress")
    dead = tmp_path / ".abc.zctl.6951924347257046.tmp"  # an impossible PID, no token
    dead.write_bytes(b"orphan")
    assert fileio.clean_stale_temps(tmp_path) == [dead]
    assert live.exists()

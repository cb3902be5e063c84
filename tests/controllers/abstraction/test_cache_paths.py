"""The cache keeps working around one bad entry, and reads a folder it cannot write (issue 23)."""

from __future__ import annotations

import os
import shlex
import shutil
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

import pytest

import controllers.abstraction as A
from controllers.abstraction import store

from .conftest import PROBLEM

ROOT = Path(__file__).resolve().parents[3]


def _builds(ctrl):
    calls: list[int] = []

    def build():
        calls.append(1)
        return ctrl

    return calls, build


def test_a_folder_at_one_entry_is_skipped_and_the_rest_stay_on_disk(ctrl, tmp_path):
    cache = A.ControllerCache(tmp_path)
    bad, good = {"problem": PROBLEM, "variant": 1}, {"problem": PROBLEM, "variant": 2}
    cache.path(store.producer_hash(bad)).mkdir()
    calls, build = _builds(ctrl)
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        cache.get_or_build(bad, build)
    said = [str(w.message) for w in seen if w.category is store.ControllerCacheWarning]
    assert any("kept in memory, the others on disk" in m for m in said), said
    cache.get_or_build(good, build)
    assert not cache.in_memory
    assert cache.path(store.producer_hash(good)).is_file()  # written to disk
    assert cache.path(store.producer_hash(bad)).is_dir()  # left as it was
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # served from memory and disk: no more warnings
        cache.get_or_build(bad, build)
        cache.get_or_build(good, build)
    assert len(calls) == 2 and cache.hits == 2
    fresh = A.ControllerCache(tmp_path)  # another session reads the good entry from disk
    fresh.get_or_build(good, build)
    assert fresh.hits == 1 and len(calls) == 2


def test_a_link_at_one_entry_is_not_followed(ctrl, tmp_path):
    cache_dir = tmp_path / "cache"
    cache_dir.mkdir()
    victim = tmp_path / "victim"
    victim.write_text("theirs")
    cache = A.ControllerCache(cache_dir)
    producer = {"problem": PROBLEM, "variant": 3}
    cache.path(store.producer_hash(producer)).symlink_to(victim)
    calls, build = _builds(ctrl)
    with pytest.warns(store.ControllerCacheWarning):
        cache.get_or_build(producer, build)
    assert victim.read_text() == "theirs" and len(calls) == 1


_READER = r"""
import json, os, sys, warnings
assert not os.access(sys.argv[1], os.W_OK), "the folder is writable"
import controllers.abstraction as A
from controllers.abstraction import store
folder, problem = sys.argv[1], json.loads(sys.argv[2])
calls = []
def build():
    calls.append(1)
    return A.synthesize(A.problem_from_dict(problem), progress=False)
cache = A.ControllerCache(folder)
with warnings.catch_warnings(record=True) as seen:
    warnings.simplefilter("always")
    cache.get_or_build({"problem": problem}, build)  # on disk: loaded
    cache.get_or_build({"problem": problem, "variant": 9}, build)  # new: built, in memory
    cache.get_or_build({"problem": problem, "variant": 9}, build)  # then from memory
print(json.dumps({"hits": cache.hits, "builds": len(calls), "read_only": cache.read_only,
                  "warnings": [str(w.message) for w in seen]}))
"""


def test_a_read_only_cache_with_valid_controllers_is_used(ctrl, tmp_path):
    import json

    command = [sys.executable, "-c", _READER]
    if os.geteuid() == 0:  # root writes anywhere: drop the capability that lets it
        if shutil.which("capsh") is None:
            pytest.skip("running as root without capsh")
        command = ["capsh", "--drop=cap_dac_override", "--", "-c", _shell(command)]
    base = Path(tempfile.mkdtemp())
    folder = base / "cache"
    try:
        A.ControllerCache(folder).get_or_build({"problem": PROBLEM}, lambda: ctrl)
        before = sorted(os.listdir(folder))
        for p in folder.iterdir():
            p.chmod(0o444)
        folder.chmod(0o555)
        args = [str(folder), json.dumps(PROBLEM)]
        if command[0] == "capsh":
            command[-1] += " " + " ".join(shlex.quote(a) for a in args)
            args = []
        run = subprocess.run(
            [*command, *args],
            capture_output=True,
            text=True,
            cwd=ROOT,
            timeout=300,
            env={**os.environ, "PYTHONPATH": str(ROOT)},
        )
        assert run.returncode == 0, run.stderr[-2000:]
        out = json.loads(run.stdout.splitlines()[-1])
        assert out["read_only"] is True
        assert out["hits"] == 2 and out["builds"] == 1  # the stored one loaded, not rebuilt
        assert len(out["warnings"]) == 1 and "reading its controllers" in out["warnings"][0]
        assert sorted(os.listdir(folder)) == before
    finally:
        if folder.exists():
            folder.chmod(0o755)
        shutil.rmtree(base, ignore_errors=True)


def _shell(command: list[str]) -> str:
    return " ".join(shlex.quote(a) for a in command)

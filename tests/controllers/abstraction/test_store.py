"""Controller files: round trip, typed errors for damaged files, atomic writes, cache hits."""

from __future__ import annotations

import json
import struct

import numpy as np
import pytest

import controllers.abstraction as A
from controllers.abstraction import store
from controllers.errors import (
    ControllerFileError,
    CorruptControllerError,
    ForeignFileError,
    StaleControllerError,
    TruncatedControllerError,
)

from .conftest import PROBLEM


def test_round_trip_is_exact(ctrl, saved):
    back = A.load(saved)
    np.testing.assert_array_equal(back.value, ctrl.value)
    assert back.grid == ctrl.grid and back.posts.tau == ctrl.posts.tau
    x = np.array([0.1, 0.1, 0.3])
    np.testing.assert_array_equal(back.peek_control(x), ctrl.peek_control(x))
    assert back.meta["producer_hash"] == store.producer_hash({"problem": PROBLEM})


def test_truncated_file(saved):
    data = saved.read_bytes()
    for cut in (len(data) - 10, len(data) // 2, 30, 12):
        saved.write_bytes(data[:cut])
        with pytest.raises(TruncatedControllerError, match="truncated"):
            A.load(saved)


def test_corrupted_payload(saved):
    data = bytearray(saved.read_bytes())
    data[-20] ^= 0xFF
    saved.write_bytes(bytes(data))
    with pytest.raises(CorruptControllerError, match="checksum"):
        A.load(saved)


def test_trailing_garbage_is_corruption(saved):
    saved.write_bytes(saved.read_bytes() + b"xx")
    with pytest.raises(CorruptControllerError):
        A.load(saved)


def test_foreign_file(tmp_path):
    p = tmp_path / "notes.txt"
    p.write_text("hello, not a controller")
    with pytest.raises(ForeignFileError, match="not a zonoenv controller"):
        A.load(p)
    p2 = tmp_path / "arrays.npz"
    np.savez(p2, value=np.zeros(3))
    with pytest.raises(ForeignFileError):
        A.load(p2)


def test_other_format_version_is_stale(saved):
    data = bytearray(saved.read_bytes())
    struct.pack_into("<I", data, 8, store.FORMAT_VERSION + 1)
    saved.write_bytes(bytes(data))
    with pytest.raises(StaleControllerError, match="format version"):
        A.load(saved)


def test_other_producer_is_stale(saved):
    with pytest.raises(StaleControllerError, match="other inputs or code"):
        A.load(saved, expected_hash="0" * 64)


def test_code_version_enters_the_hash(monkeypatch):
    h1 = store.producer_hash({"problem": PROBLEM})
    monkeypatch.setattr(store, "ALGORITHM_VERSION", "999")
    assert store.producer_hash({"problem": PROBLEM}) != h1


def test_header_is_readable_json(saved):
    header = store.read_header(saved)
    assert header["shape"] == [63, 13, 13]
    json.dumps(header)


def test_atomic_write_leaves_old_file_on_failure(ctrl, saved, monkeypatch):
    before = saved.read_bytes()

    def boom(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(store.os, "replace", boom)
    with pytest.raises(OSError, match="disk full"):
        A.save(ctrl, saved, producer={"other": 1})
    assert saved.read_bytes() == before
    A.load(saved)


def test_cache_hits_on_second_run_and_rebuilds_damaged(tmp_path):
    cache = A.ControllerCache(tmp_path)
    calls = []

    def build():
        calls.append(1)
        return A.synthesize(A.problem_from_dict(PROBLEM), progress=False)

    producer = {"problem": PROBLEM}
    c1 = cache.get_or_build(producer, build)
    c2 = cache.get_or_build(producer, build)
    assert len(calls) == 1 and cache.hits == 1 and cache.misses == 1
    np.testing.assert_array_equal(c1.value, c2.value)
    # a damaged cache file is rebuilt, not used
    path = cache.path(store.producer_hash(producer))
    path.write_bytes(path.read_bytes()[:40])
    with pytest.warns(store.ControllerCacheWarning, match="truncated"):
        cache.get_or_build(producer, build)
    assert len(calls) == 2
    A.load(path)  # and the file is whole again
    # another producer is another entry
    cache.get_or_build({"problem": PROBLEM, "variant": 2}, build)
    assert len(calls) == 3


def test_unreadable_path(tmp_path):
    with pytest.raises(ControllerFileError, match="cannot be read"):
        A.load(tmp_path / "missing.zctl")

"""Hostile controller files (all made here): typed errors, nothing large allocated, no pickle.

Each case writes a damaged or forged file into ``tmp_path`` and checks that
loading it (directly and through :class:`ControllerCache`) gives a typed
:class:`ControllerFileError`, that the tracemalloc peak stays small, and that
no file appears outside ``tmp_path``.
"""

from __future__ import annotations

import io
import json
import os
import struct
import tracemalloc
import zipfile
import zlib

import numpy as np
import pytest

import controllers.abstraction as A
from controllers.abstraction import store
from controllers.errors import (
    ControllerFileError,
    ControllerTooLargeError,
    CorruptControllerError,
    ForeignFileError,
    StaleControllerError,
    TruncatedControllerError,
)

from .conftest import PROBLEM

SMALL = 16 * 2**20  # [bytes] tracemalloc peak allowed while refusing a file


def _split(path):
    """``(header dict, header bytes, payload)`` of a controller file."""
    data = path.read_bytes()
    _, _, hlen, _ = store._PREFIX.unpack_from(data)
    hbytes = data[store._START : store._START + hlen]
    return json.loads(hbytes), hbytes, data[store._START + hlen :]


def _peak(fn):
    """Run ``fn``; return (its exception, the tracemalloc peak in bytes)."""
    tracemalloc.start()
    try:
        fn()
    except Exception as err:  # the caller checks the type
        return err, tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    return None, 0


def _refused(path, error=ControllerFileError, match=None):
    err, peak = _peak(lambda: A.load(path))
    assert isinstance(err, error), repr(err)
    if match is not None:
        assert match in str(err), str(err)
    assert peak < SMALL, peak
    return err


def _files(root):
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


# -- 1. the checksum covers the header ----------------------------------------------------

EDITS = [  # the header-only tampers of the issue, same length so that offsets stay put
    ('"tau": 0.3', '"tau": 1.3', -1),  # the top-level key (sorted last; the others are in
    ('"growth": 1.0', '"growth": 0.0', 0),  # the producer's and meta's copies of the problem)
    ('"upper": [0.6, 1.0]', '"upper": [3.0, 1.0]', 0),  # the inputs' v upper bound
    ('"tau": 0.3', '"tau": 1.3', None),  # every copy, the producer's included
]


def _replace(data: bytes, old: bytes, new: bytes, which: int | None) -> bytes:
    if which is None:
        return data.replace(old, new)
    starts = [i for i in range(len(data)) if data.startswith(old, i)]
    at = starts[which]
    return data[:at] + new + data[at + len(old) :]


@pytest.mark.parametrize(("old", "new", "which"), EDITS)
def test_header_edit_is_refused_directly_and_through_the_cache(ctrl, tmp_path, old, new, which):
    cache = A.ControllerCache(tmp_path / "cache")
    producer = {"problem": PROBLEM}
    builds = []

    def build():
        builds.append(1)
        return ctrl

    cache.get_or_build(producer, build)
    path = cache.path(store.producer_hash(producer))
    data = path.read_bytes()
    assert old.encode() in data
    path.write_bytes(_replace(data, old.encode(), new.encode(), which))
    _refused(path, CorruptControllerError, "checksum")
    with pytest.warns(store.ControllerCacheWarning, match="checksum"):
        back = cache.get_or_build(producer, build)
    assert len(builds) == 2 and cache.hits == 0  # rebuilt, not a hit
    assert back.posts.tau == 0.3 and back.posts.growth == 1.0
    assert back.posts.inputs.upper == (0.6, 1.0)
    A.load(path)  # the entry was replaced by a good one


def test_every_single_bit_flip_is_refused(saved):
    """A sample of single-bit mutants over the whole file: none loads (v1 let 128 through)."""
    data = saved.read_bytes()
    rng = np.random.default_rng(0)
    header_end = store._START + store._PREFIX.unpack_from(data)[2]
    # a sample of the bits of the prefix and digest, of the header and of the payload
    bits = list(rng.choice(np.arange(store._START * 8), 100, replace=False))
    bits += list(rng.choice(np.arange(store._START * 8, header_end * 8), 200, replace=False))
    bits += list(rng.choice(np.arange(header_end * 8, len(data) * 8), 100, replace=False))
    for bit in bits:
        mutant = bytearray(data)
        mutant[bit // 8] ^= 1 << (bit % 8)
        saved.write_bytes(bytes(mutant))
        with pytest.raises(ControllerFileError):
            A.load(saved)


def test_forged_header_with_recomputed_checksum_is_still_checked(ctrl, saved, tmp_path):
    """A forger can recompute the checksum; the schema still refuses an unsound bound, and
    the cache refuses a file whose dynamics differ from what its producer describes."""
    header, _, payload = _split(saved)
    forged = dict(header, growth=0.0)
    saved.write_bytes(store.pack(forged, payload))
    _refused(saved, CorruptControllerError, "growth")
    cache = A.ControllerCache(tmp_path / "cache")
    producer = {"problem": PROBLEM}
    path = cache.path(store.producer_hash(producer))
    path.parent.mkdir()
    path.write_bytes(store.pack(dict(header, tau=1.3), payload))
    assert A.load(path).posts.tau == 1.3  # well-formed: loads on its own
    with pytest.warns(store.ControllerCacheWarning, match="another controller"):
        back = cache.get_or_build(producer, lambda: ctrl)
    assert back.posts.tau == 0.3 and cache.misses == 1


# -- 2. the header's schema ---------------------------------------------------------------


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"shape": "63,13,13"}, "shape"),
        ({"shape": [63, 13, 12]}, "shape"),
        ({"shape": [True, 13, 13]}, "shape"),
        ({"shape": None}, "shape"),
        ({"tau": "0.3"}, "tau"),
        ({"tau": -0.3}, "tau"),
        ({"exact_rest": 1}, "exact_rest"),
        ({"dtype": "|O"}, "dtype"),
        ({"meta": []}, "meta"),
        ({"grid": {"lower": [0, 0], "upper": [1, 1], "eta": [1, 1], "periodic": [0, 0]}}, "grid"),
        (
            {"inputs": {"lower": [0, 0], "upper": [1, 1], "eta": [0, 1], "periodic": [False] * 2}},
            "inputs",
        ),
        ({"surprise": 1}, "unknown key"),
        ({"producer_hash": "0" * 64}, "producer_hash"),
    ],
)
def test_bad_header_fields_are_corrupt_not_keyerror(saved, change, match):
    header, _, payload = _split(saved)
    saved.write_bytes(store.pack({**header, **change}, payload))
    _refused(saved, CorruptControllerError, match)


def test_missing_shape_key_is_corrupt_and_the_cache_rebuilds(ctrl, tmp_path):
    cache = A.ControllerCache(tmp_path)
    producer = {"problem": PROBLEM}
    cache.get_or_build(producer, lambda: ctrl)
    path = cache.path(store.producer_hash(producer))
    header, _, payload = _split(path)
    del header["shape"]
    path.write_bytes(store.pack(header, payload))
    _refused(path, CorruptControllerError, "shape")
    with pytest.warns(store.ControllerCacheWarning, match="shape"):
        cache.get_or_build(producer, lambda: ctrl)
    assert cache.misses == 2
    A.load(path)


def test_deeply_nested_header_is_corrupt_not_recursionerror(saved):
    header, hbytes, payload = _split(saved)
    deep = hbytes[:-1] + b', "z": ' + b"[" * 100_000 + b"]" * 100_000 + b"}"
    saved.write_bytes(store.pack(deep, payload))
    _refused(saved, CorruptControllerError, "nested")
    # brackets inside strings are not nesting
    ok = dict(header, meta={"note": "[" * 1000})
    saved.write_bytes(store.pack(ok, payload))
    assert A.load(saved).meta["note"] == "[" * 1000


def test_header_claiming_a_huge_grid_is_refused_before_allocating(saved):
    header, _, payload = _split(saved)
    header["grid"] = dict(header["grid"], upper=[1e4, 1e4, header["grid"]["upper"][2]])
    header["grid"]["eta"] = [0.01, 0.01, 0.1]
    nx = ny = 1_000_001
    header["shape"] = [63, ny, nx]
    saved.write_bytes(store.pack(header, payload))
    err = _refused(saved, ControllerTooLargeError, "shape")
    assert err.estimate > err.limit and "ZONOENV_MEMORY_LIMIT" in str(err)


def test_header_length_field_beyond_the_file_is_truncated(saved):
    data = bytearray(saved.read_bytes())
    struct.pack_into("<Q", data, 12, 10**12)
    saved.write_bytes(bytes(data))
    _refused(saved, CorruptControllerError, "header length")
    struct.pack_into("<Q", data, 12, 1000)
    struct.pack_into("<Q", data, 20, 10**15)
    saved.write_bytes(bytes(data))
    _refused(saved, TruncatedControllerError, "truncated")


# -- 3. the payload: sizes checked before inflating, no pickle ----------------------------


def _npy(shape, dtype="<i2", fill_bytes=None):
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        buf, {"descr": dtype, "fortran_order": False, "shape": tuple(shape)}
    )
    return buf.getvalue() + (fill_bytes or b"")


def _zip(members, compress=zipfile.ZIP_DEFLATED):
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compress) as zf:
        for name, data in members.items():
            zf.writestr(name, data)
    return buf.getvalue()


def test_npy_claiming_1e12_elements_is_refused_before_allocating(saved):
    header, _, _ = _split(saved)
    payload = _zip({"value.npy": _npy((10**4, 10**4, 10**4))})  # a few hundred bytes
    saved.write_bytes(store.pack(header, payload))
    _refused(saved, CorruptControllerError, "declares")
    # the same claim with the declared size patched to look right: the .npy header is read
    good = 63 * 13 * 13 * 2 + len(_npy((1, 1, 1)))
    patched = bytearray(payload)
    for sig, off in ((b"PK\x03\x04", 22), (b"PK\x01\x02", 24)):
        at = patched.find(sig)
        struct.pack_into("<I", patched, at + off, good)
    saved.write_bytes(store.pack(header, bytes(patched)))
    _refused(saved, CorruptControllerError, "payload")


def _bomb(inflated: int) -> bytes:
    """A zip whose value.npy inflates to ``inflated`` zero bytes (about 1000:1)."""
    comp = zlib.compressobj(9, zlib.DEFLATED, -15)
    chunk = bytes(2**20)
    parts = [comp.compress(chunk) for _ in range(inflated // 2**20)]
    stream = b"".join(parts) + comp.flush()
    crc = 0
    for _ in range(inflated // 2**20):
        crc = zlib.crc32(chunk, crc)
    name = b"value.npy"
    local = (
        struct.pack(
            "<4sHHHHHIIIHH", b"PK\x03\x04", 20, 0, 8, 0, 0, crc, len(stream), inflated, len(name), 0
        )
        + name
    )
    central = (
        struct.pack(
            "<4sHHHHHHIIIHHHHHII",
            b"PK\x01\x02",
            20,
            20,
            0,
            8,
            0,
            0,
            crc,
            len(stream),
            inflated,
            len(name),
            0,
            0,
            0,
            0,
            0,
            0,
        )
        + name
    )
    end = struct.pack(
        "<4sHHHHIIH", b"PK\x05\x06", 0, 0, 1, 1, len(central), len(local) + len(stream), 0
    )
    return local + stream + central + end


def test_zip_bomb_is_refused_before_inflating(saved):
    header, _, _ = _split(saved)
    bomb = _bomb(64 * 2**20)  # 64 MiB of zeros in about 64 KB
    assert len(bomb) < 2**17
    saved.write_bytes(store.pack(header, bomb))
    _refused(saved, CorruptControllerError, "declares")
    # declared as small as the header wants: only that much is ever inflated, then the CRC fails
    small = 63 * 13 * 13 * 2 + 128
    patched = bytearray(bomb)
    for sig, off in ((b"PK\x03\x04", 22), (b"PK\x01\x02", 24)):
        struct.pack_into("<I", patched, patched.find(sig) + off, small)
    saved.write_bytes(store.pack(header, bytes(patched)))
    _refused(saved, CorruptControllerError)


def test_pickled_or_extra_members_are_refused(saved):
    header, _, _ = _split(saved)
    obj = io.BytesIO()
    np.save(obj, np.array([{"x": 1}], dtype=object), allow_pickle=True)
    for members in (
        {"value.npy": obj.getvalue()},
        {"value.npy": _npy((63, 13, 13), "<i2", bytes(63 * 13 * 13 * 2)), "evil.npy": b"x"},
        {"other.npy": b"x"},
    ):
        saved.write_bytes(store.pack(header, _zip(members)))
        _refused(saved, CorruptControllerError)
    saved.write_bytes(store.pack(header, b"not a zip at all"))
    _refused(saved, CorruptControllerError)


# -- 4. old files, non-regular files ------------------------------------------------------


def test_format_version_1_file_is_stale(saved):
    _, hbytes, payload = _split(saved)
    old = struct.pack("<8sIQ", b"ZONOCTRL", 1, len(hbytes)) + hbytes + payload
    saved.write_bytes(old)
    _refused(saved, StaleControllerError, "format version 1")


def test_fifo_and_devices_are_refused_without_reading(tmp_path):
    fifo = tmp_path / "pipe.zctl"
    os.mkfifo(fifo)
    _refused(fifo, ControllerFileError, "not a regular file")  # and does not hang
    _refused(tmp_path, ControllerFileError, "not a regular file")
    if os.path.exists("/dev/zero"):
        _refused("/dev/zero", ControllerFileError, "not a regular file")


def test_file_over_the_memory_limit_is_not_read(saved, monkeypatch):
    monkeypatch.setenv("ZONOENV_MEMORY_LIMIT", "1K")
    _refused(saved, ControllerFileError, "too large")
    monkeypatch.setenv("ZONOENV_MEMORY_LIMIT", "1M")  # the file fits, the arrays do not
    _refused(saved, ControllerTooLargeError, "ZONOENV_MEMORY_LIMIT")


def test_nothing_written_outside_the_folder(ctrl, tmp_path, saved):
    before = _files(tmp_path.parent)
    for data in (b"", b"ZONOCTRL", saved.read_bytes()[:-1]):
        p = tmp_path / "x.zctl"
        p.write_bytes(data)
        with pytest.raises((ForeignFileError, TruncatedControllerError)):
            A.load(p)
    after = _files(tmp_path.parent)
    assert set(after) - set(before) <= {f"{tmp_path.name}/x.zctl"}

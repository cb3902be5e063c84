"""Episode files: atomic, readable back, guarded against mixing sweeps."""

from __future__ import annotations

import json

import numpy as np
import pytest

from controllers.evaluation import BenchError, SweepConfig
from controllers.evaluation.store import (
    RECORD_VERSION,
    BenchWarning,
    EpisodeStore,
    write_inside,
)


def _specs(k=2, seed=0):
    config = SweepConfig(
        scenarios=("circle_swap:n=8",), policies=("offline",), episodes=k, seed=seed
    )
    return config, config.specs()


def test_records_round_trip_and_missing_ones_are_listed(tmp_path):
    store = EpisodeStore(tmp_path)
    _, specs = _specs(3)
    store.write({"seed": specs[0].seed, "status": "ok", "x": 1.5}, specs[0])
    store.write({"seed": specs[1].seed, "status": "error", "error": "E"}, specs[1])
    assert store.path(specs[0]).relative_to(tmp_path).as_posix() == (
        "episodes/circle_swap@n=8/offline/00000.json"
    )
    assert store.read(specs[0])["x"] == 1.5
    assert store.missing(specs) == [specs[2]]
    assert store.missing(specs, retry_errors=True) == [specs[1], specs[2]]
    assert [r["status"] for r in store.load(specs)] == ["ok", "error"]
    assert not list(tmp_path.rglob("*.tmp"))


def test_unreadable_or_foreign_files_count_as_missing(tmp_path):
    store = EpisodeStore(tmp_path)
    _, specs = _specs(2)
    store.path(specs[0]).parent.mkdir(parents=True)
    store.path(specs[0]).write_text('{"seed": ')  # a torn write (not ours: ours are atomic)
    store.write({"seed": specs[1].seed + 1}, specs[1])  # another seed's episode
    with pytest.warns(BenchWarning) as caught:
        assert store.missing(specs) == specs
    messages = [str(w.message) for w in caught]
    assert any("00000.json is not valid JSON" in m for m in messages)
    assert any(
        f"00001.json holds seed = {specs[1].seed + 1}, not {specs[1].seed}" in m for m in messages
    )


def test_numpy_values_and_nan_are_stored_as_plain_json(tmp_path):
    _, specs = _specs(1)
    store = EpisodeStore(tmp_path)
    record = {"seed": specs[0].seed, "v": float("nan"), "i": np.int64(3), "b": np.bool_(True)}
    record["a"] = np.array([1.5, np.inf])
    store.write(record, specs[0])
    back = store.read(specs[0])
    assert back.pop("checksum").startswith("sha256:")
    assert back == {
        "seed": specs[0].seed,
        "v": None,
        "i": 3,
        "b": True,
        "a": [1.5, None],
        "scenario": "circle_swap:n=8",  # the key fields and version are stamped on every record
        "policy": "offline",
        "index": 0,
        "version": RECORD_VERSION,
    }


def test_manifest_refuses_a_folder_of_another_sweep(tmp_path):
    store = EpisodeStore(tmp_path)
    config, _ = _specs(seed=0)
    store.check_manifest(config.manifest())
    store.check_manifest(config.manifest())  # the same sweep resumes
    other, _ = _specs(seed=1)
    with pytest.raises(BenchError, match="made with seed = 0, got 1; use another --out"):
        store.check_manifest(other.manifest())
    assert json.loads((tmp_path / "sweep.json").read_text())["seed"] == 0


def test_atomic_write_replaces_whole_files(tmp_path):
    path = tmp_path / "a" / "f.txt"
    write_inside(tmp_path, path, "one")
    write_inside(tmp_path, path, "two")
    assert path.read_text() == "two"
    assert [p.name for p in path.parent.iterdir()] == ["f.txt"]

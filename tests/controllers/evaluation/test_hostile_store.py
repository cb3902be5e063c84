"""Hostile output folders: copied, edited, corrupt or odd records are recomputed with a
warning, never used; a bad ``sweep.json`` is a BenchError, never a traceback."""

from __future__ import annotations

import json
import shutil

import pytest

from controllers.evaluation import BenchError, SweepConfig, run_sweep
from controllers.evaluation.cli import build_parser, main
from controllers.evaluation.store import BenchWarning, EpisodeStore, checksum
from controllers.evaluation.tables import read_csv
from tests.controllers.evaluation.helpers import HELPERS

GO, STILL = f"{HELPERS}:GoStraight", f"{HELPERS}:StandStill"


def _config(**kw) -> SweepConfig:
    base = {
        "scenarios": ("circle_swap:n=2",),
        "policies": (GO, STILL),
        "episodes": 2,
        "workers": 1,
        "max_cycles": 25,
    }
    return SweepConfig(**{**base, **kw})


def _run(config, out):
    return run_sweep(config, out, progress=False, plots=False)


def _metrics(out) -> dict[tuple, dict]:
    rows = read_csv(out / "episodes.csv")
    keys = [(r["policy"], r["index"]) for r in rows]
    assert len(keys) == len(set(keys)), "a duplicate row"
    return {
        (r["policy"], r["index"]): {k: r[k] for k in ("seed", "steps", "path_length")} for r in rows
    }


@pytest.fixture(scope="module")
def _stored(tmp_path_factory):
    out = tmp_path_factory.mktemp("stored")
    config = _config()
    assert _run(config, out).computed == 4
    return config, out, _metrics(out)


@pytest.fixture
def sweep(_stored, tmp_path):
    """A finished sweep's folder (a fresh copy per test), its config and its metrics."""
    config, out, expected = _stored
    shutil.rmtree(tmp_path)
    shutil.copytree(out, tmp_path)
    return config, EpisodeStore(tmp_path), expected


def _rejected(store, spec, match):
    """``spec`` is counted as missing, with a warning matching ``match``."""
    with pytest.warns(BenchWarning, match=match):
        assert store.missing([spec]) == [spec]


def _rerun_recomputes(config, out, expected, n, match):
    """A rerun warns (``match``), computes ``n`` episodes, and ends with the true metrics."""
    with pytest.warns(BenchWarning, match=match):
        result = _run(config, out)
    assert result.computed == n
    assert _metrics(out) == expected


def test_a_record_copied_from_another_policy_is_recomputed(sweep, tmp_path):
    config, store, expected = sweep
    go, still = (s for s in config.specs() if s.index == 0)
    shutil.copyfile(store.path(go), store.path(still))  # GoStraight's episode 0 as StandStill's
    _rerun_recomputes(
        config, tmp_path, expected, 1, "holds policy = .*GoStraight.*copied from another"
    )
    assert store.read(still)["policy"] == STILL


def test_a_record_from_another_index_is_recomputed(sweep):
    config, store, _ = sweep
    a, b = (s for s in config.specs() if s.policy == GO)
    store.path(b).write_bytes(store.path(a).read_bytes())
    _rejected(store, b, "holds index = 0, not 1")


def test_hand_edited_metrics_are_recomputed(sweep):
    config, store, _ = sweep
    spec = config.specs()[0]
    record = json.loads(store.path(spec).read_text())
    record["episode"]["path_length"] = 0.001  # a better result, by hand
    store.path(spec).write_text(json.dumps(record))
    _rejected(store, spec, "does not match its checksum")
    record["checksum"] = checksum(record)  # the key fields and checksum are all it checks
    store.path(spec).write_text(json.dumps(record))
    assert store.read(spec)["episode"]["path_length"] == 0.001


@pytest.mark.parametrize(
    ("content", "match"),
    [
        ("[" * 100_000 + "]" * 100_000, "nested too deep"),
        ('{"seed": ', "not valid JSON"),
        (b"\xff\xfe\x00binary", "not valid JSON"),
        ("[1, 2]", "holds a JSON list"),
        ('{"version": 1, "seed": 0}', "record version 1"),
    ],
)
def test_corrupt_records_are_recomputed(sweep, content, match):
    config, store, _ = sweep
    spec = config.specs()[1]
    store.path(spec).write_bytes(content if isinstance(content, bytes) else content.encode())
    _rejected(store, spec, match)


def test_a_directory_in_place_of_a_record_is_moved_aside_and_recomputed(sweep, tmp_path):
    config, store, expected = sweep
    path = store.path(config.specs()[2])
    path.unlink()
    (path / "inner").mkdir(parents=True)
    _rerun_recomputes(config, tmp_path, expected, 1, "is a directory")
    assert path.is_file() and (path.parent / f"{path.name}.rejected" / "inner").is_dir()


@pytest.mark.parametrize(
    ("content", "match"),
    [
        ("{not json", "sweep.json is not valid JSON"),
        ("[" * 100_000 + "]" * 100_000, "sweep.json is JSON nested too deep"),
        ('"a string"', "sweep.json holds a JSON str"),
        (None, "sweep.json is a directory"),
    ],
)
def test_a_corrupt_manifest_is_a_bench_error(sweep, tmp_path, capsys, content, match):
    config, _, _ = sweep
    manifest = tmp_path / "sweep.json"
    manifest.unlink()
    if content is None:
        manifest.mkdir()
    else:
        manifest.write_text(content)
    with pytest.raises(BenchError, match=match):
        _run(config, tmp_path)
    argv = ["--scenarios", "circle_swap:n=2", "--policies", GO, "-k", "1", "-q", "--no-plots"]
    assert main(build_parser("zonoenv bench").parse_args([*argv, "--out", str(tmp_path)])) == 2
    err = capsys.readouterr().err
    assert "not a sweep manifest" in err and "Traceback" not in err


@pytest.mark.parametrize(
    "content",
    [b"\xff\xfe\x00\x01 binary", b"robots = " + b"[" * 100_000, b"name = 'x'\n[[robots]]\n"],
)
def test_hostile_scenario_files_are_bench_errors_before_any_episode(tmp_path, content):
    path = tmp_path / "hostile.toml"
    path.write_bytes(content)
    config = _config(scenarios=(str(path),))
    with pytest.raises(BenchError, match=r"--scenarios: .*hostile\.toml.* does not load"):
        _run(config, tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_bad_files_of_other_sweeps_are_left_out_of_the_merge_with_a_warning(sweep, tmp_path):
    config, store, expected = sweep
    go_only = _config(policies=(GO,))
    still = next(s for s in config.specs() if s.policy == STILL)
    store.path(still).write_text("{broken")
    stray = store.path(still).with_name("00007.json")  # a record under another episode's name
    stray.write_bytes(store.path(next(s for s in config.specs() if s.policy == GO)).read_bytes())
    with pytest.warns(BenchWarning) as caught:
        assert _run(go_only, tmp_path).computed == 0
    messages = [str(w.message) for w in caught]
    assert any("00000.json is not valid JSON" in m and "not recomputed" in m for m in messages)
    assert any("00007.json is not the record of the episode its path names" in m for m in messages)
    rows = _metrics(tmp_path)
    assert rows == {k: v for k, v in expected.items() if k != (STILL, "0")}

"""Formula parsing rules and the automaton cache (keyed, atomic, rebuilt when damaged)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from zonoenv.tasks import cache
from zonoenv.tasks.formula import MAX_ATOMS, FormulaError, parse, region_name_problem


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ("", "non-empty string"),
        ("F(a &", "not a valid LTLf formula"),
        ("F lastmile", "not a valid LTLf formula"),
        ("F True", "does not read as region names"),
        (" & ".join(f"F r{k}" for k in range(MAX_ATOMS + 1)), "more than the limit"),
        ("F a" + " " * 3000, "longer than"),
    ],
)
def test_bad_formulas(text, reason):
    with pytest.raises(FormulaError, match=reason):
        parse(text)


def test_conjuncts_and_atoms():
    p = parse("F(pickup & F dropoff) & G !hazard & F charger")
    assert p.atoms == ("charger", "dropoff", "hazard", "pickup")
    assert len(p.conjuncts) == 3
    assert parse("F a").conjuncts == ("F(a)",)


@pytest.mark.parametrize(
    ("name", "ok"),
    [("pickup_1", True), ("a", True), ("end", True), ("1a", False), ("Pickup", False),
     ("trueish", False), ("false", False), ("last_stop", False), ("a-b", False)],
)  # fmt: skip
def test_region_names(name, ok):
    assert (region_name_problem(name) is None) == ok


@pytest.fixture
def fresh_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("ZONOENV_CACHE", str(tmp_path))
    cache.clear_memory()
    yield tmp_path / "tasks"
    cache.clear_memory()


def test_cache_hit_needs_no_mona(fresh_cache, monkeypatch):
    a = cache.automaton("F(a & F b)")
    path = cache.entry_path("F(a & F b)")
    assert path.is_file() and path.parent == fresh_cache
    assert not [p for p in fresh_cache.iterdir() if p.name.endswith(".tmp")]
    cache.clear_memory()
    monkeypatch.setenv("PATH", "")  # no MONA on the path: a hit must not need it
    b = cache.automaton("F(a & F b)")
    assert np.array_equal(a.delta, b.delta) and np.array_equal(a.accepting, b.accepting)
    cache.clear_memory()
    from zonoenv.errors import DependencyNotInstalled

    with pytest.raises(DependencyNotInstalled, match="apt-get install mona"):
        cache.automaton("F(b & F a)")


def test_damaged_entry_is_rebuilt_with_a_warning(fresh_cache):
    a = cache.automaton("G(a -> F b)")
    path = cache.entry_path("G(a -> F b)")
    outer = json.loads(path.read_bytes())
    body = json.loads(outer["body"])
    body["accepting"] = [1 - v for v in body["accepting"]]  # an edit without a new checksum
    outer["body"] = json.dumps(body, sort_keys=True)
    path.write_text(json.dumps(outer))
    cache.clear_memory()
    with pytest.warns(cache.TaskCacheWarning, match="checksum"):
        b = cache.automaton("G(a -> F b)")
    assert np.array_equal(a.accepting, b.accepting)
    cache.clear_memory()
    c = cache.automaton("G(a -> F b)")  # rewritten whole
    assert np.array_equal(a.accepting, c.accepting)


def test_unwritable_folder_keeps_automata_in_memory(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("ZONOENV_CACHE", str(blocker))
    cache.clear_memory()
    with pytest.warns(cache.TaskCacheWarning, match="kept in memory"):
        a = cache.automaton("F a")
    assert cache.automaton("F a") is a
    cache.clear_memory()

"""Scenario loading by name, by path and by generator, and its errors."""

from __future__ import annotations

import contextlib

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from zonoenv import scenario as sc
from zonoenv.errors import ScenarioError
from zonoenv.scenario import (
    available,
    dump,
    load,
)
from zonoenv.scenarios import FAMILIES, GENERATORS, circle_swap, random_scenario

from .scenario_cases import (
    SHIPPED,
    base_dict,
    base_scenario,
    toml_text,
)

# --------------------------------------------------------------------------- loading by name


def test_available_lists_files_and_generators():
    names = available()
    assert set(SHIPPED) | {"circle_swap", "random"} <= set(names)
    assert names == sorted(names)
    generators = set(GENERATORS)
    assert {"circle_swap", "random", "tasks", *FAMILIES} <= generators
    assert generators <= set(names)
    for name in names:
        if name not in generators:  # a file: it loads under the name it is listed by
            assert load(name).name == name


def test_load_generators_by_name_with_parameters():
    assert load("circle_swap:n=4") == circle_swap(4) == load("circle_swap", n=4)
    assert load("circle_swap") == circle_swap()
    assert load("random:n_robots=5,seed=3") == random_scenario(n_robots=5, seed=3)
    assert load("random:n_robots=5, seed=3, size=12.5") == random_scenario(5, size=12.5, seed=3)
    assert load("random:seed=3", n_robots=5) == random_scenario(5, seed=3)
    assert load("circle_swap:n=4", n=6) == circle_swap(6)  # keywords win


def test_load_passes_a_scenario_through():
    s = base_scenario()
    assert load(s) is s
    with pytest.raises(ScenarioError, match="cannot apply parameters to a Scenario object"):
        load(s, n=3)


@pytest.mark.parametrize(
    "args, kwargs, field, words",
    [
        (("nope",), {}, "<name>", "unknown scenario"),
        (("circle_swap:n=1",), {}, "<params>", "n must be"),
        (("circle_swap",), {"n": 1}, "<params>", "n must be"),
        (("circle_swap",), {"n": 500}, "circle_swap.n", "must be <= 200"),
        (("circle_swap:n=abc",), {}, "<params>", "n must be"),
        (("circle_swap",), {"m": 3}, "<params>", "'m'"),
        (("circle_swap:n",), {}, "<name>", "key=value"),
        (("random:n_robots=0",), {}, "<params>", "n_robots"),
        (("random",), {"seed": -1}, "<params>", "seed"),
        (("random",), {"size": "big"}, "<params>", "size"),
        (("paper",), {"n": 3}, "<params>", "takes no parameters"),
        (("no/such/file.toml",), {}, "<file>", "cannot be read"),
    ],
)
def test_load_rejects_unknown_names_and_bad_parameters(args, kwargs, field, words):
    with pytest.raises(ScenarioError) as info:
        load(*args, **kwargs)
    assert info.value.field == field
    assert words in str(info.value)


def test_unknown_names_list_what_is_available():
    with pytest.raises(ScenarioError) as info:
        load("papr")
    assert "'papr'" in str(info.value) and "paper" in str(info.value)


def test_load_a_file_by_path_and_its_errors_name_the_file(tmp_path):
    good = tmp_path / "mine.toml"
    good.write_text(toml_text(base_dict()), encoding="utf-8")
    assert load(good) == load(str(good)) == base_scenario()
    with pytest.raises(ScenarioError, match="scenario files take no parameters"):
        load(good, n=3)
    d = base_dict()
    d["robots"][0]["start"] = [5.0, 2.0, 0.0]
    bad = tmp_path / "bad.toml"
    bad.write_text(toml_text(d), encoding="utf-8")
    with pytest.raises(ScenarioError) as info:
        load(bad)
    assert str(info.value).startswith(f"{bad}: robots[0].start: ")


def test_files_are_utf8(tmp_path):
    s = base_scenario().replace(description="Größe ∆ 🚗")
    path = dump(s, tmp_path / "u.toml")
    assert path.read_bytes().decode("utf-8").count("Größe ∆ 🚗") == 1
    assert load(path) == s


def test_register_generator():
    sc.register_generator("test_tiny", lambda k=1: circle_swap(2 + k))
    assert "test_tiny" in available()
    assert sc.find_generator("test_tiny") is not None
    assert load("test_tiny:k=2") == circle_swap(4)


@settings(max_examples=20)
@given(st.text(max_size=20))
def test_load_never_fails_with_anything_but_a_scenario_error(name):
    with contextlib.suppress(ScenarioError):
        load(name)

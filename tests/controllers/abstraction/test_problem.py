"""PROBLEM.toml parsing: bad files name the key; the `zonoenv synth` command."""

from __future__ import annotations

import copy
import subprocess
import sys
from pathlib import Path

import pytest

import controllers.abstraction as A
from controllers.abstraction.problem import load_problem, problem_from_dict
from controllers.errors import ProblemError

from .test_store import PROBLEM

ROOT = Path(__file__).resolve().parents[3]


def mutated(path: tuple[str, ...], value):
    data = copy.deepcopy(PROBLEM)
    node = data
    for key in path[:-1]:
        node = node[key]
    if value is KeyError:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return data


@pytest.mark.parametrize(
    "path, value, key",
    [
        (("grid", "eta"), [0.05, 0.05], "grid.eta"),
        (("grid", "eta"), [0.05, 0.0, 0.1], "grid.eta"),
        (("grid", "upper"), [0.6, 0.0, 3.0], "grid.upper"),
        (("grid", "lower"), [0.0, float("nan"), 0.0], "grid.lower"),
        (("grid", "upper"), KeyError, "grid.upper"),
        (("grid", "periodic"), [True, False, False], "grid.periodic"),
        (("grid", "colour"), 1, "grid.colour"),
        (("inputs", "eta"), "big", "inputs.eta"),
        (("dynamics", "model"), "bicycle", "dynamics.model"),
        (("dynamics", "tau"), -0.3, "dynamics.tau"),
        (("spec", "target"), [0.6, 0.4, 0.4, 0.6], "spec.target"),
        (("spec", "obstacles"), [[0.1, 0.2, 0.3]], "spec.obstacles[0]"),
        (("spec",), KeyError, "spec"),
        (("extra",), {}, "extra"),
    ],
)
def test_bad_problem_names_the_key(path, value, key):
    with pytest.raises(ProblemError) as info:
        problem_from_dict(mutated(path, value))
    assert info.value.key == key
    assert key in str(info.value)


def test_bad_toml_and_missing_file(tmp_path):
    bad = tmp_path / "p.toml"
    bad.write_text("[grid\nlower = 1")
    with pytest.raises(ProblemError, match="not valid TOML"):
        load_problem(bad)
    with pytest.raises(ProblemError, match="cannot be read"):
        load_problem(tmp_path / "nope.toml")


def test_synth_command_writes_a_loadable_controller(tmp_path):
    out = tmp_path / "ctrl.zctl"
    problem = ROOT / "examples" / "problems" / "scots_unicycle_1x1.toml"
    res = subprocess.run(
        [sys.executable, "-m", "zonoenv.cli", "synth", str(problem), "--out", str(out)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert res.returncode == 0, res.stderr
    assert "28066 winning cells" in res.stdout
    assert "synthesis" in res.stderr  # the progress bar
    ctrl = A.load(out)
    assert ctrl.value.shape == (21, 21, 125)
    assert int((ctrl.value >= 0).sum()) == 28066
    assert int((ctrl.value == -1).sum()) == 21 * 21 * 125 - 28066


def test_synth_command_reports_bad_problem(tmp_path):
    bad = tmp_path / "p.toml"
    bad.write_text("[grid]\nlower = [0, 0, 0]\n")
    res = subprocess.run(
        [sys.executable, "-m", "zonoenv.cli", "synth", str(bad), "--out", str(tmp_path / "c")],
        capture_output=True,
        text=True,
        check=False,
    )
    assert res.returncode == 2
    assert "grid.upper: missing required key" in res.stderr
    assert not (tmp_path / "c").exists()

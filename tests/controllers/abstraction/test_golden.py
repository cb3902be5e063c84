"""The SCOTS v0.2 golden result, reproduced cell for cell (shared/reference/)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from controllers.abstraction import load_problem, synthesize

ROOT = Path(__file__).resolve().parents[3]
# A copy of shared/reference (the SCOTS v0.2 result, 8 KB) lives in the repo so that
# the golden comparison runs on every clone, CI included.
REFERENCE = ROOT / "tests" / "data" / "reference" / "scots_unicycle_1x1.npz"
PROBLEM = ROOT / "examples" / "problems" / "scots_unicycle_1x1.toml"


@pytest.fixture(scope="module")
def result():
    problem = load_problem(PROBLEM)
    ctrl = synthesize(problem, progress=False)
    return problem, ctrl, np.load(REFERENCE)


def test_grid_matches_reference(result):
    problem, _, _ref = result
    assert problem.grid.shape == (21, 21, 125)
    assert problem.inputs.size == 341
    assert np.isclose(problem.grid.first[2], -3.10)


def test_avoid_and_target_cells_match(result):
    problem, _, ref = result
    target, avoid = problem.masks()
    np.testing.assert_array_equal(np.transpose(avoid, (2, 1, 0)), ref["avoid"])
    np.testing.assert_array_equal(np.transpose(target, (2, 1, 0)), ref["target"])


def test_value_function_matches_cell_for_cell(result):
    _, ctrl, ref = result
    expected = ref["value"].astype(np.int64)
    expected[expected == 65535] = -1
    got = ctrl.value_tyx.astype(np.int64)
    mismatch = np.argwhere(got != expected)
    assert len(mismatch) == 0, f"{len(mismatch)} cells differ, first [theta, y, x]: {mismatch[:5]}"


def test_winning_domain_and_figures(result):
    _, ctrl, ref = result
    np.testing.assert_array_equal(ctrl.value_tyx >= 0, ref["value"] < 65535)
    assert ctrl.n_winning == 28066
    assert int(ctrl.value.max()) == 18
    assert int((ctrl.value == 0).sum()) == 500
    # the public layout is [x, y, theta]
    assert ctrl.value.shape == (21, 21, 125)
    assert ctrl.value[17, 17, 0] == 0  # x = 0.85, y = 0.85 is a target cell

"""Fixtures shared by the tests of controllers.abstraction: one small synthesised controller.

``PROBLEM`` is a 0.6 x 0.6 m reach-avoid problem (one wall, one target square)
that synthesises in well under a second; ``ctrl`` is its controller (once per
test module) and ``saved`` its file in ``tmp_path``.
"""

from __future__ import annotations

import math

import pytest

import controllers.abstraction as A

PROBLEM = {
    "grid": {
        "lower": [0.0, 0.0, -math.pi],
        "upper": [0.6, 0.6, math.pi],
        "eta": [0.05, 0.05, 0.1],
        "periodic": [False, False, True],
    },
    "inputs": {"lower": [0.0, -1.0], "upper": [0.6, 1.0], "eta": [0.2, 0.5]},
    "dynamics": {"model": "unicycle", "tau": 0.3},
    "spec": {"obstacles": [[0.25, 0.3, 0.0, 0.3]], "target": [0.4, 0.6, 0.4, 0.6]},
}


@pytest.fixture(scope="module")
def ctrl():
    return A.synthesize(A.problem_from_dict(PROBLEM), progress=False)


@pytest.fixture
def saved(ctrl, tmp_path):
    path = tmp_path / "c.zctl"
    A.save(ctrl, path, producer={"problem": PROBLEM})
    return path

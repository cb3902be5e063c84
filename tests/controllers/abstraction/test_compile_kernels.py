"""The synthesis kernels' warm-up compiles the one signature a solve uses, and the
local workers share the first compilation (issue 21, cold start)."""

from __future__ import annotations

import io
import pickle

import pytest

import controllers.abstraction as A
from controllers.abstraction import synthesis_kernels as K
from controllers.abstraction.worker_main import read_frame, serve, write_frame

from .conftest import PROBLEM


def test_warm_up_signatures_are_the_solvers():
    K.compile_kernels()
    A.synthesize(A.problem_from_dict(PROBLEM), progress=False)
    for name in K.COMPILE_WEIGHT:
        sigs = getattr(K, name).signatures
        assert len(sigs) == 1, (name, sigs)  # a second one: the warm-up compiled in vain


@pytest.mark.parametrize("n", [1, 2, 3, 4, 7])
def test_kernel_shares_partition_the_kernels(n):
    shares = K.kernel_shares(n)
    assert len(shares) == n
    names = [k for s in shares for k in s]
    assert sorted(names) == sorted(K.COMPILE_WEIGHT)
    assert K.kernel_shares(2) == [("level",), ("erode_rows", "minimal_boxes", "commit")]


def test_compile_kernels_rejects_unknown_names():
    with pytest.raises(ValueError, match=r"compile_kernels: names must be among .*'nope'"):
        K.compile_kernels(("level", "nope"))


def test_worker_answers_a_compile_request():
    requests = io.BytesIO()
    write_frame(requests, ("compile", ("commit",)))
    write_frame(requests, ("compile", ("nope",)))
    requests.seek(0)
    answers = io.BytesIO()
    serve(requests, answers)
    answers.seek(0)
    assert pickle.loads(read_frame(answers)) == ("compile", True, None)
    job, ok, (name, message) = pickle.loads(read_frame(answers))
    assert (job, ok, name) == ("compile", False, "ValueError") and "nope" in message

"""controllers.abstraction.reference and ``zonoenv synth --example`` / ``--check``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from controllers.abstraction import load, load_problem, synthesize
from controllers.abstraction.reference import (
    EXAMPLE_PROBLEM,
    EXAMPLE_REFERENCE,
    compare_with_reference,
)
from controllers.abstraction.synth_cli import build_parser, main


@pytest.fixture(scope="module")
def ctrl():
    return synthesize(load_problem(EXAMPLE_PROBLEM), progress=False)


def test_packaged_problem_matches_packaged_reference(ctrl):
    check = compare_with_reference(ctrl)
    assert check.ok and check.differ == 0 and check.first == ()
    assert check.cells == 21 * 21 * 125 and check.winning == 28066


def test_one_changed_cell_is_found(ctrl, tmp_path):
    with np.load(EXAMPLE_REFERENCE) as data:
        arrays = {k: data[k] for k in data.files}
    arrays["value"] = arrays["value"].copy()
    arrays["value"][3, 17, 17] = 7  # a target cell (value 0) made 7
    bad = tmp_path / "bad.npz"
    np.savez(bad, **arrays)
    check = compare_with_reference(ctrl, bad)
    assert not check.ok and check.differ == 1 and check.first == ((3, 17, 17),)


def test_reference_of_another_shape_is_refused(ctrl, tmp_path):
    other = tmp_path / "other.npz"
    np.savez(other, value=np.zeros((2, 2, 2), np.uint16))
    with pytest.raises(ValueError, match=r"shape \(2, 2, 2\)"):
        compare_with_reference(ctrl, other)


def test_synth_example_writes_and_checks(tmp_path, capsys):
    out = tmp_path / "ctrl.zctl"
    rc = main(build_parser().parse_args(["--example", "--out", str(out), "--quiet"]))
    assert rc == 0
    printed = capsys.readouterr().out
    assert "equals" in printed and "cell for cell" in printed and "28066 winning" in printed
    assert load(out).value.shape == (21, 21, 125)


def test_synth_example_without_out_writes_into_the_folder_out(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(build_parser().parse_args(["--example", "--quiet"])) == 0
    written = tmp_path / "out" / "scots_unicycle_1x1.zctl"
    assert str(Path("out") / "scots_unicycle_1x1.zctl") in capsys.readouterr().out.splitlines()
    assert load(written).value.shape == (21, 21, 125)


def test_synth_check_fails_on_a_different_reference(tmp_path, capsys):
    bad = tmp_path / "bad.npz"
    with np.load(EXAMPLE_REFERENCE) as data:
        value = data["value"].copy()
    value[0, 0, 0] = 1
    np.savez(bad, value=value)
    args = [str(EXAMPLE_PROBLEM), "--out", str(tmp_path / "c.zctl"), "--quiet", "--check", str(bad)]
    assert main(build_parser().parse_args(args)) == 1
    assert "1 of 55125 cells differ" in capsys.readouterr().err


def test_synth_needs_exactly_one_problem(tmp_path, capsys):
    out = str(tmp_path / "c.zctl")
    assert main(build_parser().parse_args(["--out", out])) == 2
    assert main(build_parser().parse_args([str(EXAMPLE_PROBLEM), "--example", "--out", out])) == 2
    assert "PROBLEM.toml or --example" in capsys.readouterr().err

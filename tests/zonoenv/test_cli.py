"""The ``zonoenv`` command itself: ``--version``, plain-text help, the scenario list."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

import zonoenv
from zonoenv.cli import COMMANDS, main, plain_text

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("flag", ["--version", "-V"])
def test_version_prints_the_package_version(flag, capsys):
    assert main([flag]) == 0
    assert capsys.readouterr().out == f"zonoenv {zonoenv.__version__}\n"


def test_the_version_has_one_source():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert "version" not in project["project"]
    assert project["project"]["dynamic"] == ["version"]
    attr = project["tool"]["setuptools"]["dynamic"]["version"]["attr"]
    assert attr == "zonoenv.__version__"
    assert re.fullmatch(r"\d+\.\d+\.\d+", zonoenv.__version__)


def test_the_console_script_prints_it_too():
    res = subprocess.run(
        [sys.executable, "-m", "zonoenv.cli", "--version"],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=ROOT,
    )
    assert res.returncode == 0 and res.stdout.strip() == f"zonoenv {zonoenv.__version__}"


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_help_texts_are_plain_text(name, capsys):
    with pytest.raises(SystemExit) as done:
        main([name, "--help"])
    assert done.value.code == 0
    text = capsys.readouterr().out
    assert text.startswith(f"usage: zonoenv {name}")
    for markup in ("``", ":mod:", ":class:", ":func:", ":meth:"):
        assert markup not in text, (name, markup)


def test_plain_text_removes_roles_and_literals():
    assert plain_text("``zonoenv demo``: see :mod:`a.b` and :class:`~a.b.C`") == (
        "'zonoenv demo': see a.b and C"
    )
    assert plain_text(None) is None


def test_scenarios_cuts_descriptions_only_between_words(capsys):
    from zonoenv.scenario import available, load

    assert main(["scenarios"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == available()
    for line in lines:
        name = line.split()[0]
        text = line.split("robot(s)", 1)[1].strip()
        sentence = load(name).description.split(". ")[0].strip().rstrip(".")
        sentence = " ".join(sentence.split())
        if text.endswith(" ..."):
            kept = text[: -len(" ...")]
            assert sentence.startswith(kept) and sentence[len(kept)] == " ", line
        else:
            assert text == sentence, line
        assert len(line) <= 100

"""``zonoenv synth --scenario``: a scenario's whole offline stage into the controller cache."""

from __future__ import annotations

import pytest

from controllers.abstraction.synth_cli import build_parser, main
from tests.controllers.abstraction.test_workers import small_map
from zonoenv.scenario import dumps


def _run(*argv: str) -> int:
    return main(build_parser().parse_args(list(argv)))


def test_the_offline_stage_goes_into_the_cache_and_is_loaded_the_next_time(tmp_path, capsys):
    toml = tmp_path / "small.toml"
    toml.write_text(dumps(small_map()))
    cache = tmp_path / "cache"
    args = ("--scenario", str(toml), "--cache", str(cache), "--quiet")
    assert _run(*args, "--workers", "2") == 0
    first = capsys.readouterr().out
    files = sorted(cache.glob("*.zctl"))
    assert files and f"{len(files)} controllers synthesised, 0 loaded" in first
    assert "3 of 3 robots planned" in first
    assert _run(*args, "--workers", "1") == 0
    assert f"0 controllers synthesised, {len(files)} loaded" in capsys.readouterr().out
    assert sorted(cache.glob("*.zctl")) == files


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--scenario", "paper", "--out", "x.zctl"], "--scenario takes no"),
        (["--example", "--out", "x.zctl", "--workers", "2"], "go with --scenario"),
        (["--scenario", "paper", "--workers", "lots"], "--workers: must be"),
        (["--scenario", "no_such_map"], "unknown scenario"),
    ],
)
def test_bad_options_are_refused_before_any_work(argv, message, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("ZONOENV_CACHE", str(tmp_path / "cache"))
    assert _run(*argv) == 2
    assert message in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # no file, no cache folder

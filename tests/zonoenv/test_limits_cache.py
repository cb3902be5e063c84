"""``limits.current()`` keeps its parse of the environment while no ``ZONOENV_LIMIT_*``
variable changes, and parses again at the first call after one does."""

from __future__ import annotations

import os

import pytest

from zonoenv import limits
from zonoenv.errors import ScenarioError


def test_the_parse_is_kept_while_the_environment_is_unchanged(monkeypatch):
    monkeypatch.delenv("ZONOENV_LIMIT_MAX_ROBOTS", raising=False)
    first = limits.current()
    assert limits.current() is first  # no variable changed: the same object, not parsed again
    monkeypatch.setenv("UNRELATED_VARIABLE_OF_THE_TEST", "1")
    assert limits.current() is first


def test_a_change_of_a_limit_variable_takes_effect_at_the_next_call(monkeypatch):
    monkeypatch.setenv("ZONOENV_LIMIT_MAX_ROBOTS", "7")
    assert limits.current().max_robots == 7
    monkeypatch.setenv("ZONOENV_LIMIT_MAX_ROBOTS", "9")
    assert limits.current().max_robots == 9
    os.environ["ZONOENV_LIMIT_MAX_LIDAR"] = "12"  # plain os.environ assignment too
    try:
        assert (limits.current().max_robots, limits.current().max_lidar) == (9, 12)
    finally:
        del os.environ["ZONOENV_LIMIT_MAX_LIDAR"]
    assert limits.current().max_lidar == limits.DEFAULTS.max_lidar
    monkeypatch.delenv("ZONOENV_LIMIT_MAX_ROBOTS")
    assert limits.current() == limits.DEFAULTS


def test_a_bad_value_raises_at_every_call_and_a_fixed_one_is_read(monkeypatch):
    monkeypatch.setenv("ZONOENV_LIMIT_MAX_STEPS", "many")
    for _ in range(2):  # nothing of the bad value is kept
        with pytest.raises(ScenarioError, match="ZONOENV_LIMIT_MAX_STEPS"):
            limits.current()
    monkeypatch.setenv("ZONOENV_LIMIT_MAX_STEPS", "123")
    assert limits.current().max_steps == 123


def test_an_override_still_wins_over_the_kept_parse(monkeypatch):
    monkeypatch.setenv("ZONOENV_LIMIT_MAX_ROBOTS", "5")
    assert limits.current().max_robots == 5
    with limits.override(max_robots=11):
        assert limits.current().max_robots == 11
    assert limits.current().max_robots == 5


def test_the_parse_equals_a_fresh_one(monkeypatch):
    monkeypatch.setenv("ZONOENV_LIMIT_MAX_EXTENT", "2.5e3")
    monkeypatch.setenv("ZONOENV_LIMIT_MAX_ENV_BYTES", "1e6")
    assert limits.current() == limits._from_environment(limits.DEFAULTS)
    assert limits.current().max_env_bytes == 1_000_000

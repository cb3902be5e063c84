"""The scenario catalog: names that :func:`load` accepts, and loading by name or path.

Names are the shipped files (``zonoenv/scenarios/*.toml``) and the generators:
the shipped ones (``zonoenv.scenarios.GENERATORS``, looked up on first use) and
those added with :func:`register_generator`.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from zonoenv import limits
from zonoenv.errors import ScenarioError
from zonoenv.files import read_text
from zonoenv.scenario.model import Scenario
from zonoenv.scenario.toml_read import loads

SCENARIO_DIR = Path(__file__).parent.parent / "scenarios"

# --------------------------------------------------------------------------- registry

_GENERATORS: dict[str, Callable[..., Scenario]] = {}
_shipped_added = False


def register_generator(name: str, fn: Callable[..., Scenario]) -> None:
    """Make a scenario generator loadable by name (``load("name", **params)``)."""
    _GENERATORS[name] = fn


def available() -> list[str]:
    """Names that :func:`load` accepts without a path."""
    _ensure_generators()
    files = sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))
    return sorted(set(files) | set(_GENERATORS))


def find_generator(name: str) -> Callable[..., Scenario] | None:
    """The generator registered under ``name``, or None."""
    _ensure_generators()
    return _GENERATORS.get(name)


def _ensure_generators() -> None:
    """Add the shipped generators the first time (a name registered before keeps its own)."""
    global _shipped_added
    if not _shipped_added:
        from zonoenv.scenarios import GENERATORS  # on first use: the generators build Scenarios

        for name, fn in GENERATORS.items():
            _GENERATORS.setdefault(name, fn)
        _shipped_added = True


def parse_params(text: str) -> dict[str, Any]:
    """The inline parameters of a spec, ``"n=4,seed=1"`` -> ``{"n": 4, "seed": 1}``."""
    params: dict[str, Any] = {}
    for item in filter(None, text.split(",")):
        if "=" not in item:
            raise ScenarioError("<name>", text, f"parameter {item!r} must be key=value")
        k, v = item.split("=", 1)
        try:
            params[k.strip()] = int(v)
        except ValueError:
            try:
                params[k.strip()] = float(v)
            except ValueError:
                params[k.strip()] = v.strip()
    return params


def load(name_or_path: str | os.PathLike[str] | Scenario, **params: Any) -> Scenario:
    """Load a scenario by name, by path, or pass a :class:`Scenario` through.

    Names are the shipped files (``"paper"``, ``"scots_vehicle"``, ...) and the
    generators (``"circle_swap"``, ``"random"``), which take keyword parameters,
    also written inline: ``load("circle_swap:n=4")``.

    Raises:
        ScenarioError: unknown name, unreadable file, or invalid content.
    """
    if isinstance(name_or_path, Scenario):
        if params:
            raise ScenarioError("<params>", params, "cannot apply parameters to a Scenario object")
        return name_or_path
    text = os.fspath(name_or_path)
    path = Path(text)
    if path.suffix == ".toml" or os.sep in text or path.is_file():
        if params:
            raise ScenarioError("<params>", params, "scenario files take no parameters")
        content = read_text(text, limits.current().max_file_bytes)
        return loads(content, source=text)
    name, _, inline = text.partition(":")
    params = {**parse_params(inline), **params}
    _ensure_generators()
    if name in _GENERATORS:
        try:
            return _GENERATORS[name](**params)
        except ScenarioError:
            raise
        except (TypeError, ValueError) as err:
            raise ScenarioError(
                "<params>", params, f"bad parameters for {name!r} ({err})"
            ) from None
    file = SCENARIO_DIR / f"{name}.toml"
    if file.is_file():
        if params:
            raise ScenarioError("<params>", params, f"scenario {name!r} takes no parameters")
        return loads(read_text(file, limits.current().max_file_bytes), source=str(file))
    raise ScenarioError("<name>", text, f"unknown scenario (available: {available()})")


__all__ = [
    "SCENARIO_DIR",
    "available",
    "find_generator",
    "load",
    "parse_params",
    "register_generator",
]

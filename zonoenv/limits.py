"""Size and range limits on scenarios, checked before anything large is allocated.

A scenario file is data from anywhere, so what it may ask for is bounded: the
number of robots, of polygon vertices, the bytes of the file, the number of
steps in an episode, the size of the workspace and the speeds. A scenario over
a limit raises :class:`~zonoenv.errors.ScenarioError` naming the field, the
value and the limit, before any array of that size exists.

The defaults (:data:`DEFAULTS`) are far above every shipped scenario:

===========================  ============  ============================================
limit                        default       what it bounds
===========================  ============  ============================================
``max_robots``               10,000        ``len(robots)``
``max_vertices``             100,000       vertices of all obstacles (a box counts 4)
                                           and polygon goals together
``max_file_bytes``           16 MiB        bytes read from a scenario file
``max_steps``                10,000,000    ``ceil(max_time / tau)``: steps in one
                                           episode
``min_tau``                  1e-6 s        ``tau`` from below
``max_tau``                  3600 s        ``tau`` from above (so every bound stays
                                           finite in float32)
``max_extent``               1e4 m         ``|coordinate|`` of the workspace bounds;
                                           ``sensing_radius <= 3 max_extent``
``max_speed``                1e3           ``|v|`` [m/s] and ``|omega|`` [rad/s] in the
                                           ranges
``max_grid_cells``           1e13          cells of the ``[abstraction]`` grid
                                           (workspace / state_eta, theta over 2 pi); a
                                           guard against absurd values only: the
                                           controller checks its own memory budget
``max_env_bytes``            4 GiB         the env's pairwise ``(n, n)`` arrays (about
                                           40 n^2 bytes); the vector env's, times
                                           ``num_envs``
``max_validation_work``      1,000,000     vertices of work spent checking that every
                                           goal is reachable
                                           (:mod:`zonoenv.scenario.connectivity`)
``max_lidar``                1,024         the env option ``n_lidar`` (rays per robot)
``max_neighbors``            256           the env option ``k_neighbors``
``max_task_states``          4,096         the env option ``task_obs_states`` (one-hot
                                           automaton states in each observation)
``max_envs``                 65,536        ``vector_env(num_envs=...)``
``max_generated_robots``     200           a generator's ``n_robots`` (``n`` of
                                           ``circle_swap``)
``max_generated_obstacles``  200           ``n_obstacles`` of ``random``
``max_generated_size``       1,000 m       a generator's ``size`` (workspace side)
===========================  ============  ============================================

Override them for a block of code with :func:`override`, or for a process
with environment variables ``ZONOENV_LIMIT_<NAME>`` (for example
``ZONOENV_LIMIT_MAX_ROBOTS=50000``)::

    from zonoenv import limits
    with limits.override(max_robots=50_000):
        s = zonoenv.load("big.toml")

Env options and generator parameters are checked against these limits too,
before anything is allocated (:func:`check_option`): an option over its limit
raises :class:`~zonoenv.errors.OptionError`, a generator parameter
:class:`~zonoenv.errors.ScenarioError`; both name the value, the limit and the
name to raise it by.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from dataclasses import dataclass, fields, replace


@dataclass(frozen=True)
class Limits:
    """The limits in force (see the module docstring for what each bounds)."""

    max_robots: int = 10_000
    max_vertices: int = 100_000
    max_file_bytes: int = 16 * 2**20
    max_steps: int = 10_000_000
    min_tau: float = 1e-6  # [s]
    max_tau: float = 3600.0  # [s]
    max_extent: float = 1e4  # [m]
    max_speed: float = 1e3  # [m/s], [rad/s]
    max_grid_cells: float = 1e13
    max_env_bytes: int = 4 * 2**30
    max_validation_work: int = 1_000_000
    max_lidar: int = 1024
    max_neighbors: int = 256
    max_task_states: int = 4096
    max_envs: int = 65_536
    max_generated_robots: int = 200
    max_generated_obstacles: int = 200
    max_generated_size: float = 1_000.0  # [m]


DEFAULTS = Limits()
_override: list[Limits] = []


_ENV_NAMES = tuple(f"ZONOENV_LIMIT_{f.name.upper()}" for f in fields(Limits))
_environ_data = getattr(os.environ, "_data", None)  # CPython's os._Environ: what .get reads
_encodekey = getattr(os.environ, "encodekey", None)
_ENV_KEYS = (
    tuple(_encodekey(k) for k in _ENV_NAMES)
    if isinstance(_environ_data, dict) and _encodekey is not None
    else None
)
_from_env_cache: tuple[tuple, Limits] | None = None


def _environment_values() -> tuple:
    """The raw values of every ``ZONOENV_LIMIT_*`` variable (None where unset).

    Read from ``os.environ``'s own mapping where it has one (CPython's ``_data``,
    which every assignment to and ``del`` of ``os.environ`` updates, as
    ``monkeypatch.setenv`` does; a bare ``os.putenv`` changes neither it nor what
    ``os.environ.get`` returns): a tenth of the cost of 18 ``os.environ.get``.
    """
    if _ENV_KEYS is not None:
        get = _environ_data.get
        return tuple(get(k) for k in _ENV_KEYS)
    return tuple(os.environ.get(k) for k in _ENV_NAMES)


def _from_environment(base: Limits, raw_values: tuple | None = None) -> Limits:
    """``base`` with the ``ZONOENV_LIMIT_*`` values applied (``raw_values``: as
    :func:`_environment_values` gives them; None reads the environment)."""
    if raw_values is None:
        raw_values = tuple(os.environ.get(k) for k in _ENV_NAMES)
    changes: dict[str, float | int] = {}
    for f, raw in zip(fields(Limits), raw_values, strict=True):
        if raw is None:
            continue
        if isinstance(raw, bytes):  # os.environ's own mapping: decoded as os.environ.get does
            raw = os.environ.decodevalue(raw)
        try:
            value = float(raw)
            changes[f.name] = int(value) if isinstance(getattr(base, f.name), int) else value
        except (ValueError, OverflowError):
            from zonoenv.errors import ScenarioError

            raise ScenarioError(
                f"ZONOENV_LIMIT_{f.name.upper()}", raw, "must be a number"
            ) from None
    return replace(base, **changes) if changes else base


def check_option(owner: str, name: str, value: int | float, limit_name: str) -> None:
    """Raise OptionError if the env option ``name`` = ``value`` exceeds limit ``limit_name``."""
    limit = getattr(current(), limit_name)
    if value > limit:
        from zonoenv.errors import OptionError

        raise OptionError(
            f"{owner}: {name} must be <= {limit:g} (zonoenv.limits {limit_name}; "
            f"ZONOENV_LIMIT_{limit_name.upper()} raises it), got {value!r}"
        )


def check_generated(fn: str, name: str, value: int | float, limit_name: str) -> None:
    """Raise ScenarioError if generator ``fn``'s parameter ``name`` exceeds ``limit_name``."""
    limit = getattr(current(), limit_name)
    if value > limit:
        from zonoenv.errors import ScenarioError

        raise ScenarioError(
            f"{fn}.{name}",
            value,
            f"must be <= {limit:g} (zonoenv.limits {limit_name}; "
            f"ZONOENV_LIMIT_{limit_name.upper()} raises it)",
        )


def current() -> Limits:
    """The limits in force: the innermost :func:`override`, else the environment, else defaults.

    The environment's limits are parsed again whenever a ``ZONOENV_LIMIT_*``
    variable's raw value differs from the last parse (so a change of the
    environment takes effect at the next call, as when every call parsed it; a bad
    value raises at every call, nothing is kept of it).
    """
    global _from_env_cache
    if _override:
        return _override[-1]
    key = _environment_values()
    cached = _from_env_cache
    if cached is not None and cached[0] == key:
        return cached[1]
    lim = _from_environment(DEFAULTS, key)  # parsed from the values the key holds
    _from_env_cache = (key, lim)
    return lim


@contextlib.contextmanager
def override(**changes: float) -> Iterator[Limits]:
    """Change some limits inside a ``with`` block (unknown names raise ``TypeError``)."""
    limits = replace(current(), **changes)
    _override.append(limits)
    try:
        yield limits
    finally:
        _override.pop()


__all__ = ["DEFAULTS", "Limits", "check_generated", "check_option", "current", "override"]

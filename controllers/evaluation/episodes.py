"""What one benchmark episode is: its spec, its seed, and the scenario it runs on.

An episode is named by ``(scenario, policy, index)``. Its seed comes from the
sweep's seed, the scenario label and the index only, never from the policy,
so every policy meets the same episodes: the same start-pose noise, the same
start-time jitter and, for seeded generators (``random``), the same layout.
"""

from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

from zonoenv.scenario import Scenario, load
from zonoenv.scenarios import FAMILIES

SEEDED_GENERATORS = frozenset({"random", *FAMILIES})
"""Generators whose layout follows the episode seed unless the label fixes ``seed=``."""

_SEED_MODULUS = 2**31 - 1  # seeds fit every consumer (numpy, generators, env.reset)


def episode_seed(seed: int, scenario: str, index: int) -> int:
    """The seed of episode ``index`` of ``scenario`` in a sweep with seed ``seed``.

    SHA-256 of ``"zonoenv-bench/{seed}/{scenario}/{index}"``, reduced to
    ``[0, 2**31 - 1)``: stable across Python versions, processes and machines
    (unlike ``hash``), and independent of the policy.
    """
    digest = hashlib.sha256(f"zonoenv-bench/{seed}/{scenario}/{index}".encode()).digest()
    return int.from_bytes(digest[:8], "little") % _SEED_MODULUS


def layout_seed(scenario: str, seed: int) -> int | None:
    """The generator seed of ``scenario`` in an episode with seed ``seed``, or None.

    A label ``random:...`` or of a family (``maze:...``, see
    :data:`zonoenv.scenarios.FAMILIES`) without ``seed=`` gets the episode seed (a new layout
    per episode); any other label, or one that fixes ``seed=``, gets None.
    """
    name, _, inline = scenario.partition(":")
    if name.strip() not in SEEDED_GENERATORS:
        return None
    keys = {item.split("=", 1)[0].strip() for item in inline.split(",") if "=" in item}
    return None if "seed" in keys else seed


@lru_cache(maxsize=64)
def _load(scenario: str, generator_seed: int | None) -> Scenario:
    if generator_seed is None:
        return load(scenario)
    return load(scenario, seed=generator_seed)


def resolve_scenario(scenario: str, seed: int) -> Scenario:
    """The :class:`~zonoenv.scenario.Scenario` of an episode (cached per process).

    Args:
        scenario: a label ``zonoenv.scenario.load`` accepts (``"paper"``,
            ``"circle_swap:n=8"``, ``"random:n_robots=10"``, a path).
        seed: the episode seed (used as the layout seed, see :func:`layout_seed`).

    Raises:
        ScenarioError: the label does not load.
    """
    return _load(scenario, layout_seed(scenario, seed))


def slug(label: str) -> str:
    """A file-system-safe directory name for a scenario or policy label.

    Letters, digits and ``_ . - + =`` are kept, ``:`` becomes ``@`` and ``,``
    becomes ``+``; if anything else had to be replaced, a short hash of the
    label is appended so that two labels never share a name.
    """
    text = label.strip().replace(":", "@").replace(",", "+")
    safe = re.sub(r"[^A-Za-z0-9_.=+@-]", "_", text)
    if safe != text or not safe or safe.startswith("."):
        safe = f"{safe.lstrip('.')}-{hashlib.sha1(label.encode()).hexdigest()[:8]}"
    return safe


@dataclass(frozen=True)
class EpisodeSpec:
    """One episode of a sweep, as sent to a worker.

    Attributes:
        scenario: the scenario label, as given on the command line.
        policy: the policy name (see :mod:`controllers.evaluation.policies`).
        index: the episode's index ``0 .. K-1``.
        seed: the episode seed (:func:`episode_seed`), the same for every policy.
        env_options: keyword options of ``zonoenv.parallel_env`` (sorted pairs).
        stall_steps: a robot that did not arrive and moved less than
            ``stall_tol`` over its last this many steps counts as stalled.
        stall_tol: [m] see ``stall_steps``.
        keep_trajectory: store the positions of every step in the record.
    """

    scenario: str
    policy: str
    index: int
    seed: int
    env_options: tuple[tuple[str, Any], ...] = ()
    stall_steps: int = 10
    stall_tol: float = 1e-3
    keep_trajectory: bool = False
    key: tuple[str, str, int] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "key", (self.scenario, self.policy, self.index))

    def options(self) -> dict[str, Any]:
        """``env_options`` as a dict (lists restored from tuples)."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in self.env_options}


__all__ = [
    "SEEDED_GENERATORS",
    "EpisodeSpec",
    "episode_seed",
    "layout_seed",
    "resolve_scenario",
    "slug",
]

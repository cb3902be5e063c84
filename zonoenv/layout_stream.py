"""Generator scenarios: a new layout at every reset, drawn from the reset seed.

A *generator spec* names a registered generator that takes a ``seed`` and gives
none (``"random:n_robots=10"``, ``"maze:n_robots=5"``). As VMAS and MPE draw a new
world per reset, :func:`zonoenv.parallel_env` and :func:`zonoenv.vector_env` draw
a new layout of such a spec at every reset, by one rule: the reset seed ``s``
seeds ``np.random.default_rng(s)`` (a reset without a seed continues the stream;
the first one without a seed starts it from entropy), and every reset draws two
integers in ``[0, 2**31 - 1)``, the layout seed and the episode seed. The episode
is then exactly ``parallel_env(f"{spec},seed={layout_seed}").reset(seed=episode_seed)``.

A spec with its ``seed=`` given, a fixed scenario, or ``fixed_layout=True`` keeps
one layout (for a generator spec without a seed: the generator's default, seed 0).
The ParallelEnv's spaces are those of the first layout, so each later one must keep
them (:func:`check_layout`); the vector env pads copies to the largest instead.
"""

from __future__ import annotations

import inspect
import warnings
from collections.abc import Callable

import numpy as np

from zonoenv.errors import OptionError, ScenarioError
from zonoenv.scenario import Scenario, find_generator, load, parse_params

SEED_HIGH = 2**31 - 1
"""Layout and episode seeds are drawn from ``[0, SEED_HIGH)``."""


def is_generator(spec: object) -> bool:
    """Whether ``spec`` names a seeded generator without a ``seed`` (a new layout per reset)."""
    if not isinstance(spec, str):
        return False
    name, _, inline = spec.partition(":")
    fn = find_generator(name)
    if fn is None or "seed" not in inspect.signature(fn).parameters:
        return False
    return "seed" not in parse_params(inline)


def seeded(spec: str, seed: int) -> str:
    """The generator spec with its seed inline: ``"random:n_robots=10"`` -> ``"...,seed=7"``."""
    return f"{spec}{',' if ':' in spec else ':'}seed={seed}"


class LayoutStream:
    """The layouts of one generator spec, one per reset (see the module docstring).

    Args:
        spec: a generator spec (:func:`is_generator`).
    """

    def __init__(self, spec: str) -> None:
        self.spec = spec
        self.rng: np.random.Generator | None = None

    def seed(self, seed: int | None) -> None:
        """Restart the stream from ``seed`` (None: from entropy)."""
        self.rng = np.random.default_rng(seed)

    def draw(self) -> tuple[int, int]:
        """The next ``(layout_seed, episode_seed)``."""
        if self.rng is None:
            self.seed(None)
        layout_seed, episode_seed = (int(x) for x in self.rng.integers(0, SEED_HIGH, 2))
        return layout_seed, episode_seed

    def next(self, layout_seed: int | None = None) -> tuple[Scenario, int]:
        """The next layout (``layout_seed``'s if given), and the episode seed drawn with it."""
        drawn, episode_seed = self.draw()
        return load(seeded(self.spec, drawn if layout_seed is None else layout_seed)), episode_seed

    def next_checked(
        self,
        seed: int | None,
        layout_seed: int | None,
        n_robots: int,
        tau: float,
        keeps_spaces: Callable[[Scenario], bool],
    ) -> tuple[Scenario, int]:
        """A ParallelEnv's next layout and episode seed (:meth:`next`), checked against the
        env's first layout (:func:`check_layout`).

        ``seed`` restarts the stream; None continues it (from entropy the first time).
        """
        if seed is not None or self.rng is None:
            self.seed(seed)
        s, episode_seed = self.next(layout_seed)
        check_layout(s, n_robots, tau, keeps_spaces)
        return s, episode_seed


def check_layout(
    s: Scenario, n_robots: int, tau: float, keeps_spaces: Callable[[Scenario], bool]
) -> None:
    """Raise unless a generator's next layout ``s`` fits a ParallelEnv made with its first.

    Args:
        s: the next layout.
        n_robots, tau: the env's robot count and control period [s].
        keeps_spaces: whether a layout (of ``n_robots`` robots) keeps the env's spaces;
            called only once the robot count and ``tau`` match.

    Raises:
        ScenarioError: another robot count or ``tau``, or spaces that leave the first's.
    """
    if s.n_robots != n_robots or s.tau != tau:
        raise ScenarioError(
            "<layout>", s.name, f"has {s.n_robots} robots and tau {s.tau} s, the env "
            f"{n_robots} and {tau} s: use fixed_layout=True or a vector env",
        )  # fmt: skip
    if not keeps_spaces(s):
        raise ScenarioError(
            "<layout>", s.name, "leaves the spaces of the first layout (other robot "
            "bounds, a larger workspace, or with terminate_on_collision=False a longer "
            "max_time): give max_cycles, or use fixed_layout=True or a vector env",
        )  # fmt: skip


def reset_options(options: object, generator: bool) -> int | None:
    """The ``layout_seed`` of a ParallelEnv's ``reset(options=...)``, checked (None if absent).

    Other keys get a warning that names them (PettingZoo's API test passes
    ``{"options": 1}``, so they cannot be an error).

    Raises:
        TypeError: ``options`` not a dict or None.
        OptionError: a ``layout_seed`` that is not an int in ``[0, 2**31 - 1)``, or one
            for an env with a single layout (``generator`` False).
    """
    if options is None:
        return None
    if not isinstance(options, dict):
        raise TypeError(f"ZonoEnv.reset: options must be a dict or None, got {options!r}")
    unknown = sorted(str(k) for k in options if k != "layout_seed")
    if unknown:
        warnings.warn(
            f"ZonoEnv.reset: options {unknown} are not options of this env and do nothing "
            "(its one reset option is 'layout_seed'; the others are arguments of parallel_env)",
            UserWarning,
            stacklevel=3,
        )
    if "layout_seed" not in options:
        return None
    k = options["layout_seed"]
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 0 <= k < SEED_HIGH:
        raise OptionError(
            f"ZonoEnv.reset: options['layout_seed'] must be an int in [0, {SEED_HIGH}), got {k!r}"
        )
    if not generator:
        raise OptionError(
            "ZonoEnv.reset: options['layout_seed'] needs a generator scenario without seed= "
            "(this env has one layout)"
        )
    return int(k)


__all__ = ["SEED_HIGH", "LayoutStream", "check_layout", "is_generator", "reset_options", "seeded"]

"""The PPO baseline's data split: which layouts it trains on, which it is evaluated on.

Three disjoint ranges of generator (layout) seeds, disjoint by construction:

* **bench** ``[0, 2**31 - 1)``: every layout ``zonoenv bench`` runs (its layout seed is
  the episode seed, :func:`controllers.evaluation.episodes.episode_seed`, reduced
  modulo ``2**31 - 1``);
* **train** ``[2**31, 2**32)``: every layout the training run draws
  (:func:`draw_layouts_from` replaces the vector env's own draw, which is in the
  bench range);
* **eval** ``[2**32, 2**32 + 2**20)``: the held-out layouts of the evaluation run
  during training (:func:`eval_specs`), of the training families and of the
  held-out families.

Families: the training mix draws ``random`` layouts and the
:data:`TRAIN_FAMILIES`; :data:`HELD_OUT_FAMILIES` are never trained on. The
bench marks a row *in-distribution* when its scenario's family is one the
checkpoint trained on (on held-out seeds, always), see
:func:`controllers.evaluation.splits.split_of`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

BENCH_SEEDS = (0, 2**31 - 1)
"""``[lo, hi)`` of the layout seeds of ``zonoenv bench`` (its episode seeds)."""
TRAIN_SEEDS = (2**31, 2**32)
"""``[lo, hi)`` of the layout seeds the training run draws."""
EVAL_SEEDS = (2**32, 2**32 + 2**20)
"""``[lo, hi)`` of the layout seeds of the held-out evaluation during training."""

TRAIN_FAMILIES = ("random", "maze", "corridor", "packed")
"""Generators the shipped checkpoint trains on."""
HELD_OUT_FAMILIES = ("doorways", "junction", "staggered")
"""Generators it never sees in training (evaluated during training and in the bench)."""
TRAIN_ROBOTS = (2, 4, 6, 8, 10)
"""Robot counts of the training copies (one copy per family and count)."""
EVAL_ROBOTS = (3, 6, 9)
"""Robot counts of the held-out evaluation."""

SEED_RULE = (
    "training layout seeds drawn uniformly from [2**31, 2**32); held-out evaluation "
    "layouts use seeds 2**32 + k; zonoenv bench layout seeds are episode_seed(...) in "
    "[0, 2**31 - 1): the three ranges are disjoint"
)


def train_specs(families: Sequence[str], robots: Sequence[int]) -> list[str]:
    """One generator spec (no seed) per family and robot count, family-major."""
    return [f"{f}:n_robots={n}" for f in families for n in robots]


def eval_specs(
    families: Sequence[str], robots: Sequence[int], layouts: int, offset: int = 0
) -> list[str]:
    """Fixed held-out layouts: ``layouts`` seeds per family and robot count.

    The ``k``-th layout of a (family, count) pair uses seed ``EVAL_SEEDS[0] + offset + k``
    (the same seeds for every pair: different generators give different layouts).

    Raises:
        ValueError: the seeds would leave :data:`EVAL_SEEDS`.
    """
    lo, hi = EVAL_SEEDS
    if layouts < 1 or offset < 0 or lo + offset + layouts > hi:
        raise ValueError(
            f"eval_specs: layouts={layouts}, offset={offset} leave EVAL_SEEDS [{lo}, {hi})"
        )
    return [
        f"{f}:n_robots={n},seed={lo + offset + k}"
        for f in families
        for n in robots
        for k in range(layouts)
    ]


def layout_seed_of(env: Any) -> int | None:
    """The generator seed a copy's current layout was made with (None for a fixed one)."""
    return getattr(env, "_split_layout_seed", None)


class _ShiftedLayoutSeeds:
    """A copy's layout stream whose first draw of each pair lands in ``[lo, hi)``.

    ``Layouts.next_layout`` draws ``(layout_seed, episode_seed)`` with one
    ``integers(0, high, 2)`` call; this wrapper makes the same draw from the wrapped
    generator and moves the layout seed to ``lo + layout_seed % (hi - lo)``.
    """

    def __init__(self, rng: np.random.Generator, lo: int, hi: int) -> None:
        self.rng, self.lo, self.hi = rng, lo, hi
        self.last: int | None = None

    def integers(self, low: int, high: int, size: int) -> np.ndarray:
        pair = self.rng.integers(low, high, size)
        self.last = self.lo + int(pair[0]) % (self.hi - self.lo)
        out = pair.astype(object)
        out[0] = self.last
        return out


def draw_layouts_from(layouts: Any, seeds: tuple[int, int] = TRAIN_SEEDS) -> None:
    """Make a vector env's generator copies draw their layout seeds from ``[lo, hi)``.

    ``layouts`` is a :class:`zonoenv.vector_layouts.Layouts` (``venv.layouts``). Each
    reset of a generator copy draws ``(layout_seed, episode_seed)`` from the copy's
    stream as before (the vector env's own ``next_layout`` makes the layout), and the
    layout seed is moved into ``[lo, hi)``: ``lo + layout_seed % (hi - lo)``. The seed
    of each layout is kept on its env (:func:`layout_seed_of`) so that tests can check
    the range.

    Raises:
        ValueError: an empty range or one reaching below :data:`BENCH_SEEDS`'s end.
    """
    lo, hi = int(seeds[0]), int(seeds[1])
    if not lo < hi or lo < BENCH_SEEDS[1]:
        raise ValueError(f"draw_layouts_from: seeds {seeds!r} must be [lo, hi) with lo >= 2**31-1")
    original = layouts.next_layout

    def next_layout(c: int) -> int:
        rng = layouts.rngs[c]
        if rng is None:
            rng = np.random.default_rng()
        shifted = _ShiftedLayoutSeeds(rng, lo, hi)
        layouts.rngs[c] = shifted
        try:
            episode_seed = original(c)
        finally:
            layouts.rngs[c] = rng
        if shifted.last is None:
            raise RuntimeError("draw_layouts_from: the vector env drew no layout seed")
        layouts.envs[c]._split_layout_seed = shifted.last
        return episode_seed

    layouts.next_layout = next_layout


def split_record(
    train_families: Sequence[str],
    held_out: Sequence[str],
    robots: Sequence[int],
    eval_robots: Sequence[int],
) -> dict[str, Any]:
    """The ``split`` entry of the checkpoint JSON (read by the bench's split marking)."""
    return {
        "train_families": list(train_families),
        "train_scenarios": [],
        "held_out_families": list(held_out),
        "train_robots": [int(n) for n in robots],
        "eval_robots": [int(n) for n in eval_robots],
        "train_seeds": list(TRAIN_SEEDS),
        "eval_seeds": list(EVAL_SEEDS),
        "bench_seeds": list(BENCH_SEEDS),
        "seed_rule": SEED_RULE,
    }


__all__ = [
    "BENCH_SEEDS",
    "EVAL_ROBOTS",
    "EVAL_SEEDS",
    "HELD_OUT_FAMILIES",
    "SEED_RULE",
    "TRAIN_FAMILIES",
    "TRAIN_ROBOTS",
    "TRAIN_SEEDS",
    "draw_layouts_from",
    "eval_specs",
    "layout_seed_of",
    "split_record",
    "train_specs",
]

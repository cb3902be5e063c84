"""What a bench policy was trained on, and whether a scenario row is in its distribution.

A learned policy (``ppo``, ``ppo+cbf`` and any spec of
:class:`~controllers.baselines.PPOPolicy` / :class:`~controllers.baselines.SafePPO`)
carries its training split in its checkpoint's JSON record (``<stem>.json`` beside
the ``.npz``, written by ``examples/train_ppo.py``; the ``.npz``'s own record when
there is no JSON): the generator families it trained on, the fixed scenarios it
trained on, the held-out families and the seed ranges. Every other policy is
"not learned".

A scenario row of the bench is, for a learned policy:

* ``in-distribution family, held-out seeds``: a generator (``random``, ``maze``, ...)
  the policy trained on, with layout seeds it never saw (the bench's layout seeds are
  its episode seeds, in ``[0, 2**31 - 1)``; the training seeds lie above);
* ``in-distribution family, seeds may overlap training``: the same, for a checkpoint
  whose training seeds are not disjoint from the bench's (an older recipe) or a label
  that fixes a ``seed=`` inside the training range;
* ``held-out family``: a generator it never trained on;
* ``trained on``: a fixed scenario (``paper``, ``crossing``, ...) of its training mix;
* ``held-out scenario``: any other fixed scenario.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

from controllers.evaluation.episodes import _SEED_MODULUS, SEEDED_GENERATORS
from controllers.evaluation.store import MAX_RECORD_BYTES
from zonoenv.fileio import read_bounded

NOT_LEARNED = "not learned"
IN_FAMILY = "in-distribution family, held-out seeds"
IN_FAMILY_OVERLAP = "in-distribution family, seeds may overlap training"
HELD_OUT_FAMILY = "held-out family"
TRAINED_ON = "trained on"
HELD_OUT_SCENARIO = "held-out scenario"
IN_DISTRIBUTION = frozenset({IN_FAMILY, IN_FAMILY_OVERLAP, TRAINED_ON})
"""The split labels that mark a row in-distribution."""

_LEARNED = frozenset({"PPOPolicy", "SafePPO"})
_BENCH_SEED_END = _SEED_MODULUS  # every bench layout seed (an episode seed) is below


@dataclass(frozen=True)
class Training:
    """What one learned policy trained on.

    Attributes:
        checkpoint: the checkpoint file.
        families: generator names trained on (new layouts per episode).
        scenarios: fixed scenario labels trained on.
        held_out: generator names declared held out.
        train_seeds: ``[lo, hi)`` of the training layout seeds, None if unknown.
        seed_rule: the record's text on how seeds were split.
    """

    checkpoint: str
    families: tuple[str, ...]
    scenarios: tuple[str, ...]
    held_out: tuple[str, ...] = ()
    train_seeds: tuple[int, int] | None = None
    seed_rule: str = ""
    extra: dict[str, Any] = field(default_factory=dict, compare=False)

    @property
    def seeds_disjoint(self) -> bool:
        """Whether every bench layout seed is outside the training seeds."""
        return self.train_seeds is not None and self.train_seeds[0] >= _BENCH_SEED_END

    def describe(self) -> str:
        """One line: families, fixed scenarios, held-out families, seed rule."""
        parts = []
        if self.families:
            parts.append("families " + ", ".join(f"`{f}`" for f in self.families))
        if self.scenarios:
            parts.append("scenarios " + ", ".join(f"`{s}`" for s in self.scenarios))
        text = "trained on " + ("; ".join(parts) if parts else "nothing recorded")
        if self.held_out:
            text += "; held out: " + ", ".join(f"`{f}`" for f in self.held_out)
        if self.train_seeds is not None:
            lo, hi = self.train_seeds
            text += f"; training layout seeds in [{lo}, {hi})"
        if not self.seeds_disjoint:
            text += " (not disjoint from the bench's layout seeds [0, 2**31 - 1))"
        return text + f" (`{self.checkpoint}`)"


def _record(checkpoint: Path) -> dict[str, Any]:
    """The training record of a checkpoint: its JSON, else the ``.npz``'s ``meta``."""
    side = checkpoint.with_suffix(".json")
    if side.is_file():
        return json.loads(read_bounded(side, MAX_RECORD_BYTES).decode("utf-8"))
    if checkpoint.suffix == ".npz" and checkpoint.is_file():
        import numpy as np

        with np.load(checkpoint, allow_pickle=False) as z:
            return json.loads(str(z["config"])).get("meta", {})
    return {}


def _name(label: str) -> str:
    return label.partition(":")[0].strip()


def training_from_record(record: dict[str, Any], checkpoint: str) -> Training:
    """A :class:`Training` from a run record (the current ``split`` entry or an older one).

    An older record without ``split`` lists its mix in ``args.scenarios``: its
    generator entries count as families, with seeds not known to be disjoint.
    """
    split = record.get("split")
    if split:
        seeds = split.get("train_seeds")
        return Training(
            checkpoint,
            tuple(split.get("train_families", ())),
            tuple(split.get("train_scenarios", ())),
            tuple(split.get("held_out_families", ())),
            (int(seeds[0]), int(seeds[1])) if seeds else None,
            str(split.get("seed_rule", "")),
        )
    mix = list((record.get("args") or {}).get("scenarios", ()))
    fams = tuple(dict.fromkeys(_name(s) for s in mix if _name(s) in SEEDED_GENERATORS))
    fixed = tuple(s for s in mix if _name(s) not in SEEDED_GENERATORS)
    return Training(checkpoint, fams, fixed)


@lru_cache(maxsize=32)
def training_of(policy: str) -> Training | None:
    """What bench policy ``policy`` trained on; None for a policy that is not learned.

    Unknown or unparsable specs count as not learned (the sweep reports their errors).
    """
    from controllers.evaluation.errors import BenchError
    from controllers.evaluation.policies import parse_spec

    try:
        entry = parse_spec(policy)
    except BenchError:
        return None
    if entry.attr not in _LEARNED or entry.module != "controllers.baselines":
        return None
    ckpt = entry.kwargs.get("checkpoint")
    if ckpt is None:
        from controllers.baselines.ppo import DEFAULT_CHECKPOINT

        path = DEFAULT_CHECKPOINT
        shown = "controllers/baselines/checkpoints/" + path.name
    else:
        path = Path(str(ckpt))
        shown = str(ckpt)
    return training_from_record(_record(path), shown)


def _fixed_seed(label: str) -> int | None:
    inline = label.partition(":")[2]
    for item in inline.split(","):
        key, sep, value = item.partition("=")
        if sep and key.strip() == "seed":
            try:
                return int(value)
            except ValueError:
                return None
    return None


def split_of(scenario: str, training: Training | None) -> str:
    """The split label of bench row ``scenario`` for a policy that trained as ``training``."""
    if training is None:
        return NOT_LEARNED
    name = _name(scenario)
    if name in SEEDED_GENERATORS:
        if name not in training.families:
            return HELD_OUT_FAMILY
        seed = _fixed_seed(scenario)
        if not training.seeds_disjoint:
            return IN_FAMILY_OVERLAP
        if seed is not None:
            lo, hi = training.train_seeds or (0, 0)
            if lo <= seed < hi:
                return IN_FAMILY_OVERLAP
        return IN_FAMILY
    if scenario.strip() in {s.strip() for s in training.scenarios}:
        return TRAINED_ON
    return HELD_OUT_SCENARIO


__all__ = [
    "HELD_OUT_FAMILY",
    "HELD_OUT_SCENARIO",
    "IN_DISTRIBUTION",
    "IN_FAMILY",
    "IN_FAMILY_OVERLAP",
    "NOT_LEARNED",
    "TRAINED_ON",
    "Training",
    "split_of",
    "training_from_record",
    "training_of",
]

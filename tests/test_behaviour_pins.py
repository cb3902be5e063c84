"""Behaviour pins: the same seeds give bit-identical trajectories and bench rows.

Goldens live in ``tests/data/pins/<group>.json``; they were generated from commit
c9c1b28 (before the architecture work of issue 11) and must not move when code is
only reorganised. Groups:

* ``env``: the ParallelEnv stepped with seeded random actions (SHA-256 of every
  observation, reward, termination, truncation and the exact poses);
* ``vector``: the same through ``zonoenv.vector_env``;
* ``bench``: ``zonoenv bench`` records (episode and robot rows, trajectories) of the
  classic policies;
* ``abstraction``: the same for the paper's controller (with a fallback budget of flows
  so large that no search here spends it: the rows are those of the complete search).

The ``bench`` and ``abstraction`` goldens were regenerated on 2026-12-24 on an AVX2
machine (AMD EPYC): the earlier ones held only on AVX-512 machines, whose numpy SVML
``sin``/``cos`` differ from glibc's in the last ulp; the tests now run numpy without its
AVX-512 kernels (``tests/cpu_dispatch.py``), so the goldens hold on any x86-64 with AVX2.

A change that moves a pin on purpose regenerates that group and says so in its commit::

    python tests/test_behaviour_pins.py --regenerate abstraction
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

PINS = Path(__file__).parent / "data" / "pins"

ENV_CASES = [
    ("paper", 3),
    ("crossing", 5),
    ("corridor_swap", 1),
    ("random:n_robots=6,seed=3", 2),
    ("maze:n_robots=5,seed=0", 0),
    ("junction:n_robots=6,seed=1", 4),
    ("packed:n_robots=6,seed=2", 6),
]
ENV_OPTIONS: dict[str, Any] = {
    "start_noise": [0.02, 0.02, 0.02],
    "start_time_jitter": 0.5,
    "max_cycles": 60,
}
STEPS = 40

BENCH_CASES = [
    ("crossing", "gotogoal", 0),
    ("crossing", "cbf", 0),
    ("random:n_robots=4", "cbf", 1),
    ("circle_swap:n=4", "orca", 0),
    ("paper", "offline", 0),
]
ABSTRACTION = "abstraction:fallback_expansions=1000000000"
ABSTRACTION_CASES = [
    ("paper", ABSTRACTION, 0),
    ("crossing", ABSTRACTION, 0),
    ("circle_swap:n=4", ABSTRACTION, 1),
    ("random:n_robots=4", ABSTRACTION, 2),
]


def _digest(h: Any, value: Any) -> None:
    """Feed ``value`` (arrays, dicts, scalars) into the hash ``h`` bit for bit."""
    if isinstance(value, dict):
        for key in sorted(value, key=str):
            h.update(str(key).encode())
            _digest(h, value[key])
    elif isinstance(value, (list, tuple)):
        for item in value:
            _digest(h, item)
    elif isinstance(value, np.ndarray):
        h.update(str(value.dtype).encode() + str(value.shape).encode())
        h.update(np.ascontiguousarray(value).tobytes())
    elif isinstance(value, (bool, np.bool_)):
        h.update(b"T" if value else b"F")
    elif isinstance(value, (int, np.integer)):
        h.update(str(int(value)).encode())
    elif isinstance(value, (float, np.floating)):
        h.update(np.float64(value).tobytes())
    else:
        h.update(repr(value).encode())


def _actions(rng: np.random.Generator, env: Any, agents: list[str]) -> dict[str, np.ndarray]:
    out = {}
    for agent in agents:
        space = env.action_space(agent)
        out[agent] = rng.uniform(space.low, space.high).astype(np.float32)
    return out


def run_env(scenario: str, seed: int) -> dict[str, Any]:
    """SHA-256 of a ParallelEnv episode under seeded random actions, and its final poses."""
    import zonoenv

    env = zonoenv.parallel_env(scenario, **ENV_OPTIONS)
    h = hashlib.sha256()
    obs, infos = env.reset(seed=seed)
    _digest(h, obs)
    rng = np.random.default_rng(seed)
    poses = {}
    for _ in range(STEPS):
        if not env.agents:
            break
        obs, rew, term, trunc, infos = env.step(_actions(rng, env, list(env.agents)))
        _digest(h, [obs, rew, term, trunc])
        poses = {a: np.asarray(i["pose"], dtype=np.float64) for a, i in infos.items()}
        _digest(h, poses)
    return {
        "sha256": h.hexdigest(),
        "final_pose": {a: p.tolist() for a, p in sorted(poses.items())},
    }


def run_vector(scenario: str, seed: int) -> dict[str, Any]:
    """SHA-256 of three copies of ``scenario`` in ``vector_env`` under seeded random actions."""
    import zonoenv

    venv = zonoenv.vector_env(scenario, num_envs=3, **ENV_OPTIONS)
    h = hashlib.sha256()
    obs, info = venv.reset(seed=seed)
    _digest(h, [obs, info["pose"], info["mask"]])
    rng = np.random.default_rng(seed)
    low, high = venv.action_space.low, venv.action_space.high
    for _ in range(STEPS):
        u = rng.uniform(low, high).astype(np.float32)
        obs, rew, term, trunc, info = venv.step(u)
        _digest(h, [obs, rew, term, trunc, info["pose"], info["mask"], info["contacts"]])
    return {"sha256": h.hexdigest(), "final_pose": np.asarray(info["pose"]).round(12).tolist()}


def run_bench(scenario: str, policy: str, index: int) -> dict[str, Any]:
    """The ``zonoenv bench`` record of one episode, without its wall-time fields."""
    from controllers.evaluation.episodes import EpisodeSpec, episode_seed
    from controllers.evaluation.runner import run_episode

    spec = EpisodeSpec(
        scenario,
        policy,
        index,
        episode_seed(0, scenario, index),
        env_options=(("start_noise", (0.02, 0.02, 0.02)), ("start_time_jitter", 0.5)),
        keep_trajectory=True,
    )
    record = run_episode(spec)
    keep = ("scenario", "policy", "index", "seed", "fingerprint", "episode", "robots", "trajectory")
    return json.loads(json.dumps({k: record[k] for k in keep}))


@pytest.fixture(autouse=True)
def _one_dispatch_class() -> None:
    """The pins hold for numpy's non-AVX-512 kernels (see ``tests/cpu_dispatch.py``)."""
    from numpy._core import _multiarray_umath as umath

    if umath.__cpu_features__.get("X86_V4"):
        pytest.fail(
            "numpy uses its AVX-512 kernels here: run pytest with -p tests.cpu_dispatch "
            "(pyproject's addopts do) or NPY_DISABLE_CPU_FEATURES set before numpy loads"
        )


def _cases(group: str) -> list[tuple[str, tuple]]:
    if group in ("env", "vector"):
        return [(f"{s}|{seed}", (s, seed)) for s, seed in ENV_CASES]
    cases = BENCH_CASES if group == "bench" else ABSTRACTION_CASES
    return [(f"{s}|{p}|{i}", (s, p, i)) for s, p, i in cases]


RUNNERS = {"env": run_env, "vector": run_vector, "bench": run_bench, "abstraction": run_bench}


def _golden(group: str) -> dict[str, Any]:
    path = PINS / f"{group}.json"
    if not path.exists():
        pytest.fail(f"missing golden {path}: run python {__file__} --regenerate {group}")
    return json.loads(path.read_text())


@pytest.mark.parametrize(
    "group,key,args",
    [(g, key, args) for g in ("env", "vector", "bench") for key, args in _cases(g)],
)
def test_pinned(group: str, key: str, args: tuple) -> None:
    """The same seeds give the same bits as the golden run."""
    golden = _golden(group)
    assert key in golden, f"{key} not pinned in {group}.json"
    assert RUNNERS[group](*args) == golden[key]


@pytest.mark.parametrize("key,args", _cases("abstraction"))
def test_pinned_abstraction(key: str, args: tuple) -> None:
    """The paper's controller gives the same rows as the golden run."""
    golden = _golden("abstraction")
    assert key in golden, f"{key} not pinned in abstraction.json"
    assert run_bench(*args) == golden[key]


def test_digest_sees_one_bit() -> None:
    """The hash changes when one float changes by one ulp (the pins can fail)."""
    a = np.array([1.0, 2.0])
    b = a.copy()
    b[1] = np.nextafter(b[1], 3.0)
    h1, h2 = hashlib.sha256(), hashlib.sha256()
    _digest(h1, a)
    _digest(h2, b)
    assert h1.hexdigest() != h2.hexdigest()


def regenerate(groups: list[str]) -> None:
    """Recompute and write the goldens of ``groups`` with the code on ``sys.path``."""
    PINS.mkdir(parents=True, exist_ok=True)
    for group in groups:
        out = {key: RUNNERS[group](*args) for key, args in _cases(group)}
        tmp = PINS / f"{group}.json.tmp"
        tmp.write_text(json.dumps(out, indent=1, sort_keys=True) + "\n")
        tmp.replace(PINS / f"{group}.json")
        print(f"wrote {PINS / f'{group}.json'} ({len(out)} pins)")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--regenerate", nargs="+", choices=sorted(RUNNERS), required=True)
    parser.add_argument("--root", help="import zonoenv/controllers from this checkout")
    ns = parser.parse_args()
    if ns.root:
        sys.path.insert(0, ns.root)
    regenerate(ns.regenerate)

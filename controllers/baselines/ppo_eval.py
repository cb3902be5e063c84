"""Held-out evaluation of a PPO actor: one episode per fixed layout, in one vector env.

Used by ``examples/train_ppo.py`` during training (the held-out line of the
learning curve) and by tests. The actor acts exactly as
:class:`~controllers.baselines.ppo.PPOPolicy` does (numpy actor, mean action
clipped and mapped onto each robot's ``U``; zero, clipped into ``U``, for a robot
not started yet).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from controllers.baselines.ppo_actor import to_box


def family_of(spec: str) -> str:
    """The generator name of a spec: ``"maze:n_robots=6,seed=3"`` -> ``"maze"``."""
    return spec.partition(":")[0].strip()


def evaluate(
    actor: Callable[[np.ndarray], np.ndarray],
    features: Callable[[np.ndarray], np.ndarray],
    specs: Sequence[str],
    options: dict[str, Any],
    seed: int = 0,
) -> dict[str, dict[str, float]]:
    """Run one episode on each spec (fixed layouts) and score it per family.

    Args:
        actor: ``(m, F)`` features -> ``(m, 2)`` actions in about ``[-1, 1]``.
        features: ``(m, obs_dim)`` observations -> ``(m, F)`` features.
        specs: scenario specs with their ``seed`` fixed (:func:`~.ppo_split.eval_specs`).
        options: zonoenv options of the episodes (as in training).
        seed: episode seed of copy 0 (copy ``c`` gets ``seed + c``: start noise, jitter).

    Returns:
        ``{family: {"robot_success", "success", "robots", "episodes"}}``: the fraction
        of robots that reached their goal, the fraction of episodes in which every robot
        did, and the counts.
    """
    from zonoenv.vector import vector_env

    venv = vector_env(list(specs), len(specs), autoreset_mode="next_step", **options)
    try:
        obs, info = venv.reset(seed=seed)
        n_max, dim = venv.max_robots, venv.obs_dim
        lo = venv.a.lo.reshape(-1, 2)
        hi = venv.a.hi.reshape(-1, 2)
        idle = np.clip(0.0, lo, hi)
        counts = venv.a.n.copy()
        reached = np.zeros((len(specs), n_max), dtype=bool)
        done = np.zeros(len(specs), dtype=bool)
        while not done.all():
            act = (info["mask"] & info["started"]).reshape(-1)
            u = idle.copy()
            k = np.flatnonzero(act)
            if len(k):
                u[k] = to_box(actor(features(obs.reshape(-1, dim)[k])), lo[k], hi[k])
            obs, _, _, _, info = venv.step(u.reshape(len(specs), n_max, 2))
            over = (venv.a.n_rows == 0) & ~done
            reached[over] = info["reached"][over]
            done |= over
    finally:
        venv.close()
    out: dict[str, dict[str, float]] = {}
    fam = [family_of(s) for s in specs]
    for f in dict.fromkeys(fam):
        rows = [c for c, g in enumerate(fam) if g == f]
        robots = int(sum(counts[c] for c in rows))
        hit = int(sum(reached[c, : counts[c]].sum() for c in rows))
        full = sum(bool(reached[c, : counts[c]].all()) for c in rows)
        out[f] = {
            "robot_success": hit / robots,
            "success": full / len(rows),
            "robots": robots,
            "episodes": len(rows),
        }
    return out


def pooled(scores: dict[str, dict[str, float]], families: Sequence[str]) -> dict[str, float]:
    """Robot and episode success pooled over ``families`` (weighted by their counts)."""
    rows = [scores[f] for f in families if f in scores]
    robots = sum(r["robots"] for r in rows)
    episodes = sum(r["episodes"] for r in rows)
    if not robots:
        return {"robot_success": float("nan"), "success": float("nan")}
    return {
        "robot_success": sum(r["robot_success"] * r["robots"] for r in rows) / robots,
        "success": sum(r["success"] * r["episodes"] for r in rows) / episodes,
    }


__all__ = ["evaluate", "family_of", "pooled"]

"""PPO checkpoints: the project's numpy format, and SB3 ``.zip`` files (trusted only).

Two formats:

* **The numpy format** (``.npz``, :data:`FORMAT`): the actor's weights and
  biases as plain arrays and a JSON ``config`` (activation, observation
  features, training facts). It is read with ``allow_pickle=False`` from a
  regular file of bounded size, so a hostile file can only fail to load. This
  is what :class:`~controllers.baselines.ppo.PPOPolicy` reads by default, and
  acting on it needs numpy only.
* **A stable-baselines3 ``.zip``**: SB3's ``PPO.load`` *unpickles* the zip's
  ``data`` and policy entries, and unpickling runs whatever code the file
  names, so such a file is as dangerous as a script. It is loaded only with
  ``trusted=True`` (:class:`~controllers.errors.UntrustedCheckpointError`
  otherwise), needs the ``rl`` extra (``pip install 'zonoenv[rl]'``,
  :class:`~zonoenv.errors.DependencyNotInstalled` otherwise), and is best
  converted once to the numpy format (:func:`convert_checkpoint`, or
  ``python -m controllers.baselines.ppo_checkpoint MODEL.zip OUT.npz --trusted``).

The observation features of a ``.zip`` come from a JSON beside it (same stem,
key ``"features"``, as ``examples/train_ppo.py`` writes) when there is one;
otherwise they are derived from the env at ``reset``: a network whose input
size is that of :class:`ObservationFeatures` of the env (``3 + 5 K + L``) reads
those features with their default scales, one whose input size is the env's
observation (``5 + 4 K + L``) reads the raw observation
(:class:`RawObservations`), as a model trained through
:class:`~controllers.baselines.vec_env.ParallelVecEnv` with or without
``features`` does.
"""

from __future__ import annotations

import argparse
import io
import json
import sys
import zipfile
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from controllers.baselines.ppo_actor import Actor, ObservationFeatures, RawObservations
from controllers.errors import CheckpointError, CheckpointNotFoundError, UntrustedCheckpointError
from zonoenv.errors import DependencyNotInstalled
from zonoenv.fileio import atomic_writer, read_bounded

FORMAT = "zonoenv-ppo-actor/1"
MAX_CHECKPOINT_BYTES = 256 * 2**20  # [bytes] of a numpy checkpoint, file and arrays each
MAX_SIDECAR_BYTES = 2**20  # [bytes] of the features file beside an SB3 .zip
RL_EXTRA = "pip install 'zonoenv[rl]'"
Features = ObservationFeatures | RawObservations


def actor_from_sb3(model: Any) -> Actor:
    """The deterministic actor of an SB3 PPO model with an ``MlpPolicy`` (Box actions).

    Raises:
        ValueError: for a policy this module cannot run (not an MLP of Linear layers and
            one activation type, or a features extractor that is not a plain flatten).
    """
    import torch.nn as nn
    from stable_baselines3.common.torch_layers import FlattenExtractor

    policy = model.policy
    if not isinstance(policy.features_extractor, FlattenExtractor) and not isinstance(
        getattr(policy, "pi_features_extractor", None), FlattenExtractor
    ):
        raise ValueError("actor_from_sb3: only the default FlattenExtractor is supported")
    weights, biases, acts = [], [], set()
    for layer in policy.mlp_extractor.policy_net:
        if isinstance(layer, nn.Linear):
            weights.append(layer.weight.detach().cpu().numpy())
            biases.append(layer.bias.detach().cpu().numpy())
        else:
            acts.add(type(layer).__name__)
    head = policy.action_net
    if not isinstance(head, nn.Linear):
        raise ValueError(f"actor_from_sb3: action_net must be Linear, got {type(head).__name__}")
    weights.append(head.weight.detach().cpu().numpy())
    biases.append(head.bias.detach().cpu().numpy())
    if len(acts) > 1:
        raise ValueError(f"actor_from_sb3: one activation type expected, got {sorted(acts)}")
    return Actor(weights, biases, acts.pop() if acts else "Tanh")


def export_actor(
    model: Any,
    path: str | Path,
    features: Features,
    meta: dict | None = None,
) -> Path:
    """Write the actor of an SB3 PPO model and its features as a ``.npz`` checkpoint.

    Args:
        model: the trained SB3 PPO model.
        path: target file (``.npz``).
        features: the features it was trained on (:class:`RawObservations` for a
            network that reads the raw observation).
        meta: extra JSON-serialisable facts to keep (command, seed, steps, ...).

    Returns:
        The path written.
    """
    actor = actor_from_sb3(model)
    return _write(actor, path, features, meta)


def _write(actor: Actor, path: str | Path, features: Features, meta: dict | None) -> Path:
    config = {
        "format": FORMAT,
        "activation": actor.activation,
        "features": asdict(features),
        "meta": meta or {},
    }
    if isinstance(features, RawObservations):
        config["observation"] = "raw"
    arrays = {f"w{k}": w for k, w in enumerate(actor.weights)}
    arrays.update({f"b{k}": b for k, b in enumerate(actor.biases)})
    path = Path(path)
    if not path.name.endswith(".npz"):  # what np.savez_compressed does with a name
        path = path.with_name(path.name + ".npz")
    with atomic_writer(path) as fh:
        np.savez_compressed(fh, config=np.array(json.dumps(config)), **arrays)
    return path


def _missing_rl(err: ImportError) -> DependencyNotInstalled:
    return DependencyNotInstalled(
        f"PPOPolicy: loading a stable-baselines3 .zip needs the 'rl' extra "
        f"(stable-baselines3 and torch; missing {err.name or err}): {RL_EXTRA}"
    )


def load_sb3(path: Path, trusted: bool) -> tuple[Actor, Features | None, dict]:
    """The actor of a trusted SB3 ``.zip``, its features (None: derive from the env), meta.

    Raises:
        UntrustedCheckpointError: ``trusted`` is not True.
        DependencyNotInstalled: stable-baselines3 or torch is missing (the ``rl`` extra).
        CheckpointError: not an SB3 PPO model with an MLP policy.
    """
    if trusted is not True:
        raise UntrustedCheckpointError(
            f"PPOPolicy: {path} is a stable-baselines3 .zip, which is loaded by unpickling "
            "and so can run any code it holds; pass trusted=True only for a file you made "
            "or trust, or convert it once to the numpy format (convert_checkpoint, or "
            "python -m controllers.baselines.ppo_checkpoint MODEL.zip OUT.npz --trusted)"
        )
    try:
        import torch
        from stable_baselines3 import PPO
    except ImportError as err:
        raise _missing_rl(err) from None
    torch.set_num_threads(1)
    try:
        model = PPO.load(path, device="cpu")
        actor = actor_from_sb3(model)
    except (ValueError, KeyError, TypeError, OSError, zipfile.BadZipFile, RuntimeError) as err:
        raise CheckpointError(f"PPOPolicy: {path} is not an SB3 PPO model ({err})") from None
    sidecar = path.with_suffix(".json")
    if sidecar.is_file():
        try:
            info = json.loads(read_bounded(sidecar, MAX_SIDECAR_BYTES).decode("utf-8"))
            return actor, ObservationFeatures(**info["features"]), info
        except (ValueError, KeyError, TypeError, OSError, RecursionError) as err:
            raise CheckpointError(
                f"PPOPolicy: {sidecar}: not a features file ({type(err).__name__}: {err})"
            ) from None
    return actor, None, {"observation_space": str(model.observation_space)}


def _load_npz(path: Path) -> tuple[Actor, Features, dict]:
    try:
        data = read_bounded(path, MAX_CHECKPOINT_BYTES)
        with zipfile.ZipFile(io.BytesIO(data)) as zf:
            declared = sum(i.file_size for i in zf.infolist())
        if declared > MAX_CHECKPOINT_BYTES:
            raise ValueError(f"its arrays declare {declared} bytes uncompressed")
        with np.load(io.BytesIO(data), allow_pickle=False) as npz:
            config = json.loads(str(npz["config"]))
            if not isinstance(config, dict) or config.get("format") != FORMAT:
                got = config.get("format") if isinstance(config, dict) else config
                raise ValueError(f"format {got!r}, expected {FORMAT!r}")
            n = sum(1 for k in npz.files if k.startswith("w"))
            weights = [npz[f"w{k}"] for k in range(n)]
            biases = [npz[f"b{k}"] for k in range(n)]
        actor = Actor(weights, biases, config["activation"])
        raw = config.get("observation", "features") == "raw"
        features = (RawObservations if raw else ObservationFeatures)(**config["features"])
    except (KeyError, ValueError, TypeError, OSError, zipfile.BadZipFile, RecursionError) as err:
        raise CheckpointError(
            f"PPOPolicy: {path} is not a zonoenv PPO checkpoint ({type(err).__name__}: {err})"
        ) from None
    if actor.in_dim != features.dim:
        raise CheckpointError(
            f"PPOPolicy: {path}: the network takes {actor.in_dim} inputs, its features give "
            f"{features.dim}"
        )
    return actor, features, config.get("meta", {})


def load_actor(path: str | Path, trusted: bool = False) -> tuple[Actor, Features | None, dict]:
    """Read a checkpoint: the numpy format, or (``trusted=True`` only) an SB3 ``.zip``.

    Returns:
        ``(actor, features, meta)``; ``features`` is None for a ``.zip`` without a
        features JSON beside it (see the module: derived from the env by
        :func:`features_for_env`).

    Raises:
        CheckpointNotFoundError: no such file (also a FileNotFoundError).
        UntrustedCheckpointError: a ``.zip`` without ``trusted=True``.
        DependencyNotInstalled: a trusted ``.zip`` without the ``rl`` extra.
        CheckpointError: a file that is not such a checkpoint (also a ValueError).
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointNotFoundError(f"PPOPolicy: checkpoint {path} does not exist")
    if path.suffix.lower() == ".zip":
        return load_sb3(path, trusted)
    return _load_npz(path)


def features_for_env(actor: Actor, env: Any, source: str = "the network") -> Features:
    """The features of ``env`` that ``actor`` reads, from its input size (see the module).

    Raises:
        CheckpointError: the input size is neither the env's features nor its observation.
    """
    features = ObservationFeatures.for_env(env)
    if actor.in_dim == features.dim:
        return features
    raw = RawObservations.for_env(env)
    if actor.in_dim == raw.dim:
        return raw
    raise CheckpointError(
        f"PPOPolicy: {source} takes {actor.in_dim} inputs, but this env's features have "
        f"{features.dim} and its observations {raw.dim} (k_neighbors={raw.k_neighbors}, "
        f"n_lidar={raw.n_lidar}); make the env with the options the model was trained "
        "with, or put its features in a JSON beside the .zip"
    )


def convert_checkpoint(
    zip_path: str | Path,
    out: str | Path,
    *,
    trusted: bool = False,
    features: Features | None = None,
    env: Any = None,
) -> Path:
    """Turn a trusted SB3 ``.zip`` into the numpy format once (then load that).

    Args:
        zip_path: the SB3 model.
        out: the ``.npz`` to write.
        trusted: must be True: converting unpickles the zip (see the module).
        features: its features; default the JSON beside the zip, else derived from ``env``.
        env: a zonoenv env of the model's observation layout (when no features are known).

    Raises:
        UntrustedCheckpointError, DependencyNotInstalled, CheckpointError: as
            :func:`load_actor`; CheckpointError also when no features are known.
    """
    actor, found, meta = load_sb3(Path(zip_path), trusted)
    features = features or found
    if features is None:
        if env is None:
            raise CheckpointError(
                f"convert_checkpoint: {zip_path} has no features JSON beside it; pass "
                "features= or env= (an env of the layout it was trained on)"
            )
        features = features_for_env(actor, env, str(zip_path))
    if actor.in_dim != features.dim:
        raise CheckpointError(
            f"convert_checkpoint: the network takes {actor.in_dim} inputs, the features give "
            f"{features.dim}"
        )
    return _write(actor, out, features, {**meta, "converted_from": str(zip_path)})


def main(argv: list[str] | None = None) -> int:
    """``python -m controllers.baselines.ppo_checkpoint MODEL.zip OUT.npz --trusted``."""
    p = argparse.ArgumentParser(
        prog="python -m controllers.baselines.ppo_checkpoint",
        description="Convert a trusted SB3 PPO .zip (a pickle) into zonoenv's numpy format.",
    )
    p.add_argument("model", help="the SB3 .zip")
    p.add_argument("out", help="the .npz to write")
    p.add_argument("--trusted", action="store_true", help="the zip is yours (it is unpickled)")
    p.add_argument("--scenario", default="crossing", help="env whose layout the model reads")
    p.add_argument("--k-neighbors", type=int, default=None)
    p.add_argument("--n-lidar", type=int, default=None)
    p.add_argument("--lidar-range", type=float, default=None)
    args = p.parse_args(argv)
    from zonoenv.errors import ZonoEnvError

    try:
        options = {
            k: v
            for k, v in (
                ("k_neighbors", args.k_neighbors),
                ("n_lidar", args.n_lidar),
                ("lidar_range", args.lidar_range),
            )
            if v is not None
        }
        import zonoenv

        env = zonoenv.parallel_env(args.scenario, **options)
        path = convert_checkpoint(args.model, args.out, trusted=args.trusted, env=env)
    except ZonoEnvError as err:
        print(f"ppo_checkpoint: {err}", file=sys.stderr)
        return 2
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Train a shared-parameter PPO policy with TorchRL through its ``PettingZooWrapper``.

``zonoenv.wrappers.torchrl_env`` gives TorchRL's ``PettingZooWrapper`` with the
robots in one group (``"robot"``, shape ``(n_robots,)``) on an env made with
``array_infos=True`` (infos of numbers and fixed-shape arrays only; the
default infos hold lists of collision events, which TorchRL cannot stack),
dead robots masked (``use_mask=True``) and the episode ending when every robot
is done (``done_on_any=False``; TorchRL's default resets the fleet when one
robot finishes). The actor is one MLP shared by every robot, ``TanhNormal``
in each robot's input box; the critic is centralised (MAPPO); the loss also
sees the masked steps of finished robots (zero reward, done), as in TorchRL's
multi-agent tutorials. Saves the actor's ``state_dict`` as ``OUT/actor.pt`` and prints the
mean per-robot return of each batch.

``--steps`` and ``--batch`` count robot-steps, as in every ``examples/train_*.py``: one env
step of a fleet of n robots is n robot-steps (TorchRL's frames are env steps of the whole
group, so the collector gets ``ceil(steps / n)`` frames).

    python examples/train_torchrl.py --scenario crossing --steps 100000 --out trl_ppo
    python examples/train_torchrl.py --steps 200 --out /tmp/trl_smoke      # a smoke run

Needs: pip install 'zonoenv[torchrl]' (tests/test_extras.py checks that it is enough).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line (see the module docstring)."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", default="crossing", help="a zonoenv scenario spec")
    p.add_argument(
        "--steps", type=int, default=100_000, help="robot-steps of experience (env steps x robots)"
    )
    p.add_argument("--batch", type=int, default=4000, help="robot-steps per PPO batch")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--max-cycles", type=int, default=300, help="steps before truncation")
    p.add_argument("--out", default="torchrl_ppo", help="folder for actor.pt")
    args = p.parse_args(argv)
    for name in ("steps", "batch", "max_cycles"):
        if getattr(args, name) < 1:
            p.error(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    args.batch = min(args.batch, args.steps)
    return args


def main(argv: list[str] | None = None) -> int:
    """Train and save; returns the exit status."""
    args = parse_args(argv)
    import torch
    from tensordict.nn import NormalParamExtractor, TensorDictModule
    from torchrl.collectors import Collector
    from torchrl.data.replay_buffers import ReplayBuffer
    from torchrl.data.replay_buffers.samplers import SamplerWithoutReplacement
    from torchrl.data.replay_buffers.storages import LazyTensorStorage
    from torchrl.modules import MultiAgentMLP, ProbabilisticActor, TanhNormal
    from torchrl.objectives import ClipPPOLoss, ValueEstimators

    from controllers.progress import Progress
    from zonoenv.wrappers import torchrl_env

    torch.set_num_threads(1)
    torch.manual_seed(args.seed)
    # TorchRL's PettingZooWrapper on zonoenv.parallel_env(..., array_infos=True), episodes
    # ending when every robot is done, dead robots masked (zonoenv/wrappers/torchrl.py)
    env = torchrl_env(scenario=args.scenario, max_cycles=args.max_cycles, seed=args.seed)
    group = next(iter(env.group_map))  # "robot"
    n_agents = len(env.group_map[group])
    obs_dim = env.observation_spec[group, "observation"].shape[-1]
    action_spec = env.full_action_spec_unbatched[group, "action"]
    act_dim = action_spec.shape[-1]

    actor_net = torch.nn.Sequential(
        MultiAgentMLP(
            n_agent_inputs=obs_dim,
            n_agent_outputs=2 * act_dim,
            n_agents=n_agents,
            centralised=False,
            share_params=True,
            depth=2,
            num_cells=64,
            activation_class=torch.nn.Tanh,
        ),
        NormalParamExtractor(),
    )
    actor = ProbabilisticActor(
        TensorDictModule(
            actor_net, in_keys=[(group, "observation")], out_keys=[(group, "loc"), (group, "scale")]
        ),
        spec=action_spec,
        in_keys=[(group, "loc"), (group, "scale")],
        out_keys=[(group, "action")],
        distribution_class=TanhNormal,
        distribution_kwargs={"low": action_spec.space.low, "high": action_spec.space.high},
        return_log_prob=True,
        log_prob_key=(group, "sample_log_prob"),
    )
    critic = TensorDictModule(
        MultiAgentMLP(
            n_agent_inputs=obs_dim,
            n_agent_outputs=1,
            n_agents=n_agents,
            centralised=True,
            share_params=True,
            depth=2,
            num_cells=64,
            activation_class=torch.nn.Tanh,
        ),
        in_keys=[(group, "observation")],
        out_keys=[(group, "state_value")],
    )
    # robot-steps -> TorchRL frames (one frame: one env step of the whole group)
    frames_per_batch = -(-args.batch // n_agents)
    total_frames = -(-args.steps // n_agents)
    collector = Collector(
        env,
        actor,
        frames_per_batch=frames_per_batch,
        total_frames=total_frames,
        device="cpu",
        auto_register_policy_transforms=False,
    )
    minibatch = max(1, min(256, frames_per_batch))
    buffer = ReplayBuffer(
        storage=LazyTensorStorage(frames_per_batch),
        sampler=SamplerWithoutReplacement(),
        batch_size=minibatch,
    )
    loss = ClipPPOLoss(actor_network=actor, critic_network=critic, entropy_coeff=1e-3)
    loss.set_keys(
        reward=(group, "reward"),
        action=(group, "action"),
        sample_log_prob=(group, "sample_log_prob"),
        value=(group, "state_value"),
        done=(group, "done"),
        terminated=(group, "terminated"),
    )
    loss.make_value_estimator(ValueEstimators.GAE, gamma=0.99, lmbda=0.95)
    optim = torch.optim.Adam(loss.parameters(), lr=3e-4)

    bar = Progress(args.steps, "train_torchrl", "steps")
    t0 = time.perf_counter()
    frames = 0
    for data in collector:
        with torch.no_grad():
            loss.value_estimator(
                data,
                params=loss.critic_network_params,
                target_params=loss.target_critic_network_params,
            )
        buffer.extend(data.reshape(-1))
        for _ in range(4):  # epochs
            for _ in range(max(1, frames_per_batch // minibatch)):
                part = loss(buffer.sample())
                total = part["loss_objective"] + part["loss_critic"] + part["loss_entropy"]
                total.backward()
                torch.nn.utils.clip_grad_norm_(loss.parameters(), 1.0)
                optim.step()
                optim.zero_grad()
        collector.update_policy_weights_()
        frames += data.numel()
        reward = data["next", group, "reward"].sum(0).mean().item()
        bar.set(min(frames * n_agents, args.steps), postfix=f"batch reward per robot {reward:.2f}")
    bar.close()
    collector.shutdown()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    torch.save(actor.state_dict(), out / "actor.pt")
    print(
        f"trained {frames * n_agents} robot-steps ({frames} env steps x {n_agents} robots) on "
        f"{args.scenario} with TorchRL in "
        f"{time.perf_counter() - t0:.1f} s; wrote {out / 'actor.pt'}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""TorchRL's ``PettingZooWrapper`` around a zonoenv ParallelEnv with array-only infos.

TorchRL stores every value of a step in tensors; zonoenv's default ``infos``
hold lists of collision events (dicts), on which ``rollout`` fails with
``Could not infer dtype of dict``. :func:`torchrl_env` therefore makes the env
with ``array_infos=True`` (numbers and fixed-shape arrays only, see the
``ZonoEnv`` docstring) and refuses an env made without it. The robots form one
TorchRL group (``"robot"``, shape ``(n_robots,)``); ``use_mask=True`` marks the
robots that are no longer live (their actions are not sent to the env).

The episode ends (root ``"done"``, which makes TorchRL reset) when *every*
robot is done: ``done_on_any=False``. TorchRL's default for parallel envs,
``done_on_any=True``, would reset the whole fleet as soon as one robot reaches
its goal or touches something. TorchRL then keeps sending an action for every
robot of the group; :class:`LiveActionsOnly` passes on only the live robots'
(the strict env raises :class:`~zonoenv.errors.ActionError` for a finished one).
"""

from __future__ import annotations

from typing import Any

from pettingzoo.utils.wrappers import BaseParallelWrapper

from zonoenv.errors import DependencyNotInstalled


class LiveActionsOnly(BaseParallelWrapper):
    """A ParallelEnv that drops the actions of agents that are no longer live.

    For libraries that send one action per possible agent every step (TorchRL's
    ``PettingZooWrapper``); everything else is the wrapped env's.
    """

    @property
    def agents(self) -> list[str]:
        """The wrapped env's live agents."""
        return self.env.agents

    @property
    def possible_agents(self) -> list[str]:
        """The wrapped env's possible agents."""
        return self.env.possible_agents

    @property
    def metadata(self) -> dict:
        """The wrapped env's metadata."""
        return self.env.metadata

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        """Step the env with the actions of its live agents only."""
        live = set(self.env.agents)
        return self.env.step({a: u for a, u in actions.items() if a in live})


def torchrl_env(
    env: Any = None,
    *,
    scenario: Any = "crossing",
    use_mask: bool = True,
    seed: int | None = None,
    **env_kwargs: Any,
) -> Any:
    """A ``torchrl.envs.libs.pettingzoo.PettingZooWrapper`` of a zonoenv ParallelEnv.

    Args:
        env: a zonoenv ParallelEnv made with ``array_infos=True``; None to make
            ``zonoenv.parallel_env(scenario, array_infos=True, **env_kwargs)``.
        scenario: the scenario when ``env`` is None.
        use_mask: TorchRL's per-agent ``mask`` of live robots (needed: robots finish
            at different times).
        seed: seed of the wrapper's first reset.
        env_kwargs: more ``ZonoEnv`` options when ``env`` is None.

    Raises:
        DependencyNotInstalled: torchrl is not installed.
        ValueError: ``env`` was made without ``array_infos=True``, or both ``env`` and
            env options were given.
    """
    try:
        from torchrl.envs.libs.pettingzoo import PettingZooWrapper
    except ImportError:
        raise DependencyNotInstalled(
            "torchrl_env needs torchrl: pip install 'zonoenv[torchrl]'"
        ) from None
    if env is None:
        import zonoenv

        env = zonoenv.parallel_env(scenario=scenario, array_infos=True, **env_kwargs)
    elif env_kwargs:
        raise ValueError(f"torchrl_env: env options {sorted(env_kwargs)} given with an env")
    if not getattr(env.unwrapped, "array_infos", False):
        raise ValueError(
            "torchrl_env: the env must be made with array_infos=True (TorchRL cannot stack "
            "the default infos' lists of collision dicts), got array_infos="
            f"{getattr(env.unwrapped, 'array_infos', None)!r}"
        )
    return PettingZooWrapper(
        env=LiveActionsOnly(env),
        use_mask=use_mask,
        done_on_any=False,
        categorical_actions=False,
        seed=seed,
    )

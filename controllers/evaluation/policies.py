"""The policies a sweep can run, by name; imported only when a worker makes one.

Built-in names:

=============  ==============================================================
``abstraction`` :class:`controllers.AbstractionController` (the paper: REG/DET)
``offline``     :class:`controllers.OfflineController` (offline controllers only)
``gotogoal``    :class:`controllers.baselines.GoToGoal`
``cbf``         :class:`controllers.baselines.CBFController`
``ppo``         :class:`controllers.baselines.PPOPolicy`
=============  ==============================================================

Any other policy runs by import path, ``package.module:Factory``, where
``Factory()`` (no arguments) returns a :class:`~controllers.base.Policy`.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from controllers.base import Policy
from controllers.evaluation.errors import BenchError


@dataclass(frozen=True)
class PolicyEntry:
    """Where a named policy lives and how it is made.

    Attributes:
        module: the module to import.
        attr: the class (or factory) in it.
        kwargs: keyword arguments of the constructor.
    """

    module: str
    attr: str
    kwargs: dict[str, Any] = field(default_factory=dict)


POLICIES: dict[str, PolicyEntry] = {
    "abstraction": PolicyEntry(
        "controllers.coordination.policy", "AbstractionController", {"progress": False}
    ),
    "offline": PolicyEntry(
        "controllers.abstraction.offline_policy", "OfflineController", {"progress": False}
    ),
    "gotogoal": PolicyEntry("controllers.baselines", "GoToGoal"),
    "cbf": PolicyEntry("controllers.baselines", "CBFController"),
    "ppo": PolicyEntry("controllers.baselines", "PPOPolicy"),
}
"""Built-in policy names (the order of the default ``--policies``)."""


def _entry(name: str) -> PolicyEntry:
    if name in POLICIES:
        return POLICIES[name]
    module, sep, attr = name.partition(":")
    if sep and module and attr:
        return PolicyEntry(module, attr)
    raise BenchError(
        f"--policies: unknown policy {name!r} (built-in: {', '.join(POLICIES)}; "
        "or give an import path 'package.module:Factory')"
    )


def policy_factory(name: str) -> Callable[[], Policy]:
    """The zero-argument constructor of policy ``name`` (imports its module).

    Raises:
        BenchError: unknown name, or its module or class cannot be imported.
    """
    entry = _entry(name)
    try:
        module = importlib.import_module(entry.module)
    except ImportError as err:
        raise BenchError(
            f"--policies: policy {name!r} needs module {entry.module!r}, which does not "
            f"import ({type(err).__name__}: {err})"
        ) from err
    cls = getattr(module, entry.attr, None)
    if cls is None or not callable(cls):
        raise BenchError(
            f"--policies: policy {name!r}: {entry.module!r} has no callable {entry.attr!r}"
        )
    kwargs = dict(entry.kwargs)
    return lambda: cls(**kwargs)


def make_policy(name: str) -> Policy:
    """A new policy object of ``name``."""
    policy = policy_factory(name)()
    if not (callable(getattr(policy, "reset", None)) and callable(getattr(policy, "act", None))):
        raise BenchError(
            f"--policies: {name!r} made a {type(policy).__name__}, which is not a Policy "
            "(it needs reset(env, seed) and act(observations, infos))"
        )
    return policy


__all__ = ["POLICIES", "PolicyEntry", "make_policy", "policy_factory"]

"""Old import path of :mod:`zonoenv.environment`, kept so ``from zonoenv.env import ZonoEnv`` works.

``zonoenv.env`` must be the AEC factory :func:`zonoenv.aec.env` in every
import order: ``zonoenv.env(...)`` is the documented AEC constructor (PettingZoo's
convention), and ``import zonoenv.env`` / ``from zonoenv.env import ZonoEnv`` are
old import paths that users have. Both cannot hold with a plain module: importing
a submodule binds the package attribute ``env`` to whatever
``sys.modules["zonoenv.env"]`` is, and a module object is not callable. The
alternatives are worse: a ``ModuleType`` subclass with ``__call__`` makes
``zonoenv.env`` a module that merely acts like the function (``inspect`` and
``pydoc`` then describe a module, not ``env``'s signature and docstring), and a
meta-path hook hides the same trick in the import system. So this module puts
the factory function itself into ``sys.modules`` (with the public names of
:mod:`zonoenv.environment` and :mod:`zonoenv.aec` as its attributes, for
``from zonoenv.env import ...``),
and ``tests/zonoenv/test_env_hostile.py`` checks every import order.
New code imports from :mod:`zonoenv.environment` (or just ``import zonoenv``).
"""

from __future__ import annotations

import sys

from zonoenv import aec, environment

_factory = aec.env
for _module in (environment, aec):
    for _name in _module.__all__:
        if _name != "env":
            setattr(_factory, _name, getattr(_module, _name))
sys.modules[__name__] = _factory  # type: ignore[assignment]

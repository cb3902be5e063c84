"""Old import path of :mod:`zonoenv.environment`, kept so ``from zonoenv.env import ZonoEnv`` works.

``zonoenv.env`` must be the AEC factory :func:`zonoenv.environment.env` in every
import order. Importing a submodule makes the import system bind
``sys.modules["zonoenv.env"]`` to the package attribute ``env``, so this module
puts the factory function itself there (with the public names of
:mod:`zonoenv.environment` as attributes, for ``from zonoenv.env import ...``).
New code imports from :mod:`zonoenv.environment`.
"""

from __future__ import annotations

import sys

from zonoenv import environment

_factory = environment.env
for _name in environment.__all__:
    if _name != "env":
        setattr(_factory, _name, getattr(environment, _name))
sys.modules[__name__] = _factory  # type: ignore[assignment]

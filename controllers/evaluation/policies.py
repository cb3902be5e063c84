"""The policies a sweep can run, by spec; imported only when a worker makes one.

A policy spec is ``NAME``, ``NAME:key=value,...``, or an import path with
optional keyword arguments. Built-in names:

=============  ==============================================================
``abstraction`` :class:`controllers.AbstractionController` (the paper: REG/DET)
``offline``     :class:`controllers.OfflineController` (offline controllers only)
``gotogoal``    :class:`controllers.baselines.GoToGoal`
``cbf``         :class:`controllers.baselines.CBFController`
``ppo``         :class:`controllers.baselines.PPOPolicy`
``orca``        :class:`controllers.baselines.ORCAPolicy` (needs the ``baselines`` extra)
``ppo+cbf``     :class:`controllers.baselines.SafePPO` (PPO through the CBF filter)
=============  ==============================================================

Other forms:

* ``package.module:Factory`` or ``package.module:Factory:key=value,...``:
  ``Factory(**kwargs)`` returns a :class:`~controllers.base.Policy`;
* ``path/to/file.py:Factory[:key=value,...]``: the same, from a Python file
  (no ``PYTHONPATH`` needed);
* a name registered by an installed package in the entry-point group
  ``zonoenv.policies`` (``name = "package.module:Factory"``).

Modules are also searched in the folders of ``ZONOENV_POLICY_PATH``
(``os.pathsep``-separated; ``zonoenv bench --policy-path`` sets it, and the
workers inherit it). Keyword values are read as ``true``/``false``, ``none``,
integers, floats, or else text, and are checked against the factory's
signature: an unknown key, or a value of the wrong type for a parameter
whose default or annotation is a plain bool, int, float or str, is a
:class:`~controllers.evaluation.errors.BenchError` naming the spec, the key
and the value, raised before any episode runs.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import inspect
import math
import os
import sys
import types
import typing
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

from controllers.base import Policy
from controllers.evaluation.errors import BenchError

POLICY_PATH_ENV = "ZONOENV_POLICY_PATH"
ENTRY_POINT_GROUP = "zonoenv.policies"


@dataclass(frozen=True)
class PolicyEntry:
    """Where a named policy lives and how it is made.

    Attributes:
        module: the module to import (or a ``.py`` file path).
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
    "orca": PolicyEntry("controllers.baselines", "ORCAPolicy"),
    "ppo+cbf": PolicyEntry("controllers.baselines", "SafePPO"),
}
"""Built-in policy names (the order of the default ``--policies``)."""


@lru_cache(maxsize=1)
def _entry_points() -> dict[str, str]:
    """Policies that installed packages register (group ``zonoenv.policies``)."""
    from importlib.metadata import entry_points

    try:
        return {ep.name: ep.value for ep in entry_points(group=ENTRY_POINT_GROUP)}
    except Exception:  # a broken distribution's metadata must not stop the sweep
        return {}


def parse_value(text: str) -> Any:
    """A keyword value of a policy spec: bool, None, int, float, or the text itself."""
    low = text.strip().lower()
    if low in ("true", "false"):
        return low == "true"
    if low == "none":
        return None
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    if len(text) >= 2 and text[0] == text[-1] and text[0] in "'\"":
        return text[1:-1]
    return text


def parse_kwargs(spec: str, text: str) -> dict[str, Any]:
    """``key=value,key=value`` of policy ``spec`` as a dict (values by :func:`parse_value`).

    Raises:
        BenchError: an item without ``=``, an empty or non-identifier key, or a key twice.
    """
    out: dict[str, Any] = {}
    for item in (s.strip() for s in text.split(",")):
        if not item:
            continue
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key.isidentifier():
            raise BenchError(
                f"--policies: {spec!r}: expected key=value items after ':', got {item!r}"
            )
        if key in out:
            raise BenchError(f"--policies: {spec!r}: keyword {key!r} given twice")
        out[key] = parse_value(value.strip())
    return out


def parse_spec(spec: str) -> PolicyEntry:
    """Where policy ``spec`` lives and its keyword arguments (nothing is imported).

    Raises:
        BenchError: an unknown name, a malformed import path or keyword list.
    """
    spec = spec.strip()
    head, sep, rest = spec.partition(":")
    named = POLICIES.get(head)
    if named is None and head in _entry_points():
        module, _, attr = _entry_points()[head].partition(":")
        named = PolicyEntry(module.strip(), attr.strip())
    if named is not None:
        kwargs = parse_kwargs(spec, rest) if sep else {}
        return PolicyEntry(named.module, named.attr, {**named.kwargs, **kwargs})
    attr, sep2, kw = rest.partition(":")
    if not sep or "=" in attr or not head or not attr.strip():
        builtin = ", ".join([*POLICIES, *_entry_points()])
        raise BenchError(
            f"--policies: unknown policy {spec!r} (built-in: {builtin}; or give an import "
            "path 'package.module:Factory' or 'path/to/file.py:Factory', with optional "
            "':key=value,...')"
        )
    return PolicyEntry(head.strip(), attr.strip(), parse_kwargs(spec, kw) if sep2 else {})


def _search_path() -> None:
    """Put the folders of ``ZONOENV_POLICY_PATH`` on ``sys.path`` (once each)."""
    for folder in os.environ.get(POLICY_PATH_ENV, "").split(os.pathsep):
        if folder and folder not in sys.path:
            sys.path.insert(0, folder)


def _import(spec: str, module: str) -> types.ModuleType:
    _search_path()
    if module.endswith(".py"):
        path = Path(module).expanduser().resolve()
        if not path.is_file():
            raise BenchError(f"--policies: {spec!r}: no Python file {str(path)!r}")
        name = f"_zonoenv_policy_{path.stem}_{hashlib.sha1(str(path).encode()).hexdigest()[:8]}"
        if name in sys.modules:
            return sys.modules[name]
        loader_spec = importlib.util.spec_from_file_location(name, path)
        if loader_spec is None or loader_spec.loader is None:
            raise BenchError(f"--policies: {spec!r}: {str(path)!r} cannot be imported")
        mod = importlib.util.module_from_spec(loader_spec)
        sys.modules[name] = mod
        try:
            loader_spec.loader.exec_module(mod)
        except Exception as err:
            del sys.modules[name]
            raise BenchError(
                f"--policies: {spec!r}: {str(path)!r} fails to import ({type(err).__name__}: {err})"
            ) from err
        return mod
    try:
        return importlib.import_module(module)
    except ImportError as err:
        raise BenchError(
            f"--policies: policy {spec!r} needs module {module!r}, which does not "
            f"import ({type(err).__name__}: {err}); for your own module give "
            "--policy-path FOLDER or a path/to/file.py:Factory spec"
        ) from err


_PLAIN = (bool, int, float, str, type(None))


def _plain_types(annotation: Any) -> tuple[type, ...] | None:
    """The plain types an annotation allows, or None if it allows anything else too."""
    if annotation is inspect.Parameter.empty:
        return None
    if annotation in _PLAIN:
        return (annotation,)
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        args = typing.get_args(annotation)
        return tuple(args) if all(a in _PLAIN for a in args) else None
    return None


def _check_value(spec: str, key: str, value: Any, param: inspect.Parameter) -> Any:
    """``value`` for ``param`` (an int made float where a float is wanted), or BenchError."""
    allowed = _plain_types(param.annotation)
    if allowed is None and param.default is not inspect.Parameter.empty:
        default = param.default
        allowed = (type(default),) if isinstance(default, _PLAIN[:4]) else None
    if allowed is None:
        return value
    if isinstance(value, bool):
        ok = bool in allowed
    elif isinstance(value, int):
        ok = int in allowed or float in allowed
        value = float(value) if int not in allowed and ok else value
    elif isinstance(value, float):
        ok = float in allowed and math.isfinite(value)
    elif value is None:
        ok = type(None) in allowed
    else:
        ok = str in allowed
    if not ok:
        names = " or ".join("None" if t is type(None) else t.__name__ for t in allowed)
        raise BenchError(f"--policies: {spec!r}: {key}={value!r} must be {names}")
    return value


def _check_kwargs(spec: str, factory: Callable, kwargs: dict[str, Any]) -> dict[str, Any]:
    try:
        try:
            sig = inspect.signature(factory, eval_str=True)
        except Exception:  # an annotation that does not evaluate: check the names only
            sig = inspect.signature(factory)
    except (TypeError, ValueError):
        return kwargs
    params = sig.parameters
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()):
        named = {}
    else:
        named = {
            k: p
            for k, p in params.items()
            if p.kind in (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)
        }
        unknown = [k for k in kwargs if k not in named]
        if unknown:
            raise BenchError(
                f"--policies: {spec!r}: {getattr(factory, '__name__', factory)!r} takes no "
                f"keyword {unknown[0]!r} (it takes: {', '.join(named) or 'none'})"
            )
    return {k: _check_value(spec, k, v, named[k]) if k in named else v for k, v in kwargs.items()}


def policy_factory(name: str) -> Callable[[], Policy]:
    """The zero-argument constructor of policy spec ``name`` (imports its module).

    Raises:
        BenchError: unknown name, its module or class cannot be imported, or a
            keyword argument it does not take or of the wrong type.
    """
    entry = parse_spec(name)
    module = _import(name, entry.module)
    cls = getattr(module, entry.attr, None)
    if cls is None or not callable(cls):
        raise BenchError(
            f"--policies: policy {name!r}: {entry.module!r} has no callable {entry.attr!r}"
        )
    kwargs = _check_kwargs(name, cls, dict(entry.kwargs))
    return lambda: cls(**kwargs)


def make_policy(name: str) -> Policy:
    """A new policy object of ``name``.

    Raises:
        BenchError: see :func:`policy_factory`; or what it made is not a Policy.
    """
    factory = policy_factory(name)
    try:
        policy = factory()
    except (TypeError, ValueError) as err:
        raise BenchError(f"--policies: {name!r}: {type(err).__name__}: {err}") from err
    if not (callable(getattr(policy, "reset", None)) and callable(getattr(policy, "act", None))):
        raise BenchError(
            f"--policies: {name!r} made a {type(policy).__name__}, which is not a Policy "
            "(it needs reset(env, seed) and act(observations, infos))"
        )
    return policy


__all__ = [
    "ENTRY_POINT_GROUP",
    "POLICIES",
    "POLICY_PATH_ENV",
    "PolicyEntry",
    "make_policy",
    "parse_kwargs",
    "parse_spec",
    "parse_value",
    "policy_factory",
]

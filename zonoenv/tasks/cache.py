"""The automaton cache: :func:`automaton` translates a formula once per machine.

Like the controller cache (:mod:`controllers.abstraction.store`), entries are keyed
by a hash of what produced them (the formula as written, the ``ltlf2dfa`` version
and :data:`TASK_CODE_VERSION`) and written atomically (a temporary file in the same
folder, then a rename, :func:`zonoenv.fileio.atomic_write`: a reader sees the old file
or the new one, whole; reads are bounded, :func:`zonoenv.fileio.read_bounded`). Each
file is JSON with a SHA-256 of its content; a damaged, foreign or unreadable one is
rebuilt with a :class:`TaskCacheWarning`, and a folder that cannot be written
makes the cache keep automata in memory only. The folder is ``$ZONOENV_CACHE/tasks``
(else the platform's user cache folder for zonoenv, ``tasks/`` in it).

In one process, automata are also kept in memory (least recently used first out,
:data:`MEMORY_ENTRIES`); a hit on disk or in memory needs neither ``ltlf2dfa`` nor
MONA.
"""

from __future__ import annotations

import hashlib
import json
import os
import warnings
from collections import OrderedDict
from functools import lru_cache
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from zonoenv.fileio import atomic_write, read_bounded
from zonoenv.tasks.automaton import TaskAutomaton
from zonoenv.tasks.formula import parse
from zonoenv.tasks.mona import translate

TASK_CODE_VERSION = "1"  # bump when the reading of MONA's output or the letter encoding changes
FILE_FORMAT = 1
MAX_FILE_BYTES = 64 * 2**20  # [bytes] larger cache files are not read (MAX_ATOMS bounds them)
MEMORY_ENTRIES = 256


class TaskCacheWarning(UserWarning):
    """The automaton cache cannot use its folder or one of its files (it carries on)."""


def cache_dir() -> Path:
    """``$ZONOENV_CACHE/tasks``, else ``tasks/`` in the platform's user cache folder."""
    env = os.environ.get("ZONOENV_CACHE")
    if env:
        return Path(env).expanduser() / "tasks"
    import platformdirs

    return Path(platformdirs.user_cache_dir("zonoenv", appauthor=False)) / "tasks"


@lru_cache(maxsize=1)
def _library_version() -> str:
    try:
        return metadata.version("ltlf2dfa")
    except metadata.PackageNotFoundError:
        return "missing"


def cache_key(formula: str) -> str:
    """The cache key of ``formula``: SHA-256 of its producer."""
    producer = {
        "formula": formula,
        "ltlf2dfa": _library_version(),
        "code": TASK_CODE_VERSION,
        "format": FILE_FORMAT,
    }
    return hashlib.sha256(json.dumps(producer, sort_keys=True).encode()).hexdigest()


def _to_json(a: TaskAutomaton, key: str) -> bytes:
    body = {
        "key": key,
        "formula": a.formula,
        "atoms": list(a.atoms),
        "conjuncts": list(a.conjuncts),
        "initial": a.initial,
        "accepting": a.accepting.astype(int).tolist(),
        "delta": a.delta.tolist(),
    }
    text = json.dumps(body, sort_keys=True)
    digest = hashlib.sha256(text.encode()).hexdigest()
    return json.dumps({"format": FILE_FORMAT, "sha256": digest, "body": text}).encode()


def _from_json(data: bytes, key: str, formula: str) -> TaskAutomaton:
    """The automaton of a cache file; ValueError if the file is not a good entry for ``key``."""
    outer = json.loads(data)
    if not isinstance(outer, dict) or outer.get("format") != FILE_FORMAT:
        raise ValueError("not a task-cache file of this format")
    text = outer.get("body")
    if not isinstance(text, str) or hashlib.sha256(text.encode()).hexdigest() != outer.get(
        "sha256"
    ):
        raise ValueError("checksum mismatch")
    body = json.loads(text)
    if body.get("key") != key or body.get("formula") != formula:
        raise ValueError("the entry is for another formula")
    atoms = tuple(str(a) for a in body["atoms"])
    delta = np.asarray(body["delta"], dtype=np.int32)
    accepting = np.asarray(body["accepting"], dtype=bool)
    n = len(accepting)
    initial = int(body["initial"])
    if delta.shape != (n, 1 << len(atoms)) or not 0 <= initial < n:
        raise ValueError("inconsistent shapes")
    if delta.size and (delta.min() < 0 or delta.max() >= n):
        raise ValueError("transition out of range")
    conjuncts = tuple(str(c) for c in body.get("conjuncts", ()))
    return TaskAutomaton(formula, atoms, delta, initial, accepting, conjuncts)


_memory: OrderedDict[str, TaskAutomaton] = OrderedDict()
_unwritable: set[Path] = set()


def _read(path: Path, key: str, formula: str) -> TaskAutomaton | None:
    try:
        data = read_bounded(path, MAX_FILE_BYTES, follow_links=False)
    except (FileNotFoundError, NotADirectoryError):  # no entry (yet)
        return None
    try:
        return _from_json(data, key, formula)
    except (ValueError, KeyError, TypeError) as err:
        warnings.warn(f"task cache: rebuilding {path.name} ({err})", TaskCacheWarning, stacklevel=3)
        return None


def _read_or_none(path: Path, key: str, formula: str) -> TaskAutomaton | None:
    try:
        return _read(path, key, formula)
    except OSError as err:  # a link, a folder, too large, unreadable: rebuilt in memory
        warnings.warn(f"task cache: cannot read {path} ({err})", TaskCacheWarning, stacklevel=3)
        return None


def _write(path: Path, data: bytes) -> None:
    folder = path.parent
    if folder in _unwritable:
        return
    try:
        atomic_write(path, data)
    except OSError as err:
        _unwritable.add(folder)
        warnings.warn(
            f"task cache: cannot write to {folder} ({err}); automata are kept in memory "
            "for this session (set ZONOENV_CACHE to a writable folder)",
            TaskCacheWarning,
            stacklevel=3,
        )


def automaton(formula: str) -> TaskAutomaton:
    """The DFA of ``formula``: from memory, else from the disk cache, else translated.

    Raises:
        FormulaError: the formula does not parse (see :func:`zonoenv.tasks.formula.parse`).
        DependencyNotInstalled: a translation is needed and ltlf2dfa or MONA is missing.
        TaskTranslationError: MONA failed.
    """
    if not isinstance(formula, str):
        parse(formula)  # raises the FormulaError for a non-string
    key = cache_key(formula)
    got = _memory.get(key)
    if got is not None:
        _memory.move_to_end(key)
        return got
    path = cache_dir() / f"{key}.json"
    got = _read_or_none(path, key, formula)
    if got is None:
        got = translate(parse(formula))
        _write(path, _to_json(got, key))
    _memory[key] = got
    if len(_memory) > MEMORY_ENTRIES:
        _memory.popitem(last=False)
    return got


def clear_memory() -> None:
    """Forget the automata kept in memory (the disk cache stays)."""
    _memory.clear()
    _unwritable.clear()


def entry_path(formula: str) -> Path:
    """Where the disk cache keeps ``formula``'s automaton."""
    return cache_dir() / f"{cache_key(formula)}.json"


def describe(a: TaskAutomaton) -> dict[str, Any]:
    """A short JSON-able summary of an automaton (states, atoms, accepting)."""
    return {
        "formula": a.formula,
        "atoms": list(a.atoms),
        "states": a.n_states,
        "accepting": np.flatnonzero(a.accepting).tolist(),
    }


__all__ = [
    "TASK_CODE_VERSION",
    "TaskCacheWarning",
    "automaton",
    "cache_dir",
    "cache_key",
    "clear_memory",
    "describe",
    "entry_path",
]

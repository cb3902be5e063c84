"""The sweep's output folder: one JSON file per finished episode, written atomically.

Layout of ``DIR``::

    .bench.lock                                  held while a sweep runs (lock.py)
    .bench.pid                                   the PID of the sweep holding it
    sweep.json                                   what the episodes depend on (seed, env options)
    episodes/<scenario>/<policy>/<index>.json    one record per finished episode
    episodes.csv, robots.csv, summary.md, *.png  rebuilt from the records after every run

Every file is written with :func:`write_inside` (:func:`zonoenv.fileio.atomic_write`
confined to the folder: no link followed, unguessable temp names, ``fsync``,
``os.replace``), so a file either holds a whole record or does not exist, and
nothing is written outside the folder: an interrupted sweep
(Ctrl-C, a killed process) loses only the episodes that were running, and a
rerun computes exactly the missing ones. ``sweep.json`` guards the folder: a
rerun with another seed or other env options would mix different episodes
under the same names, so it is refused; and an existing folder that holds
files but no ``sweep.json`` is not a bench folder, so it is refused before
anything is written or deleted (:func:`check_folder`).

Every record carries its episode's ``scenario``, ``policy``, ``index`` and
``seed`` and a ``checksum`` (SHA-256 of its canonical JSON without the
checksum). A record is used only if all of them match the episode it is read
for; one that does not (copied from another policy's folder, edited by hand,
torn, a directory, not JSON, nested too deep, of an older record version) is
reported with a :class:`BenchWarning` and counted as missing, so the sweep
computes it again; a directory in its place is moved aside (``.rejected``).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import stat
import time
import warnings
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from controllers.evaluation.episodes import EpisodeSpec, episode_seed, slug
from controllers.evaluation.errors import BenchError
from zonoenv.errors import (
    FileRefusedError,
    FileTooLargeError,
    LinkRefusedError,
    NotRegularFileError,
)
from zonoenv.fileio import atomic_write, is_temp_name, read_bounded

MANIFEST = "sweep.json"
LOCK_FILE = ".bench.lock"  # (controllers.evaluation.lock.LOCK_NAME)
PID_FILE = ".bench.pid"  # the lock holder's PID (controllers.evaluation.lock.PID_NAME)
RECORD_VERSION = 2
"""Version of the record layout (2: with key fields and checksum); others are recomputed."""
KEY_FIELDS = ("scenario", "policy", "index", "seed")
MAX_RECORD_BYTES = 256 * 2**20  # [B] a record file larger than this is not read
MAX_MANIFEST_BYTES = 2**20  # [B]
_STALE_TMP_S = 600.0  # [s] temporary files older than this are leftovers of a killed run


class BenchWarning(UserWarning):
    """Something in the output folder was not used as it was (a bad record, recomputed)."""


def checksum(record: dict[str, Any]) -> str:
    """``sha256:<hex>`` of the canonical JSON of ``record`` without its ``checksum`` key."""
    body = {k: v for k, v in record.items() if k != "checksum"}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return "sha256:" + hashlib.sha256(text.encode()).hexdigest()


class _Unreadable(Exception):
    """A file that is there but cannot be used (the message says why)."""


def read_json_file(path: Path, limit: int, root: Path | None = None) -> Any:
    """The JSON value in regular file ``path`` (at most ``limit`` bytes).

    Read with :func:`zonoenv.fileio.read_bounded`; with ``root``, no link at or
    above ``path`` (below ``root``) is followed.

    Raises:
        FileNotFoundError: nothing at ``path``.
        _Unreadable: not a regular file, a link, too large, unreadable, not JSON, or
            nested too deep.
    """
    try:
        data = read_bounded(path, limit, follow_links=root is None, root=root)
    except FileNotFoundError:
        raise
    except LinkRefusedError:
        why = "is (or lies under) a symbolic link, which the bench does not follow"
        raise _Unreadable(why) from None
    except NotRegularFileError as err:
        kind = "a directory" if "folder" in err.reason else "not a regular file"
        raise _Unreadable(f"is {kind}") from None
    except FileTooLargeError as err:
        why = f"is {err.size} bytes, more than the {limit} a record may have"
        raise _Unreadable(why) from None
    except OSError as err:
        raise _Unreadable(f"cannot be read ({err.strerror or err})") from None
    try:
        return json.loads(data.decode("utf-8"))
    except (ValueError, UnicodeDecodeError) as err:  # JSONDecodeError is a ValueError
        raise _Unreadable(f"is not valid JSON ({str(err)[:80]})") from None
    except RecursionError:
        raise _Unreadable("is JSON nested too deep") from None


def record_problem(record: Any, spec: EpisodeSpec) -> str | None:
    """Why ``record`` is not the stored result of ``spec``, or None if it is."""
    if not isinstance(record, dict):
        return f"holds a JSON {type(record).__name__}, not a record"
    if record.get("version") != RECORD_VERSION:
        return f"has record version {record.get('version')!r}, not {RECORD_VERSION}"
    for key in KEY_FIELDS:
        if record.get(key) != getattr(spec, key):
            return (
                f"holds {key} = {record.get(key)!r}, not {getattr(spec, key)!r} "
                "(copied from another episode's file?)"
            )
    if record.get("checksum") != checksum(record):
        return "does not match its checksum (edited after it was written?)"
    return None


def jsonable(value: Any) -> Any:
    """``value`` with numpy scalars and arrays made plain, and NaN or inf made None."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value


def write_inside(root: Path, path: Path, data: str | bytes) -> Path:
    """Replace ``path`` under the output folder ``root`` with ``data``, atomically.

    Through :func:`zonoenv.fileio.atomic_write` with ``root``: only regular files
    inside ``root`` are written, no link is followed, temp names are unguessable.

    Raises:
        BenchError: a link, folder or other non-regular file in the way.
    """
    try:
        return atomic_write(path, data, root=root)
    except FileRefusedError as err:
        raise BenchError(
            f"--out {str(root)!r}: {err}; the bench writes only regular files inside its "
            "folder and follows no links: remove it, or give another --out"
        ) from None


def check_folder(root: Path) -> None:
    """Refuse an existing folder that is not a bench folder, before anything is written.

    A folder may be used if it is missing, empty (a lock file aside), or holds a
    ``sweep.json`` (:meth:`EpisodeStore.read_manifest` then checks it): the bench
    never writes over, or deletes, files in a folder it did not make.

    Raises:
        BenchError: ``root`` is not a folder, is a link, or is a non-empty folder
            without ``sweep.json``.
    """
    try:
        info = root.lstat()
    except FileNotFoundError:
        return
    except OSError as err:
        raise BenchError(f"--out {str(root)!r} cannot be read: {err.strerror or err}") from None
    if stat.S_ISLNK(info.st_mode) and root.is_dir():
        info = root.stat()  # --out itself may be a link the user gave: follow that one
    if not stat.S_ISDIR(info.st_mode):
        raise BenchError(f"--out {str(root)!r} is not a folder")
    try:
        names = set(os.listdir(root)) - {LOCK_FILE, PID_FILE}
    except OSError as err:
        raise BenchError(f"--out {str(root)!r} cannot be read: {err.strerror or err}") from None
    if names and MANIFEST not in names:  # (a sweep.json that is not a manifest: read_manifest)
        shown = ", ".join(sorted(names)[:3]) + (", ..." if len(names) > 3 else "")
        raise BenchError(
            f"--out {str(root)!r} is a folder that holds files ({shown}) but no {MANIFEST}: "
            "not a bench folder, so nothing in it is written over or deleted; "
            "give a new or empty folder"
        )


def _spec_named_by(record: Any, seed: int) -> EpisodeSpec | None:
    """The episode a record names by its key fields (its seed from ``seed``), or None."""
    if not isinstance(record, dict):
        return None
    scenario, policy, index = (record.get(k) for k in ("scenario", "policy", "index"))
    if not (isinstance(scenario, str) and isinstance(policy, str)):
        return None
    if isinstance(index, bool) or not isinstance(index, int) or index < 0:
        return None
    return EpisodeSpec(scenario, policy, index, episode_seed(seed, scenario, index))


class EpisodeStore:
    """Episode records under ``root`` (see the module docstring).

    Args:
        root: the sweep's output folder (made if missing).
    """

    def __init__(self, root: str | os.PathLike[str]):
        self.root = Path(root)
        self.episodes = self.root / "episodes"
        self._warned: set[Path] = set()

    def path(self, spec: EpisodeSpec) -> Path:
        """Where the record of ``spec`` lives."""
        return self.episodes / slug(spec.scenario) / slug(spec.policy) / f"{spec.index:05d}.json"

    def read_manifest(self) -> dict[str, Any] | None:
        """The folder's ``sweep.json``, or None if it has none.

        Raises:
            BenchError: it is there but is not a manifest (not a file, not JSON, not an object).
        """
        path = self.root / MANIFEST
        try:
            old = read_json_file(path, MAX_MANIFEST_BYTES, self.root)
        except FileNotFoundError:
            return None
        except _Unreadable as err:
            old = err
        if not isinstance(old, dict):
            why = str(old) if isinstance(old, _Unreadable) else f"holds a JSON {type(old).__name__}"
            raise BenchError(
                f"--out {str(self.root)!r}: {MANIFEST} {why}, not a sweep manifest; it names the "
                "seed and env options of the stored episodes: restore it, or delete the folder "
                "(or give another --out) to start a new sweep"
            )
        return old

    def check_manifest(self, manifest: dict[str, Any]) -> None:
        """Write ``manifest`` on first use; refuse a folder made with other values.

        Raises:
            BenchError: the folder holds a sweep with a different value of a key, or a
                ``sweep.json`` that is not a manifest.
        """
        path = self.root / MANIFEST
        old = self.read_manifest()
        if old is not None:
            for key, value in manifest.items():
                if key in old and old[key] != value:
                    raise BenchError(
                        f"--out {str(self.root)!r} holds a sweep made with {key} = {old[key]!r}, "
                        f"got {value!r}; use another --out folder, or the same options to resume"
                    )
            if all(key in old for key in manifest):
                return
            manifest = {**old, **manifest}
        write_inside(self.root, path, json.dumps(manifest, indent=2, sort_keys=True) + "\n")

    def read(self, spec: EpisodeSpec) -> dict[str, Any] | None:
        """The stored record of ``spec``, or None if missing or not a valid record of it.

        A file that is there but is not the record of ``spec`` (see the module
        docstring) is reported once with a :class:`BenchWarning`.
        """
        path = self.path(spec)
        try:
            record = read_json_file(path, MAX_RECORD_BYTES, self.root)
        except FileNotFoundError:
            return None
        except _Unreadable as err:
            self._reject(path, str(err))
            return None
        problem = record_problem(record, spec)
        if problem is not None:
            self._reject(path, problem)
            return None
        return record

    def _reject(self, path: Path, why: str, then: str = "the episode is computed again") -> None:
        if path in self._warned:
            return
        self._warned.add(path)
        warnings.warn(f"{path} {why}: not used; {then}", BenchWarning, stacklevel=3)

    def missing(
        self, specs: Iterable[EpisodeSpec], retry_errors: bool = False
    ) -> list[EpisodeSpec]:
        """The specs without a stored record (or with an error record, if ``retry_errors``)."""
        out = []
        for spec in specs:
            record = self.read(spec)
            if record is None or (retry_errors and record.get("status") != "ok"):
                out.append(spec)
        return out

    def write(self, record: dict[str, Any], spec: EpisodeSpec) -> Path:
        """Store ``record`` as the result of ``spec``, atomically (NaN and inf as null).

        The record gets the spec's key fields where it lacks them, the record
        version, and its checksum. Something other than a file in its place
        (a directory) is moved aside to ``<name>.rejected``.
        """
        path = self.path(spec)
        data = jsonable(record)
        data.setdefault("version", RECORD_VERSION)
        for key in KEY_FIELDS:
            data.setdefault(key, getattr(spec, key))
        data["checksum"] = checksum(data)
        text = json.dumps(data, allow_nan=False, separators=(",", ":"))
        if path.is_dir() and not path.is_symlink():
            aside = path.with_name(f"{path.name}.rejected")
            k = 1
            while aside.exists():
                aside, k = path.with_name(f"{path.name}.rejected{k}"), k + 1
            path.rename(aside)
            warnings.warn(f"{path} was a directory: moved to {aside}", BenchWarning, stacklevel=2)
        return write_inside(self.root, path, text)

    def load(self, specs: Iterable[EpisodeSpec]) -> list[dict[str, Any]]:
        """The stored records of ``specs``, in their order (missing ones skipped)."""
        return [r for r in (self.read(s) for s in specs) if r is not None]

    def stored(self, seed: int, skip: Iterable[Path] = ()) -> Iterator[dict[str, Any]]:
        """Every valid record in the folder of a sweep with seed ``seed`` (any scenario,
        policy or K: the rows of earlier runs that a rerun merges), in path order.

        A file is used only if it is the record its path names (see :meth:`read`);
        the files in ``skip`` are not read.
        """
        if not self.episodes.is_dir():
            return
        skipped = set(skip)
        left_out = "left out of the tables (not an episode of this run's sweep: not recomputed)"
        for path in sorted(self.episodes.glob("*/*/*.json")):
            if path in skipped:
                continue
            try:
                record = read_json_file(path, MAX_RECORD_BYTES, self.root)
            except FileNotFoundError:
                continue
            except _Unreadable as err:
                self._reject(path, str(err), left_out)
                continue
            spec = _spec_named_by(record, seed)
            if spec is None or self.path(spec) != path:
                self._reject(path, "is not the record of the episode its path names", left_out)
                continue
            problem = record_problem(record, spec)
            if problem is None:
                yield record
            else:
                self._reject(path, problem, left_out)

    def remove_stale_temporaries(self, min_age_s: float = _STALE_TMP_S) -> int:
        """Delete temporary files left by a killed run (older than ``min_age_s``); how many.

        Only regular files named as :mod:`zonoenv.fileio` names its temporary files,
        in the folder itself and in ``episodes/<scenario>/<policy>/``, reached without
        following links. With the folder's lock held no other sweep writes here, so
        every such file is a leftover (``min_age_s=0``).
        """
        now = time.time()
        removed = 0
        for folder in self._record_folders():
            for entry in _entries(folder):
                if not is_temp_name(entry.name):
                    continue
                try:
                    st = entry.stat(follow_symlinks=False)
                    if stat.S_ISREG(st.st_mode) and now - st.st_mtime >= min_age_s:
                        os.unlink(entry.path)
                        removed += 1
                except OSError:
                    pass
        return removed

    def _record_folders(self) -> Iterator[Path]:
        """The folder and ``episodes/*/*`` (real folders only, no links)."""
        yield self.root
        level = [self.episodes] if _real_dir(self.episodes) else []
        for _ in range(2):
            level = [Path(e.path) for d in level for e in _entries(d) if _real_dir(Path(e.path))]
        yield from level


def _entries(folder: Path) -> list[os.DirEntry[str]]:
    try:
        return list(os.scandir(folder))
    except OSError:
        return []


def _real_dir(path: Path) -> bool:
    try:
        return stat.S_ISDIR(path.lstat().st_mode)
    except OSError:
        return False


__all__ = [
    "KEY_FIELDS",
    "MANIFEST",
    "RECORD_VERSION",
    "BenchWarning",
    "EpisodeStore",
    "check_folder",
    "checksum",
    "jsonable",
    "read_json_file",
    "record_problem",
    "write_inside",
]

"""The sweep's output folder: one JSON file per finished episode, written atomically.

Layout of ``DIR``::

    sweep.json                                   what the episodes depend on (seed, env options)
    episodes/<scenario>/<policy>/<index>.json    one record per finished episode
    episodes.csv, robots.csv, summary.md, *.png  rebuilt from the records after every run

A record is written to a temporary file in its folder, flushed to disk and
moved into place with ``os.replace``, so a file either holds a whole record
or does not exist: an interrupted sweep (Ctrl-C, a killed process) loses only
the episodes that were running, and a rerun computes exactly the missing
ones. ``sweep.json`` guards the folder: a rerun with another seed or other env
options would mix different episodes under the same names, so it is refused.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from controllers.evaluation.episodes import EpisodeSpec, slug
from controllers.evaluation.errors import BenchError

MANIFEST = "sweep.json"
_STALE_TMP_S = 600.0  # [s] temporary files older than this are leftovers of a killed run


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


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` so that readers see the old file or the new one, whole."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write(text)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


class EpisodeStore:
    """Episode records under ``root`` (see the module docstring).

    Args:
        root: the sweep's output folder (made if missing).
    """

    def __init__(self, root: str | os.PathLike[str]):
        self.root = Path(root)
        self.episodes = self.root / "episodes"

    def path(self, spec: EpisodeSpec) -> Path:
        """Where the record of ``spec`` lives."""
        return self.episodes / slug(spec.scenario) / slug(spec.policy) / f"{spec.index:05d}.json"

    def check_manifest(self, manifest: dict[str, Any]) -> None:
        """Write ``manifest`` on first use; refuse a folder made with other values.

        Raises:
            BenchError: the folder holds a sweep with a different value of a key.
        """
        path = self.root / MANIFEST
        if path.is_file():
            old = json.loads(path.read_text(encoding="utf-8"))
            for key, value in manifest.items():
                if key in old and old[key] != value:
                    raise BenchError(
                        f"--out {str(self.root)!r} holds a sweep made with {key} = {old[key]!r}, "
                        f"got {value!r}; use another --out folder, or the same options to resume"
                    )
            if all(key in old for key in manifest):
                return
            manifest = {**old, **manifest}
        atomic_write_text(path, json.dumps(manifest, indent=2, sort_keys=True) + "\n")

    def read(self, spec: EpisodeSpec) -> dict[str, Any] | None:
        """The stored record of ``spec``, or None if missing or unreadable."""
        try:
            record = json.loads(self.path(spec).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None
        if not isinstance(record, dict) or record.get("seed") != spec.seed:
            return None
        return record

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
        """Store ``record`` as the result of ``spec``, atomically (NaN and inf as null)."""
        path = self.path(spec)
        text = json.dumps(jsonable(record), allow_nan=False, separators=(",", ":"))
        atomic_write_text(path, text)
        return path

    def load(self, specs: Iterable[EpisodeSpec]) -> list[dict[str, Any]]:
        """The stored records of ``specs``, in their order (missing ones skipped)."""
        return [r for r in (self.read(s) for s in specs) if r is not None]

    def remove_stale_temporaries(self) -> int:
        """Delete temporary files left by a killed run; returns how many."""
        if not self.episodes.is_dir():
            return 0
        now = time.time()
        removed = 0
        for tmp in self.episodes.rglob(".*.tmp"):
            try:
                if now - tmp.stat().st_mtime > _STALE_TMP_S:
                    tmp.unlink()
                    removed += 1
            except OSError:
                pass
        return removed


__all__ = ["MANIFEST", "EpisodeStore", "atomic_write_text", "jsonable"]

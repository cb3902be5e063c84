"""Episode records as flat tables: one row per episode, one per robot; CSV and Parquet.

``columns.csv`` beside them gives the unit and meaning of every column
(:mod:`~controllers.evaluation.units`).

The CSV files are written with the standard library (empty cell = no value).
Parquet files are written too when ``pyarrow`` is importable (it is not a
dependency of zonoenv; ``pip install pyarrow`` to get them).
"""

from __future__ import annotations

import csv
import io
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from controllers.evaluation.store import write_inside
from controllers.evaluation.units import columns_csv
from zonoenv.fileio import read_bounded

KEY_COLUMNS = ("scenario", "policy", "index", "seed")
MAX_TABLE_BYTES = 2**30  # [B] a table larger than this is not read back
_EPISODE_HEAD = (*KEY_COLUMNS, "status", "error", "scenario_name")
_TAIL = ("worker", "finished_at")


def episode_rows(records: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """One flat dict per episode record: keys, status, episode metrics, timing."""
    rows = []
    for r in records:
        row = {k: r.get(k) for k in _EPISODE_HEAD}
        row.update(r.get("episode") or {})
        row.update(r.get("timing") or {})
        row.update({k: r.get(k) for k in _TAIL})
        rows.append(row)
    return rows


def robot_rows(records: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """One flat dict per robot of every successful episode record."""
    rows = []
    for r in records:
        for robot in r.get("robots") or ():
            rows.append({**{k: r.get(k) for k in KEY_COLUMNS}, **robot})
    return rows


def columns(rows: Sequence[dict[str, Any]]) -> list[str]:
    """The union of the rows' keys, in first-seen order."""
    seen: dict[str, None] = {}
    for row in rows:
        seen.update(dict.fromkeys(row))
    return list(seen)


def to_csv(rows: Sequence[dict[str, Any]]) -> str:
    """The rows as CSV text, with a header of :func:`columns`."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns(rows), restval="", lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: "" if v is None else v for k, v in row.items()})
    return buf.getvalue()


def read_csv(path: str | Path, max_bytes: int = MAX_TABLE_BYTES) -> list[dict[str, str]]:
    """Read a CSV written by :func:`to_csv` (all values as strings; at most ``max_bytes``)."""
    text = read_bounded(path, max_bytes).decode("utf-8")
    return list(csv.DictReader(io.StringIO(text, newline="")))


def write_tables(records: Sequence[dict[str, Any]], out: Path) -> list[Path]:
    """Write ``episodes.csv``, ``robots.csv`` and ``columns.csv`` (and ``.parquet`` with
    pyarrow) to ``out``."""
    tables = {"episodes": episode_rows(records), "robots": robot_rows(records)}
    written = []
    for name, rows in tables.items():
        path = out / f"{name}.csv"
        write_inside(out, path, to_csv(rows))
        written.append(path)
    units = out / "columns.csv"
    names = [*columns(tables["episodes"]), *columns(tables["robots"])]
    write_inside(out, units, columns_csv(names))
    written.append(units)
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return written
    for name, rows in tables.items():
        if not rows:
            continue
        cols = columns(rows)
        path = out / f"{name}.parquet"
        buf = io.BytesIO()
        try:
            table = pa.Table.from_pylist([{c: row.get(c) for c in cols} for row in rows])
            pq.write_table(table, buf)
        except (pa.ArrowException, TypeError, ValueError) as err:  # a column of mixed types
            print(f"zonoenv bench: {name}.parquet not written ({err}); the CSV has every row")
            continue
        write_inside(out, path, buf.getvalue())
        written.append(path)
    return written


__all__ = [
    "KEY_COLUMNS",
    "columns",
    "episode_rows",
    "read_csv",
    "robot_rows",
    "to_csv",
    "write_tables",
]

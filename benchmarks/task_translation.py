"""Formula-to-automaton time on the shipped tasks: ltlf2dfa + MONA, cold, from disk, in memory.

Each formula of the shipped task scenarios (``depot``, ``patrol``) and of the ``tasks``
generator's templates is translated with an empty cache folder (cold: ltlf2dfa's MONA
program, one MONA process), then read back from the disk cache, then from memory. The
first parse also pays the import of ltlf2dfa (lark, sympy). Prints a table and writes
``benchmarks/results/task_translation.json``.

    python benchmarks/task_translation.py
"""

from __future__ import annotations

import json
import os
import platform
import sys
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def main() -> int:
    folder = tempfile.mkdtemp(prefix="zonoenv-task-bench-")
    os.environ["ZONOENV_CACHE"] = folder  # before zonoenv.tasks reads it
    import zonoenv.scenario as S
    from zonoenv.fileio import atomic_write
    from zonoenv.scenarios.tasks import TEMPLATES
    from zonoenv.tasks.cache import automaton, clear_memory
    from zonoenv.tasks.formula import parse

    t = time.perf_counter()
    parse("F a")
    first_import = time.perf_counter() - t
    formulas = []
    for name in ("depot", "patrol"):
        formulas += [r.task for r in S.load(name).robots if r.task is not None]
    formulas += [tpl.format(i=0) for tpl in TEMPLATES]
    os.environ["ZONOENV_CACHE"] = tempfile.mkdtemp(prefix="zonoenv-task-bench-")  # empty again
    clear_memory()
    rows = []
    for f in formulas:
        t = time.perf_counter()
        a = automaton(f)
        cold = time.perf_counter() - t
        clear_memory()
        t = time.perf_counter()
        automaton(f)
        disk = time.perf_counter() - t
        t = time.perf_counter()
        automaton(f)
        memory = time.perf_counter() - t
        row = {"formula": f, "states": a.n_states, "atoms": len(a.atoms)}
        row.update(cold_ms=cold * 1e3, disk_ms=disk * 1e3, memory_us=memory * 1e6)
        rows.append(row)
        print(f"{cold * 1e3:7.1f} ms cold  {disk * 1e3:6.2f} ms disk  {memory * 1e6:6.1f} us "
              f"memory  {a.n_states:2d} states  {f}")  # fmt: skip
    print(f"first parse (imports ltlf2dfa, lark, sympy): {first_import:.2f} s")
    out = ROOT / "benchmarks" / "results" / "task_translation.json"
    summary = {
        "date_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "machine": platform.node(),
        "first_import_s": first_import,
        "rows": rows,
    }
    atomic_write(out, json.dumps(summary, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""mkdocs hooks (``hooks:`` in ``mkdocs.yml``): the benchmarks page is generated from
``benchmarks/results/`` at every build (:mod:`gen_benchmarks`), so the site never shows a
stale table even where the committed ``docs/benchmarks.md`` lags a new result."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from typing import Any

from mkdocs.structure.files import File, Files

HERE = Path(__file__).resolve().parent


def _generator() -> Any:
    spec = importlib.util.spec_from_file_location("gen_benchmarks", HERE / "gen_benchmarks.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def on_files(files: Files, config: Any) -> Files:
    """Replace ``benchmarks.md`` by the generator's page and add its plots."""
    gen = _generator()
    page = gen.page(plots=True)  # writes docs/figures/*.png from the results
    old = files.get_file_from_path("benchmarks.md")
    if old is not None:
        files.remove(old)
    files.append(File.generated(config, "benchmarks.md", content=page))
    return files

"""The README and the docs site as a user reads them: every Python snippet runs as it
stands, on its own, in a fresh folder, within seconds; the generated pages match what
their generators write; every page the site's navigation names exists.

A snippet is left out only by a first line ``# not run by tests/test_docs.py: REASON``,
which the reader sees in the snippet itself.
"""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
SKIP = "# not run by tests/test_docs.py:"
SECONDS = 90  # per snippet on a loaded 2-core machine (a few seconds on a quiet one)


def snippets() -> list[tuple[str, str]]:
    """``(id, code)`` of every fenced ``python`` block of the README and the docs."""
    found = []
    for page in PAGES:
        text = page.read_text(encoding="utf-8")
        for m in re.finditer(r"^( *)```python\n(.*?)^\1```", text, re.S | re.M):
            indent = len(m.group(1))
            code = "\n".join(line[indent:] for line in m.group(2).splitlines())
            line = text[: m.start()].count("\n") + 1
            found.append((f"{page.relative_to(ROOT)}:{line}", code))
    return found


def _load(path: Path):
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_snippets_are_found():
    ids = [i for i, _ in snippets()]
    assert sum(i.startswith("README.md") for i in ids) >= 2
    assert any(i.startswith("docs/env.md") for i in ids)


@pytest.mark.parametrize(("where", "code"), snippets(), ids=[i for i, _ in snippets()])
def test_snippet_runs_on_its_own(where, code, tmp_path):
    if code.lstrip().startswith(SKIP):
        reason = code.lstrip().splitlines()[0][len(SKIP) :].strip()
        assert reason, f"{where}: a skipped snippet must say why"
        pytest.skip(f"{where}: {reason}")
    env = {
        **os.environ,
        "PYTHONPATH": str(ROOT),
        "ZONOENV_PROGRESS": "0",
        "MPLBACKEND": "Agg",
        "SDL_VIDEODRIVER": "dummy",
    }
    t0 = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-c", code],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=SECONDS,
        check=False,
    )
    seconds = time.perf_counter() - t0
    assert proc.returncode == 0, f"{where}\n{code}\n{proc.stdout}\n{proc.stderr[-3000:]}"
    assert seconds < SECONDS, f"{where} took {seconds:.1f} s"


def test_the_gallery_shows_every_scenario_that_loads_by_name():
    from zonoenv.scenario import available

    text = (ROOT / "docs" / "gallery.md").read_text(encoding="utf-8")
    for name in available():
        assert f"## `{name}`" in text, f"docs/gallery.md lacks {name}: run docs/gallery.py"
        assert (ROOT / "docs" / "gallery" / f"{name}.png").is_file(), name


def test_the_benchmarks_generator_renders_every_result_file():
    # the site's page is generated at build time (docs/hooks.py); the committed copy is
    # rewritten by `python docs/gen_benchmarks.py`
    gen = _load(ROOT / "docs" / "gen_benchmarks.py")
    page = gen.page(plots=False)
    for path in sorted((ROOT / "benchmarks" / "results").glob("*.json")):
        assert f"`benchmarks/results/{path.name}`" in page, path.name
    for image in re.findall(r"\]\((figures/[^)]+)\)", page):
        assert (ROOT / "docs" / image).is_file(), image
    assert "| paper |" in page  # a table, not only the keys of env_throughput.json


def test_every_page_of_the_navigation_exists():
    text = (ROOT / "mkdocs.yml").read_text(encoding="utf-8")
    nav = re.findall(r":\s+(\S+\.md)\s*$", text, re.M)
    assert "index.md" in nav and "env.md" in nav
    for page in nav:
        assert (ROOT / "docs" / page).is_file(), page


def test_the_readme_stays_short_and_keeps_the_ci_markers():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 220
    for marker in ("demo-command", "test-command", "train-commands"):
        assert f"<!-- {marker} -->" in text and f"<!-- /{marker} -->" in text, marker

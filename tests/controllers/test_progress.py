"""controllers.progress: the tqdm-backed bar keeps its small API and shows rate and ETA."""

from __future__ import annotations

import io
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from controllers.progress import Progress, progress_enabled


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_bar_shows_count_rate_and_eta_and_postfix():
    out = _Tty()
    with Progress(10, desc="bench", unit="episodes", stream=out, enabled=True) as bar:
        for _ in range(10):
            bar.update(1, postfix="3 errors")
    text = out.getvalue()
    final = text.split("\r")[-1]
    assert "bench" in final
    assert "10/10" in final
    assert re.search(r"episodes/s", final), final  # a rate
    assert "3 errors" in final
    assert "inf" not in text  # the old bar printed '<infs' before the first rate
    assert bar.n == 10 and bar.postfix == "3 errors"


def test_eta_is_unknown_before_any_progress():
    out = _Tty()
    bar = Progress(100, desc="x", unit="it", stream=out, enabled=True)
    first = out.getvalue()
    bar.close()
    assert "0/100" in first and "?" in first and "inf" not in first


def test_set_and_unknown_total():
    out = _Tty()
    bar = Progress(None, desc="synthesis", unit="levels", stream=out, enabled=True)
    bar.set(7, postfix="12/40 cells won")
    bar.set(18)
    bar.close()
    final = out.getvalue().split("\r")[-1]
    assert bar.n == 18
    assert "18levels" in final.replace(" ", "") and "12/40 cells won" in final
    bar.close()  # idempotent


def test_disabled_writes_nothing(monkeypatch):
    out = _Tty()
    with Progress(5, stream=out, enabled=False) as bar:
        bar.update(5)
    assert out.getvalue() == ""
    monkeypatch.setenv("ZONOENV_PROGRESS", "0")
    assert not progress_enabled()
    with Progress(5, stream=out) as bar:
        bar.update(5)
    assert out.getvalue() == ""
    monkeypatch.setenv("ZONOENV_PROGRESS", "1")
    assert progress_enabled() and not progress_enabled(False)


def test_non_terminal_refreshes_at_most_every_interval():
    out = io.StringIO()  # not a tty: a CI log
    with Progress(10_000, desc="train", unit="steps", stream=out, enabled=True, interval=60) as bar:
        for _ in range(10_000):
            bar.update(1)
    draws = [s for s in out.getvalue().replace("\n", "\r").split("\r") if s.strip()]
    assert len(draws) <= 3, draws  # the first draw, the final one
    assert "10000/10000" in draws[-1]


def test_bad_arguments_raise():
    with pytest.raises(ValueError, match="total"):
        Progress(-1, enabled=False)
    with pytest.raises(ValueError, match="interval"):
        Progress(3, enabled=False, interval=0)


def test_disabled_bar_counts_without_importing_tqdm():
    code = (
        "import sys\n"
        "from controllers.progress import Progress\n"
        "p = Progress(5, enabled=False)\n"
        "p.update(2, postfix='x'); p.set(4); p.close()\n"
        "assert p.n == 4 and p.postfix == 'x', (p.n, p.postfix)\n"
        "assert 'tqdm' not in sys.modules\n"
    )
    root = str(Path(__file__).resolve().parents[2])
    done = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": root},
        check=False,
    )
    assert done.returncode == 0, done.stderr

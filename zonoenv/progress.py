"""A small, dependency-free progress bar for long work (synthesis, sweeps, training).

On a terminal it redraws one line; elsewhere (CI logs, pipes) it prints a line
at most every ``interval`` seconds, so logs stay short. ``enabled=False`` (or
``ZONOENV_PROGRESS=0``) silences it.
"""

from __future__ import annotations

import os
import sys
import time
from typing import IO


class Progress:
    """Progress of ``total`` units of work.

    Args:
        total: number of units (None if unknown).
        desc: label printed before the bar.
        unit: name of one unit.
        stream: where to write (stderr by default).
        enabled: None to follow ``ZONOENV_PROGRESS`` (default on).
        interval: [s] minimum time between lines when not on a terminal.
    """

    def __init__(
        self,
        total: int | None,
        desc: str = "",
        unit: str = "it",
        stream: IO[str] | None = None,
        enabled: bool | None = None,
        interval: float = 5.0,
    ):
        self.total = total
        self.desc = desc
        self.unit = unit
        self.stream = stream if stream is not None else sys.stderr
        if enabled is None:
            enabled = os.environ.get("ZONOENV_PROGRESS", "1") not in ("0", "false", "no")
        self.enabled = enabled
        self.interval = interval
        self.n = 0
        self.postfix = ""
        self.start = time.perf_counter()
        self._last = 0.0
        self._drawn = -1
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())

    def update(self, n: int = 1, postfix: str | None = None) -> None:
        """Advance by ``n`` units and redraw if it is time."""
        self.n += n
        if postfix is not None:
            self.postfix = postfix
        self._draw(force=False)

    def set(self, n: int, postfix: str | None = None) -> None:
        """Set the count to ``n``."""
        self.update(n - self.n, postfix)

    def close(self) -> None:
        """Draw the final state and end the line."""
        self._draw(force=True)
        if self.enabled and self._tty:
            self.stream.write("\n")
            self.stream.flush()

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _draw(self, force: bool) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if not force and now - self._last < (0.1 if self._tty else self.interval):
            return
        if force and self._drawn == self.n:
            return
        self._last = now
        self._drawn = self.n
        elapsed = now - self.start
        rate = self.n / elapsed if elapsed > 0 else 0.0
        if self.total:
            frac = min(1.0, self.n / self.total)
            bar = "#" * int(frac * 24)
            eta = (self.total - self.n) / rate if rate > 0 else float("inf")
            text = (
                f"{self.desc} [{bar:<24}] {self.n}/{self.total} {self.unit} "
                f"{elapsed:.1f}s<{eta:.0f}s {self.postfix}"
            )
        else:
            text = f"{self.desc} {self.n} {self.unit} {elapsed:.1f}s {self.postfix}"
        if self._tty:
            self.stream.write("\r" + text.ljust(100)[:160])
        else:
            self.stream.write(text.rstrip() + "\n")
        self.stream.flush()

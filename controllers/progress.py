"""Progress bars for long work (synthesis, sweeps, training), drawn by tqdm.

:class:`Progress` is a thin layer over ``tqdm.auto.tqdm``: a terminal gets
tqdm's one-line bar with count, rate and ETA (``?`` until there is a rate);
a Jupyter notebook gets its widget (when ``ipywidgets`` is installed); other
streams (CI logs, pipes) get a refresh at most every ``interval`` seconds, so
logs stay short. ``enabled=False`` (or ``ZONOENV_PROGRESS=0``) silences it, and
then tqdm is not even imported (~0.1 s of a cold start with ``tqdm.auto``'s asyncio).

The class keeps the small API every caller uses (``update``, ``set``,
``close``, a context manager, ``n``/``total``/``postfix``), so the bar's
library stays an implementation detail.
"""

from __future__ import annotations

import os
import sys
from typing import IO, Any

_OFF = ("0", "false", "no", "off")


def progress_enabled(enabled: bool | None = None) -> bool:
    """Whether a bar should draw: ``enabled`` if given, else ``ZONOENV_PROGRESS`` (default on)."""
    if enabled is not None:
        return bool(enabled)
    return os.environ.get("ZONOENV_PROGRESS", "1").strip().lower() not in _OFF


class Progress:
    """Progress of ``total`` units of work, as a tqdm bar.

    Args:
        total: number of units (None if unknown: count and rate, no ETA).
        desc: label printed before the bar.
        unit: name of one unit.
        stream: where to write (stderr by default; ignored by the notebook widget).
        enabled: None to follow ``ZONOENV_PROGRESS`` (default on).
        interval: [s] minimum time between refreshes when ``stream`` is not a terminal.

    Raises:
        ValueError: a negative ``total`` or a non-positive ``interval``.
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
        if total is not None and total < 0:
            raise ValueError(f"Progress: total must be >= 0 or None, got {total!r}")
        if not interval > 0:
            raise ValueError(f"Progress: interval must be positive, got {interval!r}")
        self.total = total
        self.desc = desc
        self.unit = unit
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = progress_enabled(enabled)
        self.interval = interval
        self.postfix = ""
        if not self.enabled:  # nothing to draw: tqdm (and asyncio) stay unimported
            self._bar: Any = _Silent()
            return
        from tqdm.auto import tqdm

        tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._bar = tqdm(
            total=total,
            desc=desc,
            unit=unit,
            file=self.stream,
            disable=not self.enabled,
            mininterval=0.1 if tty else interval,
            dynamic_ncols=tty,
            ncols=None if tty else 100,
            leave=True,
        )

    @property
    def n(self) -> int:
        """Units done so far."""
        return int(self._bar.n)

    def update(self, n: int = 1, postfix: str | None = None) -> None:
        """Advance by ``n`` units (and set the text after the bar); redraws if it is time."""
        if postfix is not None:
            self.postfix = postfix
            self._bar.set_postfix_str(postfix, refresh=False)
        self._bar.update(n)

    def set(self, n: int, postfix: str | None = None) -> None:
        """Set the count to ``n``."""
        self.update(n - self.n, postfix)

    def close(self) -> None:
        """Draw the final state and end the line (idempotent)."""
        self._bar.close()

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class _Silent:
    """What a disabled :class:`Progress` counts with (a disabled tqdm bar's part)."""

    def __init__(self) -> None:
        self.n = 0

    def update(self, n: int = 1) -> None:
        self.n += n

    def set_postfix_str(self, text: str, refresh: bool = False) -> None:
        pass

    def close(self) -> None:
        pass

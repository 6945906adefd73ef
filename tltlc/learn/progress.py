"""The one progress printer of ``tltlc train`` and ``tltlc sweep``, on stderr.

On a terminal: a rich display, refreshed at most every :data:`REFRESH_SECONDS`. Otherwise
(in the background, under a scheduler, into a log file): one plain line every
:func:`heartbeat_seconds` (``TLTLC_HEARTBEAT_SECONDS``, default 10), never cut to a width.
Lines printed through it (a warning, a run's end) go above the display.
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Callable
from typing import Any

REFRESH_SECONDS = 0.2         # the display's refresh
HEARTBEAT_SECONDS = 10.0      # a plain progress line this often when stderr is no terminal
HEARTBEAT_ENV = "TLTLC_HEARTBEAT_SECONDS"   # ... or this often


def heartbeat_seconds() -> float:
    """Seconds between two heartbeat lines: ``TLTLC_HEARTBEAT_SECONDS``, else
    :data:`HEARTBEAT_SECONDS`."""
    from .config import ConfigError

    raw = os.environ.get(HEARTBEAT_ENV, "").strip()
    if not raw:
        return HEARTBEAT_SECONDS
    try:
        value = float(raw)
    except ValueError:
        raise ConfigError(f"{HEARTBEAT_ENV}={raw!r}: not a number of seconds",
                          hint="e.g. TLTLC_HEARTBEAT_SECONDS=30") from None
    if not math.isfinite(value) or value <= 0:
        raise ConfigError(f"{HEARTBEAT_ENV}={raw!r}: must be a positive number of seconds",
                          hint="e.g. TLTLC_HEARTBEAT_SECONDS=30")
    return value


def clock(seconds: float) -> str:
    """``h:mm:ss``."""
    s = int(round(seconds))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"


class Display:
    """Progress on stderr (module docstring). ``columns(rich)`` gives the display's rich
    columns (called only on a terminal; ``rich`` is the ``rich.progress`` module) and
    ``fields`` their first values; ``auto_refresh`` lets rich refresh from a thread of its
    own (off where worker processes are forked while it shows)."""

    def __init__(self, enabled: bool, total: int, completed: int,
                 columns: Callable[[Any], list[Any]], fields: dict[str, Any],
                 auto_refresh: bool = True):
        self.enabled = enabled
        self.t0 = time.perf_counter()
        self.last = 0.0
        self.printed = ""           # the last plain line
        self.bar: Any = None
        self.auto_refresh = auto_refresh
        if not enabled:
            return
        self.every = heartbeat_seconds()
        self.last_beat = self.t0
        if not sys.stderr.isatty():
            return
        # rich's progress machinery only when a display is shown (library callers, --quiet)
        import rich.progress
        from rich.console import Console

        self.bar = rich.progress.Progress(*columns(rich.progress),
                                          console=Console(stderr=True), transient=False,
                                          auto_refresh=auto_refresh)
        self.task = self.bar.add_task("progress", total=total, completed=completed, **fields)
        self.bar.start()

    @property
    def plain(self) -> bool:
        """No display: the heartbeat lines."""
        return self.bar is None

    def beat(self, line: Callable[[], str], force: bool = False) -> None:
        """The heartbeat: ``line()`` printed if :func:`heartbeat_seconds` have passed since
        the last one (or ``force``)."""
        if not self.enabled or self.bar is not None:
            return
        now = time.perf_counter()
        if force or now - self.last_beat >= self.every:
            self.last_beat = now
            self.print(line())

    def show(self, force: bool = False, **fields: Any) -> None:
        """The display with these fields (at most every :data:`REFRESH_SECONDS`, or
        ``force``)."""
        if not self.enabled or self.bar is None:
            return
        now = time.perf_counter()
        if force or now - self.last >= REFRESH_SECONDS:
            self.last = now
            self.bar.update(self.task, **fields)
            if not self.auto_refresh:
                self.bar.refresh()

    def print(self, text: str) -> None:
        """A line on stderr (above the display)."""
        if not self.enabled:
            return
        if self.bar is None:
            self.printed = text
            sys.stderr.write(text + "\n")
            sys.stderr.flush()
        else:
            self.bar.console.print(text, markup=False, highlight=False, soft_wrap=True)

    def close(self) -> None:
        if self.enabled:
            self.enabled = False
            if self.bar is not None:
                self.bar.stop()

"""The progress of a whole sweep on stderr.

On a terminal: one rich display (runs done of all, episodes done of all, episodes per
second, elapsed time, ETA, the run in training), refreshed from the training's own
callbacks, so that no thread runs beside the forks of the local executor. Otherwise (a log
file, a scheduler): a plain line every :func:`~tltlc.learn.train.heartbeat_seconds`
(``TLTLC_HEARTBEAT_SECONDS``, default 10) and one at the end, never cut to a width. Either
way, one line when each run ends. Episodes count per seed, as ``tltlc train`` counts them.
"""

from __future__ import annotations

import sys
import time
from typing import Any

from ..learn.train import heartbeat_seconds

REFRESH_SECONDS = 0.2


def clock(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"


class SweepProgress:
    """Runs done of ``runs``, each of ``episodes`` episodes (per seed)."""

    def __init__(self, enabled: bool, runs: int, episodes: int):
        self.enabled = enabled
        self.runs, self.per_run = runs, episodes
        self.total = runs * episodes
        self.done_runs = 0
        self.done = 0               # episodes of the runs that are done
        self.current = 0            # ... and of the run in training
        self.trained = 0            # episodes trained in this call (the rate)
        self.label = ""
        self.base: int | None = 0   # where the run in training started (None: not known)
        self.t0 = time.perf_counter()
        self.t_train: float | None = None   # when this call first trained
        self.last = 0.0
        self.printed = ""           # the last plain line
        self.bar: Any = None
        if not enabled:
            return
        self.every = heartbeat_seconds()
        self.last_beat = self.t0
        if not sys.stderr.isatty():
            return
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

        # auto_refresh off: no refresh thread (the local executor forks worker processes)
        self.bar = Progress(TextColumn("sweep"), BarColumn(), MofNCompleteColumn(),
                            TextColumn("episodes, runs {task.fields[runs]}"),
                            TextColumn("{task.fields[rate]} episodes/s"),
                            TextColumn("elapsed {task.fields[elapsed]}, ETA {task.fields[eta]}"),
                            TextColumn("{task.fields[label]}"),
                            console=Console(stderr=True), transient=False, auto_refresh=False)
        self.task = self.bar.add_task("sweep", total=self.total, completed=0,
                                      runs=f"0/{runs}", rate="-", elapsed="0:00:00", eta="-",
                                      label="")
        self.bar.start()

    # -- what the driver reports
    def begin(self, label: str, start: int | None) -> None:
        """Training ``label`` begins; ``start``: its episodes already done (0 for a fresh
        run; None for a resumed one: its first chunk then counts as done, not as trained)."""
        self.label = label
        self.base = start
        self.current = start or 0
        if self.t_train is None:
            self.t_train = time.perf_counter()
        self.show()

    def episode(self, e: int) -> None:
        """The run in training has done ``e`` episodes (``train``'s ``on_episode``)."""
        if self.base is None:
            self.base = e
        else:
            self.trained += max(0, e - self.current)
        self.current = e
        self.show()

    def end(self, line: str | None) -> None:
        """The run ends (trained, resumed, reused or evaluated): ``line`` says how."""
        self.done_runs += 1
        self.done += self.per_run
        self.current = 0
        self.label = ""
        if line is not None:
            self.print(line)
        self.show(force=self.bar is not None)

    def finish(self) -> None:
        """The last line (or the display's last state)."""
        self.show(force=True)
        if self.bar is None and self.enabled and self.line() != self.printed:
            self.print(self.line())

    # -- output
    def rate(self) -> float:
        if self.t_train is None:
            return 0.0
        return self.trained / max(time.perf_counter() - self.t_train, 1e-9)

    def line(self) -> str:
        """The heartbeat line."""
        e = self.done + self.current
        rate = self.rate()
        eta = clock((self.total - e) / rate) if rate > 0 else "-"
        now = f", training {self.label}" if self.label else ""
        return (f"sweep {self.done_runs}/{self.runs} runs, {e}/{self.total} episodes "
                f"({e / max(self.total, 1):.0%}), {rate:.1f} episodes/s, elapsed "
                f"{clock(time.perf_counter() - self.t0)}, ETA {eta}{now}")

    def show(self, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if self.bar is None:       # the heartbeat
            if not force and now - self.last_beat >= self.every:
                self.last_beat = now
                self.print(self.line())
            return
        if force or now - self.last >= REFRESH_SECONDS:
            self.last = now
            rate = self.rate()
            e = self.done + self.current
            self.bar.update(self.task, completed=e, runs=f"{self.done_runs}/{self.runs}",
                            rate=f"{rate:.1f}" if rate > 0 else "-",
                            elapsed=clock(now - self.t0),
                            eta=clock((self.total - e) / rate) if rate > 0 else "-",
                            label=self.label)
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

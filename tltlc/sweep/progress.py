"""The progress of a whole sweep on stderr.

On a terminal: one rich display (runs done of all, episodes done of all, episodes per
second, elapsed time, ETA, the run in training), refreshed from the training's own
callbacks, so that no thread runs beside the forks of the local executor. Otherwise (a log
file, a scheduler): a plain line every :func:`~tltlc.learn.train.heartbeat_seconds`
(``TLTLC_HEARTBEAT_SECONDS``, default 10) and one at the end, never cut to a width. Either
way, one line when each run ends. Episodes count per seed, as ``tltlc train`` counts them.
"""

from __future__ import annotations

import time
from typing import Any

from ..learn.progress import Display, clock

__all__ = ["SweepProgress", "clock"]


def _sweep_columns(p: Any) -> list[Any]:
    return [p.TextColumn("sweep"), p.BarColumn(), p.MofNCompleteColumn(),
            p.TextColumn("episodes, runs {task.fields[runs]}"),
            p.TextColumn("{task.fields[rate]} episodes/s"),
            p.TextColumn("elapsed {task.fields[elapsed]}, ETA {task.fields[eta]}"),
            p.TextColumn("{task.fields[label]}")]


class SweepProgress:
    """Runs done of ``runs``, each of ``episodes`` episodes (per seed), on the one progress
    printer (:class:`~tltlc.learn.progress.Display`; no refresh thread: the local executor
    forks worker processes)."""

    def __init__(self, enabled: bool, runs: int, episodes: int):
        self.runs, self.per_run = runs, episodes
        self.total = runs * episodes
        self.done_runs = 0
        self.done = 0               # episodes of the runs that are done
        self.current = 0            # ... and of the run in training
        self.trained = 0            # episodes trained in this call (the rate)
        self.label = ""
        self.base: int | None = 0   # where the run in training started (None: not known)
        self.t_train: float | None = None   # when this call first trained
        self.display = Display(enabled, self.total, 0, _sweep_columns,
                               {"runs": f"0/{runs}", "rate": "-", "elapsed": "0:00:00",
                                "eta": "-", "label": ""}, auto_refresh=False)
        self.t0 = self.display.t0

    @property
    def enabled(self) -> bool:
        return self.display.enabled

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
        self.show(force=not self.display.plain)

    def finish(self) -> None:
        """The last line (or the display's last state)."""
        self.show(force=True)
        if self.display.plain and self.enabled and self.line() != self.display.printed:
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
        if not force:          # the heartbeat (its last line: finish)
            self.display.beat(self.line)
        if self.display.plain:
            return
        rate = self.rate()
        e = self.done + self.current
        self.display.show(force, completed=e, runs=f"{self.done_runs}/{self.runs}",
                          rate=f"{rate:.1f}" if rate > 0 else "-",
                          elapsed=clock(time.perf_counter() - self.t0),
                          eta=clock((self.total - e) / rate) if rate > 0 else "-",
                          label=self.label)

    def print(self, text: str) -> None:
        """A line on stderr (above the display)."""
        self.display.print(text)

    def close(self) -> None:
        self.display.close()

"""The sweep driver: every (task, configuration) of a sweep file trained, evaluated and
summarized (``tltlc sweep``, docs/scale.md).

Each run is a run folder ``OUT/<task>/<configuration>/`` exactly as ``tltlc train`` writes
it: :func:`~tltlc.learn.train.train` with the sweep's executors (its seed ranges run as
pure units of work, so the folder's bytes are the same for any executor and any number of
shards), then :func:`~tltlc.learn.evaluate.evaluate` (its ``report.json``). Runs go one
after the other, in the file's order, each over all the shards at once.

Without ``resume`` a sweep starts only into folders that hold no run. With ``resume`` a
finished run of the same configuration is reused (nothing in its folder changes), an
interrupted one continues from its checkpoint, and a run of other settings is refused.
Ctrl-C: the run in training writes its checkpoint (``train`` does), and the sweep stops
with :class:`SweepInterrupted` (exit code 130); ``--resume`` then completes it to the
same bytes. At the end the driver writes ``OUT/summary.json`` and ``OUT/summary.md``
(:mod:`tltlc.sweep.summary`), only where their bytes change.

Every run's set-up (:mod:`tltlc.learn.setup_cache`) is cached in ``OUT/setup/``, shared by
all the runs of a task: the first run that needs a piece computes it, the others read it.
``OUT/timing.json`` records, per run, the set-up's seconds and where it came from.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..artifacts import json_bytes, load_json_file, write_atomic
from ..errors import ArtifactError, TltlcError
from ..filenames import path_under, safe_filename
from ..learn.config import TrainConfig, config_from_json
from ..learn.evaluate import evaluate
from ..learn.groups import resolve_settings
from ..learn.records import Report
from ..learn.reports import read_report, report_is_current, run_settings
from ..learn.runs import Game, RunLock, read_run
from ..learn.setup_cache import SETUP_DIR
from ..learn.train import TrainingInterrupted, heartbeat_seconds, train
from ..limits import MAX_SWEEP_RUNS
from ..task import load_task
from .executors import Factory, executors_for
from .progress import SweepProgress, clock
from .spec import Config, Sweep, Task, load_sweep
from .summary import (
    TIMING_FORMAT,
    VERSION,
    Entry,
    summary_json,
    summary_markdown,
    training_outcomes,
)

SUMMARY_JSON, SUMMARY_MD, TIMING_JSON = "summary.json", "summary.md", "timing.json"
RUN_FILES = ("config.json", "checkpoint.npz", "policy.npz")   # a folder holding a run
RESUME_HINT = ("rerun the same command with --resume: finished runs are reused and "
               "interrupted ones continue from their checkpoint")


class SweepInterrupted(TltlcError):
    """The sweep stopped on Ctrl-C; what had returned is on disk (exit code 130)."""

    exit_code = 130


@dataclass(frozen=True)
class RunOutcome:
    task: str
    config: str
    run: Path
    status: str              # "trained", "resumed" or "reused"
    evaluated: bool          # report.json written in this call
    seconds: float           # wall time of this call's training and evaluation
    report: Report


@dataclass(frozen=True)
class SweepResult:
    out: Path
    sweep: Sweep
    runs: list[RunOutcome]
    files: dict[str, Path] = field(default_factory=dict)
    seconds: float = 0.0

    def counts(self) -> dict[str, int]:
        out = {"trained": 0, "resumed": 0, "reused": 0}
        for r in self.runs:
            out[r.status] += 1
        return out


def default_out(sweep: Sweep) -> Path:
    """``build/<sweep name>`` (``experiments/suite.sweep.yaml``: ``build/suite``)."""
    name = safe_filename(sweep.name, what="the sweep's default folder name",
                         hint="pass the output folder with --out DIR")
    return path_under("build", name)


def default_shards(seeds: int) -> int:
    """One shard per CPU this process may use, at most one per seed."""
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else \
        (os.cpu_count() or 1)
    return max(1, min(cpus, seeds))


def run_dir(out: Path, task: Task, conf: Config) -> Path:
    return path_under(path_under(out, task.name), conf.name)


def holds_run(run: Path) -> bool:
    return any((run / f).exists() for f in RUN_FILES)


def sweep(path: str | Path, out: str | Path | None = None, *, executor: str = "local",
          address: str | None = None, resume: bool = False,
          cpus_per_unit: float | None = None, progress: bool = True,
          executors: Factory | None = None,
          warn: Callable[[str], None] | None = None,
          max_runs: int = MAX_SWEEP_RUNS, allow_outside: bool = True) -> SweepResult:
    """Run the sweep file ``path`` into ``out`` (default :func:`default_out`).

    ``executor`` is ``local`` or ``ray`` (:func:`~tltlc.sweep.executors.executors_for`,
    with ``address`` and ``cpus_per_unit``); ``executors``, if given, is the executor
    factory itself (tests, other back ends). ``progress`` shows the sweep's progress on
    stderr (:class:`~tltlc.sweep.progress.SweepProgress`); ``warn`` gets the trainings'
    warnings (default: printed with the progress). Raises :class:`SweepInterrupted` on
    Ctrl-C and the library's errors (:class:`~tltlc.learn.config.ConfigError` for the
    sweep file, :class:`~tltlc.errors.ArtifactError` for run folders) otherwise.
    ``max_runs`` and ``allow_outside`` bound the sweep file (:func:`load_sweep`)."""
    sw = load_sweep(path, max_runs=max_runs, allow_outside=allow_outside)
    if executors is None:
        executors_for(executor, address, cpus_per_unit, check_only=True)
    if progress:
        heartbeat_seconds()        # a bad TLTLC_HEARTBEAT_SECONDS: refused before any write
    root = Path(out) if out is not None else default_out(sw)
    shards = sw.shards if sw.shards is not None else default_shards(sw.seeds)
    plan = [(task, conf, sw.train_config(task, conf), run_dir(root, task, conf))
            for task, conf in sw.runs()]
    _preflight(sw, plan, resume)
    factory = executors if executors is not None else \
        executors_for(executor, address, cpus_per_unit)
    try:
        with RunLock(root):   # one sweep at a time writes OUT (its timing.json, its summary)
            return _Driver(sw, root, plan, factory, executor, shards, progress, warn).run()
    finally:
        close = getattr(factory, "close", None)   # a Ray connection: shut down what it started
        if executors is None and callable(close):
            close()


def _preflight(sw: Sweep, plan: list[tuple[Task, Config, TrainConfig, Path]],
               resume: bool) -> None:
    """Before anything is written: every task loads (spec, world, weights), and every run
    folder is new (without ``resume``) or holds a run of the same settings."""
    for task in sw.tasks:
        load_task(task.spec, task.world, task.weights)
    for task, conf, cfg, run in plan:
        if not holds_run(run):
            continue
        if not resume:
            raise ArtifactError(f"{run}: already holds a run (of {task.name} with "
                                f"{conf.name})", hint=RESUME_HINT + ", or choose another --out")
        if (run / "config.json").exists():
            stored = config_from_json(read_run(run)["config"], str(run / "config.json"))
            game = Game(load_task(task.spec, task.world, task.weights), cfg.reward.terms)
            mine = resolve_settings(cfg, game).to_json()   # (auto settings, as trained)
            theirs = stored.to_json()
            diff = [k for k in mine if mine[k] != theirs.get(k)]
            if diff:
                raise ArtifactError(
                    f"{run}: holds a run of other settings than the sweep file gives it "
                    f"({', '.join(diff)} differ)",
                    hint="remove that folder to train it with the sweep's settings, or "
                         "choose another --out")


class _Driver:
    def __init__(self, sw: Sweep, out: Path, plan: list[tuple[Task, Config, TrainConfig, Path]],
                 factory: Factory, executor: str, shards: int, progress: bool,
                 warn: Callable[[str], None] | None):
        self.sw, self.out, self.plan = sw, out, plan
        self.factory, self.executor, self.shards = factory, executor, shards
        self.bar = SweepProgress(progress, len(plan), sw.episodes)
        self.warn = warn
        self.timing = self._read_timing()
        self.outcomes: list[RunOutcome] = []

    def note(self, text: str) -> None:
        if self.warn is not None:
            self.warn(text)
        else:
            self.bar.print(text)

    def run(self) -> SweepResult:
        t0 = time.perf_counter()
        label = ""
        try:
            for task, conf, cfg, run in self.plan:
                label = f"{task.name}/{conf.name}"
                self.outcomes.append(self.one(label, task, conf, cfg, run))
            self.bar.finish()
        except TrainingInterrupted as exc:
            raise self._interrupted(label, exc.message) from None
        except KeyboardInterrupt:
            raise self._interrupted(label, "nothing of it was lost") from None
        finally:
            self.bar.close()
        files = self._write_summary()
        return SweepResult(self.out, self.sw, self.outcomes, files, time.perf_counter() - t0)

    def _interrupted(self, label: str, what: str) -> SweepInterrupted:
        done = len(self.outcomes)
        return SweepInterrupted(f"sweep interrupted in {label} ({done} of {len(self.plan)} runs "
                                f"done): {what}", hint=RESUME_HINT)

    # -- one run
    def one(self, label: str, task: Task, conf: Config, cfg: TrainConfig,
            run: Path) -> RunOutcome:
        # (an aborted start, config.json alone, starts again: train rewrites it)
        fresh = not (run / "checkpoint.npz").exists() and not (run / "policy.npz").exists()
        self.bar.begin(label, 0 if fresh else None)
        t0 = time.perf_counter()
        try:
            result = train(cfg, run, resume=not fresh, progress=False,
                           on_episode=self.bar.episode, workers=self.shards,
                           warn=lambda msg: self.note(f"{label}: {msg}"),
                           executors=self.factory, setup_dir=self.out / SETUP_DIR)
        except TrainingInterrupted:
            self._add_timing(label, time.perf_counter() - t0, None)
            raise
        status = "reused" if result.already_finished else (
            "resumed" if result.resumed_from is not None else "trained")
        report = self._report(label, run, cfg) if status == "reused" else None
        evaluated = report is None
        if report is None:
            report = evaluate(run, self.sw.eval_episodes)
        seconds = time.perf_counter() - t0
        if status != "reused":
            self._add_timing(label, seconds, result)
        opt = report["optimal_rate"]
        what = {"trained": f"trained in {clock(seconds)}",
                "resumed": f"resumed from episode {result.resumed_from}, done in "
                           f"{clock(seconds)}",
                "reused": "reused (finished)" + (", evaluated" if evaluated else "")}[status]
        known = f"{opt['count']}/{report['seeds']}" if opt is not None else "unknown"
        self.bar.end(f"sweep: {label} {what}; optimal {known}, "
                     f"greedy success {report['greedy_success_rate']['count']}/"
                     f"{report['seeds']}")
        return RunOutcome(task.name, conf.name, run, status, evaluated, seconds, report)

    def _report(self, label: str, run: Path, cfg: TrainConfig) -> Report | None:
        """The run's report.json, if it is this sweep's evaluation of this run, as
        evaluate wrote it: this run's (its run id), unedited (its digest), computed from
        the policy.npz and curves.npz now in the folder (their fingerprints), with this
        sweep's evaluation episodes. Otherwise None: the run is evaluated again (the same
        figures for an intact run: evaluation is deterministic), and a report that was
        edited or is another run's is named in a note."""
        path = run / "report.json"
        if not path.exists():
            return None
        try:
            report = read_report(path, read_run(run))
            why = report_is_current(report, run)
        except ArtifactError as err:   # (a damaged policy.npz: evaluate says what it is)
            self.note(f"{label}: {err.message}; evaluating the run again")
            return None
        if why is not None:
            # an old report, or the report of this folder before it was moved: evaluated
            # again, as before; anything else is said
            if report.get("version") != 1 and report.get("run") == str(run):
                self.note(f"{label}: {path} is not the evaluation of this run's files: "
                          f"{why}; evaluating the run again")
            return None
        ok = (report.get("evaluation_episodes") == self.sw.eval_episodes
              and report.get("episodes_trained") == cfg.run.episodes
              and report.get("seeds") == cfg.run.seeds)
        return report if ok else None

    # -- timing.json
    def _read_timing(self) -> dict[str, Any]:
        path = self.out / TIMING_JSON
        empty: dict[str, Any] = {"format": TIMING_FORMAT, "version": VERSION, "runs": {}}
        if not path.exists():
            return empty
        try:
            obj = load_json_file(path, "timing file")
        except ArtifactError:
            return empty          # informational only: a damaged one starts again
        if not isinstance(obj, dict) or obj.get("format") != TIMING_FORMAT or \
                not isinstance(obj.get("runs"), dict):
            return empty
        return obj

    def _add_timing(self, label: str, seconds: float, result: Any) -> None:
        t = self.timing["runs"].setdefault(label, {"wall_seconds": 0.0, "train_seconds": 0.0,
                                                   "cpu_seconds": 0.0, "agent_steps": 0,
                                                   "calls": 0})
        t["wall_seconds"] = round(t["wall_seconds"] + seconds, 3)
        if result is not None:
            t["train_seconds"] = round(t["train_seconds"] + result.seconds, 3)
            t["cpu_seconds"] = round(t["cpu_seconds"] + result.cpu_seconds, 3)
            t["agent_steps"] += result.agent_steps
            # the set-up of each call: its seconds added up, where it came from in order
            t["setup_seconds"] = round(t.get("setup_seconds", 0.0) + result.setup_seconds, 3)
            came = t.get("setup_from")
            t["setup_from"] = [*(came if isinstance(came, list) else []), result.setup_from]
        t["calls"] += 1
        t["executor"], t["shards"] = self.executor, self.shards
        write_atomic(self.out / TIMING_JSON, json_bytes(self.timing))

    # -- the summary
    def _write_summary(self) -> dict[str, Path]:
        entries = [Entry(o.task, o.config, o.report, run_settings(read_run(o.run)),
                         training_outcomes(Path(o.run) / "curves.npz"))
                   for o in self.outcomes]
        obj = summary_json(self.sw, entries)
        runs = self.timing.get("runs", {})
        timing = {"runs": {f"{t.name}/{c.name}": runs[f"{t.name}/{c.name}"]
                           for t, c, _, _ in self.plan if f"{t.name}/{c.name}" in runs}}
        files = {"summary_json": self.out / SUMMARY_JSON, "summary_md": self.out / SUMMARY_MD}
        _write_if_changed(files["summary_json"], json_bytes(obj))
        _write_if_changed(files["summary_md"], summary_markdown(obj, timing).encode("utf-8"))
        if (self.out / TIMING_JSON).exists():
            files["timing"] = self.out / TIMING_JSON
        return files


def _write_if_changed(path: Path, data: bytes) -> None:
    """Write ``data`` atomically unless ``path`` holds exactly it (a rerun that changes
    nothing leaves the file, its mtime included, as it was)."""
    try:
        if path.read_bytes() == data:
            return
    except OSError:
        pass
    write_atomic(path, data)

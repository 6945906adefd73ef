"""Training runs: the episode loop, checkpoints, Ctrl-C and resume (docs/learning.md).

``train(config, out_dir)`` trains ``config.run.seeds`` independent runs at once and writes
the run folder (:mod:`tltlc.learn.runs`). The seeds are split into shards
(:mod:`tltlc.learn.shards`): with one worker, one shard runs here round by round; with
several, every shard's chunks run as pure units of work on a process pool, and this driver
keeps the states they return. Either way the result is the same, bit for bit, and so is a
run interrupted (Ctrl-C: a checkpoint, exit code 130) and resumed with any number of
workers.
"""

from __future__ import annotations

import dataclasses
import shutil
import signal
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NoReturn, cast

import numpy as np

from ..artifacts import json_bytes, write_atomic
from ..automata.product import ProductFspa, component_states
from ..errors import ArtifactError, PlanError, TaskError, TltlcError
from ..filenames import path_under, safe_filename
from ..game.rewards import dead_mode, parse_reward
from ..product.plan import (
    SATISFIED_AT_START,
    TRAPPED_AT_START,
    UNSATISFIABLE,
    StartVerdict,
    plan,
    start_verdict,
)
from ..product.togo import togo_kind
from ..resources import ResourceError, memory_budget
from .config import (
    PATH_FIELDS,
    RUN_INPUTS,
    ConfigError,
    TrainConfig,
    before_values,
    load_config,
    portable_config_json,
    resolve,
    run_config,
)
from .curves import SUCCESS_WINDOW, Curves, success_rate
from .diagnostics import (
    METRICS_FILE,
    StallWatch,
    StateInfo,
    metrics_csv,
    state_info,
    success_fall,
)
from .groups import resolve_lambda, resolve_observation, resolve_togo
from .preflight import check_train
from .progress import Display, clock, heartbeat_seconds
from .records import RunMeta
from .runs import (
    Checkpoint,
    Game,
    RunLock,
    as_run_format,
    input_changed,
    load_game,
    read_checkpoint,
    read_run,
    run_id,
    run_metadata,
    write_checkpoint,
    write_run_files,
)
from .setup_cache import SETUP_DIR, Setup, prepare
from .shards import InlineShards, PoolShards, auto_workers, local_executor, split_seeds

FINISHED_KEYS = ("config", "policy", "curves", "checkpoint", "metrics")
FINISHED_FILES = ("config.json", "policy.npz", "curves.npz", "checkpoint.npz", METRICS_FILE)


class TrainingInterrupted(TltlcError):
    """Training stopped by Ctrl-C; ``checkpoint`` holds the state to resume from."""

    exit_code = 130

    def __init__(self, message: str, *, checkpoint: Path | None, episode: int | None,
                 hint: str | None = None):
        super().__init__(message, hint=hint)
        self.checkpoint = checkpoint
        self.episode = episode


@dataclass(frozen=True)
class RunResult:
    out_dir: Path
    config: TrainConfig
    episodes: int                 # completed episodes (per seed)
    seconds: float                # wall time of the episode loop in this call
    cpu_seconds: float            # CPU time of the episode loop (this process and workers)
    agent_steps: int              # agent-steps simulated in this call (active ones)
    episodes_run: int             # episodes run in this call (per seed)
    success_rate: float           # successes over the last 100 episodes, all seeds
    resumed_from: int | None
    files: dict[str, Path] = field(default_factory=dict)
    workers: int = 1              # processes that trained seed ranges side by side
    warnings: tuple[str, ...] = ()  # the stall warning, a stale lock taken over
    already_finished: bool = False  # resumed a finished run: nothing was trained
    completed: tuple[str, ...] = ()  # ... and the files it lacked, written from its checkpoint
    setup_seconds: float = 0.0    # the set-up's wall time in this call (setup_cache.prepare)
    setup_from: str | None = None  # where it came from (Setup.source); None: no set-up

    @property
    def note(self) -> str | None:
        """What a resume of a finished run says."""
        if not self.already_finished:
            return None
        done = (f"wrote its missing {', '.join(self.completed)} from the checkpoint"
                if self.completed else "nothing was changed")
        return (f"{self.out_dir}: the run is already finished ({self.episodes} of "
                f"{self.config.run.episodes} episodes); {done}")

    def summary(self) -> dict:
        return {"run": str(self.out_dir), "algo": self.config.algo,
                "reward": self.config.reward.terms, "seeds": self.config.run.seeds,
                "episodes": self.episodes, "resumed_from": self.resumed_from,
                "workers": self.workers,
                "seconds": round(self.seconds, 3),
                "cpu_seconds": round(self.cpu_seconds, 3),
                "episodes_per_second": round(self.episodes_run / self.seconds, 3)
                if self.seconds > 0 else None,
                "agent_steps_per_second": round(self.agent_steps / self.seconds)
                if self.seconds > 0 else None,
                "success_rate_last_100": round(self.success_rate, 6),
                "setup_seconds": round(self.setup_seconds, 3), "setup_from": self.setup_from,
                "already_finished": self.already_finished,
                "warnings": list(self.warnings),
                "files": {k: str(v) for k, v in self.files.items()}}


def heartbeat_line(e: int, total: int, rate: float, curves: Curves, elapsed: float) -> str:
    """One plain progress line: episodes done, episodes/s, success rate and trap share of
    the last 100 episodes (all seeds), elapsed time and ETA."""
    recent = curves.outcome[max(0, e - SUCCESS_WINDOW):e]
    trap = float((recent == -1).mean()) if recent.size else 0.0
    eta = clock((total - e) / rate) if rate > 0 else "-"
    return (f"train {e}/{total} episodes ({e / max(total, 1):.0%}), {rate:.1f} episodes/s, "
            f"success {success_rate(curves, e):.1%} and trap {trap:.1%} (last "
            f"{SUCCESS_WINDOW}), elapsed {clock(elapsed)}, ETA {eta}")


def _train_columns(p: Any) -> list[Any]:
    return [p.TextColumn("train"), p.BarColumn(), p.MofNCompleteColumn(),
            p.TextColumn("{task.fields[rate]} episodes/s"),
            p.TextColumn("success {task.fields[success]} (last 100)"),
            p.TimeElapsedColumn(), p.TimeRemainingColumn()]


class _Progress(Display):
    """The training's progress (:class:`~tltlc.learn.progress.Display`): a bar on a
    terminal, else a plain line every :func:`heartbeat_seconds` and a last one at the end."""

    def __init__(self, enabled: bool, total: int, start: int):
        super().__init__(enabled, total, start, _train_columns, {"rate": "-", "success": "-"})
        self.total = total

    def update(self, e: int, rate: float, curves: Curves, force: bool = False) -> None:
        self.beat(lambda: heartbeat_line(e, self.total, rate, curves,
                                         time.perf_counter() - self.t0), force)
        self.show(force, completed=e, rate=f"{rate:.1f}",
                  success=f"{success_rate(curves, e):.1%}")


class _Sigint:
    """Ctrl-C sets a flag (checked between episodes) instead of raising in the middle of an
    update. Only in the main thread; elsewhere KeyboardInterrupt behaves as usual."""

    def __init__(self) -> None:
        self.hit = False
        self.old: Any = None
        self.installed = threading.current_thread() is threading.main_thread()

    def __enter__(self) -> _Sigint:
        if self.installed:
            self.old = signal.signal(signal.SIGINT, self._handler)
        return self

    def _handler(self, signum, frame) -> None:
        self.hit = True

    def __exit__(self, *exc) -> None:
        if self.installed:
            signal.signal(signal.SIGINT, self.old)


class _Background:
    """One job at a time in a thread of its own: :meth:`start` runs it, :meth:`wait` waits
    for it and raises what it raised, :meth:`join` waits and forgets its error (for the
    path on which another exception is already on its way)."""

    def __init__(self) -> None:
        self._thread: threading.Thread | None = None
        self._error: BaseException | None = None

    def start(self, job: Callable[[], None]) -> None:
        self.wait()

        def run() -> None:
            try:
                job()
            except BaseException as exc:  # noqa: BLE001 - handed to wait()
                self._error = exc

        self._thread = threading.Thread(target=run, name="tltlc-checkpoint")
        self._thread.start()

    def join(self) -> None:
        if self._thread is not None:
            self._thread.join()
            self._thread = None

    def wait(self) -> None:
        self.join()
        error, self._error = self._error, None
        if error is not None:
            raise error


def _children_cpu() -> float:
    """CPU seconds of this process's ended (and waited-for) children."""
    try:
        import resource
    except ImportError:  # pragma: no cover - not on POSIX
        return 0.0
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def train(config: TrainConfig, out_dir: str | Path, resume: bool = False,
          progress: bool = True, on_episode: Callable[[int], None] | None = None,
          workers: int | None = None, warn: Callable[[str], None] | None = None,
          max_memory: str | int | None = None,
          executors: Callable[[int], list[Any]] | None = None,
          setup_dir: str | Path | None = None) -> RunResult:
    """Train ``config.run.seeds`` runs of ``config.algo`` for ``config.run.episodes``
    episodes.

    ``resume=True`` continues from ``out_dir/checkpoint.npz`` (same configuration, same
    files) to the same result, bit for bit, as an uninterrupted run; resuming a finished
    run changes nothing (the result's ``already_finished`` is True). ``on_episode(e)`` is
    called after each completed round of episodes ``e`` (1-based, all seeds; with worker
    processes, after each chunk). Ctrl-C (or a KeyboardInterrupt raised by
    ``on_episode``) writes a checkpoint and raises :class:`TrainingInterrupted`.

    A task with nothing to learn (unsatisfiable, decided by the world's first state, or
    proved unrealizable by the planner: :func:`refuse_unrealizable`) is refused with
    :class:`~tltlc.errors.TaskError` before anything is written. While it
    writes ``out_dir``, the training holds its lock (:class:`~tltlc.learn.runs.RunLock`): a
    second training into the same folder is refused with the holder's pid.

    ``workers`` processes (default :func:`auto_workers`) train contiguous ranges of the
    seeds side by side; as seeds are independent, the result is the same, bit for bit,
    for any number of workers. ``executors(k)``, if given, returns the
    :class:`concurrent.futures.Executor` of each of the ``k`` seed ranges (``workers``
    ranges, one or more; default: one local worker process each,
    :func:`~tltlc.learn.shards.local_executor`), e.g. a distributed one: the ranges then
    always run through :func:`~tltlc.learn.shards.run_unit`, even a single one.

    The stall warning (:class:`~tltlc.learn.diagnostics.StallWatch`: no success after a
    tenth of the episodes and a rising trap share) goes to ``warn`` if given, else above
    the progress bar if one is shown; it is in the result's ``warnings`` either way, and so
    is the note that a stale lock was taken over. ``metrics.csv`` is written with every
    checkpoint and at the end; at the end ``policy.npz`` is written first.

    ``progress`` shows a bar on stderr when it is a terminal; otherwise a plain line (episodes,
    episodes/s, success and trap share of the last 100, ETA) every
    :func:`heartbeat_seconds` (``TLTLC_HEARTBEAT_SECONDS``, default 10) and at the end.

    The set-up (the world searches: :mod:`~tltlc.learn.setup_cache`) runs after the memory
    preflight and the checks of the run folder, before anything but the lock is written;
    a long one is cached in ``setup_dir`` (default ``out_dir/setup``; a sweep passes its
    own, shared by its runs) and says so on stderr with ``progress``. Ctrl-C during it
    raises :class:`TrainingInterrupted` (no checkpoint), and a run folder this call created
    is removed again, as on any error before its ``config.json`` is written."""
    cfg = resolve(config)
    if not cfg.algorithm.trainable:   # (before any file: its build says why)
        cfg.algorithm.build(cfg, np.zeros(0, dtype=np.int64), 0, 0, np.zeros(0, bool), 0)
    if progress:
        heartbeat_seconds()        # a bad TLTLC_HEARTBEAT_SECONDS: refused before any write
    out = Path(out_dir)
    game = load_game(cfg)
    cfg = resolve_observation(cfg, game.world)   # (auto: the clock where its tables fit)
    asked_togo = cfg.reward.togo
    cfg = resolve_togo(cfg, game)                # (auto: exact where its table fits)
    cfg = resolve_lambda(cfg)                    # (unset: 0, or BOUND_LAMBDA with the bound)
    refuse_decided(game, cfg)
    # before any array: refuse settings whose memory exceeds the limit (docs/learning.md)
    check_train(cfg, game.world, game.fspa.num_states, len(game.fspa.predicates), max_memory,
                bound_states=component_states(game.fspa))
    meta = run_metadata(cfg, game)
    meta["config"] = portable_config_json(cfg, out)   # paths relative to the run folder
    given: list[str] = []

    def say(line: str | None) -> None:   # a note kept in the result, and shown
        if line is None:
            return
        given.append(line)
        if warn is not None:
            warn(line)
        elif progress:
            sys.stderr.write(line + "\n")

    if not resume:   # (a run trained before: it was checked then, or trains on regardless)
        say(refuse_unrealizable(game, cfg, max_memory))
    say(togo_note(game, cfg, asked_togo))
    # a run folder this call creates and that ends with no run (no config.json: the call
    # ended during or before its set-up) is removed: its set-up cache under the lock, the
    # folder once the lock is gone, if nothing else is in it
    existed, unstarted = out.exists(), False
    try:
        with RunLock(out) as lock:
            if lock.took_over is not None:
                given.append(f"{out}: took over the lock of pid {lock.took_over}, which no "
                             "longer runs (a training that ended without releasing it)")
                if warn is not None:
                    warn(given[-1])
                elif progress:
                    sys.stderr.write(given[-1] + "\n")
            try:
                return _train(cfg, out, game, meta, resume, progress, on_episode, workers,
                              warn, given, executors,
                              Path(setup_dir) if setup_dir is not None else out / SETUP_DIR,
                              sweep_cache=setup_dir is not None)
            except BaseException:
                unstarted = not existed and not (out / "config.json").exists()
                if unstarted:
                    shutil.rmtree(out / SETUP_DIR, ignore_errors=True)
                raise
    finally:
        if unstarted:
            try:
                out.rmdir()
            except OSError:   # something else is in it: left alone
                pass


def togo_note(game: Game, cfg: TrainConfig, asked: str) -> str | None:
    """The line that says a ``togo`` reward uses the time-to-go bound (None: no ``togo``, or
    the exact table); ``asked``: the setting as given (``auto`` or ``bound``)."""
    if "togo" not in parse_reward(cfg.reward.terms):
        return None
    if togo_kind(game.world, game.fspa, cfg.reward.togo) != "bound":
        return None
    why = ("chosen" if asked == "bound" else
           "the exact table would not fit" + (" (the automaton is decomposed)"
                                              if isinstance(game.fspa, ProductFspa) else ""))
    dead = dead_mode(cfg.reward.togo_dead, "bound", cfg.algorithm.togo_dead)
    return (f"note: time-to-go: the bound (no joint search; {why}), potential per "
            f"{'agent' if cfg.reward.togo_share == 'agent' else 'team'}, dead value "
            f"{dead} (docs/rewards.md)")


def _set_up(game: Game, cfg: TrainConfig, folder: Path, progress: bool, resume: bool,
            pool: bool, shared: bool = False) -> Setup:
    """:func:`~tltlc.learn.setup_cache.prepare` (``shared``: ``folder`` is a sweep's, whose
    runs share every set-up, however small); Ctrl-C during it is
    :class:`TrainingInterrupted` with nothing written."""
    try:
        return prepare(game, cfg, folder, progress=progress, pool=pool, always=shared)
    except KeyboardInterrupt:
        what = "the run folder is as it was" if resume else "nothing was written"
        raise TrainingInterrupted(f"interrupted during set-up; {what}", checkpoint=None,
                                  episode=None) from None


def _train(cfg: TrainConfig, out: Path, game: Game, meta: RunMeta, resume: bool,
           progress: bool, on_episode: Callable[[int], None] | None, workers: int | None,
           warn: Callable[[str], None] | None, given: list[str],
           executors: Callable[[int], list[Any]] | None = None,
           setup_dir: Path | None = None, sweep_cache: bool = False) -> RunResult:
    """:func:`train` with the run folder's lock held."""
    E = cfg.run.episodes
    curves = Curves.empty(E, cfg.run.seeds, game.world.horizon, game.fspa.num_states)
    ck_path = out / "checkpoint.npz"
    W = auto_workers(cfg.run.seeds) if workers is None else max(1, int(workers))
    ranges = split_seeds(cfg.run.seeds, W)
    pool = executors is not None or len(ranges) > 1   # the environments are the workers'
    done: list[Setup] = []

    def set_up(start: int) -> None:   # the run folder checked, nothing written yet
        if not (resume and start == E and (out / "policy.npz").exists()):   # (finished)
            done.append(_set_up(game, cfg, setup_dir or out / SETUP_DIR, progress, resume,
                                pool, sweep_cache))

    start, params, rng_states, meta = _starting_state(out, meta, ck_path, resume, curves,
                                                      set_up)
    if not done:
        return _finished(cfg, out, game, meta, curves, given)
    setup = done[0]
    game = setup.apply(game)
    # the workers read the cache file where they can (an absolute path: their own folder)
    shared = str(setup.path.absolute()) if setup.path is not None else None
    if resume:   # --spec/--world elsewhere (checked by hash): config.json records them
        _record_paths(out, meta)
    engine: InlineShards | PoolShards
    if executors is not None:
        engine = PoolShards(cfg, ranges, start, params, rng_states, executors(len(ranges)),
                            game=game, setup_file=shared)
    elif len(ranges) == 1:
        engine = InlineShards(cfg, start, params, rng_states, game)
    else:
        # the pool's processes are forked here, before the progress bar starts its thread
        engine = PoolShards(cfg, ranges, start, params, rng_states,
                            [local_executor() for _ in ranges], game=game, setup_file=shared)
    training = _Training(cfg, out, game, meta, curves, engine, start, progress, warn, given)
    result = training.run(on_episode)
    return dataclasses.replace(result, resumed_from=start if resume else None,
                               workers=len(ranges), setup_seconds=setup.seconds,
                               setup_from=setup.source)


class _Training:
    """One training, the run folder's lock held: the engine that runs the seed ranges
    (their learners: this loop knows no learner), the curves, the checkpoint writer, the
    progress and the stall watch. :meth:`run` runs episodes ``start ..`` to the end."""

    def __init__(self, cfg: TrainConfig, out: Path, game: Game, meta: RunMeta, curves: Curves,
                 engine: InlineShards | PoolShards, start: int, progress: bool,
                 warn: Callable[[str], None] | None, given: list[str]):
        self.cfg, self.out, self.game, self.meta, self.curves = cfg, out, game, meta, curves
        self.engine, self.start, self.warn, self.given = engine, start, warn, given
        self.E = cfg.run.episodes
        self.ck_path = out / "checkpoint.npz"
        self.info: StateInfo | None = None   # J and Jw of the states, computed when needed
        self.writes = _Background()
        self.bar = _Progress(progress, self.E, start)
        self.watch = StallWatch(self.E, cfg.run.seeds, cfg)

    def end_energy(self) -> tuple[np.ndarray, str]:
        if self.info is None:
            self.info = state_info(self.game)
        return self.info.end_energy()

    def write_metrics(self, e: int) -> None:
        table, name = self.end_energy()
        write_atomic(self.out / METRICS_FILE, metrics_csv(
            self.curves.arrays(e), table, name, self.cfg.algorithm.loss_per_update))

    def checkpoint(self, e: int, background: bool = False) -> None:
        """The checkpoint (and metrics.csv) of episode ``e``. The state is taken now; with
        ``background`` the files are written in a thread while training goes on (one write
        at a time; the next checkpoint, Ctrl-C and the end wait for it)."""
        state = self.engine.snapshot(e)
        rows = self.curves.arrays(e)   # views of rows < e, which later chunks do not touch

        def write() -> None:
            p, st = state()
            write_checkpoint(self.ck_path, self.meta, e, p, st, rows)
            self.write_metrics(e)

        self.writes.wait()
        if background:
            self.writes.start(write)
        else:
            write()

    def emit(self, msg: str) -> None:
        """A warning: to ``warn``, else above the progress bar; kept in the result."""
        self.given.append(msg)
        if self.warn is not None:
            self.warn(msg)
        elif self.bar.enabled:
            self.bar.print(msg)

    def run(self, on_episode: Callable[[int], None] | None) -> RunResult:
        engine, curves, E, start = self.engine, self.curves, self.E, self.start
        every = self.cfg.run.checkpoint_every
        e = start
        steps = 0
        t0, c0, k0 = time.perf_counter(), time.process_time(), _children_cpu()
        try:
            with _Sigint() as sigint:
                while e < E:
                    end = _chunk_end(e, E, engine.chunk, engine.rounds, every)
                    steps += engine.run(e, end - e, curves)
                    before, e = e, end
                    if on_episode is not None:
                        on_episode(e)
                    if every and e // every > before // every and e < E:
                        self.checkpoint(e, background=True)
                    msg = self.watch.check(curves, e)
                    if msg is not None:
                        self.emit(msg)
                    self.bar.update(e, (e - start) / max(time.perf_counter() - t0, 1e-9),
                                    curves)
                    if sigint.hit:
                        raise KeyboardInterrupt
                self.bar.update(e, (e - start) / max(time.perf_counter() - t0, 1e-9), curves,
                                force=True)
                self.writes.wait()   # the last checkpoint's writing counts as training time
                fell = success_fall(curves.arrays(e))   # the sampling policy degraded
                if fell is not None:
                    self.emit(fell)
            seconds, cpu = time.perf_counter() - t0, time.process_time() - c0
            # the state before the policy: PPO's policy() lets the final parameters compete
            # in its greedy selection, which the checkpoint must not include (bit-identical
            # resumes)
            last_params, last_rng = engine.state(e)
            final = engine.policy()
        except KeyboardInterrupt:
            self.bar.close()
            self.writes.wait()   # the checkpoint being written, if any, is complete first
            _interrupted(engine.dirty, e, E, self.ck_path, self.checkpoint)
        finally:
            self.bar.close()
            self.writes.join()   # (its error, if any, is raised by wait above, or yields)
            engine.close()
        if isinstance(engine, PoolShards):
            cpu += _children_cpu() - k0   # the workers' CPU time (they have ended)
        out, meta = self.out, self.meta
        # the trained policy first, before anything that could still fail (the world search
        # behind the energy table, a full disk): a run whose policy.npz exists is never lost.
        # Ctrl-C here waits for these few writes (the run is trained).
        with _Sigint():
            files = write_run_files(out, meta, final)
            write_checkpoint(self.ck_path, meta, e, last_params, last_rng, curves.arrays(e))
            table, name = self.end_energy()
            files.update(write_run_files(out, meta, None, curves.arrays(e),
                                         _end_energy_arrays(table, name)))
            self.write_metrics(e)
        files["checkpoint"] = self.ck_path
        files["metrics"] = out / METRICS_FILE
        return RunResult(out, self.cfg, e, seconds, cpu, steps, e - start,
                         success_rate(curves, e), None, files, 1, tuple(self.given))


def _end_energy_arrays(table: Any, name: str) -> dict[str, np.ndarray]:
    """curves.npz's end-energy members: the table where it is an array (a decomposed
    automaton's with more codes than an array holds is computed again by its readers)."""
    if not isinstance(table, np.ndarray):
        return {}
    return {"end_energy": table, "end_energy_name": np.array(name)}


def _finished(cfg: TrainConfig, out: Path, game: Game, meta: RunMeta, curves: Curves,
              given: list[str]) -> RunResult:
    """Resuming a finished run (its checkpoint at the last episode, its policy.npz written):
    nothing is trained and nothing rewritten; only files that a training stopped after its
    policy.npz did not write (curves.npz, metrics.csv) are written, from the checkpoint."""
    E = cfg.run.episodes
    missing = tuple(f for f in ("curves.npz", METRICS_FILE) if not (out / f).exists())
    if missing:
        table, name = state_info(game).end_energy()
        if "curves.npz" in missing:
            write_run_files(out, meta, None, curves.arrays(E), _end_energy_arrays(table, name))
        if METRICS_FILE in missing:
            write_atomic(out / METRICS_FILE,
                         metrics_csv(curves.arrays(E), table, name,
                                     cfg.algorithm.loss_per_update))
    files = {k: out / f for k, f in zip(FINISHED_KEYS, FINISHED_FILES, strict=True)}
    return RunResult(out, cfg, E, 0.0, 0.0, 0, 0, success_rate(curves, E), E, files, 0,
                     tuple(given), already_finished=True, completed=missing)


def product_start_verdict(game: Game) -> StartVerdict | None:
    """:func:`~tltlc.product.plan.start_verdict` of a decomposed automaton: unsatisfiable
    where some component accepts nothing (or the components provably share no length:
    :func:`~tltlc.automata.decomposed.product_satisfiable`), trapped or satisfied in
    ``q_0 = δ(q_init, x_0)``."""
    from ..automata.decomposed import product_satisfiable

    fspa = game.fspa
    assert isinstance(fspa, ProductFspa)
    if product_satisfiable(fspa) is False:
        return StartVerdict("unsatisfiable", UNSATISFIABLE)
    w = game.world
    q0 = np.array([fspa.start_code(game.predicates, np.array([a.start for a in w.agents]),
                                   len(w.requests))])
    if fspa.trap_of(q0)[0]:
        return StartVerdict("trap", TRAPPED_AT_START)
    if fspa.final_of(q0)[0]:
        return StartVerdict("satisfied", SATISFIED_AT_START)
    return None


def refuse_decided(game: Game, cfg: TrainConfig) -> None:
    """Raise :class:`~tltlc.errors.TaskError` for a task decided before any step
    (:func:`tltlc.product.plan.start_verdict`): there is nothing to learn."""
    try:
        verdict = (product_start_verdict(game) if isinstance(game.fspa, ProductFspa) else
                   start_verdict(game.world, game.fspa, predicates=game.predicates))
    except PlanError:   # pragma: no cover - a world the first-state check cannot evaluate
        return
    if verdict is None:
        return
    world = f"world {game.world.name!r}"
    check = f"`tltlc check {cfg.inputs.spec} --world {cfg.inputs.world}` says more"
    if verdict.kind == "unsatisfiable":
        what = "the task is unsatisfiable (no trace reaches a final state of its automaton)"
        hint = f"fix the spec; {check}"
    elif verdict.kind == "trap":
        what = (f"the task is unrealizable in {world}: its first state x_0 already drives "
                "the automaton into the trap, so every episode fails before a step")
        hint = f"fix the spec or the agents' starts; {check}"
    else:
        what = (f"the task is already satisfied in {world}: its first state x_0 drives the "
                "automaton into a final state, so every episode succeeds before a step")
        hint = f"fix the spec or the agents' starts; {check}"
    raise TaskError(f"{cfg.inputs.spec}: nothing to train: {what}", hint=hint)


# the states the planner may visit to decide, before a training, whether its task is
# realizable: about a second of search (docs/learning.md, "Tasks with nothing to learn")
PLAN_CHECK_STATES = 200_000


def refuse_unrealizable(game: Game, cfg: TrainConfig, max_memory: str | int | None = None
                        ) -> str | None:
    """Refuse (:class:`~tltlc.errors.TaskError`, with the planner's reason) a task that the
    planner (:func:`tltlc.product.plan.plan`, within ``max_memory`` and
    :data:`PLAN_CHECK_STATES`) proves unrealizable in its world: no team plan reaches a
    final state within the horizon, so every episode fails. The message also names the
    smallest set of the spec's conjuncts that is already unrealizable
    (:func:`tltlc.analysis.core.unrealizable_core`, each of its planner calls within
    :data:`PLAN_CHECK_STATES`). Where the planner's search does not decide, the line that
    says so (training goes on: the learner may still find a plan the bounded search did
    not)."""
    # (here: only a task proved unrealizable loads the core search and tltlc check's helpers)
    from ..analysis.core import unrealizable_core

    world = f"world {game.world.name!r}"
    if isinstance(game.fspa, ProductFspa):   # the planner searches one automaton
        return (f"note: {cfg.inputs.spec}: whether the task is realizable in {world} is not "
                f"known (the planner searches one automaton; this one is decomposed into "
                f"{len(game.fspa.components)} components); training anyway")
    try:
        with memory_budget(max_memory):
            best = plan(game.world, game.fspa, predicates=game.predicates,
                        max_states=PLAN_CHECK_STATES)
    except (PlanError, ResourceError) as exc:
        return (f"note: {cfg.inputs.spec}: whether the task is realizable in {world} is not "
                f"known ({exc.message}); training anyway")
    if best.realizable:
        return None
    try:
        with memory_budget(max_memory):
            core = unrealizable_core(game.task, whole=best, max_states=PLAN_CHECK_STATES)
    except (PlanError, ResourceError):
        core = None   # (its own searches: the refusal stands on the task's)
    raise TaskError(f"{cfg.inputs.spec}: nothing to train: the task is unrealizable in "
                    f"{world}: {best.reason}"
                    + (f"; {core.line()}" if core is not None and core.adds else ""),
                    hint=f"`tltlc plan {cfg.inputs.spec} --world {cfg.inputs.world}` says "
                    "more; fix the spec, the world or its horizon")


def _starting_state(out: Path, meta: RunMeta, ck_path: Path, resume: bool, curves: Curves,
                    ready: Callable[[int], None] = lambda start: None
                    ) -> tuple[int, dict | None, list[dict] | None, RunMeta]:
    """(first episode, learner state, generator states, the run's metadata as its files
    record it): the checkpoint's when resuming (its curves copied into ``curves``; a run
    of run format 1 goes on in its format), else a fresh start (``config.json`` written).
    ``ready(first episode)`` is called once the folder is checked, before anything is
    written (the set-up)."""
    if resume:
        ck, version, meta, longer = _resume_state(out, meta, ck_path)
        ready(ck.episode)
        for k, v in ck.curves.items():
            getattr(curves, k)[:ck.episode] = v
        meta = as_run_format(meta, version)
        if longer:
            # trained on: the run becomes the run of the new length (its id with it). The
            # checkpoint first, then config.json, each atomic: the state is never lost
            write_checkpoint(ck_path, meta, ck.episode, ck.params, ck.rng_states,
                             ck.curves)
            write_atomic(out / "config.json", json_bytes(meta))
        return ck.episode, ck.params, ck.rng_states, meta
    if ck_path.exists() or (out / "policy.npz").exists():
        raise ArtifactError(f"{out}: already holds a training run",
                            hint="resume it, or choose another output folder")
    ready(0)
    write_atomic(out / "config.json", json_bytes(meta))  # (over an aborted start's)
    return 0, None, None, meta


def _chunk_end(e: int, E: int, chunk: int, rounds: int, every: int) -> int:
    """Where the chunk that starts at ``e`` ends: ``chunk`` episodes on, or sooner at the
    round boundary of the next checkpoint, or at ``E``."""
    end = min(E, e + chunk)
    if every:
        nxt = (e // every + 1) * every
        end = min(end, e + rounds * -(-(nxt - e) // rounds))
    return end


def _interrupted(dirty: bool, e: int, E: int, ck_path: Path,
                 checkpoint: Callable[[int], None]) -> NoReturn:
    """After Ctrl-C at episode ``e``: write the checkpoint (or, inside a round that changed
    the parameters, keep the last one) and raise :class:`TrainingInterrupted`."""
    if dirty:
        kept = read_checkpoint(ck_path).episode if ck_path.exists() else None
        raise TrainingInterrupted(
            f"interrupted in the middle of episode {e + 1}; "
            + (f"the checkpoint of episode {kept} is kept" if kept is not None
               else "no checkpoint was written yet"),
            checkpoint=ck_path if kept is not None else None, episode=kept,
            hint="resume with the same configuration and --resume") from None
    checkpoint(e)
    raise TrainingInterrupted(
        f"interrupted after episode {e} of {E}; checkpoint written to {ck_path}",
        checkpoint=ck_path, episode=e,
        hint="resume with the same configuration and --resume") from None


def _resume_state(out: Path, meta: RunMeta, ck_path: Path
                  ) -> tuple[Checkpoint, int, RunMeta, bool]:
    """The checkpoint to resume from, the run format of the run, this training's metadata
    as the run's files record it (:func:`_recorded`), and whether it trains the run on
    (more episodes than the run was trained for), checked: the same
    configuration and inputs as ``meta`` (this training's), in config.json and in the
    checkpoint (which :func:`~tltlc.learn.runs.read_checkpoint` ties to config.json)."""
    stored = read_run(out)
    if not ck_path.exists():
        raise ArtifactError(f"{ck_path}: no checkpoint to resume from",
                            hint="start a new run without --resume")
    ck = read_checkpoint(ck_path)
    # the paths may differ (a moved run folder, --spec/--world elsewhere, an older run's
    # absolute paths): the inputs' hashes below say whether the files are the same
    # a run trains on (more episodes than it was trained for): the same run, longer (the
    # schedules are absolute in episodes, so a run of E episodes is the prefix of one of N)
    trained = stored["config"].get("episodes")
    longer = isinstance(trained, int) and meta["config"]["episodes"] > trained
    if isinstance(trained, int) and meta["config"]["episodes"] < trained:
        raise ArtifactError(f"{out}: the run was trained for {trained} episodes; it cannot "
                            f"be shortened to {meta['config']['episodes']}",
                            hint=f"resume with --episodes {trained} or more, or train a new "
                            "run")
    mine = _settings(meta["config"])
    if longer:
        mine["episodes"] = trained
    if _settings(stored["config"]) != mine or _settings(ck.config) != mine:
        theirs = _settings(stored["config"])
        diff = sorted(k for k in mine if theirs.get(k) != mine[k])
        raise ArtifactError(f"{out}: the run was trained with another configuration"
                            + (f" ({', '.join(diff)} differ)" if diff else ""),
                            hint="resume with the configuration in its config.json")
    changed = [what for what, sha in meta["sha256"].items()
               if stored["sha256"].get(what) != sha]
    if changed:
        err = input_changed(out, changed, stored, None, "started")
        raise ArtifactError(err.message, hint="resume with the files the run was started "
                            "with" if changed[0] != "fspa" else err.hint)
    meta = _recorded(meta, stored)
    same = meta
    if longer:   # the run as it was, but for its episodes: its own id
        same = cast(RunMeta, {**meta, "config": {**meta["config"], "episodes": trained}})
        if "run_id" in meta:
            same["run_id"] = run_id(same)
    if stored["version"] >= 2 and stored["run_id"] != same["run_id"]:
        raise ArtifactError(f"{out}: the run was trained with another configuration (its "
                            "run_id differs from this training's)",
                            hint="resume with the configuration in its config.json")
    if ck.episode > meta["config"]["episodes"]:
        raise ArtifactError(f"{ck_path}: checkpoint at episode {ck.episode}, beyond the "
                            f"configured {meta['config']['episodes']}")
    return ck, int(stored["version"]), meta, longer


def _recorded(meta: RunMeta, stored: RunMeta) -> RunMeta:
    """``meta`` (this training's) as the run ``stored`` (its config.json) records it: a run
    written before a setting existed lacks it (it was trained with the setting's
    ``before`` value, which :func:`_resume_state` compared), and keeps its settings and so
    its run id."""
    extra = [k for k in meta["config"] if k not in stored["config"]]
    # what config.json's game says since (the time-to-go's kind): a run without it had
    # the exact one, which the settings' ``before`` values already compared
    extra_game = [k for k in meta["game"] if k not in stored.get("game", {})]
    if not extra and not extra_game:
        return meta
    out = cast(RunMeta, dict(meta))
    out["config"] = {k: v for k, v in meta["config"].items() if k not in extra}
    out["game"] = {k: v for k, v in meta["game"].items()  # type: ignore[typeddict-item]
                   if k not in extra_game}
    if "run_id" in meta:
        out["run_id"] = run_id(out)
    return out


def _record_paths(out: Path, meta: RunMeta) -> None:
    """Rewrite only the input paths of ``out/config.json`` to those of this resume (its
    hashes are the same: :func:`_resume_state` checked them), so that a later ``evaluate``
    without --spec/--world finds the inputs where they are now."""
    stored = read_run(out)
    paths = {k: meta["config"].get(k) for k in PATH_FIELDS}
    if all(stored["config"].get(k) == v for k, v in paths.items()):
        return
    stored["config"].update(paths)
    write_atomic(out / "config.json", json_bytes(stored))


def _settings(conf: dict) -> dict:
    """A stored configuration as resuming compares it: the input paths only as given or
    not (their files are compared by hash), and the settings an older run did not record
    with the values it was trained with (:func:`~tltlc.learn.config.before_values`)."""
    full = {**{k: v for k, v in before_values().items() if k not in conf}, **conf}
    return {k: (v is not None if k in PATH_FIELDS else v) for k, v in full.items()}


# ------------------------------------------------------------------------- for the CLI


def default_run_dir(cfg: TrainConfig) -> Path:
    """``runs/<world file stem>-<algo>-<reward>``, made safe (:mod:`tltlc.filenames`)."""
    world = Path(cfg.inputs.world).stem if cfg.inputs.world else "world"
    name = safe_filename(f"{world}-{cfg.algo}-{cfg.reward.terms.replace('+', '_')}",
                         what="the run's default folder name",
                         hint="pass the run folder with --out DIR")
    return path_under("runs", name)


def train_main(config_path: str | None = None, out: str | None = None, *,
               resume: bool = False, progress: bool = True, workers: int | None = None,
               warn: Callable[[str], None] | None = None, max_memory: str | None = None,
               **flags: Any) -> RunResult:
    """``tltlc train``: ``config_path`` (YAML, optional) < ``flags`` (``None`` = not given).

    With ``resume`` and no configuration at all, the run's own ``config.json`` is used.
    Raises :class:`~tltlc.learn.config.ConfigError`, :class:`~tltlc.errors.ArtifactError`,
    :class:`TrainingInterrupted` (exit code 130), or the spec/world errors."""
    given = {k: v for k, v in flags.items() if v is not None}
    for key in ("spec", "world"):
        if given.get(key) == "-":
            raise ConfigError(f"train reads its {key} from a file, not from stdin (-)",
                              key=key, hint=f"save it to a file and pass --{key} FILE (the "
                              "run folder records the path and hash of every input)")
    if resume and out is not None and config_path is None and \
            set(given) <= {*RUN_INPUTS, "episodes"}:
        episodes = given.pop("episodes", None)
        cfg = run_config(out, read_run(Path(out)), **given)
        if episodes is not None:   # train on: the same run, longer (docs/learning.md)
            cfg = resolve(cfg.replace(episodes=episodes))
    else:
        cfg = load_config(config_path, given, flags=True)
    run_dir = Path(out) if out is not None else default_run_dir(cfg)
    return train(cfg, run_dir, resume=resume, progress=progress, workers=workers, warn=warn,
                 max_memory=max_memory)

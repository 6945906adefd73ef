"""Seed ranges trained side by side: the shard, the pure unit of work, and executors.

Seeds are independent (each has its own generator and its own rows of every parameter
array), so a run's seeds split into contiguous ranges, *shards*, that train apart and give,
merged, the same bytes as one batch of all seeds.

- :class:`Shard` is one range's learner, environment and random streams, live in a process.
- :func:`run_unit` is the unit of work: ``(run settings, seed range, state, episodes) ->
  (state, curve rows, agent-steps)``. It is a pure function of its arguments (the state is
  the learner's :meth:`~tltlc.learn.learner.Learner.checkpoint_arrays` and the generators'
  exact states), so any process, on any machine, can run any chunk of any shard. It never
  touches the run folder. A per-process cache keeps the compiled task and environment
  between calls; that cache never changes a result. The settings may name the run's set-up
  cache file (:data:`~tltlc.learn.setup_cache.SETUP_KEY`): a worker that can read it takes
  the world searches' results from it instead of searching again (one that cannot, e.g. on
  another machine, searches: the same numbers either way).
- Engines drive the shards for :func:`tltlc.learn.train.train`. :class:`InlineShards` runs
  one shard in this process, round by round. :class:`PoolShards` submits every shard's next
  chunk to a :class:`concurrent.futures.Executor` (by default a process pool,
  :func:`local_executor`) and keeps the states that come back. The driver persists those
  states as the checkpoint and merges the shards at the end. A lost worker is reported as
  an error, never waited for.
  A distributed executor (Ray: :mod:`tltlc.learn.ray_executor`) plugs in as another
  ``Executor`` that runs :func:`run_unit`.

An executor is *stateful* by default: every chunk of its shard runs in the same process, so
that process keeps the live shard and only a token travels. An executor that may run each
call anywhere (a Ray task lands on any worker of any node) declares ``stateless = True``
(:func:`is_stateless`): :class:`PoolShards` then sends and receives full states (the arrays)
with every chunk and never relies on a worker's cache, so a chunk that is retried elsewhere
starts from exactly the state it was given. As the arrays then travel with every chunk, such
an executor may also ask for longer chunks with ``chunk_episodes = N`` (:func:`chunk_of`):
the split into chunks never changes a result.
"""

from __future__ import annotations

import ctypes
import dataclasses
import functools
import json
import multiprocessing as mp
import os
import shutil
import signal
import sys
import tempfile
import uuid
from collections.abc import Callable
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..allocator import keep_freed_memory
from ..errors import ArtifactError, TltlcError
from .config import TrainConfig
from .curves import ENTROPY_EVERY, Curves
from .inputs import resolved, with_inputs
from .learner import episodes_per_round, make_learner
from .packing import slice_state
from .rng import UniformStream, generator, seed_sequences
from .runs import Game, close_inherited_locks, load_game
from .setup_cache import SETUP_KEY, apply_file

WORKER_MIN_SEEDS = 100     # auto: one worker process per this many seeds, at most the CPUs
WORKER_CHUNK = 50          # episodes of a unit of work (a multiple of the learner's round)


def auto_workers(seeds: int) -> int:
    """The default number of worker processes for ``seeds`` seeds on this machine."""
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else \
        (os.cpu_count() or 1)
    return max(1, min(cpus, seeds // WORKER_MIN_SEEDS))


def split_seeds(S: int, workers: int) -> list[tuple[int, int]]:
    """Contiguous seed ranges ``[lo, hi)`` of nearly equal size."""
    w = max(1, min(workers, S))
    edges = [S * k // w for k in range(w + 1)]
    return [(edges[k], edges[k + 1]) for k in range(w)]


def merge_params(parts: list[dict[str, np.ndarray]], shared: tuple[str, ...]
                 ) -> dict[str, np.ndarray]:
    """The arrays of consecutive shards as one run's (``shared`` keys from the first)."""
    return {k: (parts[0][k] if k in shared else np.concatenate([p[k] for p in parts]))
            for k in parts[0]}


def slice_params(params: dict[str, np.ndarray], lo: int, hi: int, shared: tuple[str, ...]
                 ) -> dict[str, np.ndarray]:
    """The arrays of seeds ``lo .. hi - 1`` of a run's (``shared`` ones whole)."""
    return slice_state(params, lo, hi, shared)


def shard_config(cfg: TrainConfig, lo: int, hi: int) -> TrainConfig:
    """The configuration of the run's seeds ``lo .. hi - 1`` (indices into its seed list)."""
    run = dataclasses.replace(cfg.run, seed=cfg.run.seed + lo, seeds=hi - lo)
    return dataclasses.replace(cfg, run=run)


_STATE_HINT = "the file is damaged or from other settings; remove it to train from the start"


class Shard:
    """The learner, environment and random streams of the seeds of ``cfg`` (a contiguous
    range of a run's seeds): runs episodes and reports their outcomes."""

    def __init__(self, cfg: TrainConfig, start: int, params: dict | None = None,
                 rng_states: list[dict] | None = None, game: Game | None = None,
                 env: Any = None):
        keep_freed_memory()   # the loops' temporaries stay in the heap (tltlc/allocator.py)
        game = game if game is not None else load_game(cfg)
        self.game, self.cfg = game, cfg
        self.env = env if env is not None else game.env(cfg)
        w = game.world
        self.learner = make_learner(cfg, game.num_actions, self.env.num_observations, w.horizon,
                                    game.final, period=self.env.observation_period)
        self.S, self.n, self.H = cfg.run.seeds, self.env.n, self.env.horizon
        gens = [generator(seed_sequences(s)[0]) for s in cfg.seed_list]
        if params is not None:
            try:    # a checkpoint's learner state that does not fit these settings
                self.learner.load(params)
            except KeyError as exc:
                raise ArtifactError(f"checkpoint.npz: the learner's {exc.args[0]} is missing",
                                    hint=_STATE_HINT) from None
            except ValueError as exc:
                raise ArtifactError("checkpoint.npz: the learner's state does not fit these "
                                    f"settings ({exc})", hint=_STATE_HINT) from None
        self.learner.attach(self.env)   # PPO's final greedy selection, even with no rollout left
        if rng_states is not None:
            for g, st in zip(gens, rng_states, strict=True):
                g.bit_generator.state = st  # type: ignore[assignment]
        # a stochastic world draws one more uniform per agent and step: its slips and
        # failures (the last channel), from each seed's own stream like the learner's
        self.noisy = bool(getattr(self.env, "dyn", None) is not None and self.env.dyn.stochastic)
        self.stream = UniformStream(gens, self.H, self.learner.uniforms_per_step + self.noisy,
                                    self.n, start)
        self.rounds = episodes_per_round(cfg)
        self.dirty = False

    def uniforms(self, e: int) -> np.ndarray:
        """The uniforms of episodes e .. e + rounds - 1, columns (seed, copy, agent)."""
        return self.stream.episodes(e, self.rounds)

    def run(self, e: int, k: int, curves: Curves) -> int:
        """Episodes ``e .. e + k - 1`` (``k`` a multiple of ``rounds``), recorded into
        ``curves`` (rows ``e ..``); returns the agent-steps played."""
        steps = 0
        for r in range(e, e + k, self.rounds):
            u = self.uniforms(r)
            if self.noisy:
                self.env.noise = u[:, -1]
            self.dirty = self.learner.online  # online learners change parameters while acting
            T = self.learner.rollout(self.env, u)
            self.dirty = True                 # until the round is recorded: half-new state
            self.learner.update(T)
            entropy = (r // self.rounds) % ENTROPY_EVERY == 0
            curves.record(r, self.env, self.game.final, self.game.trap, self.rounds,
                          self.learner.episode_stats(self.env, T, entropy))
            steps += int(self.env.t.sum()) * self.n
            self.dirty = False
        return steps

    def state(self, e: int) -> tuple[dict[str, np.ndarray], list[dict]]:
        """(learner state, generator states) at the round boundary ``e``."""
        return self.learner.checkpoint_arrays(), self.stream.states_at(e)

    def policy(self) -> dict[str, np.ndarray]:
        return self.learner.arrays()


# ------------------------------------------------------------------- the unit of work


@dataclass(frozen=True)
class ShardState:
    """Where one shard stands: episodes done, learner state and generator states (both
    None with no token: a fresh start). ``token`` names the live shard a worker process
    keeps after a chunk; a state with a token and no arrays stands for that live state."""

    episode: int
    params: dict[str, np.ndarray] | None = None
    rng_states: list[dict] | None = None
    token: str | None = None

    @property
    def full(self) -> bool:
        return self.token is None or self.params is not None


@dataclass(frozen=True)
class UnitResult:
    state: ShardState
    curves: dict[str, np.ndarray]   # rows state.episode - k .. state.episode - 1
    steps: int


@functools.lru_cache(maxsize=4)
def _game_and_env(settings_key: str, setup_file: str | None = None) -> tuple[Game, Any]:
    """The compiled task and environment of a run's settings, once per process (the env
    holds no state between rounds: every rollout resets it), with the set-up of the cache
    file ``setup_file`` where it can be read (:func:`~tltlc.learn.setup_cache.apply_file`)."""
    cfg = TrainConfig.of(**json.loads(settings_key))
    game = apply_file(load_game(cfg), setup_file)
    return game, game.env(cfg)


def _settings_key(settings: dict) -> str:
    # what the task and the environment depend on; the seed range does not matter
    keep = {k: v for k, v in settings.items() if k not in ("seed", "seeds")}
    return json.dumps({**keep, "seed": 0, "seeds": 1}, sort_keys=True)


# the live shards of this process: (settings, lo, hi) -> (token, shard). An optimization
# only: the shard a token names is exactly the state that token's chunk ended in. Only a
# token-only state needs one: calls that return or receive full states (a stateless
# executor's, whose workers outlive runs) leave nothing here.
_LIVE: dict[tuple[str, int, int], tuple[str, Shard]] = {}


class StateLost(TltlcError):
    """A token-only state whose live shard this process does not hold (send the arrays)."""


def _shard_for(settings: dict, lo: int, hi: int, state: ShardState) -> tuple[tuple, Shard]:
    setup_file = settings.get(SETUP_KEY)
    settings = resolved({k: v for k, v in settings.items() if k != SETUP_KEY})
    # input files sent by value: local copies (inputs.py)
    key = (_settings_key(settings), lo, hi)
    live = _LIVE.pop(key, None)
    if state.token is not None and live is not None and live[0] == state.token:
        return key, live[1]
    if not state.full:
        raise StateLost(f"no live shard {lo}-{hi} with token {state.token}")
    cfg = shard_config(TrainConfig.of(**settings), lo, hi)
    game, env = _game_and_env(key[0], setup_file)
    return key, Shard(cfg, state.episode, state.params, state.rng_states, game, env)


def run_unit(settings: dict, lo: int, hi: int, state: ShardState, episodes: int, *,
             full: bool = True) -> UnitResult:
    """Train the run's seeds ``lo .. hi - 1`` (``settings``: ``TrainConfig.to_json()`` of
    the whole run) for ``episodes`` episodes from ``state``: the unit of work.

    With ``full`` the returned state holds the arrays (what a checkpoint keeps) and this
    process keeps nothing; without, only a token for the live shard this process keeps
    (:func:`state_unit` gets the arrays later). Either way the numbers are the same as from
    a fresh process given full states."""
    key, shard = _shard_for(settings, lo, hi, state)
    e = state.episode
    curves = Curves.empty(e + episodes, shard.S, shard.H, shard.game.fspa.num_states)
    steps = shard.run(e, episodes, curves)   # an exception leaves no live shard behind
    token = uuid.uuid4().hex
    if not full:
        _LIVE[key] = (token, shard)
    rows = {k: v[e:e + episodes] for k, v in curves.arrays(e + episodes).items()}
    return UnitResult(_state_of(shard, e + episodes, token, full), rows, steps)


def _state_of(shard: Shard, e: int, token: str, full: bool) -> ShardState:
    if not full:
        return ShardState(e, token=token)
    params, rng = shard.state(e)
    return ShardState(e, params, rng, token)


def state_unit(settings: dict, lo: int, hi: int, state: ShardState) -> ShardState:
    """The full state of the live shard ``state`` names (or ``state`` itself if full)."""
    if state.full:
        return state
    key, shard = _shard_for(settings, lo, hi, state)
    _LIVE[key] = (state.token or "", shard)
    return _state_of(shard, state.episode, state.token or "", True)


SPILL_MIN_BYTES = 1 << 20   # arrays at least this large go through the spill file


@dataclass(frozen=True)
class Spilled:
    """Arrays written to a file by one process and mapped by another (:func:`spill`):
    ``small`` travels as it is, ``large`` names each array's dtype, shape and offset."""

    path: str
    small: dict[str, np.ndarray]
    large: dict[str, tuple[str, tuple[int, ...], int]]

    def load(self) -> dict[str, np.ndarray]:
        """The arrays, the large ones as read-only maps of the file, which is then
        removed (the maps keep its pages until they are dropped)."""
        out = dict(self.small)
        for k, (dtype, shape, offset) in self.large.items():
            out[k] = np.memmap(self.path, dtype=np.dtype(dtype), mode="r", offset=offset,
                               shape=shape)
        try:
            os.unlink(self.path)
        except OSError:   # pragma: no cover - a platform that cannot remove a mapped file
            pass
        return out


def spill(arrays: dict[str, np.ndarray], path: str) -> Spilled:
    """Write the large ``arrays`` to ``path`` (no fsync: a hand-over between processes
    of one machine, read back from the page cache; pickling them through the pool's pipe
    costs several times as long)."""
    small: dict[str, np.ndarray] = {}
    large: dict[str, tuple[str, tuple[int, ...], int]] = {}
    offset = 0
    try:
        with open(path, "wb") as fh:
            for k, v in arrays.items():
                if v.nbytes < SPILL_MIN_BYTES:
                    small[k] = v
                    continue
                v = np.ascontiguousarray(v)   # (a large array is never 0-d)
                large[k] = (v.dtype.str, v.shape, offset)
                fh.write(v.data)
                offset += v.nbytes
    except OSError as exc:   # a full temporary folder: an error the driver reports
        try:
            os.unlink(path)
        except OSError:
            pass
        raise ArtifactError(
            f"{path}: a worker cannot hand its learner state over ({exc.strerror or exc})",
            hint=f"free space in {os.path.dirname(path) or '.'}'s file system (or point "
            "TMPDIR elsewhere), or train with --workers 1") from None
    return Spilled(path, small, large)


def spilled_state_unit(settings: dict, lo: int, hi: int, state: ShardState, path: str
                       ) -> tuple[ShardState, Spilled]:
    """:func:`state_unit`, its arrays handed over in the file ``path`` (:func:`spill`):
    the state without them (episode, generator states, token) and the spill."""
    full = state_unit(settings, lo, hi, state)
    assert full.params is not None
    return dataclasses.replace(full, params=None), spill(full.params, path)


def policy_unit(settings: dict, lo: int, hi: int, state: ShardState) -> dict[str, np.ndarray]:
    """The policy (``policy.npz`` arrays) of the seeds ``lo .. hi - 1`` in ``state``."""
    key, shard = _shard_for(settings, lo, hi, state)
    if not state.full:
        _LIVE[key] = (state.token or "", shard)
    return shard.policy()


PR_SET_PDEATHSIG = 1   # linux/prctl.h


def die_with_parent(parent: int) -> bool:
    """Have the kernel SIGKILL this process when its parent ends (Linux: ``prctl
    PR_SET_PDEATHSIG``; elsewhere nothing), and end now if the parent ``parent`` has already
    gone. Returns whether the kernel will do it."""
    armed = False
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            armed = libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0
        except (OSError, AttributeError):  # pragma: no cover - no usable libc
            armed = False
    if os.getppid() != parent:   # it ended before the request above: follow it now
        os._exit(1)
    return armed


def _worker_init(parent: int) -> None:  # pragma: no cover - runs in the worker processes
    close_inherited_locks()          # the run folder's lock is the driver's alone
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the driver's business
    die_with_parent(parent)          # a driver killed with SIGKILL leaves no worker behind


def is_stateless(executor: Executor) -> bool:
    """Whether ``executor`` may run each call in another process (its class or instance has
    ``stateless = True``): then its shard's state travels in full with every chunk."""
    return bool(getattr(executor, "stateless", False))


def chunk_of(executors: list[Executor], rounds: int) -> int:
    """The episodes of a chunk on ``executors``: :data:`WORKER_CHUNK`, or the most any of
    them asks for (``chunk_episodes``), as a multiple of the learner's ``rounds``."""
    want = max([WORKER_CHUNK] + [int(getattr(ex, "chunk_episodes", 0) or 0)
                                 for ex in executors])
    return rounds * max(1, want // rounds)


def local_executor() -> Executor:
    """One worker process on this machine (the default executor of a shard). It is forked,
    so that a calling script's top level is not run again as spawn would; where there is no
    fork, spawned. It ignores Ctrl-C, which the driver handles between chunks, and on Linux
    it dies with the driver (``PR_SET_PDEATHSIG``: the kernel kills it when the thread that
    forked it ends, which is the thread that runs the training)."""

    ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
    return ProcessPoolExecutor(max_workers=1, mp_context=ctx, initializer=_worker_init,
                               initargs=(os.getpid(),))


# ------------------------------------------------------------------------ engines


class InlineShards:
    """One shard in this process, driven round by round (``workers=1``)."""

    def __init__(self, cfg: TrainConfig, start: int, params: dict | None,
                 rng_states: list[dict] | None, game: Game):
        self.shard = Shard(cfg, start, params, rng_states, game)
        self.rounds = self.chunk = self.shard.rounds

    @property
    def dirty(self) -> bool:
        """Interrupted inside a round that changed the parameters: no consistent state."""
        return self.shard.dirty

    def run(self, e: int, k: int, curves: Curves) -> int:
        return self.shard.run(e, k, curves)

    def state(self, e: int) -> tuple[dict[str, np.ndarray], list[dict]]:
        return self.shard.state(e)

    def snapshot(self, e: int) -> Callable[[], tuple[dict[str, np.ndarray], list[dict]]]:
        """The state at ``e`` (copies, taken now), returned by the function this returns."""
        state = self.shard.state(e)
        return lambda: state

    def policy(self) -> dict[str, np.ndarray]:
        return self.shard.policy()

    def close(self) -> None:
        pass


class PoolShards:
    """Every shard's chunks as :func:`run_unit` calls, each shard on its own executor (one
    worker process by default, :func:`local_executor`), so that its live state stays in that
    process between chunks and only curve rows travel. :meth:`state` fetches the arrays
    (checkpoints, Ctrl-C, the end); a worker that died is reported, never waited for.

    A shard whose executor is stateless (:func:`is_stateless`) runs every chunk with
    ``full=True``: the arrays go out and come back each time, and the driver always holds
    the shard's whole state (nothing to fetch for a checkpoint).

    ``game``: the driver's task (with its set-up), for the state of a shard that has run no
    chunk yet; ``setup_file``: the set-up cache file the workers read, if any."""

    dirty = False

    def __init__(self, cfg: TrainConfig, ranges: list[tuple[int, int]], start: int,
                 params: dict | None, rng_states: list[dict] | None,
                 executors: list[Executor], *, game: Game | None = None,
                 setup_file: str | None = None):
        self.cfg, self.ranges, self.executors = cfg, ranges, executors
        self.game = game
        self.stateless = [is_stateless(ex) for ex in executors]
        self.settings = cfg.to_json()
        if any(self.stateless):   # its workers may lack the driver's files: send their bytes
            self.settings = with_inputs(self.settings)
        if setup_file is not None:
            self.settings[SETUP_KEY] = setup_file
        self.rounds = episodes_per_round(cfg)
        self.chunk = chunk_of(executors, self.rounds)
        self._spill_dir: str | None = None   # where workers hand states over (_fetch)
        self.states = [ShardState(start,
                                  None if params is None else
                                  slice_params(params, lo, hi,
                                               cfg.algorithm.shared_keys),
                                  None if rng_states is None else rng_states[lo:hi])
                       for lo, hi in ranges]
        # start the worker processes now (fork before the caller starts any thread)
        self._gather([ex.submit(os.getpid) for ex in executors])

    def _gather(self, futures: list[Future]) -> list:
        try:
            return [f.result() for f in futures]
        except BrokenProcessPool:
            for f in futures:
                f.cancel()
            raise TltlcError("a training worker process died",
                             hint="run again with --workers 1 to see the error") from None

    def _each(self, fn: Any, *args: Any) -> list:
        return self._gather([ex.submit(fn, self.settings, lo, hi, st, *args)
                             for ex, (lo, hi), st in zip(self.executors, self.ranges,
                                                         self.states, strict=True)])

    def run(self, e: int, k: int, curves: Curves) -> int:
        if any(self.stateless):
            results = self._gather([
                ex.submit(run_unit, self.settings, lo, hi, st, k, full=full)
                for ex, (lo, hi), st, full in zip(self.executors, self.ranges, self.states,
                                                   self.stateless, strict=True)])
        else:
            results = self._each(functools.partial(run_unit, full=False), k)
        steps = 0
        for (lo, hi), res in zip(self.ranges, results, strict=True):
            for key, v in res.curves.items():
                getattr(curves, key)[e:e + k, lo:hi] = v
            steps += res.steps
        self.states = [res.state for res in results]   # only once every chunk is back
        return steps

    def state(self, e: int) -> tuple[dict[str, np.ndarray], list[dict]]:
        return self.snapshot(e)()

    def snapshot(self, e: int) -> Callable[[], tuple[dict[str, np.ndarray], list[dict]]]:
        """Fetch every shard's state at ``e`` now; the function returned merges them (the
        arrays are the fetched ones, which later chunks never change: it may run in another
        thread while the shards train on)."""
        if any(st.episode != e for st in self.states):  # pragma: no cover - a driver bug
            raise AssertionError(f"shards are not at episode {e}")
        if any(st.params is None and st.token is None for st in self.states):
            fresh = Shard(self.cfg, e, None, None, self.game).state(e)  # no chunk has run
            return lambda: fresh
        states = self.states
        if not all(st.full for st in states):          # fetch the live states' arrays
            states = self._fetch()
        shared = self.cfg.algorithm.shared_keys
        return lambda: (merge_params([st.params for st in states if st.params is not None],
                                     shared),
                        [r for st in states for r in (st.rng_states or [])])

    def policy(self) -> dict[str, np.ndarray]:
        return merge_params(self._each(policy_unit), self.cfg.algorithm.shared_keys)

    def _fetch(self) -> list[ShardState]:
        """The full states of the live shards. A stateful executor's worker is on this
        machine: it hands its arrays over in a file of a private temporary folder
        (:func:`spill`), the others (stateless: already full) keep theirs. The next chunks
        go on with the live shards: they are sent the tokens, not the arrays."""
        if self._spill_dir is None:
            self._spill_dir = tempfile.mkdtemp(prefix="tltlc-states-")
        live = {k: ex.submit(spilled_state_unit, self.settings, lo, hi, st,
                             os.path.join(self._spill_dir, f"shard-{k}.bin"))
                for k, (ex, (lo, hi), st) in enumerate(zip(self.executors, self.ranges,
                                                           self.states, strict=True))
                if not st.full}
        got = dict(zip(live, self._gather(list(live.values())), strict=True))
        states = [dataclasses.replace(got[k][0], params=got[k][1].load()) if k in got else st
                  for k, st in enumerate(self.states)]
        self.states = [ShardState(st.episode, token=st.token) if k in got else st
                       for k, st in enumerate(states)]
        return states

    def close(self) -> None:
        for ex in self.executors:
            ex.shutdown(wait=True, cancel_futures=True)
        if self._spill_dir is not None:
            shutil.rmtree(self._spill_dir, ignore_errors=True)
            self._spill_dir = None

"""Training runs: seeds, the episode loop, checkpoints, Ctrl-C and resume, the run folder.

``train(config, out_dir)`` trains ``config.seeds`` independent runs at once and writes RUN/:

``config.json``     the resolved configuration, versions, sha256 of spec, world and FSPA;
``policy.npz``      the learned parameters per seed and agent;
``curves.npz``      per episode and seed: outcome (+1 success, -1 trap, 0 otherwise, the
                    normalized original reward), episode length, last FSPA state;
``checkpoint.npz``  every ``checkpoint_every`` episodes, at the end and on Ctrl-C:
                    parameters, the exact state of every seed's generator, the episode
                    counter and the curves so far.

Randomness (docs/learning.md, "Seeds"): seed ``s`` draws from its own generator, built
from the first child of ``np.random.SeedSequence(s)``, a fixed number of uniforms per
episode, whatever the other seeds do; so seed ``s`` gives the same numbers alone or among
500 others, and a resumed run the same numbers as an uninterrupted one.
"""

from __future__ import annotations

import io
import json
import platform
import signal
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..artifacts import json_bytes, sha256_bytes, write_atomic
from ..errors import ArtifactError, TltlcError
from ..filenames import path_under, safe_filename
from .config import TrainConfig, config_from_json, load_config, resolve

RUN_FORMAT = "tltlc.run"
CHECKPOINT_FORMAT = "tltlc.checkpoint"
POLICY_FORMAT = "tltlc.policy"
CURVES_FORMAT = "tltlc.curves"
FORMAT_VERSION = 1
RNG_BUFFER_BYTES = 32 << 20   # uniforms drawn ahead, all seeds together
MAX_RNG_CHUNK = 16            # episodes drawn ahead per generator call
SUCCESS_WINDOW = 100          # episodes in the progress bar's success rate
PROGRESS_SECONDS = 0.2        # progress bar refresh


class TrainingInterrupted(TltlcError):
    """Training stopped by Ctrl-C; ``checkpoint`` holds the state to resume from."""

    exit_code = 130

    def __init__(self, message: str, *, checkpoint: Path | None, episode: int | None,
                 hint: str | None = None):
        super().__init__(message, hint=hint)
        self.checkpoint = checkpoint
        self.episode = episode


# --------------------------------------------------------------------------- the game


@dataclass(frozen=True)
class Game:
    """Everything built from a configuration's spec and world."""

    world: Any
    spec: Any
    fspa: Any
    energy: Any
    energy_world: dict | None
    predicates: Any
    sha256: dict[str, str]
    final: np.ndarray   # bool [Q]
    trap: np.ndarray    # bool [Q]

    def env(self, cfg: TrainConfig):
        from ..game.env import VecEnv

        return VecEnv(self.world, self.fspa, self.energy, cfg.reward, self.energy_world,
                      gamma=cfg.discount, C=cfg.C, kappa=cfg.kappa, phi_g=cfg.phi_g,
                      phi_end=cfg.phi_end,
                      predicates=self.predicates)

    @property
    def num_actions(self) -> np.ndarray:
        from ..game.dynamics import num_actions

        return np.array([num_actions(self.world, i) for i in range(len(self.world.agents))],
                        dtype=np.int64)


def fspa_sha256(fspa) -> str:
    """sha256 of the automaton itself (the ``fspa.json`` content without its source path
    and tltlc version), so that it does not depend on where the spec lives."""
    from ..automata.serialize import fspa_json

    obj = fspa_json(fspa, "", "")
    obj.pop("source")
    obj.pop("tltlc_version")
    return sha256_bytes(json_bytes(obj))


def load_game(cfg: TrainConfig) -> Game:
    from ..automata.energy import Weights, energy, load_weights
    from ..automata.fspa import compile_formula
    from ..compile import read_source
    from ..game.rewards import NEEDS_ENERGY_WORLD, parse_reward
    from ..logic.parse import parse_spec
    from ..world.load import load_world
    from ..world.predicates import bind_predicates, check_spec_against_world

    world = load_world(cfg.world)
    text, shown = read_source(cfg.spec)
    spec = parse_spec(text, shown)
    bound = check_spec_against_world(spec, world, spec_path=shown)
    fspa = compile_formula(spec.formula)
    if tuple(bound.names) != tuple(fspa.predicates):  # pragma: no cover - same order
        bound = bind_predicates(list(fspa.predicates), world)
    weights = load_weights(Path(cfg.weights), fspa) if cfg.weights else Weights()
    en = energy(fspa, weights)
    ew = None
    if any(t in NEEDS_ENERGY_WORLD for t in parse_reward(cfg.reward)):
        from ..game.planner import world_energy

        ew = dict(world_energy(world, fspa, weights).J)
    sha = {"spec": sha256_bytes(text.encode("utf-8")),
           "world": sha256_bytes(Path(cfg.world).read_bytes()),
           "fspa": fspa_sha256(fspa)}
    if cfg.weights:
        sha["weights"] = sha256_bytes(Path(cfg.weights).read_bytes())
    final = np.array([s.final for s in fspa.states])
    trap = np.array([s.trap for s in fspa.states])
    return Game(world, spec, fspa, en, ew, bound, sha, final, trap)


def run_metadata(cfg: TrainConfig, game: Game) -> dict:
    """The content of ``config.json``."""
    w = game.world
    return {
        "format": RUN_FORMAT,
        "version": FORMAT_VERSION,
        "config": cfg.to_json(),
        "tltlc_version": __version__,
        "numpy_version": np.__version__,
        "python_version": platform.python_version(),
        "sha256": game.sha256,
        "game": {
            "world": w.name,
            "formula": game.fspa.formula,
            "agents": [a.name for a in w.agents],
            "num_actions": [int(k) for k in game.num_actions],
            "observations": w.graph.num_vertices,
            "horizon": w.horizon,
            "fspa_states": game.fspa.num_states,
        },
        "seeds": cfg.seed_list,
    }


def rounds_of(cfg: TrainConfig) -> int:
    """Episodes per seed that a learner plays between two updates (PPO: its batch)."""
    return cfg.ppo_batch if cfg.algo == "ppo" else 1


def make_learner(cfg: TrainConfig, game: Game):
    from .gaps import Gaps
    from .ppo import Ppo
    from .qlearning import QLearning

    S, n = cfg.seeds, len(game.world.agents)
    V, H = game.world.graph.num_vertices, game.world.horizon
    if cfg.algo == "gaps":
        return Gaps(S, n, cfg.memory, V, game.num_actions, H, tau=cfg.tau, alpha=cfg.alpha,
                    gamma=cfg.gamma)
    if cfg.algo == "ppo":
        return Ppo(S, n, cfg.memory, V, game.num_actions, H, batch=cfg.ppo_batch,
                   updates=cfg.episodes // cfg.ppo_batch, tau=cfg.tau, tau_end=cfg.ppo_tau_end,
                   lr=cfg.ppo_lr, gamma=cfg.gamma, clip=cfg.ppo_clip, epochs=cfg.ppo_epochs,
                   entropy=cfg.ppo_entropy, entropy_end=cfg.ppo_entropy_end,
                   step_cost=cfg.step_cost, select_every=cfg.ppo_select_every,
                   final=game.final)
    return QLearning(S, n, V, game.num_actions, H, epsilon=cfg.q_epsilon, alpha=cfg.q_alpha,
                     gamma=cfg.q_gamma)


# ------------------------------------------------------------------------- randomness


def seed_sequences(seed: int) -> tuple[np.random.SeedSequence, np.random.SeedSequence]:
    """The streams of one seed: (training, evaluation), children of SeedSequence(seed)."""
    train, evaluate = np.random.SeedSequence(seed).spawn(2)
    return train, evaluate


def generator(ss: np.random.SeedSequence) -> np.random.Generator:
    return np.random.Generator(np.random.PCG64(ss))


class UniformStream:
    """The uniforms of every episode, ``[H, k, S*n]`` for episode ``e``: seed ``s`` draws
    ``H * k * n`` doubles per episode from its own generator, in episode order. Episodes
    are drawn a chunk ahead (the values do not depend on how draws are grouped);
    :meth:`states_at` gives the generators' exact states at an episode boundary."""

    def __init__(self, gens: list[np.random.Generator], H: int, k: int, n: int,
                 first_episode: int):
        self.gens, self.H, self.k, self.n = gens, H, k, n
        self.per = H * k * n
        S = len(gens)
        self.chunk = int(max(1, min(MAX_RNG_CHUNK, RNG_BUFFER_BYTES // (8 * S * self.per))))
        self.buf = np.empty((S, self.chunk * self.per))
        self.start = first_episode     # episode of buf's first block
        self.filled = 0                # episodes in buf
        self.start_states: list[dict[str, Any]] = []

    def episode(self, e: int) -> np.ndarray:
        if not self.start <= e < self.start + self.filled:
            if e != self.start + self.filled:
                raise AssertionError("episodes are drawn in order")  # pragma: no cover
            self.start_states = [dict(g.bit_generator.state) for g in self.gens]
            for s, g in enumerate(self.gens):
                g.random(out=self.buf[s])
            self.start, self.filled = e, self.chunk
        j = e - self.start
        S = len(self.gens)
        block = self.buf[:, j * self.per:(j + 1) * self.per].reshape(S, self.H, self.k, self.n)
        return np.ascontiguousarray(block.transpose(1, 2, 0, 3)).reshape(
            self.H, self.k, S * self.n)

    def states_at(self, e: int) -> list[dict[str, Any]]:
        """Every generator's state just before the draws of episode ``e``."""
        if self.filled == 0 or e == self.start + self.filled:
            return [dict(g.bit_generator.state) for g in self.gens]
        out = []
        for st in self.start_states:
            bg = np.random.PCG64()
            bg.state = st  # type: ignore[assignment]
            g = np.random.Generator(bg)
            if e > self.start:
                g.random((e - self.start) * self.per)
            out.append(dict(bg.state))
        return out


# ------------------------------------------------------------------------ run folder


def _npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)  # type: ignore[arg-type]
    return buf.getvalue()


def load_npz(path: Path, fmt: str) -> dict[str, np.ndarray]:
    """A run's ``.npz`` artifact (policy, curves, checkpoint), its format and version checked."""
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except FileNotFoundError:
        raise ArtifactError(f"{path}: no such file",
                            hint="pass a run folder written by `tltlc train`") from None
    except (OSError, ValueError) as exc:
        raise ArtifactError(f"{path}: not a readable npz file ({exc})") from None
    if str(data.get("format", "")) != fmt:
        raise ArtifactError(f"{path}: not a {fmt} file")
    if int(data.get("version", -1)) != FORMAT_VERSION:
        raise ArtifactError(f"{path}: unsupported {fmt} version {data.get('version')}")
    return data


def read_run(run_dir: Path) -> dict:
    """A run's ``config.json``, checked."""
    path = Path(run_dir) / "config.json"
    try:
        obj = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ArtifactError(f"{path}: no such file",
                            hint="pass a folder written by `tltlc train`") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ArtifactError(f"{path}: not a readable run configuration ({exc})") from None
    if not isinstance(obj, dict) or obj.get("format") != RUN_FORMAT:
        raise ArtifactError(f"{path}: not a {RUN_FORMAT} file")
    if obj.get("version") != FORMAT_VERSION:
        raise ArtifactError(f"{path}: unsupported {RUN_FORMAT} version {obj.get('version')!r}")
    return obj


@dataclass
class Curves:
    outcome: np.ndarray   # int8 [E, S]: +1 success, -1 trap, 0 otherwise
    length: np.ndarray    # [E, S] steps
    last_q: np.ndarray    # [E, S] FSPA state at the end

    @classmethod
    def empty(cls, E: int, S: int, horizon: int, Q: int) -> Curves:
        def small(m: int) -> type:
            return np.int16 if m < 1 << 15 else np.int32

        return cls(np.zeros((E, S), dtype=np.int8), np.zeros((E, S), dtype=small(horizon)),
                   np.zeros((E, S), dtype=small(Q)))

    def record(self, e: int, env, final: np.ndarray, trap: np.ndarray, rounds: int = 1
               ) -> None:
        """Episodes ``e .. e + rounds - 1`` from the environment's rows ``(seed, copy)``."""
        S = self.outcome.shape[1]
        q = env.q.reshape(S, rounds)
        t = env.t.reshape(S, rounds)
        for b in range(rounds):
            qb = q[:, b]
            self.outcome[e + b] = final[qb].astype(np.int8) - trap[qb].astype(np.int8)
            self.length[e + b] = t[:, b]
            self.last_q[e + b] = qb

    def arrays(self, upto: int) -> dict[str, np.ndarray]:
        return {"outcome": self.outcome[:upto], "length": self.length[:upto],
                "last_q": self.last_q[:upto]}


def write_run_files(out: Path, meta: dict, params: dict[str, np.ndarray],
                    curves: dict[str, np.ndarray] | None = None) -> dict[str, Path]:
    """Write ``policy.npz`` (and ``curves.npz``) atomically; ``config.json`` if missing."""
    out = Path(out)
    files = {"config": out / "config.json", "policy": out / "policy.npz"}
    if not files["config"].exists():
        write_atomic(files["config"], json_bytes(meta))
    cfg = meta["config"]
    policy = {"format": np.array(POLICY_FORMAT), "version": np.array(FORMAT_VERSION),
              "algo": np.array(cfg["algo"]), "seeds": np.array(meta["seeds"], dtype=np.int64),
              "agents": np.array(meta["game"]["agents"]),
              "num_actions": np.array(meta["game"]["num_actions"], dtype=np.int64),
              "tau": np.array(cfg["tau"]), "epsilon": np.array(cfg["q_epsilon"]), **params}
    write_atomic(files["policy"], _npz_bytes(policy))
    if curves is not None:
        files["curves"] = out / "curves.npz"
        write_atomic(files["curves"], _npz_bytes(
            {"format": np.array(CURVES_FORMAT), "version": np.array(FORMAT_VERSION),
             "seeds": np.array(meta["seeds"], dtype=np.int64), **curves}))
    return files


def write_checkpoint(path: Path, meta: dict, episode: int, params: dict[str, np.ndarray],
                     rng_states: list[dict], curves: dict[str, np.ndarray]) -> None:
    arrays = {"format": np.array(CHECKPOINT_FORMAT), "version": np.array(FORMAT_VERSION),
              "episode": np.array(episode, dtype=np.int64),
              "config": np.array(json.dumps(meta["config"], sort_keys=True)),
              "sha256": np.array(json.dumps(meta["sha256"], sort_keys=True)),
              "rng_states": np.array([json.dumps(s, sort_keys=True) for s in rng_states]),
              **{"param_" + k: v for k, v in params.items()},
              **{"curve_" + k: v for k, v in curves.items()}}
    write_atomic(path, _npz_bytes(arrays))


@dataclass(frozen=True)
class Checkpoint:
    episode: int
    params: dict[str, np.ndarray]
    rng_states: list[dict]
    curves: dict[str, np.ndarray]
    config: dict
    sha256: dict


def read_checkpoint(path: Path) -> Checkpoint:
    d = load_npz(Path(path), CHECKPOINT_FORMAT)
    try:
        return Checkpoint(
            episode=int(d["episode"]),
            params={k[6:]: v for k, v in d.items() if k.startswith("param_")},
            rng_states=[json.loads(str(s)) for s in d["rng_states"]],
            curves={k[6:]: v for k, v in d.items() if k.startswith("curve_")},
            config=json.loads(str(d["config"])), sha256=json.loads(str(d["sha256"])))
    except (KeyError, ValueError) as exc:
        raise ArtifactError(f"{path}: incomplete checkpoint ({exc})") from None


# ---------------------------------------------------------------------------- train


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

    def summary(self) -> dict:
        return {"run": str(self.out_dir), "algo": self.config.algo,
                "reward": self.config.reward, "seeds": self.config.seeds,
                "episodes": self.episodes, "resumed_from": self.resumed_from,
                "workers": self.workers,
                "seconds": round(self.seconds, 3),
                "cpu_seconds": round(self.cpu_seconds, 3),
                "episodes_per_second": round(self.episodes_run / self.seconds, 3)
                if self.seconds > 0 else None,
                "agent_steps_per_second": round(self.agent_steps / self.seconds)
                if self.seconds > 0 else None,
                "success_rate_last_100": round(self.success_rate, 6),
                "files": {k: str(v) for k, v in self.files.items()}}


def _success(curves: Curves, e: int) -> float:
    if e == 0:
        return 0.0
    return float((curves.outcome[max(0, e - SUCCESS_WINDOW):e] == 1).mean())


class _Progress:
    def __init__(self, enabled: bool, total: int, start: int):
        self.enabled = enabled
        self.last = 0.0
        if not enabled:
            return
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        self.bar = Progress(TextColumn("train"), BarColumn(), MofNCompleteColumn(),
                            TextColumn("{task.fields[rate]} episodes/s"),
                            TextColumn("success {task.fields[success]} (last 100)"),
                            TimeElapsedColumn(), TimeRemainingColumn(),
                            console=Console(stderr=True), transient=False)
        self.task = self.bar.add_task("train", total=total, completed=start, rate="-",
                                      success="-")
        self.bar.start()

    def update(self, e: int, rate: float, curves: Curves, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if force or now - self.last >= PROGRESS_SECONDS:
            self.last = now
            self.bar.update(self.task, completed=e, rate=f"{rate:.1f}",
                            success=f"{_success(curves, e):.1%}")

    def close(self) -> None:
        if self.enabled:
            self.enabled = False
            self.bar.stop()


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


SHARED_KEYS = {"ppo": ("tau", "updates_done", "checked")}   # learner state not per seed
WORKER_MIN_SEEDS = 100     # auto: one worker process per this many seeds, at most the CPUs
WORKER_CHUNK = 50          # episodes a worker runs between two reports to the parent


def _children_cpu() -> float:
    """CPU seconds of this process's ended (and waited-for) children."""
    try:
        import resource
    except ImportError:  # pragma: no cover - not on POSIX
        return 0.0
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def auto_workers(seeds: int) -> int:
    """The default number of worker processes for ``seeds`` seeds on this machine."""
    import os

    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else \
        (os.cpu_count() or 1)
    return max(1, min(cpus, seeds // WORKER_MIN_SEEDS))


def split_seeds(S: int, workers: int) -> list[tuple[int, int]]:
    """Contiguous seed ranges ``[lo, hi)`` of nearly equal size."""
    w = max(1, min(workers, S))
    edges = [S * k // w for k in range(w + 1)]
    return [(edges[k], edges[k + 1]) for k in range(w)]


def merge_params(parts: list[dict[str, np.ndarray]], algo: str) -> dict[str, np.ndarray]:
    shared = SHARED_KEYS.get(algo, ())
    return {k: (parts[0][k] if k in shared else np.concatenate([p[k] for p in parts]))
            for k in parts[0]}


def slice_params(params: dict[str, np.ndarray], lo: int, hi: int, algo: str
                 ) -> dict[str, np.ndarray]:
    shared = SHARED_KEYS.get(algo, ())
    return {k: (v if k in shared else v[lo:hi]) for k, v in params.items()}


class Shard:
    """The learner, environment and random streams of the seeds of ``cfg`` (a contiguous
    range of a run's seeds): runs episodes and reports their outcomes."""

    def __init__(self, cfg: TrainConfig, start: int, params: dict | None = None,
                 rng_states: list[dict] | None = None, game: Game | None = None):
        game = game if game is not None else load_game(cfg)
        self.game, self.cfg = game, cfg
        self.env = game.env(cfg)
        self.learner = make_learner(cfg, game)
        self.S, self.n, self.H = cfg.seeds, self.env.n, self.env.horizon
        gens = [generator(seed_sequences(s)[0]) for s in cfg.seed_list]
        if params is not None:
            self.learner.load(params)
        if rng_states is not None:
            for g, st in zip(gens, rng_states, strict=True):
                g.bit_generator.state = st  # type: ignore[assignment]
        self.stream = UniformStream(gens, self.H, self.learner.uniforms_per_step, self.n,
                                    start)
        self.rounds = int(getattr(self.learner, "episodes_per_round", 1))
        self._state_of = getattr(self.learner, "checkpoint_arrays", self.learner.arrays)
        self.dirty = False

    def uniforms(self, e: int) -> np.ndarray:
        """The uniforms of episodes e .. e + rounds - 1, columns (seed, copy, agent)."""
        H, S, n = self.H, self.S, self.n
        if self.rounds == 1:
            return self.stream.episode(e)
        parts = [self.stream.episode(e + b).reshape(H, -1, S, n) for b in range(self.rounds)]
        return np.stack(parts, axis=3).reshape(H, -1, S * self.rounds * n)

    def run(self, e: int, k: int, curves: Curves) -> int:
        """Episodes ``e .. e + k - 1`` (``k`` a multiple of ``rounds``), recorded into
        ``curves`` (rows ``e ..``); returns the agent-steps played."""
        steps = 0
        for r in range(e, e + k, self.rounds):
            u = self.uniforms(r)
            self.dirty = self.learner.online  # online learners change parameters while acting
            T = self.learner.rollout(self.env, u)
            self.dirty = True                 # until the round is recorded: half-new state
            self.learner.update(T)
            curves.record(r, self.env, self.game.final, self.game.trap, self.rounds)
            steps += int(self.env.t.sum()) * self.n
            self.dirty = False
        return steps

    def state(self, e: int) -> tuple[dict[str, np.ndarray], list[dict]]:
        return self._state_of(), self.stream.states_at(e)

    def policy(self) -> dict[str, np.ndarray]:
        return self.learner.arrays()


def _worker_main(conn, cfg_json: dict, start: int, params: dict | None,
                 rng_states: list[dict] | None) -> None:  # pragma: no cover - subprocess
    """A worker process: one :class:`Shard`, driven by the parent through ``conn``.
    Ctrl-C is the parent's business (it stops the workers between chunks)."""
    import traceback

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        cfg = TrainConfig(**cfg_json)
        shard = Shard(cfg, start, params, rng_states)
        E = cfg.episodes
        conn.send(("ok", None))
        while True:
            cmd, arg = conn.recv()
            if cmd == "run":
                e, k = arg
                curves = Curves.empty(E, shard.S, shard.H, shard.game.fspa.num_states)
                steps = shard.run(e, k, curves)
                conn.send(("ok", (steps, {key: v[e:e + k] for key, v in
                                          curves.arrays(e + k).items()})))
            elif cmd == "state":
                conn.send(("ok", shard.state(arg)))
            elif cmd == "policy":
                conn.send(("ok", shard.policy()))
            else:
                conn.send(("ok", None))
                return
    except Exception:
        conn.send(("error", traceback.format_exc()))


class _Workers:
    """Worker processes, one per seed range, each holding a :class:`Shard`."""

    def __init__(self, cfg: TrainConfig, ranges: list[tuple[int, int]], start: int,
                 params: dict | None, rng_states: list[dict] | None):
        import dataclasses
        import multiprocessing as mp

        # fork: no re-import of the caller's main module (spawn would run a script's
        # top level again); the workers start before the progress bar's thread
        ctx: Any = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
        self.ranges, self.algo = ranges, cfg.algo
        self.conns, self.procs = [], []
        for lo, hi in ranges:
            sub = dataclasses.replace(cfg, seed=cfg.seed + lo, seeds=hi - lo)
            here, there = ctx.Pipe()
            proc = ctx.Process(target=_worker_main, daemon=True, args=(
                there, sub.to_json(), start,
                None if params is None else slice_params(params, lo, hi, cfg.algo),
                None if rng_states is None else rng_states[lo:hi]))
            proc.start()
            self.conns.append(here)
            self.procs.append(proc)
        self._gather()

    def _gather(self) -> list:
        out = []
        for conn in self.conns:
            try:
                status, value = conn.recv()
            except EOFError:
                raise TltlcError("a training worker process died",
                                 hint="run again with --workers 1 to see the error") from None
            if status != "ok":
                raise TltlcError(f"a training worker failed:\n{value}")
            out.append(value)
        return out

    def ask(self, cmd: str, arg: Any = None) -> list:
        for conn in self.conns:
            conn.send((cmd, arg))
        return self._gather()

    def run(self, e: int, k: int, curves: Curves) -> int:
        steps = 0
        for (lo, hi), (st, rows) in zip(self.ranges, self.ask("run", (e, k)), strict=True):
            steps += st
            for key, v in rows.items():
                getattr(curves, key)[e:e + k, lo:hi] = v
        return steps

    def state(self, e: int) -> tuple[dict[str, np.ndarray], list[dict]]:
        parts = self.ask("state", e)
        return (merge_params([p for p, _ in parts], self.algo),
                [st for _, sts in parts for st in sts])

    def policy(self) -> dict[str, np.ndarray]:
        return merge_params(self.ask("policy"), self.algo)

    def close(self) -> None:
        for conn in self.conns:
            try:
                conn.send(("stop", None))
            except (OSError, BrokenPipeError):
                pass
        for proc in self.procs:
            proc.join(timeout=5)
            if proc.is_alive():
                proc.terminate()


def train(config: TrainConfig, out_dir: str | Path, resume: bool = False,
          progress: bool = True, on_episode: Callable[[int], None] | None = None,
          workers: int | None = None) -> RunResult:
    """Train ``config.seeds`` runs of ``config.algo`` for ``config.episodes`` episodes.

    ``resume=True`` continues from ``out_dir/checkpoint.npz`` (same configuration, same
    files) to the same result, bit for bit, as an uninterrupted run. ``on_episode(e)`` is
    called after each completed round of episodes ``e`` (1-based, all seeds; with worker
    processes, after each chunk). Ctrl-C (or a KeyboardInterrupt raised by
    ``on_episode``) writes a checkpoint and raises :class:`TrainingInterrupted`.

    ``workers`` processes (default :func:`auto_workers`) train contiguous ranges of the
    seeds side by side; as seeds are independent, the result is the same, bit for bit,
    for any number of workers."""
    cfg = resolve(config)
    out = Path(out_dir)
    game = load_game(cfg)
    meta = run_metadata(cfg, game)
    S, E = cfg.seeds, cfg.episodes
    H = game.world.horizon
    curves = Curves.empty(E, S, H, game.fspa.num_states)
    ck_path = out / "checkpoint.npz"
    start = 0
    resumed_from: int | None = None
    params = rng_states = None
    if resume:
        ck = _resume_state(out, meta, ck_path)
        params, rng_states = ck.params, ck.rng_states
        start = resumed_from = ck.episode
        for k, v in ck.curves.items():
            getattr(curves, k)[:start] = v
    else:
        if ck_path.exists() or (out / "policy.npz").exists():
            raise ArtifactError(f"{out}: already holds a training run",
                                hint="resume it, or choose another output folder")
        write_atomic(out / "config.json", json_bytes(meta))  # (over an aborted start's)
    W = auto_workers(S) if workers is None else max(1, int(workers))
    ranges = split_seeds(S, W)
    engine: Shard | _Workers
    if len(ranges) == 1:
        engine = Shard(cfg, start, params, rng_states, game)
        rounds, chunk = engine.rounds, engine.rounds
    else:
        engine = _Workers(cfg, ranges, start, params, rng_states)
        rounds = rounds_of(cfg)
        chunk = rounds * max(1, WORKER_CHUNK // rounds)

    def checkpoint(e: int) -> None:
        p, st = engine.state(e)
        write_checkpoint(ck_path, meta, e, p, st, curves.arrays(e))

    bar = _Progress(progress, E, start)
    e = start
    steps = 0
    t0, c0, k0 = time.perf_counter(), time.process_time(), _children_cpu()
    ce = cfg.checkpoint_every
    try:
        with _Sigint() as sigint:
            while e < E:
                end = min(E, e + chunk)
                if ce:
                    nxt = (e // ce + 1) * ce          # the next checkpoint, on a round boundary
                    end = min(end, e + rounds * -(-(nxt - e) // rounds))
                steps += engine.run(e, end - e, curves)
                before, e = e, end
                if on_episode is not None:
                    on_episode(e)
                if ce and e // ce > before // ce and e < E:
                    checkpoint(e)
                bar.update(e, (e - start) / max(time.perf_counter() - t0, 1e-9), curves)
                if sigint.hit:
                    raise KeyboardInterrupt
            bar.update(e, (e - start) / max(time.perf_counter() - t0, 1e-9), curves, force=True)
        seconds, cpu = time.perf_counter() - t0, time.process_time() - c0
        checkpoint(e)
        final = engine.policy()
    except KeyboardInterrupt:
        bar.close()
        dirty = isinstance(engine, Shard) and engine.dirty
        if isinstance(engine, _Workers) and not sigint.installed:
            dirty = True   # raised while waiting for the workers: their state is unknown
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
    finally:
        bar.close()
        if isinstance(engine, _Workers):
            engine.close()
    if isinstance(engine, _Workers):
        cpu += _children_cpu() - k0   # the workers' CPU time (they have ended)
    files = write_run_files(out, meta, final, curves.arrays(e))
    files["checkpoint"] = ck_path
    return RunResult(out, cfg, e, seconds, cpu, steps, e - start, _success(curves, e),
                     resumed_from, files, len(ranges))


def _resume_state(out: Path, meta: dict, ck_path: Path) -> Checkpoint:
    stored = read_run(out)
    if not ck_path.exists():
        raise ArtifactError(f"{ck_path}: no checkpoint to resume from",
                            hint="start a new run without --resume")
    ck = read_checkpoint(ck_path)
    if stored["config"] != meta["config"] or ck.config != meta["config"]:
        diff = sorted(k for k in meta["config"]
                      if stored["config"].get(k) != meta["config"][k])
        raise ArtifactError(f"{out}: the run was trained with another configuration"
                            + (f" ({', '.join(diff)} differ)" if diff else ""),
                            hint="resume with the configuration in its config.json")
    for what, sha in meta["sha256"].items():
        if stored["sha256"].get(what) != sha:
            raise ArtifactError(f"{out}: the {what} file changed since the run started",
                                hint="resume with the files the run was started with")
    if ck.episode > meta["config"]["episodes"]:
        raise ArtifactError(f"{ck_path}: checkpoint at episode {ck.episode}, beyond the "
                            f"configured {meta['config']['episodes']}")
    return ck


# ------------------------------------------------------------------------- for the CLI


def default_run_dir(cfg: TrainConfig) -> Path:
    """``runs/<world file stem>-<algo>-<reward>``, made safe (:mod:`tltlc.filenames`)."""
    world = Path(cfg.world).stem if cfg.world else "world"
    name = safe_filename(f"{world}-{cfg.algo}-{cfg.reward.replace('+', '_')}",
                         what="the run's default folder name",
                         hint="pass the run folder with --out DIR")
    return path_under("runs", name)


def train_main(config_path: str | None = None, out: str | None = None, *,
               resume: bool = False, progress: bool = True, workers: int | None = None,
               **flags: Any) -> RunResult:
    """``tltlc train``: ``config_path`` (YAML, optional) < ``flags`` (``None`` = not given).

    With ``resume`` and no configuration at all, the run's own ``config.json`` is used.
    Raises :class:`~tltlc.learn.config.ConfigError`, :class:`~tltlc.errors.ArtifactError`,
    :class:`TrainingInterrupted` (exit code 130), or the spec/world errors."""
    given = {k: v for k, v in flags.items() if v is not None}
    if resume and out is not None and config_path is None and not given:
        cfg = config_from_json(read_run(Path(out))["config"], str(Path(out) / "config.json"))
    else:
        cfg = load_config(config_path, given)
    run_dir = Path(out) if out is not None else default_run_dir(cfg)
    return train(cfg, run_dir, resume=resume, progress=progress, workers=workers)

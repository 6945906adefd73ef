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
                   step_cost=cfg.step_cost)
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
    cpu_seconds: float            # CPU time of this process in the episode loop
    agent_steps: int              # agent-steps simulated in this call (active ones)
    episodes_run: int             # episodes run in this call (per seed)
    success_rate: float           # successes over the last 100 episodes, all seeds
    resumed_from: int | None
    files: dict[str, Path] = field(default_factory=dict)

    def summary(self) -> dict:
        return {"run": str(self.out_dir), "algo": self.config.algo,
                "reward": self.config.reward, "seeds": self.config.seeds,
                "episodes": self.episodes, "resumed_from": self.resumed_from,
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


def train(config: TrainConfig, out_dir: str | Path, resume: bool = False,
          progress: bool = True, on_episode: Callable[[int], None] | None = None) -> RunResult:
    """Train ``config.seeds`` runs of ``config.algo`` for ``config.episodes`` episodes.

    ``resume=True`` continues from ``out_dir/checkpoint.npz`` (same configuration, same
    files) to the same result, bit for bit, as an uninterrupted run. ``on_episode(e)`` is
    called after each completed episode ``e`` (1-based, all seeds). Ctrl-C (or a
    KeyboardInterrupt raised by ``on_episode``) writes a checkpoint and raises
    :class:`TrainingInterrupted`."""
    cfg = resolve(config)
    out = Path(out_dir)
    game = load_game(cfg)
    meta = run_metadata(cfg, game)
    env = game.env(cfg)
    learner = make_learner(cfg, game)
    S, E, n, H = cfg.seeds, cfg.episodes, env.n, env.horizon
    curves = Curves.empty(E, S, H, game.fspa.num_states)
    gens = [generator(seed_sequences(s)[0]) for s in cfg.seed_list]
    ck_path = out / "checkpoint.npz"
    start = 0
    resumed_from: int | None = None
    if resume:
        ck = _resume_state(out, meta, ck_path)
        learner.load(ck.params)
        for g, st in zip(gens, ck.rng_states, strict=True):
            g.bit_generator.state = st  # type: ignore[assignment]
        start = resumed_from = ck.episode
        for k, v in ck.curves.items():
            getattr(curves, k)[:start] = v
    else:
        if ck_path.exists() or (out / "policy.npz").exists():
            raise ArtifactError(f"{out}: already holds a training run",
                                hint="resume it, or choose another output folder")
        write_atomic(out / "config.json", json_bytes(meta))  # (over an aborted start's)
    stream = UniformStream(gens, H, learner.uniforms_per_step, n, start)

    rounds = int(getattr(learner, "episodes_per_round", 1))
    state_of = getattr(learner, "checkpoint_arrays", learner.arrays)

    def checkpoint(e: int) -> None:
        write_checkpoint(ck_path, meta, e, state_of(), stream.states_at(e), curves.arrays(e))

    def uniforms(e: int) -> np.ndarray:
        """The uniforms of episodes e .. e + rounds - 1, columns (seed, copy, agent)."""
        if rounds == 1:
            return stream.episode(e)
        parts = [stream.episode(e + b).reshape(H, -1, S, n) for b in range(rounds)]
        return np.stack(parts, axis=3).reshape(H, -1, S * rounds * n)

    bar = _Progress(progress, E, start)
    e = start
    steps = 0
    dirty = False
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        with _Sigint() as sigint:
            while e < E:
                u = uniforms(e)
                dirty = learner.online     # online learners change parameters while acting
                T = learner.rollout(env, u)
                dirty = True               # from here until e advances the state is half-new
                learner.update(T)
                curves.record(e, env, game.final, game.trap, rounds)
                steps += int(env.t.sum()) * n
                e += rounds
                dirty = False
                if on_episode is not None:
                    on_episode(e)
                ce = cfg.checkpoint_every
                if ce and e // ce > (e - rounds) // ce and e < E:
                    checkpoint(e)
                bar.update(e, (e - start) / max(time.perf_counter() - t0, 1e-9), curves)
                if sigint.hit:
                    raise KeyboardInterrupt
            bar.update(e, (e - start) / max(time.perf_counter() - t0, 1e-9), curves, force=True)
    except KeyboardInterrupt:
        bar.close()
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
    seconds, cpu = time.perf_counter() - t0, time.process_time() - c0
    checkpoint(e)
    files = write_run_files(out, meta, learner.arrays(), curves.arrays(e))
    files["checkpoint"] = ck_path
    return RunResult(out, cfg, e, seconds, cpu, steps, e - start, _success(curves, e),
                     resumed_from, files)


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
    world = Path(cfg.world).stem if cfg.world else "world"
    return Path("runs") / f"{world}-{cfg.algo}-{cfg.reward.replace('+', '_')}"


def train_main(config_path: str | None = None, out: str | None = None, *,
               resume: bool = False, progress: bool = True, **flags: Any) -> RunResult:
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
    return train(cfg, run_dir, resume=resume, progress=progress)

"""Run folders: ``config.json``, ``policy.npz``, ``curves.npz``, ``checkpoint.npz``.

``train(config, out_dir)`` (:mod:`tltlc.learn.train`) writes RUN/:

``config.json``     the resolved configuration, versions, sha256 of spec, world and FSPA;
``policy.npz``      the learned parameters per seed and agent;
``curves.npz``      per episode and seed: outcome (+1 success, -1 trap, 0 otherwise, the
                    normalized original reward), episode length, last FSPA state, and the
                    learner's diagnostics (shaped return, entropy, loss);
``metrics.csv``     one row per 100 episodes over all seeds (:mod:`tltlc.learn.diagnostics`);
``checkpoint.npz``  every ``checkpoint_every`` episodes, at the end and on Ctrl-C:
                    parameters, the exact state of every seed's generator, the episode
                    counter and the curves so far;
``train.lock``      while a training writes the folder: its pid (:class:`RunLock`).

This module reads and writes them (atomically; npz never with pickles), and loads the task a
run was trained on, refusing input files that changed since (:func:`load_run_game`).
"""

from __future__ import annotations

import errno
import io
import json
import os
import platform
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..artifacts import json_bytes, write_atomic
from ..automata.energy import Energy
from ..automata.fspa import Fspa
from ..errors import ArtifactError
from ..game.env import VecEnv
from ..game.rewards import NEEDS_ENERGY_WORLD, parse_reward
from ..logic.syntax import Spec
from ..task import Task, changed_inputs, load_task
from ..world.model import World
from .config import TrainConfig

RUN_FORMAT = "tltlc.run"
CHECKPOINT_FORMAT = "tltlc.checkpoint"
POLICY_FORMAT = "tltlc.policy"
CURVES_FORMAT = "tltlc.curves"
FORMAT_VERSION = 1
LOCK_FILE = "train.lock"


# --------------------------------------------------------------------------- the game


@dataclass(frozen=True)
class Game:
    """A configuration's task (:class:`tltlc.task.Task`, loaded once by
    :func:`tltlc.task.load_task`) as training and evaluation read it. Everything is the
    task's; the world energy table is computed only when asked for, and only when the
    configuration's reward needs it (evaluation never does)."""

    task: Task
    reward: str

    @property
    def world(self) -> World:
        return self.task.need_world()

    @property
    def spec(self) -> Spec:
        return self.task.spec

    @property
    def fspa(self) -> Fspa:
        return self.task.fspa

    @property
    def energy(self) -> Energy:
        return self.task.energy

    @property
    def predicates(self) -> Any:
        return self.task.predicates

    @property
    def sha256(self) -> dict[str, str]:
        return self.task.sha256

    @property
    def final(self) -> np.ndarray:
        return self.task.final

    @property
    def trap(self) -> np.ndarray:
        return self.task.trap

    @property
    def num_actions(self) -> np.ndarray:
        return self.task.num_actions

    @property
    def energy_world(self) -> dict | None:
        """J over the edges the world can take, where the reward reads it (else None)."""
        if not any(t in NEEDS_ENERGY_WORLD for t in parse_reward(self.reward)):
            return None
        return dict(self.task.world_energy().J)

    def env(self, cfg: TrainConfig) -> VecEnv:
        return VecEnv(self.world, self.fspa, self.energy, cfg.reward, self.energy_world,
                      gamma=cfg.discount, C=cfg.C, kappa=cfg.kappa, phi_g=cfg.phi_g,
                      phi_end=cfg.phi_end, predicates=self.predicates,
                      step_cost=cfg.step_cost if cfg.algo == "ppo" else 0.0, order=cfg.order)


def load_game(cfg: TrainConfig) -> Game:
    """The task of ``cfg`` (:func:`tltlc.task.load_task`)."""
    return Game(load_task(cfg.spec, cfg.world, cfg.weights), cfg.reward)


def load_run_game(run: Path, meta: dict, cfg: TrainConfig) -> Game:
    """:func:`load_game` for a trained run, refusing inputs that changed since it was
    trained (its ``config.json`` keeps their hashes; :func:`tltlc.task.changed_inputs`)."""
    game = load_game(cfg)
    changed = changed_inputs(meta["sha256"], game.sha256)
    if changed:
        what = changed[0]
        raise ArtifactError(f"{run}: the {what} file changed since the run was trained",
                            hint=f"restore {getattr(cfg, what, what)} as it was")
    return game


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


# ------------------------------------------------------------------------ the files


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


def write_run_files(out: Path, meta: dict, params: dict[str, np.ndarray] | None,
                    curves: dict[str, np.ndarray] | None = None,
                    curves_extra: dict[str, np.ndarray] | None = None) -> dict[str, Path]:
    """Write ``policy.npz`` of ``params`` (unless None), then ``curves.npz`` (with the
    arrays of ``curves_extra`` beside the curves) atomically; ``config.json`` if missing.
    Returns the files written."""
    out = Path(out)
    files = {"config": out / "config.json"}
    if not files["config"].exists():
        write_atomic(files["config"], json_bytes(meta))
    cfg = meta["config"]
    if params is not None:
        files["policy"] = out / "policy.npz"
        policy = {"format": np.array(POLICY_FORMAT), "version": np.array(FORMAT_VERSION),
                  "algo": np.array(cfg["algo"]),
                  "seeds": np.array(meta["seeds"], dtype=np.int64),
                  "agents": np.array(meta["game"]["agents"]),
                  "num_actions": np.array(meta["game"]["num_actions"], dtype=np.int64),
                  "tau": np.array(cfg["tau"]), "epsilon": np.array(cfg["q_epsilon"]),
                  **params}
        write_atomic(files["policy"], _npz_bytes(policy))
    if curves is not None:
        files["curves"] = out / "curves.npz"
        write_atomic(files["curves"], _npz_bytes(
            {"format": np.array(CURVES_FORMAT), "version": np.array(FORMAT_VERSION),
             "seeds": np.array(meta["seeds"], dtype=np.int64), **curves,
             **(curves_extra or {})}))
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


# ------------------------------------------------------------------------ the lock


class RunLock:
    """The exclusive right to write a run folder, held by one training (fresh or resumed)
    at a time: ``RUN/train.lock``, locked with ``flock`` and holding the holder's pid.

    The kernel drops the lock when its holder ends, however it ends (SIGKILL included), so
    a lock file left behind is *stale*: the next training takes it over and says so
    (:attr:`took_over`). Where ``flock`` does not exist, the file is created exclusively
    and a stale one is recognized by its pid no longer running."""

    def __init__(self, run_dir: Path):
        self.run_dir = Path(run_dir)
        self.path = self.run_dir / LOCK_FILE
        self.fd: int | None = None
        self.took_over: int | None = None   # the pid of a stale lock taken over

    def acquire(self) -> RunLock:
        try:
            self.run_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ArtifactError(f"{self.run_dir}: cannot create the run folder "
                                f"({exc.strerror})",
                                hint="choose an output folder that is not a file") from None
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not on POSIX
            return self._acquire_exclusive()
        for _ in range(10):
            fd = self._open(os.O_RDWR | os.O_CREAT)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                os.close(fd)
                if exc.errno not in (errno.EAGAIN, errno.EWOULDBLOCK, errno.EACCES):
                    raise ArtifactError(f"{self.path}: cannot lock ({exc.strerror})") from None
                raise self._held(self._holder(wait=True)) from None
            try:   # the file we locked must still be the one at the path (see release)
                same = os.path.samestat(os.fstat(fd), os.stat(self.path))
            except FileNotFoundError:
                same = False
            if same:
                self.fd = fd
                _HELD.add(fd)
                self._claim(fd)
                return self
            os.close(fd)
        raise self._held(None)  # pragma: no cover - ten lost races in a row

    def _open(self, flags: int) -> int:
        try:
            return os.open(self.path, flags | getattr(os, "O_CLOEXEC", 0), 0o644)
        except OSError as exc:
            raise ArtifactError(f"{self.path}: cannot create the lock ({exc.strerror})",
                                hint="choose an output folder you can write") from None

    def _claim(self, fd: int) -> None:
        """Write our pid into the locked file; remember a stale holder's."""
        old = _pid_of(os.read(fd, 64))
        if old is not None and old != os.getpid():
            self.took_over = old
        os.lseek(fd, 0, os.SEEK_SET)
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        os.fsync(fd)

    def _holder(self, wait: bool = False) -> int | None:
        for _ in range(20 if wait else 1):  # the holder writes its pid just after locking
            try:
                pid = _pid_of(self.path.read_bytes())
            except OSError:
                pid = None
            if pid is not None or not wait:
                return pid
            time.sleep(0.01)
        return None

    def _held(self, pid: int | None) -> ArtifactError:
        who = f"pid {pid}" if pid is not None else "another process"
        return ArtifactError(f"{self.run_dir}: another training ({who}) is writing this run "
                             "folder", hint="wait until it ends, or choose another output "
                             "folder; two trainings never share one")

    def _acquire_exclusive(self) -> RunLock:  # pragma: no cover - not on POSIX
        for _ in range(10):
            try:
                fd = self._open(os.O_RDWR | os.O_CREAT | os.O_EXCL)
            except ArtifactError:
                if not self.path.exists():
                    raise
                pid = self._holder(wait=True)
                if pid is not None and _alive(pid):
                    raise self._held(pid) from None
                try:
                    self.path.unlink()
                except FileNotFoundError:
                    pass
                self.took_over = pid
                continue
            self.fd = fd
            _HELD.add(fd)
            os.write(fd, f"{os.getpid()}\n".encode())
            return self
        raise self._held(None)

    def release(self) -> None:
        """Remove the lock file, then unlock (a training that opened the file meanwhile sees,
        once it holds the lock, that the path no longer names its file, and tries again)."""
        if self.fd is None:
            return
        fd, self.fd = self.fd, None
        _HELD.discard(fd)
        try:
            self.path.unlink()
        except OSError:
            pass
        try:
            import fcntl

            fcntl.flock(fd, fcntl.LOCK_UN)
        except (ImportError, OSError):  # pragma: no cover - not on POSIX
            pass
        os.close(fd)

    def __enter__(self) -> RunLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()


_HELD: set[int] = set()   # the file descriptors of the locks this process holds


def close_inherited_locks() -> None:
    """In a forked child: close the copies of the parent's lock files, so that a lock lives
    exactly as long as the training that took it (worker processes call this first)."""
    for fd in list(_HELD):
        try:
            os.close(fd)
        except OSError:
            pass
    _HELD.clear()


def _pid_of(data: bytes) -> int | None:
    text = data.decode("ascii", errors="replace").strip()
    return int(text) if text.isdigit() else None


def _alive(pid: int) -> bool:  # pragma: no cover - not on POSIX
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True
    return True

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

import json
import platform
import zipfile
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
from numpy.lib import format as npformat

from .. import __version__
from ..artifacts import json_bytes, load_json_file, write_atomic
from ..automata.energy import Energy
from ..automata.fspa import Fspa
from ..errors import ArtifactError
from ..game.env import VecEnv, num_observations
from ..game.rewards import NEEDS_ENERGY_WORLD, parse_reward
from ..limits import (
    MAX_NPZ_MEMBER_BYTES,
    NPZ_HEADER_BYTES,
    Refused,
    check_regular,
    clip,
    json_loads,
)
from ..logic.syntax import Spec
from ..task import Task, changed_inputs, load_task
from ..world.model import World
from .config import TrainConfig
from .lock import LOCK_FILE, RunLock, close_inherited_locks  # noqa: F401 (re-exported)
from .packing import MASK, ROWS

RUN_FORMAT = "tltlc.run"
CHECKPOINT_FORMAT = "tltlc.checkpoint"
POLICY_FORMAT = "tltlc.policy"
CURVES_FORMAT = "tltlc.curves"
FORMAT_VERSION = 1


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
                      step_cost=cfg.step_cost if cfg.algo == "ppo" else 0.0, order=cfg.order,
                      observation=cfg.observation)


def load_game(cfg: TrainConfig) -> Game:
    """The task of ``cfg`` (:func:`tltlc.task.load_task`)."""
    return Game(load_task(cfg.spec, cfg.world, cfg.weights), cfg.reward)


def load_run_game(run: Path, meta: dict, cfg: TrainConfig) -> Game:
    """:func:`load_game` for a trained run, refusing inputs that changed since it was
    trained (its ``config.json`` keeps their hashes; :func:`tltlc.task.changed_inputs`)."""
    for what in ("spec", "world", "weights"):
        path = getattr(cfg, what, None)
        if path is not None and not Path(path).exists():   # e.g. a project moved without it
            raise ArtifactError(f"{run}: the run's {what} file {path} is missing (config.json "
                                "records it relative to the run folder)",
                                hint=_elsewhere(what, "put it back"))
    game = load_game(cfg)
    changed = changed_inputs(meta["sha256"], game.sha256)
    if changed:
        what = changed[0]
        raise ArtifactError(f"{run}: the {what} file changed since the run was trained",
                            hint=_elsewhere(what, f"restore {getattr(cfg, what, what)} as "
                                            "it was"))
    return game


def _elsewhere(what: str, first: str) -> str:
    """The hint for a run input that is missing or changed: ``first``, or (spec, world)
    the flag that points to the file the run was trained on elsewhere."""
    if what == "spec":
        return (f"{first}, or pass the run's spec elsewhere with --spec FILE (evaluate, "
                "render world --run, train --resume; checked by hash)")
    if what == "world":
        return (f"{first}, or pass the run's world elsewhere with --world FILE (evaluate, "
                "train --resume; render world --run takes it as WORLD; checked by hash)")
    return first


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
            "observations": num_observations(w, cfg.observation),
            "horizon": w.horizon,
            "fspa_states": game.fspa.num_states,
        },
        "seeds": cfg.seed_list,
    }


# ------------------------------------------------------------------------ the files


def _npz_writer(arrays: dict[str, np.ndarray]) -> Callable[[BinaryIO], None]:
    """What writes ``arrays`` as an npz into an open file (for :func:`write_atomic`:
    written where it goes, not built in memory first)."""
    return lambda fh: np.savez(fh, **arrays)  # type: ignore[arg-type]


# what each npz artifact holds: key -> (dtype kinds, shape); in a shape, a letter is a size
# the run's config.json gives (S seeds, n agents, V observations, A actions, M memory, F FSPA
# states, E episodes; e: episodes so far, at most E), "*" any size
_POLICY_COMMON: dict[str, tuple[str, str]] = {
    "format": ("U", ""), "version": ("iu", ""), "algo": ("U", ""), "seeds": ("iu", "S"),
    "agents": ("U", "n"), "num_actions": ("iu", "n"), "tau": ("f", ""), "epsilon": ("f", ""),
}
_POLICY_PARAMS: dict[str, dict[str, tuple[str, str]]] = {
    "qlearning": {"q": ("f", "SnVA")},
    "ppo": {"theta_action": ("f", "SnMVA"), "theta_node": ("f", "SnMVM")},
    "gaps": {"theta_action": ("f", "SnMVA"), "theta_node": ("f", "SnMVM")},
}
_CURVES: dict[str, tuple[str, str]] = {
    "format": ("U", ""), "version": ("iu", ""), "seeds": ("iu", "S"),
    "outcome": ("iuf", "eS"), "length": ("iuf", "eS"), "last_q": ("iu", "eS"),
    "shaped_return": ("f", "eS"), "entropy": ("f", "eS"), "loss": ("f", "eS"),
    "end_energy": ("f", "F"), "end_energy_name": ("U", ""),
}
_CHECKPOINT: dict[str, tuple[str, str]] = {
    "format": ("U", ""), "version": ("iu", ""), "episode": ("iu", ""), "config": ("U", ""),
    "sha256": ("U", ""), "rng_states": ("U", "S"),
}
_REQUIRED = {POLICY_FORMAT: ("format", "version", "algo", "seeds", "num_actions"),
             CURVES_FORMAT: ("format", "version", "seeds", "outcome"),
             CHECKPOINT_FORMAT: ("format", "version", "episode", "config", "sha256",
                                 "rng_states")}


def _sizes(meta: dict) -> dict[str, int]:
    """The sizes a run's config.json gives (see the shapes above)."""
    g, c = meta["game"], meta["config"]
    return {"S": len(meta["seeds"]), "n": len(g["agents"]), "V": g["observations"],
            "A": max(g["num_actions"]), "M": c.get("memory", 1), "F": g["fspa_states"],
            "E": c["episodes"]}


def _expected(meta: dict, fmt: str) -> dict[str, tuple[str, str]]:
    algo = meta["config"]["algo"]
    params = _POLICY_PARAMS.get(algo, {})
    if fmt == POLICY_FORMAT:
        return {**_POLICY_COMMON, **params}
    if fmt == CURVES_FORMAT:
        return dict(_CURVES)
    return {**_CHECKPOINT, **{"param_" + k: v for k, v in params.items()},
            **{"curve_" + k: v for k, v in _CURVES.items() if "e" in v[1]}}


def _fits(shape: tuple[int, ...], want: str, sizes: dict[str, int]) -> bool:
    if len(shape) != len(want):
        return False
    for got, w in zip(shape, want, strict=True):
        if w == "e":
            if got > sizes["E"]:
                return False
        elif w != "*" and got != sizes[w]:
            return False
    return True


def _shape_text(want: str, sizes: dict[str, int]) -> str:
    dims = [f"<= {sizes['E']}" if w == "e" else "any" if w == "*" else str(sizes[w])
            for w in want]
    return "(" + ", ".join(dims) + ("," if len(dims) == 1 else "") + ")"


def _member_bound(meta: dict | None, key: str, fmt: str) -> int:
    """The most bytes the ``.npy`` member ``key`` may unpack to."""
    if meta is None:
        return MAX_NPZ_MEMBER_BYTES
    sizes = _sizes(meta)
    kinds, want = _expected(meta, fmt).get(key, ("", ""))
    if not kinds:   # a key the format does not name (checkpoint state of a learner)
        big = sizes["S"] * sizes["n"] * max(sizes["M"], 1) * sizes["V"] * \
            max(sizes["A"], sizes["M"], 1)
        return min(MAX_NPZ_MEMBER_BYTES, 8 * big + NPZ_HEADER_BYTES)
    n = 1
    for w in want:
        n *= sizes["E"] if w == "e" else sizes.get(w, 1)
    width = 2048 if kinds == "U" else 8   # a string array: up to 512 characters of UCS-4
    return min(MAX_NPZ_MEMBER_BYTES, max(n, 1) * width + NPZ_HEADER_BYTES)


def _read_members(path: Path, fmt: str, meta: dict | None) -> dict[str, np.ndarray]:
    """Each ``.npy`` member of the npz at ``path``: its unpacked size bounded before it is
    read (a zip bomb is refused), its header's dtype and shape checked before its data is
    allocated, and object arrays refused (no pickles)."""
    check_regular(path)
    data: dict[str, np.ndarray] = {}
    with zipfile.ZipFile(path) as zf:
        infos = zf.infolist()
        if len(infos) > 256:
            raise ArtifactError(f"{path}: {len(infos)} members, more than a {fmt} file has")
        for info in infos:
            key = info.filename[:-4] if info.filename.endswith(".npy") else info.filename
            bound = _member_bound(meta, key, fmt)
            if info.file_size > bound:
                raise ArtifactError(f"{path}: {clip(key)} unpacks to {info.file_size} bytes, "
                                    f"more than the {bound} a {fmt} file of this run can hold",
                                    hint="the file is damaged or not written by tltlc")
            with zf.open(info) as fh:
                version = npformat.read_magic(fh)
                if version == (1, 0):
                    shape, _, dtype = npformat.read_array_header_1_0(fh)
                elif version in ((2, 0), (3, 0)):
                    shape, _, dtype = npformat.read_array_header_2_0(fh)
                else:
                    raise ValueError(f"unsupported .npy version {version}")
                if dtype.hasobject:
                    raise ArtifactError(f"{path}: {clip(key)} is an object array",
                                        hint="tltlc never reads pickled objects")
                nbytes = int(np.prod(shape, dtype=object)) * dtype.itemsize
                if nbytes > info.file_size:
                    raise ArtifactError(f"{path}: {clip(key)} claims shape {shape} but holds "
                                        f"only {info.file_size} bytes")
            with zf.open(info) as fh:
                data[key] = npformat.read_array(fh, allow_pickle=False)
    return data


def load_npz(path: Path, fmt: str) -> dict[str, np.ndarray]:
    """A run's ``.npz`` artifact (policy, curves, checkpoint), checked before it is trusted:
    its format and version, and, against the ``config.json`` of its run folder, its keys,
    dtypes and shapes (every member's size is bounded before it is read)."""
    path = Path(path)
    meta: dict | None = None
    if (path.parent / "config.json").exists():
        meta = read_run(path.parent)
    try:
        data = _read_members(path, fmt, meta)
    except FileNotFoundError:
        raise ArtifactError(f"{path}: no such file",
                            hint="pass a run folder written by `tltlc train`") from None
    except Refused as exc:
        raise ArtifactError(f"{path}: cannot read ({exc.reason})") from None
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error,
            NotImplementedError) as exc:
        raise ArtifactError(f"{path}: not a readable npz file ({clip(str(exc))})",
                            hint="the file is damaged; train the run again") from None
    fmt_value = data.get("format")
    if fmt_value is None or fmt_value.shape != () or str(fmt_value) != fmt:
        raise ArtifactError(f"{path}: not a {fmt} file")
    version = data.get("version")
    if version is None or version.shape != () or version.dtype.kind not in "iu" or \
            int(version) != FORMAT_VERSION:
        raise ArtifactError(f"{path}: unsupported {fmt} version "
                            f"{clip(str(version)) if version is not None else None}")
    for key in _REQUIRED[fmt]:
        if key not in data:
            raise ArtifactError(f"{path}: {key} is missing",
                                hint="the file is damaged or not written by tltlc")
    if meta is not None:
        _check_against(path, fmt, data, meta)
    return data


def _check_against(path: Path, fmt: str, data: dict[str, np.ndarray], meta: dict) -> None:
    """``data`` fits the run whose ``config.json`` is ``meta``."""
    sizes = _sizes(meta)
    expected = _expected(meta, fmt)
    prefix = "param_" if fmt == CHECKPOINT_FORMAT else ""
    for key, arr in data.items():
        if key not in expected:
            if fmt == CHECKPOINT_FORMAT and key.startswith("param_"):
                continue   # a learner's own state (Adam moments, ...), bounded in size above
            if fmt == POLICY_FORMAT and key in ("tau",):
                continue
            raise ArtifactError(f"{path}: unexpected array {clip(key)!r}",
                                hint="the file is damaged or not written by tltlc")
        kinds, want = expected[key]
        if arr.dtype.kind not in kinds:
            raise ArtifactError(f"{path}: {key} has dtype {arr.dtype} but a {fmt} file "
                                f"holds {'strings' if kinds == 'U' else 'numbers'} there")
        if not _fits(arr.shape, want, sizes):
            raise ArtifactError(f"{path}: {key} has shape {arr.shape} but the run's config "
                                f"says {_shape_text(want, sizes)}",
                                hint="the file is damaged, or from another run")
    if fmt != CURVES_FORMAT:
        for key in _POLICY_PARAMS.get(meta["config"]["algo"], {}):
            packed = prefix + MASK + key in data and prefix + ROWS + key in data
            if prefix + key not in data and not (fmt == CHECKPOINT_FORMAT and packed):
                raise ArtifactError(f"{path}: {prefix + key} is missing",
                                    hint="the file is damaged or not written by tltlc")
    if "seeds" in data and [int(s) for s in data["seeds"]] != list(meta["seeds"]):
        raise ArtifactError(f"{path}: seeds {clip(str(data['seeds'].tolist()))} but the "
                            f"run's config says {meta['seeds']}")
    if fmt == POLICY_FORMAT:
        if str(data["algo"]) != meta["config"]["algo"]:
            raise ArtifactError(f"{path}: algo is {clip(str(data['algo']))!r} but the run's "
                                f"config says {meta['config']['algo']!r}")
        if [int(k) for k in data["num_actions"]] != list(meta["game"]["num_actions"]):
            raise ArtifactError(f"{path}: num_actions {data['num_actions'].tolist()} but the "
                                f"run's config says {meta['game']['num_actions']}")
        if "agents" in data and [str(a) for a in data["agents"]] != meta["game"]["agents"]:
            raise ArtifactError(f"{path}: agents {clip(str(data['agents'].tolist()))} but "
                                f"the run's config says {meta['game']['agents']}")
    lengths = {arr.shape[0] for k, arr in data.items()
               if expected.get(k, ("", ""))[1].startswith("e")}
    if len(lengths) > 1:
        raise ArtifactError(f"{path}: the curves have different numbers of episodes "
                            f"({sorted(lengths)})")
    if fmt == CHECKPOINT_FORMAT and lengths and lengths != {int(data["episode"])}:
        raise ArtifactError(f"{path}: episode is {int(data['episode'])} but the curves hold "
                            f"{lengths.pop()} episodes")
    last_q = data.get(prefix.replace("param_", "curve_") + "last_q")
    if last_q is not None and last_q.size and (last_q.min() < 0 or
                                               last_q.max() >= sizes["F"]):
        raise ArtifactError(f"{path}: last_q holds FSPA states outside 0 .. "
                            f"{sizes['F'] - 1}")


def read_run(run_dir: Path) -> dict:
    """A run's ``config.json``, checked: its format, version, and the types of the fields
    the readers of the run rely on (seeds, the game's sizes, the configuration's inputs)."""
    path = Path(run_dir) / "config.json"
    obj = load_json_file(path, "run configuration",
                         missing_hint="pass a folder written by `tltlc train`")
    if not isinstance(obj, dict) or obj.get("format") != RUN_FORMAT:
        raise ArtifactError(f"{path}: not a {RUN_FORMAT} file")
    if obj.get("version") != FORMAT_VERSION or isinstance(obj.get("version"), bool):
        raise ArtifactError(f"{path}: unsupported {RUN_FORMAT} version "
                            f"{clip(repr(obj.get('version')))}")
    _check_run(path, obj)
    return obj


def _is_int(x: Any, lo: int = 0, hi: int = 2**63 - 1) -> bool:
    return isinstance(x, int) and not isinstance(x, bool) and lo <= x <= hi


def _check_run(path: Path, obj: dict) -> None:
    def bad(field: str, value: Any, want: str) -> ArtifactError:
        return ArtifactError(f"{path}: {field} is {clip(repr(value))}, expected {want}",
                             hint="the file is damaged; restore it or train the run again")

    cfg, game, seeds, sha = (obj.get(k) for k in ("config", "game", "seeds", "sha256"))
    if not isinstance(cfg, dict):
        raise bad("config", cfg, "a mapping of the training's settings")
    for key in ("spec", "world"):
        if not isinstance(cfg.get(key), str):
            raise bad(f"config.{key}", cfg.get(key), "a file name")
    if cfg.get("weights") is not None and not isinstance(cfg["weights"], str):
        raise bad("config.weights", cfg["weights"], "a file name or null")
    if not isinstance(cfg.get("algo"), str):
        raise bad("config.algo", cfg.get("algo"), "the name of a learner")
    if not _is_int(cfg.get("episodes"), 1):
        raise bad("config.episodes", cfg.get("episodes"), "a positive integer")
    if "memory" in cfg and not _is_int(cfg["memory"], 1, 4096):
        raise bad("config.memory", cfg["memory"], "a positive integer")
    if not isinstance(seeds, list) or not seeds or not all(_is_int(s) for s in seeds):
        raise bad("seeds", seeds, "a list of seeds (integers >= 0)")
    if not isinstance(sha, dict) or not all(isinstance(v, str) for v in sha.values()):
        raise bad("sha256", sha, "a mapping of file hashes")
    if not isinstance(game, dict):
        raise bad("game", game, "a mapping")
    agents = game.get("agents")
    if not isinstance(agents, list) or not agents or not all(isinstance(a, str)
                                                             for a in agents):
        raise bad("game.agents", agents, "a list of agent names")
    na = game.get("num_actions")
    if not isinstance(na, list) or len(na) != len(agents) or \
            not all(_is_int(k, 1, 1 << 20) for k in na):
        raise bad("game.num_actions", na, f"{len(agents)} positive integers, one per agent")
    for key in ("observations", "horizon", "fspa_states"):
        if not _is_int(game.get(key), 1, 1 << 24):
            raise bad(f"game.{key}", game.get(key), "a positive integer")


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
        write_atomic(files["policy"], _npz_writer(policy))
    if curves is not None:
        files["curves"] = out / "curves.npz"
        write_atomic(files["curves"], _npz_writer(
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
    write_atomic(path, _npz_writer(arrays))


@dataclass(frozen=True)
class Checkpoint:
    episode: int
    params: dict[str, np.ndarray]
    rng_states: list[dict]
    curves: dict[str, np.ndarray]
    config: dict
    sha256: dict


def read_checkpoint(path: Path) -> Checkpoint:
    """A run's ``checkpoint.npz``, checked (:func:`load_npz`), its generator states too."""
    path = Path(path)
    d = load_npz(path, CHECKPOINT_FORMAT)

    def parsed(key: str, value: Any) -> Any:
        try:
            return json_loads(str(value))
        except Refused as exc:
            raise ArtifactError(f"{path}: {key} is not readable ({exc.reason})") from None

    states = [parsed(f"rng_states[{i}]", s) for i, s in enumerate(np.atleast_1d(d["rng_states"]))]
    for i, st in enumerate(states):
        try:
            np.random.PCG64().state = st
        except (TypeError, ValueError, KeyError, OverflowError):
            raise ArtifactError(f"{path}: rng_states[{i}] is not the state of a PCG64 "
                                "generator", hint="the file is damaged; remove it to train "
                                "from the start") from None
    config, sha = parsed("config", d["config"]), parsed("sha256", d["sha256"])
    if not isinstance(config, dict) or not isinstance(sha, dict):
        raise ArtifactError(f"{path}: config and sha256 must be JSON mappings")
    return Checkpoint(
        episode=int(d["episode"]),
        params={k[6:]: v for k, v in d.items() if k.startswith("param_")},
        rng_states=states,
        curves={k[6:]: v for k, v in d.items() if k.startswith("curve_")},
        config=config, sha256=sha)

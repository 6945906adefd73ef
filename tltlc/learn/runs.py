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

**What ties a run's files together** (run format 2, :data:`FORMAT_VERSION`): ``config.json``
records the run's id (:func:`run_id`: the sha256 of its settings, its inputs' sha256, its
game and its seeds; nothing that depends on where, when or by how many workers it ran), and
every npz records that id, the tltlc version that wrote it and the list of its members. A
reader refuses a file of another run, a member or key that is missing (naming the file and
the field, never a default), and a ``config.json`` whose content no longer gives its id (it
was edited). Files of run format 1, written before the tie, are still read, with one
:class:`OldRunWarning` per file; a run of format 1 that is resumed goes on writing files of
its format.
"""

from __future__ import annotations

import json
import platform
import re
import warnings
import zipfile
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO, cast

import numpy as np
from numpy.lib import format as npformat

from .. import __version__
from ..artifacts import json_bytes, load_json_file, sha256_bytes, write_atomic
from ..automata.energy import Energy
from ..automata.fspa import Fspa
from ..automata.product import ProductFspa
from ..errors import ArtifactError
from ..game.env import VecEnv, num_observations
from ..game.rewards import NEEDS_ENERGY_WORLD, Observation, Rewards, parse_reward
from ..limits import (
    MAX_NPZ_MEMBER_BYTES,
    NPZ_HEADER_BYTES,
    Refused,
    check_regular,
    clip,
    json_loads,
)
from ..logic.syntax import Spec
from ..product.bound import TimeToGoBound
from ..product.togo import TimeToGo
from ..schema import Array
from ..task import Task, changed_inputs, load_task
from ..world.model import World
from .algos import algorithm
from .config import PATH_FIELDS, TrainConfig, config_from_json, required_settings
from .groups import resolve_observation
from .lock import LOCK_FILE, RunLock, close_inherited_locks  # noqa: F401 (re-exported)
from .packing import MASK, ROWS
from .records import GAME_KEYS, RUN_KEYS, RunMeta

RUN_FORMAT = "tltlc.run"
CHECKPOINT_FORMAT = "tltlc.checkpoint"
POLICY_FORMAT = "tltlc.policy"
CURVES_FORMAT = "tltlc.curves"
FORMAT_VERSION = 2          # the run format this tltlc writes: files tied to their run
READ_VERSIONS = (1, 2)      # the run formats it reads (1: before the tie, with a warning)


class OldRunWarning(UserWarning):
    """A run file of run format 1, written before run files recorded their run: it is read,
    but it cannot be checked against the other files of its run (one warning per file;
    the command line shows it as one line on stderr)."""


def _predates_the_tie(path: Path) -> None:
    warnings.warn(f"{path}: written before run files recorded their run (run format 1), so "
                  "it cannot be checked against its run's config.json; train the run again "
                  "to have its files checked", OldRunWarning, stacklevel=1)


def writer_of(tltlc_version: Any) -> str:
    """``tltlc X`` where a file says which tltlc wrote it with a version number (letters,
    digits, ``.+-_``, at most 40: nothing else of a file is echoed), else ``another
    tltlc``."""
    if isinstance(tltlc_version, str) and re.fullmatch(r"[0-9A-Za-z.+_-]{1,40}",
                                                       tltlc_version):
        return f"tltlc {tltlc_version}"
    return "another tltlc"


def _unsupported(path: Path, fmt: str, version: Any, tltlc_version: Any) -> ArtifactError:
    """The error for a run file of a version this tltlc does not read."""
    return ArtifactError(
        f"{path}: {fmt} version {clip(repr(version))}, written by "
        f"{writer_of(tltlc_version)}; this tltlc ({__version__}) reads versions "
        f"{READ_VERSIONS[0]}-{READ_VERSIONS[-1]} of the run format",
        hint="use the tltlc that wrote it, or train the run again with this one")


# --------------------------------------------------------------------------- the game


@dataclass(frozen=True)
class Game:
    """A configuration's task (:class:`tltlc.task.Task`, loaded once by
    :func:`tltlc.task.load_task`) as training and evaluation read it. Everything is the
    task's; the world energy table is computed only when asked for, and only when the
    configuration's reward needs it (evaluation never does). ``togo``: the ``togo`` reward's
    time-to-go table where the run's set-up already has it (:mod:`.setup_cache`)."""

    task: Task
    reward: str
    togo: TimeToGo | TimeToGoBound | None = field(default=None, compare=False, repr=False)

    @property
    def world(self) -> World:
        return self.task.need_world()

    @property
    def spec(self) -> Spec:
        return self.task.spec

    @property
    def fspa(self) -> Fspa | ProductFspa:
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
        cfg = resolve_observation(cfg, self.world)   # (auto: as a training resolves it)
        r = cfg.reward
        rewards = Rewards.parse(r.terms, gamma=cfg.discount, C=r.C, kappa=r.kappa,
                                phi_g=r.phi_g, phi_end=r.phi_end,
                                step_cost=cfg.algorithm.step_cost(cfg), order=r.order,
                                togo=r.togo, togo_share=r.togo_share,
                                togo_dead=r.togo_dead)
        return VecEnv(self.world, self.fspa, self.energy, rewards,
                      Observation.parse(cfg.observation.terms),
                      energy_world=self.energy_world, predicates=self.predicates,
                      togo=self.togo)


def load_game(cfg: TrainConfig) -> Game:
    """The task of ``cfg`` (:func:`tltlc.task.load_task`)."""
    i = cfg.inputs
    return Game(load_task(i.spec, i.world, i.weights), cfg.reward.terms)


def load_run_game(run: Path, meta: RunMeta, cfg: TrainConfig) -> Game:
    """:func:`load_game` for a trained run, refusing inputs that changed since it was
    trained (its ``config.json`` keeps their hashes; :func:`tltlc.task.changed_inputs`)."""
    for what in ("spec", "world", "weights"):
        path = getattr(cfg.inputs, what)
        if path is not None and not Path(path).exists():   # e.g. a project moved without it
            raise ArtifactError(f"{run}: the run's {what} file {path} is missing (config.json "
                                "records it relative to the run folder)",
                                hint=_elsewhere(what, "put it back"))
    game = load_game(cfg)
    changed = changed_inputs(meta["sha256"], game.sha256)
    if changed:
        raise input_changed(run, changed, meta, cfg, "trained")
    return game


def input_changed(run: Path, changed: list[str], meta: RunMeta, cfg: TrainConfig | None,
                  since: str) -> ArtifactError:
    """The error for a run whose inputs ``changed`` (:func:`tltlc.task.changed_inputs`;
    ``meta``: its config.json). An automaton that differs from an unchanged spec's is no
    file that changed: the tltlc that trained the run compiled the spec otherwise (another
    version or build), and the message says which tltlc wrote the run."""
    what = changed[0]
    if what == "fspa":
        return ArtifactError(
            f"{run}: this tltlc ({__version__}) compiles the run's spec, unchanged, into "
            f"another automaton than the tltlc that trained the run did "
            f"({writer_of(meta.get('tltlc_version'))}, run format "
            f"{meta.get('version')}): the run's policies and curves are about that "
            "automaton's states", hint="use the tltlc that trained the run, or train it "
            "again with this one")
    path = getattr(cfg, what, what) if cfg is not None else what
    return ArtifactError(f"{run}: the {what} file changed since the run was {since}",
                         hint=_elsewhere(what, f"restore {path} as it was"))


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


def run_id(meta: RunMeta | dict[str, Any]) -> str:
    """The id of the run whose ``config.json`` is ``meta``: the sha256 of the canonical JSON
    of what makes it this configuration of this task: its settings (the input paths only as
    given or not: where the files lie is no setting), its inputs' sha256, its game and its
    seeds. Nothing in it depends on the run folder's path, the time, the process or the
    number of workers, so the same settings and inputs always give the same id."""
    conf = {k: (v is not None) if k in PATH_FIELDS else v for k, v in meta["config"].items()}
    source = {"format": RUN_FORMAT, "config": conf, "sha256": meta["sha256"],
              "game": meta["game"], "seeds": meta["seeds"]}
    return sha256_bytes(json.dumps(source, sort_keys=True, ensure_ascii=False,
                                   allow_nan=False, separators=(",", ":")).encode("utf-8"))


def run_metadata(cfg: TrainConfig, game: Game) -> RunMeta:
    """The content of ``config.json`` (run format 2: with its :func:`run_id`)."""
    w = game.world
    meta: RunMeta = {
        "format": RUN_FORMAT,
        "version": FORMAT_VERSION,
        "run_id": "",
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
            "observations": num_observations(w, cfg.observation.terms),
            "horizon": w.horizon,
            "fspa_states": game.fspa.num_states,
        },
        "seeds": cfg.seed_list,
    }
    if isinstance(game.fspa, ProductFspa):   # decomposed: the components' sizes
        meta["game"]["components"] = [c.num_states for c in game.fspa.components]

    meta["run_id"] = run_id(meta)
    return meta


def as_run_format(meta: RunMeta, version: int) -> RunMeta:
    """``meta`` as a run of format ``version`` records it: a run of format 1 (an old run
    resumed) has no run id, and its files are written in its format."""
    if version >= 2:
        return meta
    return cast(RunMeta, {k: (version if k == "version" else v) for k, v in meta.items()
                          if k != "run_id"})


# ------------------------------------------------------------------------ the files


def _npz_writer(arrays: dict[str, np.ndarray], meta: RunMeta) -> Callable[[BinaryIO], None]:
    """What writes ``arrays`` as an npz of the run ``meta`` into an open file (for
    :func:`write_atomic`: written where it goes, not built in memory first). In run format
    2 the file also gets its tie: the run's id, the tltlc version, the list of its members."""
    if meta["version"] >= 2:
        arrays = {**arrays, "run_id": np.array(meta["run_id"]),
                  "tltlc_version": np.array(__version__)}
        arrays["members"] = np.array(sorted(arrays))
    return lambda fh: np.savez(fh, **arrays)  # type: ignore[arg-type]


def npz_fingerprint(path: Path) -> str:
    """The sha256 of the names, CRC-32s and sizes of the members of the npz at ``path``,
    read from the zip's directory (nothing is unpacked): it changes with any member's bytes,
    but not with the zip's timestamps, so the same arrays give the same fingerprint. A
    report records those of the files it was computed from."""
    try:
        check_regular(path)
        with zipfile.ZipFile(path) as zf:
            rows = [[i.filename, i.CRC, i.file_size] for i in zf.infolist()]
    except FileNotFoundError:
        raise ArtifactError(f"{path}: no such file") from None
    except Refused as exc:
        raise ArtifactError(f"{path}: cannot read ({exc.reason})") from None
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise ArtifactError(f"{path}: not a readable npz file ({clip(str(exc))})") from None
    return sha256_bytes(json.dumps(rows).encode("utf-8"))


# what each npz artifact holds: key -> its schema (tltlc.schema.Array: dtype kinds, shape);
# in a shape, a letter is a size the run's config.json gives (S seeds, n agents, V
# observations, A actions, M memory, F FSPA states, E episodes; e: episodes so far, at
# most E), "*" any size. A learner's parameters: its algorithm's policy_members.
_TIE: dict[str, Array] = {   # format 2
    "run_id": Array("U"), "tltlc_version": Array("U"), "members": Array("U", "*"),
}
_POLICY_COMMON: dict[str, Array] = {
    "format": Array("U"), "version": Array("iu"), "algo": Array("U"),
    "seeds": Array("iu", "S"), "agents": Array("U", "n"), "num_actions": Array("iu", "n"),
    "tau": Array("f"), "epsilon": Array("f"),
}


def _policy_params(algo: Any) -> dict[str, Array]:
    """The learner's parameters in its policy.npz (its algorithm's ``policy_members``)."""
    alg = algorithm(algo) if isinstance(algo, str) else None
    return dict(alg.policy_members) if alg is not None else {}


_CURVES: dict[str, Array] = {
    "format": Array("U"), "version": Array("iu"), "seeds": Array("iu", "S"),
    "outcome": Array("iuf", "eS"), "length": Array("iuf", "eS"), "last_q": Array("iu", "eS"),
    "shaped_return": Array("f", "eS"), "entropy": Array("f", "eS"), "loss": Array("f", "eS"),
    "end_energy": Array("f", "F"), "end_energy_name": Array("U"),
}
_CHECKPOINT: dict[str, Array] = {
    "format": Array("U"), "version": Array("iu"), "episode": Array("iu"),
    "config": Array("U"), "sha256": Array("U"), "rng_states": Array("U", "S"),
}
# what a file of run format 1 must hold (format 2: every member of its format, and every
# member it lists); policy.npz has had all of its common members since the first version
_REQUIRED = {POLICY_FORMAT: tuple(_POLICY_COMMON),
             CURVES_FORMAT: ("format", "version", "seeds", "outcome"),
             CHECKPOINT_FORMAT: ("format", "version", "episode", "config", "sha256",
                                 "rng_states")}
MAX_MEMBERS = 256   # members of an npz artifact (a checkpoint has about 30)


def _sizes(meta: RunMeta) -> dict[str, int]:
    """The sizes a run's config.json gives (see the shapes above)."""
    g, c = meta["game"], meta["config"]
    return {"S": len(meta["seeds"]), "n": len(g["agents"]), "V": g["observations"],
            "A": max(g["num_actions"]), "M": c.get("memory", 1), "F": g["fspa_states"],
            "E": c["episodes"], "H": g["horizon"]}


def _expected(meta: RunMeta, fmt: str) -> dict[str, Array]:
    algo = meta["config"]["algo"]
    params = _policy_params(algo)
    if fmt == POLICY_FORMAT:
        return {**_POLICY_COMMON, **params, **_TIE}
    if fmt == CURVES_FORMAT:
        return {**_CURVES, **_TIE}
    return {**_CHECKPOINT, **{"param_" + k: v for k, v in params.items()},
            **{"curve_" + k: v for k, v in _CURVES.items() if "e" in v.shape}, **_TIE}


def _required(fmt: str) -> list[str]:
    """The members every file of format 2 of ``fmt`` holds (the learner's parameters are
    checked with the run's config: dense or row-packed, :func:`_check_against`)."""
    if fmt == POLICY_FORMAT:
        return [*_POLICY_COMMON, *_TIE]
    if fmt == CURVES_FORMAT:
        return [*_CURVES, *_TIE]
    return [*_CHECKPOINT, *("curve_" + k for k, v in _CURVES.items() if "e" in v.shape),
            *_TIE]


def _member_bound(meta: RunMeta | None, key: str, fmt: str) -> int:
    """The most bytes the ``.npy`` member ``key`` may unpack to."""
    if meta is None:
        return MAX_NPZ_MEMBER_BYTES
    sizes = _sizes(meta)
    member = _expected(meta, fmt).get(key)
    if member is None:   # a key the format does not name (checkpoint state of a learner)
        big = sizes["S"] * sizes["n"] * max(sizes["M"], 1) * sizes["V"] * \
            max(sizes["A"], sizes["M"], 1)
        return min(MAX_NPZ_MEMBER_BYTES, 8 * big + NPZ_HEADER_BYTES)
    n = member.most_items(sizes, MAX_MEMBERS)
    width = 2048 if member.kinds == "U" else 8   # a string: up to 512 characters of UCS-4
    return min(MAX_NPZ_MEMBER_BYTES, n * width + NPZ_HEADER_BYTES)


def _read_members(path: Path, fmt: str, meta: RunMeta | None) -> dict[str, np.ndarray]:
    """Each ``.npy`` member of the npz at ``path``: its unpacked size bounded before it is
    read (a zip bomb is refused), its header's dtype and shape checked before its data is
    allocated, and object arrays refused (no pickles)."""
    check_regular(path)
    data: dict[str, np.ndarray] = {}
    with zipfile.ZipFile(path) as zf:
        infos = zf.infolist()
        if len(infos) > MAX_MEMBERS:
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
    its format and version; in run format 2 every member it lists and every member of its
    format, and its tie to the ``config.json`` of its run folder (the same run id and run
    format); against that ``config.json``, its keys, dtypes and shapes (every member's size
    is bounded before it is read). A file of run format 1 is read with an
    :class:`OldRunWarning`."""
    path = Path(path)
    meta: RunMeta | None = None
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
    for key in ("format", "version"):
        if key not in data:
            raise ArtifactError(f"{path}: member {key} is missing: not a {fmt} file",
                                hint="the file is damaged or not written by tltlc")
    fmt_value = data["format"]
    if fmt_value.shape != () or str(fmt_value) != fmt:
        raise ArtifactError(f"{path}: not a {fmt} file")
    version = data["version"]
    writer = _text_member(data.get("tltlc_version"))
    if version.shape != () or version.dtype.kind not in "iu" or \
            int(version) not in READ_VERSIONS:
        raise _unsupported(path, fmt, version.tolist(), writer)
    v = int(version)
    if meta is not None and v != meta["version"]:
        raise ArtifactError(f"{path}: a file of run format {v} in a run of format "
                            f"{meta['version']} (its config.json): not this run's file",
                            hint="the file was copied from another run folder; put back this "
                            "run's, or train the run again")
    if v >= 2:
        _check_members(path, fmt, data)
    else:
        _predates_the_tie(path)
        for key in _REQUIRED[fmt]:
            if key not in data:
                raise missing_member(path, key)
    if meta is not None:
        _check_against(path, fmt, data, meta)
    if v >= 2:
        extra = sorted(set(data) - {str(x) for x in data["members"]} - {"members"})
        if extra:
            raise ArtifactError(f"{path}: unexpected member {clip(extra[0])!r} (not in its "
                                "list of members)",
                                hint="the file is damaged or not written by tltlc")
    if meta is not None:
        if v >= 2 and _text_member(data["run_id"]) != meta["run_id"]:
            raise ArtifactError(
                f"{path}: belongs to another run: its run_id is not the one in its folder's "
                "config.json (a run of another configuration, seeds or inputs)",
                hint="put back this run's file, or train the run again")
    return data


def missing_member(path: Path, key: str) -> ArtifactError:
    return ArtifactError(f"{path}: member {key} is missing",
                         hint="the file is damaged or not written by tltlc")


def _text_member(arr: np.ndarray | None) -> str | None:
    """A 0-d string member's value (None where it is absent or not one)."""
    if arr is None or arr.shape != () or arr.dtype.kind != "U":
        return None
    return str(arr)


def _check_members(path: Path, fmt: str, data: dict[str, np.ndarray]) -> None:
    """A file of run format 2 holds the members it lists (``members``), and those include
    every member of its format and its tie (:func:`load_npz` refuses those it does not
    list)."""
    listed = data.get("members")
    if listed is None:
        raise missing_member(path, "members")
    if listed.ndim != 1 or listed.dtype.kind != "U":
        raise ArtifactError(f"{path}: members has dtype {listed.dtype} and shape "
                            f"{listed.shape}, expected a list of names")
    names = [str(x) for x in listed]
    for key in [*names, *_required(fmt)]:
        if key not in data:
            raise missing_member(path, key)
    for key in ("run_id", "tltlc_version"):
        if _text_member(data[key]) is None:
            raise ArtifactError(f"{path}: {key} has dtype {data[key].dtype} and shape "
                                f"{data[key].shape}, expected a string")


def _check_against(path: Path, fmt: str, data: dict[str, np.ndarray], meta: RunMeta) -> None:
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
        member = expected[key]
        if arr.dtype.kind not in member.kinds:
            raise ArtifactError(f"{path}: {key} has dtype {arr.dtype} but a {fmt} file holds "
                                f"{'strings' if member.kinds == 'U' else 'numbers'} there")
        if not member.fits(arr.shape, sizes):
            raise ArtifactError(f"{path}: {key} has shape {arr.shape} but the run's config "
                                f"says {member.shape_text(sizes)}",
                                hint="the file is damaged, or from another run")
    if fmt != CURVES_FORMAT:
        for key in _policy_params(meta["config"]["algo"]):
            packed = prefix + MASK + key in data and prefix + ROWS + key in data
            if prefix + key not in data and not (fmt == CHECKPOINT_FORMAT and packed):
                raise missing_member(path, prefix + key)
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
               if k in expected and expected[k].shape.startswith("e")}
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


# what a config.json of run format 2 holds: every key, each of its config's settings, the
# hashes of its inputs (and of its weights where it has some)
INPUT_HASHES = ("spec", "world", "fspa")   # every run has them (format 1 too)


def read_run(run_dir: Path) -> RunMeta:
    """A run's ``config.json``, checked: its format, version, and the types of the fields
    the readers of the run rely on (seeds, the game's sizes, the configuration's inputs,
    the hashes of spec, world and automaton). In run format 2 every key and setting is
    there (a missing one is an error naming it, never a default), the settings are valid,
    and the content still gives the recorded :func:`run_id`; format 1 is read with an
    :class:`OldRunWarning`."""
    path = Path(run_dir) / "config.json"
    obj = load_json_file(path, "run configuration",
                         missing_hint="pass a folder written by `tltlc train`")
    if not isinstance(obj, dict) or obj.get("format") != RUN_FORMAT:
        gone = isinstance(obj, dict) and "format" not in obj
        raise ArtifactError(f"{path}: " + ("key format is missing: " if gone else "")
                            + f"not a {RUN_FORMAT} file",
                            hint="pass a run folder written by `tltlc train`")
    version = obj.get("version")
    if "version" not in obj:
        raise ArtifactError(f"{path}: key version is missing", hint="the file is damaged or "
                            "was edited; restore it, or train the run again")
    if not _is_int(version) or version not in READ_VERSIONS:
        raise _unsupported(path, RUN_FORMAT, version, obj.get("tltlc_version"))
    if version >= 2:
        _check_keys(path, obj)
    _check_run(path, obj)
    if version >= 2:
        config_from_json(obj["config"], str(path))   # a hand-edited algo "dqn", gamma 2, ...
        if run_id(obj) != obj["run_id"]:
            raise ArtifactError(f"{path}: its content no longer gives its run_id: the file "
                                "was edited after training", hint="restore config.json as "
                                "the training wrote it, or train the run again")
    else:
        _predates_the_tie(path)
    return cast(RunMeta, obj)   # (format 1: the keys _check_run checked)


def _check_keys(path: Path, obj: dict) -> None:
    """Every key of a config.json of run format 2 is there."""
    def missing(key: str) -> ArtifactError:
        return ArtifactError(f"{path}: key {key} is missing", hint="the file is damaged or "
                             "was edited; restore it, or train the run again")

    for key in RUN_KEYS:
        if key not in obj:
            raise missing(key)
    algo = obj["config"].get("algo") if isinstance(obj["config"], dict) else None
    writer = obj.get("tltlc_version")
    settings = required_settings(algo if isinstance(algo, str) and algorithm(algo) else "",
                                 writer if isinstance(writer, str) else None)
    for key, names in (("config", settings), ("game", GAME_KEYS)):
        if isinstance(obj[key], dict):
            for name in names:
                if name not in obj[key]:
                    raise missing(f"{key}.{name}")
    for key in ("run_id", "tltlc_version", "numpy_version", "python_version"):
        if not isinstance(obj[key], str) or not obj[key]:
            raise ArtifactError(f"{path}: {key} is {clip(repr(obj[key]))}, expected a string",
                                hint="the file is damaged; restore it or train the run again")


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
    for key in (*INPUT_HASHES, *(("weights",) if cfg.get("weights") is not None else ())):
        if key not in sha:
            raise ArtifactError(f"{path}: key sha256.{key} is missing: the run's {key} "
                                "cannot be checked", hint="the file is damaged or was edited; "
                                "restore it, or train the run again")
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
    for key in ("observations", "horizon"):
        if not _is_int(game.get(key), 1, 1 << 24):
            raise bad(f"game.{key}", game.get(key), "a positive integer")
    for key in ("fspa_states",):   # (a decomposed automaton's codes: up to 2^62)
        if not _is_int(game.get(key), 1, 1 << 62):
            raise bad(f"game.{key}", game.get(key), "a positive integer")


def write_run_files(out: Path, meta: RunMeta, params: dict[str, np.ndarray] | None,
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
        policy = {"format": np.array(POLICY_FORMAT), "version": np.array(meta["version"]),
                  "algo": np.array(cfg["algo"]),
                  "seeds": np.array(meta["seeds"], dtype=np.int64),
                  "agents": np.array(meta["game"]["agents"]),
                  "num_actions": np.array(meta["game"]["num_actions"], dtype=np.int64),
                  "tau": np.array(cfg["tau"]), "epsilon": np.array(cfg["q_epsilon"]),
                  **params}
        write_atomic(files["policy"], _npz_writer(policy, meta))
    if curves is not None:
        files["curves"] = out / "curves.npz"
        write_atomic(files["curves"], _npz_writer(
            {"format": np.array(CURVES_FORMAT), "version": np.array(meta["version"]),
             "seeds": np.array(meta["seeds"], dtype=np.int64), **curves,
             **(curves_extra or {})}, meta))
    return files


def write_checkpoint(path: Path, meta: RunMeta, episode: int, params: dict[str, np.ndarray],
                     rng_states: list[dict], curves: dict[str, np.ndarray]) -> None:
    arrays = {"format": np.array(CHECKPOINT_FORMAT), "version": np.array(meta["version"]),
              "episode": np.array(episode, dtype=np.int64),
              "config": np.array(json.dumps(meta["config"], sort_keys=True)),
              "sha256": np.array(json.dumps(meta["sha256"], sort_keys=True)),
              "rng_states": np.array([json.dumps(s, sort_keys=True) for s in rng_states]),
              **{"param_" + k: v for k, v in params.items()},
              **{"curve_" + k: v for k, v in curves.items()}}
    write_atomic(path, _npz_writer(arrays, meta))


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

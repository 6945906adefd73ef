"""The one configuration of a training run, filled from a YAML file and from flags.

:class:`TrainConfig` is frozen; every field has a docstring (read by ``docs/learning.md`` and
by the command line's help). :func:`load_config` merges, in this order, the defaults, a YAML
file and explicit overrides (flags win; ``None`` means "not given"). Paths in a YAML file are
relative to the file's folder, paths given as flags to the working directory; the resolved
configuration holds absolute paths.

The file goes through the positioned YAML layer (:mod:`tltlc.positioned`), and every value,
from the file or a flag, is checked against :data:`SCHEMA`, the :class:`~tltlc.schema.Record`
built from the dataclass's real type hints (:func:`tltlc.schema.record_of`). Unknown keys,
duplicate keys and wrong types are :class:`ConfigError` located at the file and line.
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import os
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from ..errors import Location, TltlcError
from ..game.rewards import (
    DEFAULT_OBSERVATION,
    DEFAULT_REWARD,
    PHI_END,
    PHI_PROGRESS,
    RewardParams,
    parse_observation,
    parse_reward,
)
from ..positioned import Document, Problem, describe
from ..schema import Mismatch, Record, record_of
from .gaps import GapsConfig
from .policy_graph import GraphConfig
from .ppo import ADVANTAGES, PpoConfig
from .qlearning import QConfig

ALGOS = ("gaps", "qlearning", "ppo")
PATH_FIELDS = ("spec", "world", "weights")
MAX_SEED = 2**63 - 1  # seeds are int64 in policy.npz and curves.npz


class ConfigError(TltlcError):
    """A training configuration that cannot be used: unknown key, wrong type, bad value."""

    def __init__(self, message: str, *, key: str | None = None, path: str | None = None,
                 line: int | None = None, hint: str | None = None):
        if key is not None:
            message = f"{key}: {message}"
        super().__init__(message, location=Location(path, line) if path else None, hint=hint)
        self.key = key
        self.path = path
        self.line = line


@dataclass(frozen=True)
class TrainConfig:
    """Settings of one training run (docs/learning.md). Everything a run depends on is here."""

    spec: str
    """Path of the TLTL specification (``.tltl``)."""
    world: str
    """Path of the world file (YAML, docs/world.md)."""
    algo: str = "ppo"
    """Learner: ``ppo`` (policy graphs trained by clipped-surrogate policy gradient, our
    default), ``gaps`` (policy graphs, the paper's method) or ``qlearning`` (independent
    memoryless Q-learning, the paper's baseline)."""
    reward: str = DEFAULT_REWARD
    """Reward terms summed per agent and step (docs/rewards.md), e.g. ``original``,
    ``original+rho``, ``original+rho+J`` (the paper's), ``original+phi`` (the former
    default), ``original+togo`` (the default)."""
    episodes: int = 10_000
    """Training episodes per seed (the paper: 10 000)."""
    seeds: int = 1
    """Number of independent training runs S (the paper: 500); they advance together as one
    vectorized batch."""
    seed: int = 0
    """First seed: the runs use the seeds ``seed, seed + 1, ..., seed + seeds - 1``. Seed s
    gives the same result alone or in any batch."""
    memory: int = GraphConfig.memory
    """Memory nodes M of each agent's policy graph (the paper: 10; the default recipe: 4).
    Node 0 is the first."""
    tau: float = GraphConfig.tau
    """Boltzmann temperature of the policy graphs: probabilities are softmax(theta / tau)
    (the paper: 1)."""
    alpha: float = GapsConfig.alpha
    """GAPS learning rate (the paper: 0.01)."""
    gamma: float = RewardParams.gamma
    """GAPS and PPO discount factor (the paper: 0.995); also the gamma of the ``phi`` reward
    term."""
    C: float = RewardParams.C
    """The constant C of the original reward, Eq. 1 (the paper: 1)."""
    checkpoint_every: int = 1000
    """Write ``checkpoint.npz`` every this many episodes (0: only at the end and on Ctrl-C)."""
    q_epsilon: float = QConfig.epsilon
    """Q-learning: probability of a uniformly random action (epsilon-greedy exploration)."""
    q_alpha: float = QConfig.alpha
    """Q-learning: learning rate."""
    q_gamma: float = RewardParams.gamma
    """Q-learning: discount factor; also the gamma of the ``phi`` reward term."""
    weights: str | None = None
    """Optional YAML file of FSPA edge weights for the energy J (docs/formats.md)."""
    kappa: float = RewardParams.kappa
    """Weight of the progress term g in the potential of the ``phi`` reward term,
    ``Phi = -Jw(q) + kappa * g(x, q)`` (docs/rewards.md)."""
    phi_g: str = RewardParams.phi_g
    """The progress term g of the ``phi`` potential: ``go`` (the go(s) atoms of the next
    downhill edges), ``go-mean`` (the same, a shared request counting its owners' mean
    distance instead of the largest) or ``rho`` (the robustness of the exit guard)."""
    phi_end: str = RewardParams.phi_end
    """The potential of the ``phi`` reward term once an episode ends: ``zero`` (Ng et al.
    1999; the shaped return then differs from the unshaped one by the constant -Phi(s_0))
    or ``hold`` (the potential of the state the episode ends in, so that the progress
    made by the end is paid for; docs/rewards.md)."""
    ppo_batch: int = PpoConfig.batch
    """PPO: episodes per seed in one update (the leave-one-out baseline compares them);
    ``episodes`` must be a multiple of it."""
    ppo_epochs: int = PpoConfig.epochs
    """PPO: Adam steps on each batch."""
    ppo_lr: float = PpoConfig.lr
    """PPO: Adam step size."""
    ppo_clip: float = PpoConfig.clip
    """PPO: the clipping range eps of the probability ratio."""
    ppo_entropy: float = PpoConfig.entropy
    """PPO: entropy bonus weight at the start (decays linearly to ``ppo_entropy_end`` over
    ``ppo_anneal`` episodes)."""
    ppo_entropy_end: float = PpoConfig.entropy_end
    """PPO: entropy bonus weight once ``ppo_anneal`` episodes are done."""
    ppo_tau_end: float = PpoConfig.tau_end
    """PPO: temperature once ``ppo_anneal`` episodes are done (annealed geometrically from
    ``tau``); the policy file stores the temperature the run ended at."""
    ppo_anneal: int = PpoConfig.anneal
    """PPO: episodes per seed over which the temperature and the entropy weight anneal
    (absolute, whatever ``episodes`` is: a run of E episodes is the prefix of a longer
    run with the same settings); constant after."""
    ppo_select_every: int = PpoConfig.select_every
    """PPO: every this many updates (and after the last), roll out each seed's greedy
    policy, as ``tltlc evaluate`` deploys it, and keep the parameters of its fastest
    success so far; ``policy.npz`` holds those (0: the last parameters)."""
    ppo_advantage: str = PpoConfig.advantage
    """PPO: the advantage of a decision: ``mc`` (its discounted return minus the mean of
    the batch's other copies of the seed, leave-one-out), ``td`` (lambda-returns of the
    shaped reward, whose potential acts as the critic; docs/learning.md) or ``auto``
    (``td`` when the reward has the ``togo`` potential, else ``mc``)."""
    ppo_lambda: float = PpoConfig.lam
    """PPO: lambda of ``ppo_advantage: td`` (0: each step's own shaped reward)."""
    ppo_lazy: bool = PpoConfig.lazy
    """PPO: Adam updates only the table rows the batch visited (lazy Adam), for large
    observation tables."""
    observation: str = DEFAULT_OBSERVATION
    """What each agent observes at deployment and in training: ``vertex`` (the paper's
    O_i = V_i), plus ``+services`` (its own finished services) and/or ``+clock`` (the step
    number); docs/learning.md, "Observations"."""
    step_cost: float = PpoConfig.step_cost
    """PPO: a cost subtracted from each agent's reward on every step it plays (a time
    preference on top of the discount)."""
    order: bool = RewardParams.order
    """Keep the order of outcomes (docs/rewards.md): when the reward has a shaping term of
    ours (``phi``, ``Jw``, ``robustness``) or the learner a step cost, the ``original``
    term pays ``+K_s`` / ``-K_t`` instead of ``+-C`` (derived from C, the step cost, the
    horizon, the discount and the other terms' bounds), so that entering the trap is worse
    than idling to the horizon and any success better. Off by default for now: on the paper
    task it lowers the default recipe from 91 % to 77 % optimal (docs/learning.md). The
    paper's rewards without a step cost always pay C."""

    def to_json(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    # the nested settings each learner module owns (tltlc.learn.learner)
    def graph(self) -> GraphConfig:
        return GraphConfig(memory=self.memory, tau=self.tau)

    def gaps(self) -> GapsConfig:
        return GapsConfig(alpha=self.alpha)

    def ppo(self) -> PpoConfig:
        return PpoConfig(batch=self.ppo_batch, epochs=self.ppo_epochs, lr=self.ppo_lr,
                         clip=self.ppo_clip, entropy=self.ppo_entropy,
                         entropy_end=self.ppo_entropy_end, tau_end=self.ppo_tau_end,
                         select_every=self.ppo_select_every, step_cost=self.step_cost,
                         anneal=self.ppo_anneal, advantage=self.ppo_advantage,
                         lam=self.ppo_lambda, lazy=self.ppo_lazy)

    def qlearning(self) -> QConfig:
        return QConfig(epsilon=self.q_epsilon, alpha=self.q_alpha)

    @property
    def seed_list(self) -> list[int]:
        return list(range(self.seed, self.seed + self.seeds))

    @property
    def discount(self) -> float:
        """The discount of the chosen learner."""
        return self.q_gamma if self.algo == "qlearning" else self.gamma


FIELD_DOCS: dict[str, str] = {}  # filled below from the attribute docstrings


def _field_docs() -> dict[str, str]:
    """The docstring under each field, read from this module's source."""
    tree = ast.parse(inspect.getsource(TrainConfig))
    body = tree.body[0].body  # type: ignore[attr-defined]
    out: dict[str, str] = {}
    for a, b in zip(body, body[1:], strict=False):
        if (isinstance(a, ast.AnnAssign) and isinstance(a.target, ast.Name)
                and isinstance(b, ast.Expr) and isinstance(b.value, ast.Constant)):
            out[a.target.id] = " ".join(str(b.value.value).split())
    return out


def field_doc(name: str) -> str:
    """The documentation of one field (for command-line help)."""
    if not FIELD_DOCS:
        FIELD_DOCS.update(_field_docs())
    return FIELD_DOCS.get(name, "")


# the schema of a configuration: one field per TrainConfig field, typed from its real type
# hints (int, float, str, str | None), required when it has no default (tltlc.schema)
SCHEMA: Record = record_of(TrainConfig)
_REQUIRED = SCHEMA.required


def _check_type(key: str, value: Any, where: dict) -> Any:
    """A value given in Python (a flag, a field of a built TrainConfig), checked and
    converted by the field's schema type."""
    try:
        return SCHEMA.fields[key].conform(value)
    except Mismatch as m:
        raise ConfigError(m.message, key=key, hint=m.hint, **where) from None


def _check_values(cfg: TrainConfig, where_of) -> None:
    def bad(key: str, message: str, hint: str | None = None) -> ConfigError:
        return ConfigError(message, key=key, hint=hint, **where_of(key))

    if cfg.algo not in ALGOS:
        raise bad("algo", f"unknown learner {cfg.algo!r}", "algo is one of: " + ", ".join(ALGOS))
    try:
        parse_reward(cfg.reward)
    except TltlcError as exc:
        raise bad("reward", exc.message, exc.hint) from None
    for key in ("episodes", "seeds", "memory"):
        if getattr(cfg, key) < 1:
            raise bad(key, f"must be at least 1, got {getattr(cfg, key)}")
    if cfg.seed < 0:
        raise bad("seed", f"must be >= 0, got {cfg.seed}")
    if cfg.seed + cfg.seeds - 1 > MAX_SEED:
        raise bad("seed", f"the last seed, seed + seeds - 1 = {cfg.seed + cfg.seeds - 1}, "
                  f"is beyond {MAX_SEED} (2^63 - 1: run files store seeds as int64)",
                  f"choose a first seed of at most {MAX_SEED - cfg.seeds + 1} for "
                  f"{cfg.seeds} seeds")
    if cfg.checkpoint_every < 0:
        raise bad("checkpoint_every", f"must be >= 0, got {cfg.checkpoint_every}")
    if cfg.phi_g not in PHI_PROGRESS:
        raise bad("phi_g", f"unknown progress term {cfg.phi_g!r}",
                  "phi_g is one of " + ", ".join(PHI_PROGRESS))
    if cfg.ppo_advantage not in ADVANTAGES:
        raise bad("ppo_advantage", f"unknown advantage {cfg.ppo_advantage!r}",
                  "ppo_advantage is one of " + ", ".join(ADVANTAGES))
    if not 0 <= cfg.ppo_lambda <= 1:
        raise bad("ppo_lambda", f"must lie in [0, 1], got {cfg.ppo_lambda}")
    try:
        parse_observation(cfg.observation)
    except TltlcError as exc:
        raise bad("observation", exc.message, exc.hint) from None
    if cfg.phi_end not in PHI_END:
        raise bad("phi_end", f"unknown convention {cfg.phi_end!r}",
                  "phi_end is one of " + ", ".join(PHI_END))
    for key in ("ppo_batch", "ppo_epochs", "ppo_anneal"):
        if getattr(cfg, key) < 1:
            raise bad(key, f"must be at least 1, got {getattr(cfg, key)}")
    if cfg.ppo_select_every < 0:
        raise bad("ppo_select_every", f"must be >= 0, got {cfg.ppo_select_every}")
    if cfg.algo == "ppo" and cfg.episodes % cfg.ppo_batch:
        raise bad("episodes", f"{cfg.episodes} is not a multiple of ppo_batch = {cfg.ppo_batch}",
                  "PPO trains in batches of ppo_batch episodes per seed")
    for key in ("ppo_clip", "ppo_entropy", "ppo_entropy_end", "step_cost", "kappa"):
        if not getattr(cfg, key) >= 0:
            raise bad(key, f"must be >= 0, got {getattr(cfg, key)}")
    for key in ("tau", "alpha", "q_alpha", "ppo_lr", "ppo_tau_end"):
        if not getattr(cfg, key) > 0:
            raise bad(key, f"must be > 0, got {getattr(cfg, key)}")
    for key in ("gamma", "q_gamma"):
        if not 0 < getattr(cfg, key) <= 1:
            raise bad(key, f"must lie in (0, 1], got {getattr(cfg, key)}")
    if not 0 <= cfg.q_epsilon <= 1:
        raise bad("q_epsilon", f"must lie in [0, 1], got {cfg.q_epsilon}")
    if cfg.C < 0:
        raise bad("C", f"must be >= 0, got {cfg.C}")


def _config_error(p: Problem) -> ConfigError:
    return ConfigError(p.message, key=p.key_path or p.ypath or None, path=p.path, line=p.line,
                       hint=p.hint)


def _read_yaml(path: Path) -> tuple[dict[str, Any], dict[str, int]]:
    """The settings of a YAML file, checked against :data:`SCHEMA`, and the line of each."""
    doc = Document.from_file(path, _config_error, noun="configuration file",
                             docs="docs/learning.md")
    root = doc.root()
    if root is None:
        return {}, {}
    nodes = SCHEMA.keys(doc, root, "a configuration file of settings", "`episodes: 1000`",
                        required=False)  # required settings may come as flags
    values: dict[str, Any] = {}
    for key, node in nodes.items():
        if node.kind != "scalar":
            raise doc.fail_at(node, f"expected a single value, not {describe(node)}",
                              f"write {key}: VALUE on one line")
        values[key] = SCHEMA.fields[key].check(doc, node)
    return values, dict(root.key_lines)


def load_config(path: str | Path | None = None, overrides: Mapping[str, Any] | None = None
                ) -> TrainConfig:
    """Defaults < the YAML file at ``path`` < ``overrides`` (``None`` values are ignored).

    Returns the resolved configuration (absolute paths). Every problem is a
    :class:`ConfigError` that names the key (and, for the file, its path and line)."""
    merged: dict[str, Any] = {}
    origin: dict[str, dict] = {}
    base: dict[str, Path] = {}
    if path is not None:
        p = Path(path)
        values, lines = _read_yaml(p)
        for key, value in values.items():
            origin[key] = {"path": str(p), "line": lines[key]}
            merged[key] = value  # checked against the schema by _read_yaml
            base[key] = p.parent
    known = {f.name for f in fields(TrainConfig)}
    for key, value in (overrides or {}).items():
        if key not in known:
            raise ConfigError("unknown setting", key=key,
                              hint="settings: " + ", ".join(sorted(known)))
        if value is None:
            continue
        if key in PATH_FIELDS and isinstance(value, Path):
            value = str(value)
        origin[key] = {}
        merged[key] = _check_type(key, value, {})
        base[key] = Path.cwd()
    missing = [k for k in _REQUIRED if k not in merged]
    if missing:
        raise ConfigError("required, give it in the configuration file or as a flag",
                          key=missing[0], path=str(path) if path is not None else None)
    for key in PATH_FIELDS:
        if merged.get(key) is not None:
            merged[key] = str((base[key] / merged[key]).resolve())
    cfg = TrainConfig(**merged)
    _check_values(cfg, lambda key: origin.get(key, {}))
    # (flags the learner would ignore are refused by the CLI, naming the flags it takes)
    _check_applicable(cfg, [k for k in merged if origin.get(k)], lambda key: origin[key])
    return cfg


def applies_to(key: str) -> tuple[str, ...] | None:
    """The learners a setting applies to (``None``: all of them)."""
    if key.startswith("ppo_") or key == "step_cost":
        return ("ppo",)
    if key.startswith("q_"):
        return ("qlearning",)
    return LEARNER_SETTINGS.get(key)


LEARNER_SETTINGS: dict[str, tuple[str, ...]] = {
    "alpha": ("gaps",), "memory": ("ppo", "gaps"), "tau": ("ppo", "gaps"),
    "gamma": ("ppo", "gaps"),
}


def _check_applicable(cfg: TrainConfig, given: list[str], where_of) -> None:
    """A setting of the configuration file with a value other than its default for a
    learner that does not read it is refused: it would be ignored silently."""
    defaults = TrainConfig(spec="", world="")
    for key in given:
        algos = applies_to(key)
        if algos is None or cfg.algo in algos or getattr(cfg, key) == getattr(defaults, key):
            continue
        raise ConfigError(f"applies to {' and '.join(algos)}, not to {cfg.algo}: the "
                          f"{cfg.algo} learner would ignore it", key=key,
                          hint=f"remove it, or set algo: {algos[0]} (docs/learning.md lists "
                          "each learner's settings)", **where_of(key))


def resolve(cfg: TrainConfig) -> TrainConfig:
    """``cfg`` with absolute paths (relative ones against the working directory), checked."""
    changes: dict[str, Any] = {k: str(Path(getattr(cfg, k)).resolve()) for k in PATH_FIELDS
                               if getattr(cfg, k) is not None}
    out = dataclasses.replace(cfg, **changes)
    for key in SCHEMA.fields:
        _check_type(key, getattr(out, key), {})
    _check_values(out, lambda key: {})
    return out


# Settings that runs written before them do not record, with the value those runs used
# (not today's default): a run folder keeps meaning what it meant when it was trained.
BEFORE: dict[str, Any] = {"observation": "vertex", "ppo_advantage": "mc", "ppo_lambda": 0.0,
                          "ppo_lazy": False}


def config_from_json(obj: Mapping[str, Any], where: str) -> TrainConfig:
    """A :class:`TrainConfig` from the ``config`` object of a run's ``config.json``
    (``where``): its relative paths are relative to the run folder, the folder of
    ``where``, and come back absolute (older runs stored absolute paths, kept as they are)."""
    known = {f.name for f in fields(TrainConfig)}
    unknown = sorted(set(obj) - known)
    if unknown:
        raise ConfigError("unknown setting in a run's configuration", key=unknown[0],
                          path=where, hint="the run was written by another tltlc version")
    values = {**{k: v for k, v in BEFORE.items() if k not in obj}, **obj}
    base = Path(where).parent
    for key in PATH_FIELDS:
        if isinstance(values.get(key), str):
            values[key] = str((base / values[key]).resolve())
    where_of = {"path": where}
    for key, value in list(values.items()):
        if value is not None or key in ("weights",):
            values[key] = _check_type(key, value, where_of) if value is not None else None
    try:
        cfg = TrainConfig(**values)
    except TypeError as exc:
        raise ConfigError(f"incomplete configuration ({exc})", path=where) from None
    _check_values(cfg, lambda _key: where_of)   # a hand-edited algo "dqn", gamma 2, ...
    return cfg


def portable_config_json(cfg: TrainConfig, run_dir: str | Path) -> dict[str, Any]:
    """``cfg.to_json()`` as a run's ``config.json`` stores it: the input paths relative to
    the run folder ``run_dir``, so that a project moved with its run folders still finds
    them (an input on another drive stays absolute)."""
    obj = cfg.to_json()
    run = Path(run_dir).resolve()
    for key in PATH_FIELDS:
        if obj.get(key) is not None:
            try:
                obj[key] = Path(os.path.relpath(Path(obj[key]).resolve(), run)).as_posix()
            except ValueError:  # pragma: no cover - another drive (Windows)
                obj[key] = str(Path(obj[key]).resolve())
    return obj


RUN_INPUTS = ("spec", "world")   # the inputs --spec / --world may point to elsewhere


def run_config(run: str | Path, meta: Mapping[str, Any], *, spec: str | Path | None = None,
               world: str | Path | None = None) -> TrainConfig:
    """The configuration of the trained run ``run`` (its ``config.json`` read as ``meta``),
    with ``spec`` and ``world``, where given, in place of the files it records: each must
    have the sha256 the run recorded (:func:`tltlc.task.check_given_input`), else an
    :class:`~tltlc.errors.ArtifactError` says which file differs."""
    from ..task import check_given_input

    run = Path(run)
    cfg = config_from_json(meta["config"], str(run / "config.json"))
    changes: dict[str, Any] = {}
    for what, given in (("spec", spec), ("world", world)):
        if given is not None:
            check_given_input(what, given, meta.get("sha256", {}), str(run))
            changes[what] = str(Path(given).resolve())
    return dataclasses.replace(cfg, **changes) if changes else cfg

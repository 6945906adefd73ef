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

import dataclasses
import os
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import Location, TltlcError
from ..knobs import UNSET, Knob, field_docs, knob_of
from ..positioned import Document, Problem, describe
from ..schema import MISSING, Enum, Field, Mismatch, Record, of_hint
from .algos.base import Algorithm, algorithm, algorithms, on_change
from .groups import (
    MAX_SEED,
    GraphConfig,
    Inputs,
    ObservationSettings,
    RewardSettings,
    RunSettings,
)

__all__ = ["MAX_SEED", "PATH_FIELDS", "ConfigError", "Setting", "TrainConfig", "applies_to",
           "before_values", "config_from_json", "field_doc", "load_config", "portable_config_json",
           "recorded_settings", "required_settings", "resolve", "run_config", "schema",
           "settings"]

PATH_FIELDS = Inputs.PATHS
ALGO = "algo"   # the flat name of the learner's name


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


PRESET = "preset"   # not a setting: a name for a set of them (an Algorithm's ``presets``)


def presets() -> dict[str, dict[str, Any]]:
    """The named presets of the registered learners (``preset: NAME`` in train.yaml and a
    sweep's configurations, ``--preset``): each its settings, ``algo`` included, which
    :func:`load_config` puts under the file's and the flags' own."""
    out: dict[str, dict[str, Any]] = {}
    for name, alg in algorithms().items():
        for preset, values in alg.presets.items():
            out.setdefault(preset, {ALGO: name, **values})
    return out


# the groups of TrainConfig that every learner has, in the order of the flat settings
GROUPS: tuple[tuple[str, type], ...] = (("inputs", Inputs), ("run", RunSettings),
                                        ("reward", RewardSettings),
                                        ("observation", ObservationSettings),
                                        ("graph", GraphConfig))


@dataclass(frozen=True)
class TrainConfig:
    """Settings of one training run (docs/learning.md). Everything a run depends on is here,
    in groups: the inputs, the run, the reward, the observation, the policy graphs, and
    ``learner``, the ``Config`` of the chosen learner (a registered
    :class:`~tltlc.learn.algos.base.Algorithm`; its name is ``algo``).

    train.yaml, sweep files, config.json and the command line name the settings flat
    (``episodes``, ``ppo_lr``; :func:`settings`): :meth:`of` builds a configuration from
    flat settings, :meth:`to_json` gives them back, :meth:`replace` changes some."""

    inputs: Inputs
    """The spec, the world and the weights (:class:`~tltlc.learn.groups.Inputs`)."""
    learner: Any
    """The chosen learner's ``Config`` (e.g. :class:`~tltlc.learn.algos.ppo.PpoConfig`)."""
    run: RunSettings = field(default_factory=RunSettings)
    """Episodes, seeds, checkpoints (:class:`~tltlc.learn.groups.RunSettings`)."""
    reward: RewardSettings = field(default_factory=RewardSettings)
    """The reward terms and constants (:class:`~tltlc.learn.groups.RewardSettings`)."""
    observation: ObservationSettings = field(default_factory=ObservationSettings)
    """What each agent observes (:class:`~tltlc.learn.groups.ObservationSettings`)."""
    graph: GraphConfig = field(default_factory=GraphConfig)
    """The policy graphs of GAPS and PPO (:class:`~tltlc.learn.groups.GraphConfig`)."""

    @property
    def algo(self) -> str:
        """The learner's name."""
        return str(self.learner.name)

    @property
    def algorithm(self) -> Algorithm:
        """The learner's descriptor in the registry."""
        alg = algorithm(self.algo)
        if alg is None:
            raise ConfigError(f"unknown learner {self.algo!r}", key=ALGO,
                              hint="algo is one of: " + ", ".join(algorithms()))
        return alg

    @property
    def discount(self) -> float:
        """The discount of the chosen learner."""
        return self.algorithm.discount(self)

    @property
    def seed_list(self) -> list[int]:
        return self.run.seed_list

    @classmethod
    def of(cls, **flat: Any) -> TrainConfig:
        """A configuration from flat settings (``spec``, ``world``, ``episodes``, ``ppo_lr``,
        ...; the rest default). Settings of other learners than ``algo`` are not held (the
        learner does not read them; as the former flat class, which kept and ignored them):
        files and flags refuse them instead (:func:`load_config`). Bounds are checked by
        :func:`resolve` (``train`` calls it)."""
        return from_flat(flat, strict=False)

    def to_json(self) -> dict[str, Any]:
        """The flat settings, as train.yaml names them and config.json records them: every
        setting of the learner and of every group, and the settings (their defaults) of the
        learners that every run records (:func:`recorded_settings`)."""
        own = _table().owned.get(self.algo, set())
        out: dict[str, Any] = {}
        for s in _table().entries.values():
            if s.group is None:
                out[s.flat] = self.algo
            elif s.group != "learner":
                out[s.flat] = getattr(getattr(self, s.group), s.attr)
            elif s.flat in own:
                out[s.flat] = getattr(self.learner, s.attrs[self.algo])
            elif s.recorded:
                out[s.flat] = s.default
        return out

    def replace(self, **flat: Any) -> TrainConfig:
        """This configuration with some flat settings changed (as :meth:`of`)."""
        return from_flat({**self.to_json(), **flat}, strict=False)


@dataclass(frozen=True)
class Setting:
    """One flat setting: where it lives in :class:`TrainConfig` (``group``: ``inputs``,
    ``run``, ..., ``learner``; None for ``algo``), its type hint, default, declaration and
    documentation, and ``owners``: the learners it applies to (None: every learner).
    ``attrs`` maps each owning learner to its field name (``lr`` for ``ppo_lr``)."""

    flat: str
    group: str | None
    attr: str
    hint: Any
    default: Any
    knob: Knob
    doc: str
    owners: tuple[str, ...] | None
    attrs: dict[str, str]
    recorded: bool = True

    @property
    def required(self) -> bool:
        return self.default is MISSING

    def applies(self, algo: str) -> bool:
        """Whether the learner ``algo`` reads this setting."""
        return self.owners is None or algo in self.owners


class _Table:
    """The flat settings derived from the groups and the registered learners."""

    def __init__(self) -> None:
        reg = algorithms()
        entries: dict[str, Setting] = {}
        first = next(iter(reg), "")
        entries_inputs = _group_settings("inputs", Inputs, None)
        entries.update(entries_inputs)
        entries[ALGO] = Setting(ALGO, None, ALGO, str, first, Knob(
            flag="--algo", complete="algo"),
            "The learner: " + ", ".join(f"``{n}`` ({a.title})" for n, a in reg.items())
            + " (docs/learning.md; the first is the default).",
            None, {})
        for name, cls in GROUPS[1:]:
            readers = None
            if name not in ("run", "reward", "observation"):
                readers = tuple(n for n, a in reg.items() if name in a.reads)
            entries.update(_group_settings(name, cls, readers))
        self.owned: dict[str, set[str]] = {}
        for name, alg in reg.items():
            cfg_cls = alg.Config
            hints = typing.get_type_hints(cfg_cls)
            docs = field_docs(cfg_cls)
            for f in dataclasses.fields(cfg_cls):
                k = knob_of(f)
                flat = k.flat or alg.prefix + f.name
                have = entries.get(flat)
                if have is not None:
                    if have.group != "learner" or have.default != f.default \
                            or have.hint != hints[f.name]:
                        raise TypeError(f"{name}'s setting {flat} clashes with another "
                                        "setting of that name (type, default or group)")
                    assert have.owners is not None
                    entries[flat] = dataclasses.replace(
                        have, owners=(*have.owners, name), attrs={**have.attrs, name: f.name},
                        recorded=have.recorded or _recorded_always(alg, k))
                else:
                    entries[flat] = Setting(flat, "learner", f.name, hints[f.name], f.default,
                                            k, docs.get(f.name, ""), (name,), {name: f.name},
                                            _recorded_always(alg, k))
                self.owned.setdefault(name, set()).add(flat)
        self.entries = entries
        fields_: dict[str, Field] = {}
        for s in entries.values():
            fields_[s.flat] = Field(of_hint(s.hint), required=s.required, default=s.default)
        # not a setting: a name for a set of them, expanded by load_config
        named = tuple(presets())
        fields_[PRESET] = Field(Enum(named), what="preset",
                                hint="presets: " + ", ".join(named) + " (docs/learning.md)")
        self.schema = Record(fields_)


def _recorded_always(alg: Algorithm, k: Knob) -> bool:
    """Whether every run records learner setting ``k`` of ``alg`` (its learner's
    ``recorded_always``), or only runs of ``alg``: a setting ``added`` since run format 2
    is recorded by its own learner's runs only, so adding one changes no other run's
    config.json or run id."""
    return alg.recorded_always and k.added is None


def _group_settings(group: str, cls: type, owners: tuple[str, ...] | None
                    ) -> dict[str, Setting]:
    hints = typing.get_type_hints(cls)
    docs = field_docs(cls)
    out: dict[str, Setting] = {}
    for f in dataclasses.fields(cls):
        k = knob_of(f)
        flat = k.flat or f.name
        default = f.default if f.default is not dataclasses.MISSING else MISSING
        out[flat] = Setting(flat, group, f.name, hints[f.name], default, k,
                            docs.get(f.name, ""), owners, {})
    return out


_TABLE: list[_Table] = []


def _table() -> _Table:
    if not _TABLE:
        _TABLE.append(_Table())
    return _TABLE[0]


on_change(_TABLE.clear)   # a learner registered later (a plug-in, a test's toy learner)


def settings() -> dict[str, Setting]:
    """Every flat setting, in the order of the documentation and of config.json."""
    return dict(_table().entries)


def schema() -> Record:
    """The schema of a configuration's flat settings (:mod:`tltlc.schema`): one field per
    setting, typed from its real type hint, required when it has no default."""
    return _table().schema


def __getattr__(name: str) -> Any:   # SCHEMA: rebuilt when the registry changes
    if name == "SCHEMA":
        return schema()
    raise AttributeError(name)


def field_doc(name: str) -> str:
    """The documentation of one flat setting (for command-line help)."""
    s = _table().entries.get(name)
    return s.doc if s is not None else ""


def applies_to(key: str) -> tuple[str, ...] | None:
    """The learners a flat setting applies to (``None``: all of them)."""
    s = _table().entries.get(key)
    return None if s is None else s.owners


def recorded_settings(algo: str) -> tuple[str, ...]:
    """The flat settings a run of ``algo`` records in its config.json (:meth:`to_json`)."""
    own = _table().owned.get(algo, set())
    return tuple(s.flat for s in _table().entries.values()
                 if s.group != "learner" or s.flat in own or s.recorded)


def required_settings(algo: str, writer: str | None = None) -> tuple[str, ...]:
    """The settings a config.json of run format 2 written by tltlc ``writer`` must hold:
    those it records, except the ones added in a later tltlc version (their ``added``),
    which it lacks and reads as their ``before`` value (:func:`before_values`)."""
    entries = _table().entries

    def required(key: str) -> bool:
        added = entries[key].knob.added
        return added is None or not _older(writer, added)

    return tuple(k for k in recorded_settings(algo) if required(k))


def _older(writer: str | None, added: str) -> bool:
    """Whether tltlc ``writer`` predates version ``added`` (an unreadable version: no)."""
    def parts(v: str) -> tuple[int, ...]:
        return tuple(int(x) for x in v.split(".")[:3])

    try:
        return writer is not None and parts(writer) < parts(added)
    except ValueError:
        return False


def before_values() -> dict[str, Any]:
    """Settings that runs written before them do not record, with the value those runs used
    (not today's default): a run folder keeps meaning what it meant when it was trained."""
    out: dict[str, Any] = {}
    for s in _table().entries.values():
        if s.knob.before is not UNSET:
            out[s.flat] = s.knob.before
        elif s.knob.added is not None:   # added since: older runs had its default
            out[s.flat] = s.default
    return out


def from_flat(values: Mapping[str, Any], where_of: Any = None, *, strict: bool = True
              ) -> TrainConfig:
    """A :class:`TrainConfig` from flat settings (types already conformed; missing ones
    default). ``where_of(key)`` locates a setting for errors (a file and line), if given.
    A setting of another learner must have its default (``strict``; else it is dropped);
    bounds are checked by :func:`check`."""
    table = _table()
    loc: Any = where_of or (lambda _key: {})
    for key in values:
        if key not in table.entries:
            raise ConfigError("unknown setting", key=key,
                              hint="settings: " + ", ".join(sorted(table.entries)))
    name = values.get(ALGO, table.entries[ALGO].default)
    alg = algorithm(name)
    if alg is None:
        raise ConfigError(f"unknown learner {name!r}", key=ALGO,
                          hint="algo is one of: " + ", ".join(algorithms()), **loc(ALGO))
    groups: dict[str, dict[str, Any]] = {g: {} for g, _ in GROUPS}
    own: dict[str, Any] = {}
    for key, value in values.items():
        s = table.entries[key]
        if s.group is None:
            continue
        if s.group != "learner":
            groups[s.group][s.attr] = value
        elif name in (s.owners or ()):
            own[s.attrs[name]] = value
        elif strict and value != s.default:
            owners = s.owners or ()
            raise ConfigError(f"applies to {' and '.join(owners)}, not to {name}: the "
                              f"{name} learner would ignore it", key=key,
                              hint=f"remove it, or set algo: {owners[0]} (docs/learning.md "
                              "lists each learner's settings)", **loc(key))
    missing = [k for k in ("spec", "world") if k not in groups["inputs"]]
    if missing:
        raise ConfigError("required, give it in the configuration file or as a flag",
                          key=missing[0])
    return TrainConfig(inputs=Inputs(**groups["inputs"]), learner=alg.Config(**own),
                       run=RunSettings(**groups["run"]),
                       reward=RewardSettings(**groups["reward"]),
                       observation=ObservationSettings(**groups["observation"]),
                       graph=GraphConfig(**groups["graph"]))


def _check_type(key: str, value: Any, where: dict) -> Any:
    """A value given in Python (a flag, a field of a built TrainConfig), checked and
    converted by the setting's schema type."""
    try:
        return schema().fields[key].conform(value)
    except Mismatch as m:
        raise ConfigError(m.message, key=key, hint=m.hint, **where) from None


def check(cfg: TrainConfig, where_of: Any) -> None:
    """Every setting within its declared bounds, then the groups' and the learner's own
    rules (:meth:`~tltlc.learn.algos.base.Algorithm.problems`)."""
    flat = cfg.to_json()
    own = _table().owned.get(cfg.algo, set())
    for s in _table().entries.values():
        if s.group == "learner" and s.flat not in own:
            continue
        value = flat[s.flat]
        if value is None:
            continue
        problem = s.knob.problem(s.flat, value)
        if problem is not None:
            raise ConfigError(problem[0], key=s.flat, hint=problem[1], **where_of(s.flat))
    for key, message, hint in (*cfg.run.problems(), *cfg.algorithm.problems(cfg)):
        raise ConfigError(message, key=key, hint=hint, **where_of(key))


def _config_error(p: Problem) -> ConfigError:
    return ConfigError(p.message, key=p.key_path or p.ypath or None, path=p.path, line=p.line,
                       hint=p.hint)


def _read_yaml(path: Path) -> tuple[dict[str, Any], dict[str, int]]:
    """The settings of a YAML file, checked against :func:`schema`, and the line of each."""
    doc = Document.from_file(path, _config_error, noun="configuration file",
                             docs="docs/learning.md")
    root = doc.root()
    if root is None:
        return {}, {}
    record = schema()
    nodes = record.keys(doc, root, "a configuration file of settings", "`episodes: 1000`",
                        required=False)  # required settings may come as flags
    values: dict[str, Any] = {}
    for key, node in nodes.items():
        if node.kind != "scalar":
            raise doc.fail_at(node, f"expected a single value, not {describe(node)}",
                              f"write {key}: VALUE on one line")
        values[key] = record.fields[key].check(doc, node)
    return values, dict(root.key_lines)


def foreign_flag(algo: str, key: str) -> ConfigError | None:
    """The error for the flag of setting ``key`` given to a learner that would ignore it,
    naming the flags it takes (None: it reads the setting)."""
    table = _table().entries
    s = table.get(key)
    if s is None or s.owners is None or algo in s.owners:
        return None
    flag = s.knob.flag or key
    takes = [t.knob.flag for t in table.values()
             if t.knob.flag and t.owners is not None and algo in t.owners]
    own = [t.flat for t in table.values() if t.group == "learner" and t.owners is not None
           and algo in t.owners]
    shown = ", ".join(own[:-1]) + " and " + own[-1] if len(own) > 1 else "".join(own)
    return ConfigError(f"{flag} applies to {' and '.join(s.owners)}, not to {algo}",
                       hint=(f"{algo} takes " + ", ".join(takes)
                             + " (its other settings: docs/learning.md)") if takes
                       else f"{algo} takes none of these flags; set {shown} in a --config "
                       "file (docs/learning.md)")


def load_config(path: str | Path | None = None, overrides: Mapping[str, Any] | None = None,
                *, flags: bool = False) -> TrainConfig:
    """Defaults < the YAML file at ``path`` < ``overrides`` (``None`` values are ignored).

    Returns the resolved configuration (absolute paths). Every problem is a
    :class:`ConfigError` that names the key (and, for the file, its path and line). A
    setting that the learner would ignore is refused unless it has its default; with
    ``flags`` (the overrides are the command line's flags) such an override is refused
    whatever its value, naming the flags the learner takes (:func:`foreign_flag`)."""
    merged: dict[str, Any] = {}
    origin: dict[str, dict] = {}
    base: dict[str, Path] = {}
    preset: tuple[str, dict] | None = None
    if path is not None:
        p = Path(path)
        values, lines = _read_yaml(p)
        if PRESET in values:
            preset = values.pop(PRESET), {"path": str(p), "line": lines[PRESET]}
        for key, value in values.items():
            origin[key] = {"path": str(p), "line": lines[key]}
            merged[key] = value  # checked against the schema by _read_yaml
            base[key] = p.parent
    known = _table().entries
    given: list[str] = []
    overrides = dict(overrides or {})
    if overrides.get(PRESET) is not None:
        preset = overrides[PRESET], {}
    overrides.pop(PRESET, None)
    for key, value in overrides.items():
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
        given.append(key)
    if preset is not None:
        _expand_preset(merged, origin, base, *preset)
    missing = [k for k in schema().required if k not in merged]
    if missing:
        raise ConfigError("required, give it in the configuration file or as a flag",
                          key=missing[0], path=str(path) if path is not None else None)
    for key in PATH_FIELDS:
        if merged.get(key) is not None:
            merged[key] = str((base[key] / merged[key]).resolve())
    name = merged.get(ALGO, known[ALGO].default)
    if flags and algorithm(name) is not None:
        for key in given:
            err = foreign_flag(name, key)
            if err is not None:
                raise err
    where_of = lambda key: origin.get(key, {})  # noqa: E731
    # the bounds of the learner's own settings first, then the foreign ones
    check(from_flat({k: v for k, v in merged.items()
                     if known[k].applies(name)}, where_of),
          where_of)
    return from_flat(merged, where_of)


def _expand_preset(merged: dict[str, Any], origin: dict[str, dict], base: dict[str, Path],
                   name: Any, where: dict) -> None:
    """The settings of preset ``name`` into ``merged`` where the file and the flags set
    none; a preset of another learner than the one chosen is refused."""
    named = presets()
    values = named.get(name) if isinstance(name, str) else None
    if values is None:
        raise ConfigError(f"unknown preset {name!r}", key=PRESET,
                          hint="presets: " + ", ".join(named) + " (docs/learning.md)",
                          **where)
    algo = merged.get(ALGO, values[ALGO])
    if algo != values[ALGO]:
        raise ConfigError(f"preset {name} is a configuration of {values[ALGO]}, not of {algo}",
                          key=PRESET, hint=f"drop algo: {algo}, or the preset", **where)
    for key, value in values.items():
        if key not in merged:
            merged[key] = value
            origin[key] = where
            base[key] = Path.cwd()


def resolve(cfg: TrainConfig) -> TrainConfig:
    """``cfg`` with absolute paths (relative ones against the working directory), checked."""
    changes: dict[str, Any] = {k: str(Path(getattr(cfg.inputs, k)).resolve())
                               for k in PATH_FIELDS if getattr(cfg.inputs, k) is not None}
    out = dataclasses.replace(cfg, inputs=dataclasses.replace(cfg.inputs, **changes))
    flat = out.to_json()
    for key in schema().fields:
        if key in flat:
            _check_type(key, flat[key], {})
    check(out, lambda key: {})
    return out


def config_from_json(obj: Mapping[str, Any], where: str) -> TrainConfig:
    """A :class:`TrainConfig` from the ``config`` object of a run's ``config.json``
    (``where``): its relative paths are relative to the run folder, the folder of
    ``where``, and come back absolute (older runs stored absolute paths, kept as they are).
    A setting the run does not record takes the value runs before it were trained with
    (:func:`before_values`); settings of another learner than the run's are not read."""
    known = _table().entries
    name = obj.get(ALGO)
    if not isinstance(name, str) or algorithm(name) is None:
        raise ConfigError(f"unknown learner {name!r}", key=ALGO, path=where,
                          hint="algo is one of: " + ", ".join(algorithms()) + " (the run was "
                          "written by another tltlc version, or with a learner not loaded)")
    unknown = sorted(set(obj) - set(known))
    if unknown:
        raise ConfigError("unknown setting in a run's configuration", key=unknown[0],
                          path=where, hint="the run was written by another tltlc version")
    values = {**{k: v for k, v in before_values().items() if k not in obj}, **obj}
    base = Path(where).parent
    for key in PATH_FIELDS:
        if isinstance(values.get(key), str):
            values[key] = str((base / values[key]).resolve())
    where_of = {"path": where}
    for key, value in list(values.items()):
        values[key] = _check_type(key, value, where_of) if value is not None else None
    values = {k: v for k, v in values.items() if known[k].applies(name)}
    missing = [k for k in ("spec", "world") if values.get(k) is None]
    if missing:
        raise ConfigError(f"incomplete configuration ({missing[0]} is missing)", path=where)
    cfg = from_flat(values, lambda _key: where_of)
    check(cfg, lambda _key: where_of)   # a hand-edited algo "dqn", gamma 2, ...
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
    return cfg.replace(**changes) if changes else cfg

"""Learners as plug-ins (docs/architecture.md, "How to add a learner", "How to add a
setting"): a toy learner added through the registry alone trains, resumes, records and
evaluates; the files derived from the declarations are current; no module outside
tltlc/learn/algos/ names a learner."""

from __future__ import annotations

import ast
import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np
import pytest

from tltlc.knobs import knob
from tltlc.learn import algos
from tltlc.learn.algos.base import Algorithm
from tltlc.learn.algos.qlearning import QLearning
from tltlc.learn.config import (
    ConfigError,
    TrainConfig,
    applies_to,
    load_config,
    required_settings,
    schema,
    settings,
)
from tltlc.learn.evaluate import evaluate
from tltlc.learn.generate import (
    DOCS_FILE,
    OPTIONS_FILE,
    docs_table,
    docs_text,
    options,
    options_source,
)
from tltlc.learn.policy_graph import Controllers
from tltlc.learn.preflight import FLOAT, Part
from tltlc.learn.train import TrainingInterrupted, train
from tltlc.schema import Array

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "specs" / "paper"


# ---------------------------------------------------------------- a toy learner


@dataclass(frozen=True)
class ToyConfig:
    """The toy's settings: train.yaml's ``toy_explore``, ``toy_step``, ``toy_gamma``."""

    name: ClassVar[str] = "toy"

    explore: float = knob(0.3, ge=0, le=1, flag="--toy-explore",
                          help="The toy's share of random actions")
    """Toy: the probability of a uniformly random action."""
    step: float = knob(0.25, gt=0)
    """Toy: its learning rate."""
    gamma: float = knob(0.9, gt=0, le=1)
    """Toy: its discount factor."""


class ToyLearner(QLearning):
    """Q-learning under another name (the learner protocol, reused)."""

    name = "toy"


class ToyAlgorithm(Algorithm):
    name = "toy"
    title = "Toy"
    Config = ToyConfig
    prefix = "toy_"
    policy_members = {"q": Array("f", "SnVA")}

    def build(self, cfg, num_actions, num_observations, horizon, final, period):
        c = cfg.learner
        return ToyLearner(cfg.run.seeds, len(num_actions), num_observations, num_actions,
                          horizon, epsilon=c.explore, alpha=c.step, gamma=c.gamma)

    def controllers(self, policy):
        return Controllers.from_q(policy["q"], policy["num_actions"], float(policy["epsilon"]))

    def memory_parts(self, cfg, sizes):
        z = sizes
        return [Part("the toy's tables", FLOAT * z.S * z.n * z.V * z.A, "8 bytes x ...",
                     "--seeds", "seeds")]


@pytest.fixture
def toy():
    algos.register(ToyAlgorithm())
    try:
        yield
    finally:
        algos.unregister("toy")


def _yaml(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "train.yaml"
    path.write_text(f"spec: {PAPER / 'spec.tltl'}\nworld: {PAPER / 'world.yaml'}\n"
                    "observation: vertex\nreward: original+rho+J\ncheckpoint_every: 10\n"
                    + text)
    return path


def test_a_toy_learner_has_its_settings_from_its_declarations(toy, tmp_path: Path):
    got = settings()
    assert got["toy_explore"].owners == ("toy",) and got["toy_step"].knob.gt == 0
    assert "toy_step" in schema().fields and applies_to("toy_gamma") == ("toy",)
    # the default learner is still PPO; the toy is one choice among four
    assert got["algo"].default == "ppo" and "``toy`` (Toy)" in got["algo"].doc
    cfg = load_config(_yaml(tmp_path, "algo: toy\ntoy_step: 0.5\n"))
    assert cfg.algo == "toy" and cfg.learner == ToyConfig(step=0.5)
    assert cfg.discount == 0.9
    # its bounds, its applicability, its flag: as for the learners tltlc ships
    with pytest.raises(ConfigError, match=r"train.yaml:7.*toy_step: must be > 0, got 0"):
        load_config(_yaml(tmp_path, "algo: toy\ntoy_step: 0\n"))
    with pytest.raises(ConfigError, match="toy_step: applies to toy, not to ppo"):
        load_config(_yaml(tmp_path, "toy_step: 0.5\n"))
    assert load_config(_yaml(tmp_path, "toy_step: 0.25\n")).algo == "ppo"   # its default
    with pytest.raises(ConfigError, match="--toy-explore applies to toy, not to gaps"):
        load_config(_yaml(tmp_path, "algo: gaps\n"), {"toy_explore": 0.5}, flags=True)
    with pytest.raises(ConfigError, match="--alpha applies to gaps, not to toy") as info:
        load_config(_yaml(tmp_path, "algo: toy\n"), {"alpha": 0.5}, flags=True)
    assert "toy takes --toy-explore" in (info.value.hint or "")
    # the generated option and the documentation row come with it
    assert ("toy_explore", "--toy-explore", "float", "0.3",
            "The toy's share of random actions (toy only).", None, None) in options()
    assert "| `toy_step` | `0.25` | > 0 | toy | Toy: its learning rate. |" in docs_table()
    # a run of another learner does not record the toy's settings, and old runs lack them
    assert not any(k.startswith("toy_") for k in TrainConfig.of(spec="s", world="w").to_json())
    assert not any(k.startswith("toy_") for k in required_settings("ppo"))


def test_a_toy_learner_trains_resumes_and_evaluates(toy, tmp_path: Path):
    cfg = load_config(_yaml(tmp_path, "algo: toy\nseeds: 3\nepisodes: 40\n"))
    full = train(cfg, tmp_path / "full", progress=False)
    assert full.episodes == 40
    meta = json.loads((tmp_path / "full" / "config.json").read_text())
    assert meta["config"]["algo"] == "toy" and meta["config"]["toy_step"] == 0.25
    # the settings of the three learners of run format 2 are recorded as always
    assert meta["config"]["ppo_lr"] == 0.02 and meta["config"]["q_alpha"] == 0.1

    def stop(e: int) -> None:
        if e >= 20:
            raise KeyboardInterrupt

    with pytest.raises(TrainingInterrupted):
        train(cfg, tmp_path / "twin", progress=False, on_episode=stop)
    train(cfg, tmp_path / "twin", resume=True, progress=False)
    for name in ("policy.npz", "curves.npz"):
        assert (tmp_path / "full" / name).read_bytes() == (tmp_path / "twin" / name).read_bytes()
    with np.load(tmp_path / "full" / "policy.npz") as policy:
        assert str(policy["algo"]) == "toy" and policy["q"].shape[:2] == (3, 2)
    report = evaluate(tmp_path / "full", episodes=5)
    assert report["algo"] == "toy" and report["seeds"] == 3
    # the run cannot be read once the toy is gone: its learner is unknown, said in one line
    algos.unregister("toy")
    with pytest.raises(ConfigError, match="unknown learner 'toy'"):
        evaluate(tmp_path / "full", episodes=5)


def test_unregistering_a_learner_removes_its_settings(toy):
    assert "toy_step" in settings()
    algos.unregister("toy")
    assert "toy_step" not in settings() and "toy_step" not in schema().fields
    algos.register(ToyAlgorithm())   # (the fixture removes it again)
    assert "toy_step" in settings()


def test_two_learners_may_not_declare_one_flat_name_differently(toy):
    @dataclass(frozen=True)
    class Clash:
        name: ClassVar[str] = "clash"
        gamma: float = knob(0.5, flat="gamma")   # PPO's and GAPS's gamma has 0.995
        """A clash."""

    class ClashAlgorithm(ToyAlgorithm):
        name = "clash"
        Config = Clash

    algos.register(ClashAlgorithm())
    try:
        with pytest.raises(TypeError, match="clash's setting gamma clashes"):
            settings()
    finally:
        algos.unregister("clash")


# ---------------------------------------------------------- the generated files


def test_the_generated_files_are_current():
    assert OPTIONS_FILE.read_text(encoding="utf-8") == options_source(), \
        "tltlc/train_options.py is stale: run `make generate`"
    current = DOCS_FILE.read_text(encoding="utf-8")
    assert docs_text(current) == current, \
        "the settings table of docs/learning.md is stale: run `make generate`"


def test_every_setting_with_a_flag_is_an_option_of_train():
    from tltlc.cli import _TRAIN_SETTING

    flagged = {s.flat for s in settings().values() if s.knob.flag}
    assert set(_TRAIN_SETTING.values()) == flagged


# ------------------------------------------------------ no learner named elsewhere


def _code_strings(tree: ast.AST) -> list[ast.Constant]:
    docs = set()
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if isinstance(body, list) and body and isinstance(body[0], ast.Expr) \
                and isinstance(body[0].value, ast.Constant):
            docs.add(id(body[0].value))
    return [n for n in ast.walk(tree) if isinstance(n, ast.Constant)
            and isinstance(n.value, str) and id(n) not in docs]


def test_no_module_outside_the_learners_branches_on_a_learners_name():
    names = set(algos.algorithms())
    assert names >= {"ppo", "gaps", "qlearning"}
    found = []
    for path in sorted((ROOT / "tltlc").rglob("*.py")):
        rel = path.relative_to(ROOT).as_posix()
        if rel.startswith("tltlc/learn/algos/") or rel == "tltlc/train_options.py":
            continue
        text = path.read_text(encoding="utf-8")
        found += [f"{rel}: {m.group(0)}" for m in re.finditer(
            r"\balgo\s*(==|!=|in)\s*[(\[{]?\s*[\"']", text)]
        found += [f"{rel}:{n.lineno}: {n.value!r}" for n in _code_strings(ast.parse(text))
                  if n.value in names]
    assert not found, "\n".join(found)


# ------------------------------------------------- a setting added after a run was trained


@dataclass(frozen=True)
class ToyConfigLater(ToyConfig):
    """The toy's settings once a tltlc version after this one adds ``toy_decay``."""

    decay: float = knob(0.0, ge=0, added="99.0.0")
    """Toy: a setting of a later version (runs before it were trained without it: 0)."""


class ToyLaterAlgorithm(ToyAlgorithm):
    Config = ToyConfigLater


def test_a_setting_added_later_keeps_the_runs_trained_before_it(tmp_path: Path):
    algos.register(ToyAlgorithm())
    try:
        cfg = load_config(_yaml(tmp_path, "algo: toy\nseeds: 2\nepisodes: 40\n"))
        train(cfg, tmp_path / "full", progress=False)

        def stop(e: int) -> None:
            if e >= 20:
                raise KeyboardInterrupt

        with pytest.raises(TrainingInterrupted):
            train(cfg, tmp_path / "half", progress=False, on_episode=stop)
    finally:
        algos.unregister("toy")
    algos.register(ToyLaterAlgorithm())   # the recipe: one field with added= (and before=)
    try:
        later = load_config(_yaml(tmp_path, "algo: toy\nseeds: 2\nepisodes: 40\n"))
        assert later.learner.decay == 0.0 and "toy_decay" in later.to_json()
        # the old run resumes to the bytes of the uninterrupted one, and keeps its id
        train(later, tmp_path / "half", resume=True, progress=False)
        for name in ("policy.npz", "curves.npz"):
            assert (tmp_path / "full" / name).read_bytes() == \
                (tmp_path / "half" / name).read_bytes(), name
        meta = json.loads((tmp_path / "half" / "config.json").read_text())
        assert "toy_decay" not in meta["config"]
        assert evaluate(tmp_path / "full", episodes=2)["algo"] == "toy"
        # another value than the one the run was trained with is another configuration
        with pytest.raises(Exception, match="another configuration.*toy_decay"):
            train(later.replace(toy_decay=0.5), tmp_path / "half", resume=True,
                  progress=False)
        # a config.json written by a tltlc that has the setting may not lack it
        path = tmp_path / "full" / "config.json"
        meta = json.loads(path.read_text())
        meta["tltlc_version"] = "99.0.1"
        path.write_text(json.dumps(meta))
        with pytest.raises(Exception, match="key config.toy_decay is missing"):
            evaluate(tmp_path / "full", episodes=2)
    finally:
        algos.unregister("toy")

"""The game on a decomposed automaton (tltlc.game.product_tables): the same episodes as on
the monolithic automaton of the same spec, step by step, on every suite task that has
conjuncts to keep apart; the reward terms that need one automaton refused in one line."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tltlc.automata.product import ProductFspa
from tltlc.game.env import VecEnv
from tltlc.game.rewards import Observation, Rewards
from tltlc.product.dynamics import GameError
from tltlc.task import load_task

ROOT = Path(__file__).resolve().parents[1]
TASKS = json.loads((ROOT / "specs/suite/suite.json").read_text())
SPLIT = [t for t in TASKS
         if isinstance(load_task(ROOT / t["spec"], decompose="always").fspa, ProductFspa)]


def _pair(t):
    mono = load_task(ROOT / t["spec"], ROOT / t["world"], decompose="never")
    prod = load_task(ROOT / t["spec"], ROOT / t["world"], decompose="always")
    return mono, prod


def test_some_suite_tasks_split():
    assert len(SPLIT) >= 3, [t["name"] for t in SPLIT]


@pytest.mark.parametrize("t", SPLIT, ids=[t["name"] for t in SPLIT])
def test_same_episodes_as_the_monolithic_automaton(t):
    mono, prod = _pair(t)
    envs = [VecEnv(k.world, k.fspa, k.energy, Rewards.parse("original+J"), Observation(),
                   predicates=k.predicates, tables="direct") for k in (mono, prod)]
    B = 512
    for e in envs:
        e.reset(B)
    rng = np.random.default_rng(7)
    Jm = np.array([np.inf if v is None else v for v in
                   (mono.energy.J[q] for q in range(mono.fspa.num_states))])
    ended = 0
    for _ in range(mono.world.horizon):
        act = (rng.random((B, envs[0].n)) * envs[0].dyn.num_actions).astype(np.int64)
        out = [e.step(act) for e in envs]
        (o1, r1, d1, i1), (o2, r2, d2, i2) = out
        np.testing.assert_array_equal(d1, d2)
        np.testing.assert_array_equal(i1["success"], i2["success"])
        np.testing.assert_array_equal(i1["trapped"], i2["trapped"])
        np.testing.assert_array_equal(i1["terms"]["original"], i2["terms"]["original"])
        # the product's J (max over components) is a lower bound of the monolithic one
        live = ~envs[0].done
        Jp = prod.fspa.energy_of(envs[1].q[live])
        assert (Jp <= Jm[envs[0].q[live]]).all()
        ended += int(d1.sum())
        if envs[0].done.all():
            break
    assert ended > 0


@pytest.mark.parametrize("reward", ["original+rho", "original+phi", "original+Jw"])
def test_terms_that_need_one_automaton_are_refused(reward):
    _, prod = _pair(SPLIT[0])
    with pytest.raises(GameError, match="needs the monolithic automaton") as err:
        VecEnv(prod.world, prod.fspa, prod.energy, Rewards.parse(reward), Observation(),
               predicates=prod.predicates)
    assert "--decompose never" in (err.value.hint or "")


def test_joint_tables_refused_and_auto_is_direct():
    _, prod = _pair(SPLIT[0])
    with pytest.raises(GameError, match="joint tables"):
        VecEnv(prod.world, prod.fspa, prod.energy, Rewards.parse("original"), Observation(),
               predicates=prod.predicates, tables="joint")
    env = VecEnv(prod.world, prod.fspa, prod.energy, Rewards.parse("original"), Observation(),
                 predicates=prod.predicates)
    assert not env.joint


def test_product_training_runs_and_evaluates(tmp_path, monkeypatch):
    """A short training on a decomposed automaton, end to end through the library (auto
    made to decompose any product: the suite's own stay monolithic): the bound is used and
    recorded, the components are recorded, and evaluate, the curves and the trajectory
    read the run."""
    import tltlc.automata.product as product
    from tltlc.learn.config import load_config
    from tltlc.learn.evaluate import evaluate
    from tltlc.learn.train import train

    monkeypatch.setattr(product, "AUTO_MONOLITHIC", 1)
    t = SPLIT[0]
    cfg = load_config(None, {"spec": str(ROOT / t["spec"]), "world": str(ROOT / t["world"]),
                             "episodes": 64, "seeds": 2})
    out = tmp_path / "run"
    train(cfg, out, progress=False)
    meta = json.loads((out / "config.json").read_text())
    assert meta["config"]["togo"] == "bound"       # auto: the exact table needs one automaton
    assert len(meta["game"]["components"]) >= 2
    rep = evaluate(out, 2)
    assert rep["seeds"] == 2 and rep["optimal_makespan"] is None

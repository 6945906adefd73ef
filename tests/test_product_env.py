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


# ----------------------------------------------------------------- a coarser clock


def test_coarse_clock_observation_codes():
    """``+clock/c``: the env's codes are those of the step counted in units of c (by hand:
    the code of step t is the code of step c * (t // c) of the plain clock), the text
    round-trips, and the table has ceil(H / c) clock values."""
    from tltlc.game.env import num_observations

    t = next(t for t in TASKS if t["name"] == "paper")
    task = load_task(ROOT / t["spec"], ROOT / t["world"])
    w = task.world
    plain = VecEnv(w, task.fspa, task.energy, Rewards.parse("original"),
                   Observation.parse("vertex+services+clock"), predicates=task.predicates)
    coarse = VecEnv(w, task.fspa, task.energy, Rewards.parse("original"),
                    Observation.parse("vertex+services+clock/4"), predicates=task.predicates)
    assert coarse.observation == "vertex+services+clock/4"
    P = plain.observation_period
    assert coarse.observation_period == P == w.graph.num_vertices * (1 << plain.K)
    H = w.horizon
    assert coarse.num_observations == num_observations(w, coarse.observation) == P * -(-H // 4)
    rng = np.random.default_rng(3)
    o1, o2 = plain.reset(32), coarse.reset(32)
    for step in range(H):
        t = min(step, H - 1)
        assert ((o1 - o2) == P * (t - t // 4)).all()
        assert (o2 < coarse.num_observations).all()
        act = (rng.random((32, plain.n)) * plain.dyn.num_actions).astype(np.int64)
        o1, *_ = plain.step(act)
        o2, *_ = coarse.step(act)


@pytest.mark.parametrize("text", ["vertex+clock/0", "vertex+clock/x", "vertex+clock/",
                                  "vertex+clock/2+clock", "clock/8"])
def test_bad_clock_units_are_refused(text):
    with pytest.raises(GameError):
        Observation.parse(text)


def test_auto_observation_coarsens_the_clock_on_the_scale_tasks_only():
    from tltlc.learn.config import load_config
    from tltlc.learn.groups import resolve_observation
    from tltlc.world.load import load_world

    for t in json.loads((ROOT / "specs/scale/scale.json").read_text()):
        cfg = load_config(None, {"spec": str(ROOT / t["spec"]), "world": str(ROOT / t["world"])})
        got = resolve_observation(cfg, load_world(ROOT / t["world"])).observation.terms
        assert got.startswith("vertex+services+clock/"), (t["name"], got)
    for t in TASKS:   # the suite keeps the clock of every step
        cfg = load_config(None, {"spec": str(ROOT / t["spec"]), "world": str(ROOT / t["world"])})
        got = resolve_observation(cfg, load_world(ROOT / t["world"])).observation.terms
        assert got == "vertex+services+clock", t["name"]

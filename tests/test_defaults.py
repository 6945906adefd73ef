"""Every knob has exactly one default: read it from every entry point and compare.

The reward knobs live in ``tltlc.game.rewards`` (``DEFAULT_REWARD``, ``RewardParams``); the
learners' in their own config dataclasses. VecEnv, Episode, make_env, the PettingZoo adapter,
the naive oracle env and TrainConfig (what ``tltlc train`` reads) must all agree, so that a
user who builds the env by hand plays the game that ``tltlc train`` trains on.
"""

from __future__ import annotations

import dataclasses
import inspect
from typing import Any

import pytest

from tests.conftest import PAPER
from tests.oracles.naive_env import NaiveEnv
from tltlc.game import env as env_module
from tltlc.game import pettingzoo
from tltlc.game.rewards import (
    DEFAULT_OBSERVATION,
    DEFAULT_REWARD,
    ENV_OBSERVATION,
    Observation,
    RewardParams,
    Rewards,
)
from tltlc.learn.config import TrainConfig
from tltlc.learn.groups import resolve_observation
from tltlc.learn.runs import load_game

REWARD_KNOBS = ("gamma", "kappa", "phi_g", "phi_end", "C", "robustness_scale",
                "robustness_clip", "go_range")


def defaults(fn: Any) -> dict[str, Any]:
    return {k: p.default for k, p in inspect.signature(fn).parameters.items()
            if p.default is not inspect.Parameter.empty}


def field_defaults(cls: Any) -> dict[str, Any]:
    return {f.name: f.default for f in dataclasses.fields(cls)
            if f.default is not dataclasses.MISSING}


def test_the_reward_defaults_are_the_default_recipes() -> None:
    """The values themselves (docs/learning.md, "The default recipe"; docs/rewards.md)."""
    assert DEFAULT_REWARD == "original+togo"
    assert DEFAULT_OBSERVATION == "vertex+services+clock"
    p = RewardParams()
    assert (p.kappa, p.phi_g, p.phi_end, p.gamma, p.C) == (2.0, "go-mean", "hold", 0.995, 1.0)


@pytest.mark.parametrize("entry", ["VecEnv", "NaiveEnv"])
def test_envs_take_every_reward_default_from_reward_params(entry: str) -> None:
    fn = {"VecEnv": env_module.VecEnv.of, "NaiveEnv": NaiveEnv.__init__}[entry]
    got = defaults(fn)
    want = field_defaults(RewardParams)
    for knob in REWARD_KNOBS:
        assert got[knob] == want[knob], (entry, knob)
    assert got["reward"] == DEFAULT_REWARD
    # the env's observation is the paper's O_i = V_i; TrainConfig's is the recipe's
    assert got["observation"] == ENV_OBSERVATION == "vertex"


def test_the_env_parts_default_to_the_same_game() -> None:
    """VecEnv's own defaults (its typed parts) are VecEnv.of's: the default reward with
    RewardParams' constants, the paper's observation."""
    got = defaults(env_module.VecEnv.__init__)
    assert got["rewards"] == Rewards() == Rewards.parse(DEFAULT_REWARD)
    assert Rewards().params == RewardParams() and Rewards().text == DEFAULT_REWARD
    assert got["observation"] == Observation() == Observation.parse(ENV_OBSERVATION)
    assert Observation().text == ENV_OBSERVATION


@pytest.mark.parametrize("fn", [env_module.Episode.__init__, env_module.make_env,
                                pettingzoo.parallel_env],
                         ids=["Episode", "make_env", "parallel_env"])
def test_every_builder_has_the_default_reward(fn: Any) -> None:
    got = defaults(fn)
    assert got["reward"] == DEFAULT_REWARD
    for knob in REWARD_KNOBS:  # any other reward knob they take must not have its own
        assert knob not in got, knob


def test_train_config_reads_the_reward_defaults() -> None:
    got = TrainConfig.of(spec="s.tltl", world="w.yaml").to_json()
    want = field_defaults(RewardParams)
    assert got["reward"] == DEFAULT_REWARD
    assert got["observation"] == "auto"   # resolved per world (tltlc.learn.groups)
    cfg = TrainConfig.of(spec=str(PAPER / "spec.tltl"), world=str(PAPER / "world.yaml"))
    assert resolve_observation(cfg, load_game(cfg).world).observation.terms == \
        DEFAULT_OBSERVATION
    for knob in ("gamma", "kappa", "phi_g", "phi_end", "C"):
        assert got[knob] == want[knob], knob
    assert got["q_gamma"] == want["gamma"]


def test_tltlc_train_plays_the_default_env() -> None:
    """The env `tltlc train` builds from a default TrainConfig has the RewardParams of a
    VecEnv built with no arguments."""
    cfg = TrainConfig.of(spec=str(PAPER / "spec.tltl"), world=str(PAPER / "world.yaml"))
    game = load_game(cfg)
    trained = game.env(cfg)
    plain = env_module.VecEnv(game.world, game.fspa, game.energy)
    # but the step cost: PPO charges it on top of the env's rewards and tells the env, for
    # the bound of the terminal reward K (docs/rewards.md); an env alone charges none
    assert trained.params.step_cost == cfg.learner.step_cost and plain.params.step_cost == 0.0
    assert trained.params == dataclasses.replace(plain.params, step_cost=cfg.learner.step_cost)
    assert trained.reward == plain.reward
    with_cost = env_module.VecEnv.of(game.world, game.fspa, game.energy,
                                     step_cost=cfg.learner.step_cost)
    assert with_cost.fs.K == trained.fs.K

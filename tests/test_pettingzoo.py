"""PettingZoo's own conformance tests on the FSPA-POSG adapter."""

from __future__ import annotations

from pathlib import Path

import pytest

import tltlc
from tltlc.automata.energy import energy
from tltlc.world.load import load_world

pettingzoo = pytest.importorskip("pettingzoo", reason="the optional pettingzoo extra is missing")
from pettingzoo.test import parallel_api_test, parallel_seed_test  # noqa: E402

from tltlc.game.pettingzoo import parallel_env  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def _make(reward: str = "original+rho+J"):
    world = load_world(ROOT / "specs/paper/world.yaml")
    spec = tltlc.parse_spec((ROOT / "specs/paper/spec.tltl").read_text())
    fspa = tltlc.compile_formula(spec.formula)
    return parallel_env(world, fspa, reward, energy_table=energy(fspa))


def test_parallel_api() -> None:
    parallel_api_test(_make(), num_cycles=300)


def test_parallel_seed() -> None:
    parallel_seed_test(lambda: _make())


def test_spaces_state_and_infos() -> None:
    env = _make()
    obs, infos = env.reset(seed=3)
    assert env.agents == ["r1", "r2"]
    assert obs == {"r1": 4, "r2": 18}
    # tltlc train's observation, vertex+services+clock: o = v + V * (own + 2^K * t) with
    # V = 25 vertices, K = 2 services per agent and a horizon of 50 steps
    assert env.observation_space("r1").n == 25 * 2**2 * 50
    # neighbors mode on a grid: 4 moves, ε, then the agent's services
    assert env.action_space("r1").n == 4 + 1 + 2
    assert infos["r1"]["q"] == env.state()[-1]
    assert list(env.state()[:2]) == [4, 18]
    stay = 4  # ε: nothing served, so own = 0 and only the clock moves the code
    obs = env.step({a: stay for a in env.agents})[0]
    assert obs == {"r1": 4 + 25 * 4 * 1, "r2": 18 + 25 * 4 * 1}


def test_the_paper_observation_on_request() -> None:
    world = load_world(ROOT / "specs/paper/world.yaml")
    spec = tltlc.parse_spec((ROOT / "specs/paper/spec.tltl").read_text())
    fspa = tltlc.compile_formula(spec.formula)
    env = parallel_env(world, fspa, observation="vertex")
    env.reset(seed=0)
    assert env.observation_space("r2").n == 25
    assert env.step({a: 4 for a in env.agents})[0] == {"r1": 4, "r2": 18}


def test_episode_truncates_at_horizon() -> None:
    env = _make("original")
    env.reset(seed=0)
    steps = 0
    stay = 4  # ε
    while env.agents:
        _, rewards, terms, truncs, _ = env.step({a: stay for a in env.agents})
        steps += 1
    assert steps == 50
    assert all(truncs.values()) and not any(terms.values())
    assert rewards == {"r1": 0.0, "r2": 0.0}


def test_from_files_is_the_default_game_of_the_task_loader(tmp_path: Path) -> None:
    """parallel_env_from_files goes through load_task: its env has the default reward and
    parameters (those of tltlc train), and a spec atom the world lacks is the loader's error
    (a SpecError pointing into the spec)."""
    from tltlc.errors import SpecError
    from tltlc.game.pettingzoo import parallel_env_from_files
    from tltlc.game.rewards import DEFAULT_REWARD, RewardParams

    env = parallel_env_from_files(str(ROOT / "specs/paper/spec.tltl"),
                                  str(ROOT / "specs/paper/world.yaml"))
    assert env.vec.reward == DEFAULT_REWARD
    assert env.vec.params.kappa == RewardParams.kappa
    parallel_api_test(env, num_cycles=100)
    bad = tmp_path / "bad.tltl"
    bad.write_text("spec F go(nowhere)\n")
    with pytest.raises(SpecError, match="nowhere"):
        parallel_env_from_files(str(bad), str(ROOT / "specs/paper/world.yaml"))

"""VecEnv's observation codes (``observation="vertex[+services][+clock]"``) against the naive
oracle (tests/oracles/naive_env.py): ``o = v + V * (own + 2^K * min(t, H - 1))``, ``own`` the
bitmask of the agent's own services it has finished by a serve, on suite tasks with shared
requests and on small worlds worked by hand."""

from __future__ import annotations

import numpy as np
import pytest

import tltlc
from tests.oracles.naive_env import NaiveEnv
from tests.test_togo import Policy, task
from tests.worlds import LINE
from tltlc.automata.energy import energy
from tltlc.game import GameError as GameErrorOfGame
from tltlc.game.env import VecEnv, num_observations
from tltlc.product.dynamics import GameError
from tltlc.world.load import load_world_text

OBSERVATIONS = ["vertex", "vertex+services", "vertex+clock", "vertex+services+clock"]
SHARED = ["three-shared", "four-robots", "handover"]


def expected_num(world, observation: str) -> int:
    K = max(len(a.services) for a in world.agents) if "services" in observation else 0
    T = world.horizon if "clock" in observation else 1
    return world.graph.num_vertices * 2 ** K * T


def rollouts(world, fspa, observation: str, n_episodes: int, seed: int, tables: str,
             auto_reset: bool = False) -> dict:
    """VecEnv and one NaiveEnv per episode on the same actions: the codes agree at reset,
    after every step (done episodes included, trusted steps too), and lie in
    [0, num_observations)."""
    en = energy(fspa)
    env = VecEnv.of(world, fspa, en, "original", observation=observation, tables=tables,
                    auto_reset=auto_reset)
    naive = [NaiveEnv(world, fspa, en, "original", observation=observation)
             for _ in range(n_episodes)]
    N = expected_num(world, observation)
    assert env.num_observations == naive[0].num_observations == N
    assert num_observations(world, observation) == N
    obs = env.reset(list(range(seed, seed + n_episodes)))
    assert obs.shape == (n_episodes, env.n)
    for b, ne in enumerate(naive):
        assert obs[b].tolist() == ne.reset()
    policy = Policy(world, fspa, n_episodes, np.random.default_rng(seed), eps=0.2)
    stats = {"own": 0, "shared_own": 0, "clock_top": 0, "resets": 0}
    shared_bits = [sum(1 << j for j, s in enumerate(a.services) if world.requests[s].shared)
                   for a in world.agents]
    for t in range(world.horizon + 3):
        acts = policy(t % world.horizon if auto_reset else t, env.sample_actions())
        trusted = t % 2 == 1 and not auto_reset
        obs, _, done, info = env.step(acts, trusted=trusted)
        assert ((0 <= obs) & (obs < N)).all()
        for b, ne in enumerate(naive):
            o2, _, d2, _ = ne.step([int(a) for a in acts[b]])
            if auto_reset and d2:
                assert info["reset"][b] and info["final_obs"][b].tolist() == o2
                o2 = ne.reset()
                stats["resets"] += 1
            assert obs[b].tolist() == o2, (t, b, obs[b].tolist(), o2, ne.own)
            stats["own"] += any(ne.own)
            stats["shared_own"] += any(o & m for o, m in zip(ne.own, shared_bits,
                                                              strict=True))
            stats["clock_top"] += ne.t >= world.horizon - 1
    return stats


@pytest.mark.parametrize("observation", OBSERVATIONS)
@pytest.mark.parametrize("name", SHARED)
def test_codes_match_naive(name: str, observation: str) -> None:
    tk = task(name)
    tables = "joint" if OBSERVATIONS.index(observation) % 2 else "direct"
    s = rollouts(tk.world, tk.fspa, observation, 15, seed=3, tables=tables)
    # the plan-following episodes finish their shared requests; some run to the horizon
    assert s["shared_own"] >= 1 and s["clock_top"] >= 1, s


@pytest.mark.parametrize("observation", ["vertex+services", "vertex+services+clock"])
def test_codes_match_naive_with_auto_reset(observation: str) -> None:
    tk = task("three-shared")
    s = rollouts(tk.world, tk.fspa, observation, 9, seed=5, tables="auto", auto_reset=True)
    assert s["resets"] >= 3, s


@pytest.mark.parametrize("bad", ["clock", "vertex+foo", "vertex+clock+clock", 3,
                                 "services+vertex", "vertex+services+services", ""])
def test_bad_observations_are_rejected(bad) -> None:
    tk = task("handover")
    with pytest.raises(GameError):
        VecEnv.of(tk.world, tk.fspa, tk.energy, "original", observation=bad)
    assert GameErrorOfGame is GameError


# ------------------------------------------------------------------ worlds by hand

E, W, STAY, SERVE = 1, 3, 4, 5


def test_hand_worked_line() -> None:
    """V = 5, K = 1, H = 10: o = v + 5 * (own + 2 * min(t, 9))."""
    world = load_world_text(LINE)
    fspa = tltlc.compile_formula(tltlc.parse_spec("spec F do(s) & G !at(r1, 0)").formula)
    env = VecEnv.of(world, fspa, energy(fspa), "original", observation="vertex+services+clock")
    assert env.num_observations == 5 * 2 * 10
    assert env.reset(1).tolist() == [[1]]
    codes = [int(env.step(np.array([[a]]))[0][0, 0]) for a in (SERVE, E, E, E, SERVE, STAY)]
    # serve at 1 (nothing there): v 1, t 1 -> 1 + 5 * 2 = 11; then 2 + 5 * 4 = 22,
    # 3 + 5 * 6 = 33, 4 + 5 * 8 = 44; the serve at 4 finishes s: 4 + 5 * (1 + 2 * 5) = 59
    # (the final state: the episode is over and the code stays)
    assert codes == [11, 22, 33, 44, 59, 59]
    for obs, acts, want in (
            ("vertex", (STAY, E), [1, 2]),
            ("vertex+clock", (STAY, E), [1 + 5 * 1, 2 + 5 * 2]),
            # E to 2, 3, 4, then the serve finishes s: 4 + 5 * 1 = 9
            ("vertex+services", (E, E, E, SERVE), [2, 3, 4, 9])):
        env = VecEnv.of(world, fspa, energy(fspa), "original", observation=obs)
        env.reset(1)
        assert [int(env.step(np.array([[a]]))[0][0, 0]) for a in acts] == want, obs
    # waiting to the horizon (K = 0 here): the clock stops at H - 1 = 9: 1 + 5 * 9 = 46
    env = VecEnv.of(world, fspa, energy(fspa), "original", observation="vertex+clock")
    assert env.num_observations == 50
    env.reset(1)
    last = [int(env.step(np.array([[STAY]]))[0][0, 0]) for _ in range(11)]
    # t = 1 .. 10, then one step of the finished episode: t = 9, t = 10 and after both read 9
    assert last == [1 + 5 * t for t in range(1, 10)] + [46, 46]


PAIR = """
format: tltlc.world
version: 1
name: pair
graph:
  grid: {rows: 1, cols: 3}
requests:
  s: {at: [2]}
  m: {at: [1]}
agents:
  r1: {start: 1, services: [s, m]}
  r2: {start: 1, services: [m]}
  r3: {start: 0, services: []}
horizon: 12
actions: neighbors
constants: {go: 0.5, do: 1.0}
"""


def test_hand_worked_shared_request() -> None:
    """m needs r1 and r2 at 1 in one step. V = 3, K = 2 (r1's [s, m]), H = 12:
    o = v + 3 * (own + 4 * t); r1's bits: s = 1, m = 2; r2's: m = 1; r3 has none."""
    world = load_world_text(PAIR)
    fspa = tltlc.compile_formula(tltlc.parse_spec("spec F do(s)").formula)
    obs = "vertex+services+clock"
    env = VecEnv.of(world, fspa, energy(fspa), "original", observation=obs)
    ne = NaiveEnv(world, fspa, energy(fspa), "original", observation=obs)
    assert env.num_observations == ne.num_observations == 3 * 4 * 12
    assert env.reset(1).tolist() == [[1, 1, 0]] and ne.reset() == [1, 1, 0]
    # r1: N E S W stay serve-s serve-m; r2: ... serve-m at 6; r3: stay 4
    r1_m, r2_m, r1_s, st = 6, 5, 5, 4
    script = [
        # r1 serves m alone: m is not finished, no bit
        ([r1_m, st, st], [1 + 3 * 4, 1 + 3 * 4, 0 + 3 * 4]),
        # r2 serves m alone: still no bit
        ([st, r2_m, st], [1 + 3 * 8, 1 + 3 * 8, 0 + 3 * 8]),
        # both serve m: finished, r1's bit 2 and r2's bit 1
        ([r1_m, r2_m, st], [1 + 3 * (2 + 12), 1 + 3 * (1 + 12), 0 + 3 * 12]),
        # r1 serves m alone again: not finished again; the bits stay
        ([r1_m, st, st], [1 + 3 * (2 + 16), 1 + 3 * (1 + 16), 0 + 3 * 16]),
        # r1 serves s at 1 (s is at 2): nothing; r3 moves E to 1
        ([r1_s, st, 1], [1 + 3 * (2 + 20), 1 + 3 * (1 + 20), 1 + 3 * 20]),
        # both serve m again: finished again, same bits
        ([r1_m, r2_m, st], [1 + 3 * (2 + 24), 1 + 3 * (1 + 24), 1 + 3 * 24]),
        # r1 to 2, then serves s: both of r1's bits; the final state ends the episode
        ([1, st, st], [2 + 3 * (2 + 28), 1 + 3 * (1 + 28), 1 + 3 * 28]),
        ([r1_s, st, st], [2 + 3 * (3 + 32), 1 + 3 * (1 + 32), 1 + 3 * 32]),
    ]
    env.reset(1)
    for acts, want in script:
        got, *_ = env.step(np.array([acts]))
        assert got[0].tolist() == want, (acts, got[0].tolist(), want)
        assert ne.step(acts)[0] == want
    assert env.done.all() and ne.done

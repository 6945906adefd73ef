"""The vectorized FSPA-POSG against the naive one (tests/oracles/naive_env.py), and its API."""

from __future__ import annotations

from collections import deque
from pathlib import Path

import numpy as np
import pytest

import tltlc
from tests.oracles.naive_env import NaiveEnv
from tltlc.automata.energy import energy
from tltlc.game import env as env_module
from tltlc.game import rewards
from tltlc.game.env import Episode, VecEnv
from tltlc.product import dynamics
from tltlc.product.dynamics import GameError
from tltlc.world.load import load_world, load_world_text

ROOT = Path(__file__).resolve().parents[1]

ALL_TERMS = "original+robustness+rho+J+Jw+phi"

# a second world: walls, a blocked cell, a restricted reach, a request at two vertices,
# a request shared by two agents and one shared by all three
TEAM_WORLD = """
format: tltlc.world
version: 1
name: team-of-three
graph:
  grid: {rows: 4, cols: 4}
  walls: [[1, 5], [6, 7], [9, 13]]
  blocked: [10]
requests:
  s1: {at: [0, 15]}
  s2: {at: [3]}
  s3: {at: [9, 6]}
agents:
  r1: {start: 12, services: [s1, s3]}
  r2: {start: 2, services: [s2, s3], reach: [0, 1, 2, 3, 4, 5, 6, 8, 9]}
  r3: {start: 11, services: [s2, s3]}
horizon: 30
actions: neighbors
constants: {go: 0.5, do: 1.0}
"""
TEAM_SPEC = ("spec ((go(s1) T do(s1)) | (go(s2) T do(s2))) & (go(s3) T do(s3)) "
             "& (!do(s3) U (do(s1) | do(s2))) & G !(at(r1, 13) & dist(r2, s3) <= 1)")


def compile_text(text: str):
    return tltlc.compile_formula(tltlc.parse_spec(text).formula)


def paper():
    world = load_world(ROOT / "specs" / "paper" / "world.yaml")
    fspa = compile_text((ROOT / "specs" / "paper" / "spec.tltl").read_text())
    return world, fspa


def team(actions: str = "neighbors"):
    text = TEAM_WORLD.replace("actions: neighbors", f"actions: {actions}")
    return load_world_text(text), compile_text(TEAM_SPEC)


def world_energy(fspa):
    """A made-up energy_world: J, with one more unit on odd states and one state unreachable."""
    J = energy(fspa).J
    out = {q: (None if v is None else v + (q % 2)) for q, v in J.items()}
    out[max(q for q, v in J.items() if v)] = None
    return out


# ------------------------------------------------------------------ policies


class Planner:
    """Noisy scripted agents: each walks to its current goal request (a fixed vertex of it,
    the same for all owners) and serves it until it is finished, then takes the next goal."""

    def __init__(self, world, goals: list[list[int]], eps: float, rng: np.random.Generator):
        self.world, self.goals, self.eps, self.rng = world, goals, eps, rng
        self.base = dynamics.action_base(world)
        self.k = [0] * len(world.agents)
        self.dist = {}

    def bfs(self, i: int, target: int) -> dict[int, int]:
        key = (i, target)
        if key not in self.dist:
            reach = set(self.world.agents[i].reach)
            d = {target: 0}
            todo = deque([target])
            while todo:
                u = todo.popleft()
                for w in self.world.graph.neighbors[u]:
                    if w is not None and w in reach and w not in d:
                        d[w] = d[u] + 1
                        todo.append(w)
            self.dist[key] = d
        return self.dist[key]

    def spot(self, s: int) -> int:
        req = self.world.requests[s]
        for v in req.at:  # a vertex every owner can reach
            if all(v in self.world.agents[i].reach for i in req.owners):
                return v
        return req.at[0]

    def act(self, i: int, v: int, finished: set[int]) -> int:
        goals = self.goals[i]
        while self.k[i] < len(goals) and goals[self.k[i]] in finished:
            self.k[i] += 1
        n_act = dynamics.num_actions(self.world, i)
        if self.k[i] >= len(goals) or self.rng.random() < self.eps:
            return int(self.rng.integers(n_act))
        s = goals[self.k[i]]
        target = self.spot(s)
        if v == target:
            return self.base + 1 + self.world.agents[i].services.index(s)
        d = self.bfs(i, target)
        g = self.world.graph
        for a in range(self.base):
            if self.world.actions == "neighbors":
                nb = g.neighbors[v]
                w = nb[a] if a < len(nb) else None
            else:
                w = a if a in g.neighbors[v] else None
            if w is not None and d.get(w, 1 << 30) < d.get(v, 1 << 30):
                return a
        return self.base


def goals_for(world, rng) -> list[list[int]]:
    """Per agent: one of its independent requests (if any), then every shared one; one team
    in four skips the independent requests (and walks into the trap of ``!do(s3) U ...``)."""
    out = []
    skip = rng.random() < 0.25
    for a in world.agents:
        own = [s for s in a.services if not world.requests[s].shared]
        shared = [s for s in a.services if world.requests[s].shared]
        rng.shuffle(own)
        out.append(([] if skip else own[:1]) + shared)
    return out


# ------------------------------------------------------------------ the oracle comparison


def compare(world, fspa, reward: str, n_episodes: int, seed: int, tables: str,
            energy_world=None, steps: int | None = None, **kw) -> dict:
    """Run the vectorized env and one naive env per episode on the same actions; every
    reward term, observation, FSPA state, finished set and done flag must agree."""
    en = energy(fspa)
    env = VecEnv.of(world, fspa, en, reward, energy_world=energy_world, tables=tables, **kw)
    naive = [NaiveEnv(world, fspa, en, reward, energy_world=energy_world, **kw)
             for _ in range(n_episodes)]
    obs = env.reset(list(range(seed, seed + n_episodes)))
    for b, ne in enumerate(naive):
        assert list(obs[b]) == ne.reset()
    rng = np.random.default_rng(seed)
    # a third random agents, the rest scripted with some noise
    planners = [None if b % 3 == 0 else
                Planner(world, goals_for(world, rng), eps=[0.0, 0.1, 0.3][b % 3], rng=rng)
                for b in range(n_episodes)]
    fin_sets = [set() for _ in range(n_episodes)]
    stats = {"success": 0, "trap": 0, "shared_done": 0, "three_owners_done": 0,
             "rho_nonzero": 0, "steps": 0}
    n_req = len(world.requests)
    for _ in range(steps or world.horizon):
        acts = env.sample_actions()
        for b, p in enumerate(planners):
            if p is not None:
                acts[b] = [p.act(i, int(v), fin_sets[b]) for i, v in enumerate(env.pos[b])]
        obs, rew, done, info = env.step(acts)
        for b, ne in enumerate(naive):
            was_done = ne.done
            o2, r2, d2, i2 = ne.step([int(a) for a in acts[b]])
            assert list(obs[b]) == o2
            if was_done:
                assert not rew[b].any()
                continue
            stats["steps"] += 1
            assert bool(done[b]) == d2
            assert int(info["q"][b]) == i2["q"] and int(info["t"][b]) == i2["t"]
            assert {s for s in range(n_req) if info["finished"][b, s]} == i2["finished"]
            np.testing.assert_allclose(rew[b], r2, rtol=0, atol=1e-12)
            for term, v2 in i2["terms"].items():
                v = info["terms"][term]
                v = v[b] if v.ndim == 2 else np.full(env.n, v[b])
                np.testing.assert_allclose(v, v2, rtol=0, atol=1e-12, err_msg=term)
            fin_sets[b] |= i2["finished"]
            stats["shared_done"] += any(world.requests[s].shared for s in i2["finished"])
            stats["three_owners_done"] += any(len(world.requests[s].owners) >= 3
                                              for s in i2["finished"])
            stats["rho_nonzero"] += "rho" in i2["terms"] and any(i2["terms"]["rho"])
            if d2:
                stats["success"] += fspa.states[i2["q"]].final
                stats["trap"] += fspa.states[i2["q"]].trap
    return stats


@pytest.mark.parametrize("tables", ["joint", "direct"])
def test_paper_world_all_terms_match_naive(tables: str) -> None:
    world, fspa = paper()
    stats = compare(world, fspa, ALL_TERMS, 36, seed=1, tables=tables,
                    energy_world=world_energy(fspa))
    # the rollouts cover what the rewards are about
    assert stats["success"] >= 3 and stats["trap"] >= 1 and stats["shared_done"] >= 3
    assert stats["rho_nonzero"] >= 20


@pytest.mark.parametrize("tables", ["joint", "direct"])
def test_team_world_all_terms_match_naive(tables: str) -> None:
    world, fspa = team()
    stats = compare(world, fspa, ALL_TERMS, 36, seed=7, tables=tables,
                    energy_world=world_energy(fspa))
    assert stats["shared_done"] >= 3 and stats["success"] >= 1 and stats["rho_nonzero"] >= 20
    assert stats["three_owners_done"] >= 1, stats


def test_team_world_vertex_actions_match_naive() -> None:
    world, fspa = team("vertices")
    assert VecEnv.of(world, fspa, energy(fspa), "J").num_actions(0) == 16 + 1 + 2
    stats = compare(world, fspa, "original+rho+J+robustness", 24, seed=3, tables="auto")
    assert stats["shared_done"] >= 1


@pytest.mark.parametrize("phi_end", ["zero", "hold"])
@pytest.mark.parametrize("phi_g", ["go", "rho", "go-mean"])
def test_phi_variants_match_naive(phi_g: str, phi_end: str) -> None:
    world, fspa = paper()
    compare(world, fspa, "phi+rho", 18, seed=11, tables="direct", phi_g=phi_g, kappa=0.7,
            gamma=0.9, energy_world=dict(energy(fspa).J), phi_end=phi_end)
    compare(world, fspa, "phi", 18, seed=13, tables="joint", phi_g=phi_g, kappa=1.5,
            energy_world=dict(energy(fspa).J), phi_end=phi_end)
    world, fspa = team()
    compare(world, fspa, "phi", 18, seed=12, tables="joint", phi_g=phi_g, go_range=3.0,
            energy_world=world_energy(fspa), phi_end=phi_end)


def test_dnf_transition_fallback_matches_naive(monkeypatch: pytest.MonkeyPatch) -> None:
    """Above MAX_LETTER_BITS predicates the transition is a vectorized DNF evaluation."""
    monkeypatch.setattr(rewards, "MAX_LETTER_BITS", 3)
    monkeypatch.setattr(env_module, "JOINT_CHUNK", 1000)  # the joint tables in pieces
    world, fspa = team()
    env = VecEnv.of(world, fspa, energy(fspa), "J", tables="direct")
    assert not env.fs.use_letters
    compare(world, fspa, "original+rho+J", 18, seed=5, tables="direct")
    world, fspa = paper()
    compare(world, fspa, "original+rho+robustness", 12, seed=6, tables="joint")


def test_random_rollouts_many_seeds() -> None:
    """Purely random actions (no scripted agents) over many seeds, both worlds."""
    for make, seed in ((paper, 100), (team, 200)):
        world, fspa = make()
        en = energy(fspa)
        env = VecEnv.of(world, fspa, en, "original+rho+J", tables="auto")
        for s in range(seed, seed + 4):
            env.reset(list(range(s * 10, s * 10 + 8)))
            naive = [NaiveEnv(world, fspa, en, "original+rho+J") for _ in range(8)]
            for ne in naive:
                ne.reset()
            for _ in range(world.horizon):
                acts = env.sample_actions()
                _, rew, done, _ = env.step(acts)
                for b, ne in enumerate(naive):
                    was_done = ne.done
                    _, r2, d2, _ = ne.step([int(a) for a in acts[b]])
                    np.testing.assert_allclose(rew[b], r2, rtol=0, atol=1e-12)
                    assert bool(done[b]) == (d2 and not was_done)


# ------------------------------------------------------------------ dynamics


def test_actions_and_moves_on_the_paper_grid() -> None:
    world, fspa = paper()
    env = VecEnv.of(world, fspa, energy(fspa), "original")
    assert [env.num_actions(i) for i in range(2)] == [7, 7]  # N E S W, stay, two services
    assert [env.describe_action(0, a) for a in range(7)] == [
        "N", "E", "S", "W", "stay", "serve s1", "serve s3"]
    obs = env.reset(1)
    assert obs.tolist() == [[4, 18]]
    # r1 at the top-right corner: N and E bump, S goes to 9, W to 3
    for a, to in [(0, 4), (1, 4), (2, 9)]:
        env.reset(1)
        obs, *_ = env.step(np.array([[a, 4]]))
        assert obs[0, 0] == to and obs[0, 1] == 18


def test_walls_blocked_and_reach() -> None:
    world, fspa = team()
    d = dynamics.Dynamics.of(world)
    N, E, S, W = range(4)
    assert d.move[0, 1, S] == 1      # wall 1-5
    assert d.move[0, 9, W] == 8 and d.move[0, 9, S] == 9   # wall 9-13
    assert d.move[0, 11, W] == 11    # 10 is blocked
    assert d.move[1, 6, S] == 6      # r2: 10 is blocked; 6 -> 7 is walled anyway
    assert d.move[1, 8, S] == 8      # 12 is outside r2's reach
    assert d.move[0, 8, S] == 12
    # serve tables: only on a vertex of l(s), only own services
    base = d.base
    assert d.serve[0, 0, base + 1] == 0 and d.serve[0, 15, base + 1] == 0
    assert d.serve[0, 3, base + 1] == -1
    assert d.serve[2, 3, base + 1] == 1 and d.serve[2, 6, base + 2] == 2
    assert d.needs.tolist() == [0b101, 0b110, 0b110]


def test_shared_requests_need_every_owner_on_one_vertex() -> None:
    world, _ = team()
    d = dynamics.Dynamics.of(world)
    s3 = d.base + 2
    serve_s2 = d.base + 1
    pos = np.array([[9, 9, 9], [9, 9, 6], [6, 6, 6], [9, 9, 9], [3, 3, 3], [3, 3, 3]])
    act = np.array([[s3, s3, s3], [s3, s3, s3], [s3, s3, s3], [s3, s3, d.base],
                    [d.base, serve_s2, serve_s2], [d.base, serve_s2, d.base]])
    new, bits = d.step(pos, act)
    assert (new == pos).all()
    assert bits.tolist() == [0b100, 0, 0b100, 0, 0b010, 0]


def test_bad_actions_are_rejected() -> None:
    world, fspa = paper()
    env = VecEnv.of(world, fspa, energy(fspa), "original")
    env.reset(2)
    with pytest.raises(GameError, match=r"episode 1, agent r2: action 7 is out of range"):
        env.step(np.array([[0, 0], [0, 7]]))
    with pytest.raises(GameError, match="out of range"):
        env.step(np.array([[-1, 0], [0, 0]]))
    with pytest.raises(GameError, match=r"shape \[B, n\] = \[2, 2\]"):
        env.step(np.array([0, 0]))
    with pytest.raises(GameError, match="integers"):
        env.step(np.array([[0.5, 0], [0, 0]]))
    with pytest.raises(GameError, match="call reset"):
        VecEnv.of(world, fspa, energy(fspa), "original").step(np.zeros((1, 2), int))


def test_done_episodes_stay_done_and_auto_reset() -> None:
    world, fspa = paper()
    en = energy(fspa)
    env = VecEnv.of(world, fspa, en, "original+rho+J")
    env.reset(3)
    for _ in range(world.horizon):
        _, rew, done, info = env.step(env.sample_actions())
    assert env.done.all() and (env.t == world.horizon).all()
    q, pos = env.q.copy(), env.pos.copy()
    obs, rew, done, info = env.step(env.sample_actions())
    assert not rew.any() and not done.any()
    assert (env.q == q).all() and (obs == pos).all() and (info["t"] == world.horizon).all()

    env = VecEnv.of(world, fspa, en, "original+J", auto_reset=True)
    env.reset([5, 6])
    for _ in range(world.horizon):
        obs, rew, done, info = env.step(np.full((2, 2), 4))  # everyone waits
    assert done.all() and (info["t"] == world.horizon).all()
    assert (obs == [[4, 18], [4, 18]]).all() and (env.t == 0).all() and not env.done.any()
    assert (info["final_obs"] == [[4, 18], [4, 18]]).all() and info["reset"].all()


def test_reset_seeds_are_reproducible() -> None:
    world, fspa = paper()
    env = VecEnv.of(world, fspa, energy(fspa), "J")
    env.reset([3, 4, 5])
    a = env.sample_actions()
    env.reset([3, 4, 5])
    assert (env.sample_actions() == a).all()
    with pytest.raises(GameError):
        env.reset(0)
    with pytest.raises(GameError):
        env.reset([])


def test_tables_choice() -> None:
    world, fspa = paper()
    assert VecEnv.of(world, fspa, energy(fspa), "J").joint
    assert not VecEnv.of(world, fspa, energy(fspa), "J", tables="direct").joint
    with pytest.raises(GameError, match="tables must be"):
        VecEnv.of(world, fspa, energy(fspa), "J", tables="fast")


# ------------------------------------------------------------------ single episode


def test_episode_api_and_render() -> None:
    world, fspa = paper()
    ep = Episode(world, fspa, energy(fspa), "original+J")
    assert ep.reset() == (4, 18)
    obs, rew, done, info = ep.step([2, 3])
    assert obs == (9, 17) and rew == (0.0, 0.0) and not done and info["q"] == 0
    text = ep.render()
    assert text.splitlines()[0] == "t=1 q=0 finished=[]"
    assert len(text.splitlines()) == 6 and "0" in text.splitlines()[2]

    # a hand-written plan through s2 then s3 reaches the final state
    N, E, S, W, stay, s_own, s3 = range(7)
    plan1 = [W, W, S, S] + [stay] * 5 + [s3]       # r1: 4 -> 12, waits, serves s3
    plan2 = [N, W, W, W, N, s_own, E, E, S, s3]    # r2: 18 -> 5, serves s2, -> 12
    ep.reset()
    total = [0.0, 0.0]
    for a1, a2 in zip(plan1, plan2, strict=True):
        obs, rew, done, info = ep.step([a1, a2])
        total = [x + y for x, y in zip(total, rew, strict=True)]
    assert done and info["success"] and info["finished"] == ("s3",)
    assert total == [1.0 + 3.0, 1.0 + 3.0]  # C = 1 on success, J(q_0) - J(final) = 3
    assert [step[1] for step in ep.trajectory].count(("s2",)) == 1
    with pytest.raises(GameError, match="episode is over"):
        ep.step([0, 0])


def test_episode_run_with_a_policy() -> None:
    world, fspa = paper()
    ep = Episode(world, fspa, energy(fspa), "original")
    traj = ep.run(lambda i, obs, t: 4)
    assert len(traj) == world.horizon + 1 and all(p == (4, 18) for p, _, _ in traj)


# ------------------------------------------------------------------ entry points


def test_make_env_and_simulate(tmp_path: Path) -> None:
    from tltlc.errors import SpecError
    from tltlc.game.env import make_env, simulate

    env = make_env(str(ROOT / "specs/paper/world.yaml"), str(ROOT / "specs/paper/spec.tltl"),
                   "original+rho+J")
    out = simulate(env, 20, seed=3)
    assert out["episodes"] == 20 and 0 < out["mean_length"] <= world_horizon()
    assert set(out["mean_return"]) == {"r1", "r2"} and 0 <= out["success_rate"] <= 1
    bad = tmp_path / "bad.tltl"
    bad.write_text("spec F go(s9)\n")
    with pytest.raises(SpecError, match="s9"):
        make_env(str(ROOT / "specs/paper/world.yaml"), str(bad))
    with pytest.raises(GameError, match="episodes"):
        simulate(env, 0)


def world_horizon() -> int:
    return paper()[0].horizon

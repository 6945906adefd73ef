"""The time-to-go table (tltlc.product.togo) and the ``togo`` reward term of VecEnv against
the naive oracle (tests/oracles/naive_env.py: its own joint-action enumeration, a backward
breadth-first search over product states, its own episode loop), the planner's makespans of
specs/suite, and a world worked by hand."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import tltlc
from tests.oracles.naive_env import NaiveEnv, naive_time_to_go, naive_togo_at_start
from tests.worlds import LINE
from tltlc.automata.energy import energy
from tltlc.game.env import VecEnv
from tltlc.product import dynamics
from tltlc.product.plan import initial_state, plan
from tltlc.product.togo import time_to_go
from tltlc.task import load_task
from tltlc.world.load import load_world_text

ROOT = Path(__file__).resolve().parents[1]
SUITE = json.loads((ROOT / "specs" / "suite" / "suite.json").read_text())
BY_NAME = {t["name"]: t for t in SUITE}

_TASKS: dict[str, object] = {}
_NAIVE: dict[str, object] = {}


def task(name: str):
    if name not in _TASKS:
        t = BY_NAME[name]
        _TASKS[name] = load_task(ROOT / t["spec"], ROOT / t["world"])
    return _TASKS[name]


def naive_table(name: str):
    if name not in _NAIVE:
        tk = task(name)
        _NAIVE[name] = naive_time_to_go(tk.world, tk.fspa)
    return _NAIVE[name]


# ------------------------------------------------------------------ D at the start


@pytest.mark.parametrize("name", [t["name"] for t in SUITE])
def test_start_value_is_the_optimal_makespan(name: str) -> None:
    """D(x_0, q_0) = the planner's minimum makespan = the suite's optimum = the naive
    forward breadth-first search's depth of the first final state."""
    tk = task(name)
    world, fspa = tk.world, tk.fspa
    tg = time_to_go(world, fspa)
    q0 = initial_state(world, fspa)
    start = np.array([[a.start for a in world.agents]], dtype=np.int64)
    d0 = float(tg(start, np.array([q0]))[0])
    p = plan(world, fspa)
    assert p.realizable and p.makespan == BY_NAME[name]["optimum"]
    assert p.fspa_states[0] == q0
    assert d0 == p.makespan
    assert naive_togo_at_start(world, fspa) == p.makespan
    assert tg.table.shape[1] == fspa.num_states
    assert tg.finite_max >= d0


# ------------------------------------------------------------------ the whole table

SMALL = ["paper", "disjunction", "detour", "sequence-hazard", "two-vertex-request"]


@pytest.mark.parametrize("name", SMALL)
def test_table_equals_naive_on_every_state(name: str) -> None:
    """Every (reachable position tuple, automaton state): the same D, inf included; the
    same tuples; the same largest finite value (which sets the dead potential)."""
    tk = task(name)
    world, fspa = tk.world, tk.fspa
    tg = time_to_go(world, fspa)
    nt = naive_table(name)
    assert tg.table.shape == (len(nt.tuples), fspa.num_states)
    keys = list(nt.D)
    pos = np.array([k[0] for k in keys], dtype=np.int64)
    q = np.array([k[1] for k in keys], dtype=np.int64)
    # every naive tuple has its own row, and every row is a naive tuple
    ids = tg.ids(np.array(nt.tuples, dtype=np.int64))
    assert sorted(ids.tolist()) == list(range(len(nt.tuples)))
    got = tg(pos, q)
    want = np.array([nt.D[k] for k in keys], dtype=np.float64)
    bad = np.flatnonzero(got != want)
    assert not len(bad), [(keys[i], want[i], got[i]) for i in bad[:5]]
    assert tg.finite_max == nt.finite_max
    # finals are 0, the trap is inf, and inf appears exactly where the oracle says
    for qq, st in enumerate(fspa.states):
        if st.final:
            assert (tg.table[:, qq] == 0).all()
        if st.trap:
            assert np.isinf(tg.table[:, qq]).all()


# ------------------------------------------------------------------ the reward term


def plan_actions(world, fspa) -> np.ndarray:
    """The planner's optimal team plan as action indices ``[T, n]``."""
    p = plan(world, fspa)
    base = dynamics.action_base(world)
    names = [r.name for r in world.requests]
    out = np.zeros((p.makespan, len(world.agents)), dtype=np.int64)
    for i, ag in enumerate(p.agents):
        for t in range(p.makespan):
            v, nxt = ag.steps[t].vertex, ag.steps[t + 1]
            if nxt.service is not None:
                out[t, i] = base + 1 + world.agents[i].services.index(names.index(nxt.service))
            elif nxt.vertex == v:
                out[t, i] = base
            else:
                nb = world.graph.neighbors[v]
                out[t, i] = (nb.index(nxt.vertex) if world.actions == "neighbors"
                             else nxt.vertex)
    return out


class Policy:
    """Episode b: b % 3 == 0 random, 1 the optimal plan, 2 the plan with a random action
    in one step of ``eps``; past the plan's end, random."""

    def __init__(self, world, fspa, n_episodes: int, rng: np.random.Generator,
                 eps: float = 0.15):
        self.plan = plan_actions(world, fspa)
        self.kind = [b % 3 for b in range(n_episodes)]
        self.rng, self.eps = rng, eps

    def __call__(self, t: int, acts: np.ndarray) -> np.ndarray:
        acts = acts.copy()
        for b, k in enumerate(self.kind):
            if k and t < len(self.plan) and not (k == 2 and self.rng.random() < self.eps):
                acts[b] = self.plan[t]
        return acts


def rollouts(world, fspa, reward: str, n_episodes: int, seed: int, tables: str,
             nt, **kw) -> dict:
    """VecEnv and one NaiveEnv per episode on the same actions (a third random, the rest
    scripted with noise): the togo term, the total reward and the done flags agree."""
    en = energy(fspa)
    env = VecEnv.of(world, fspa, en, reward, tables=tables, **kw)
    naive = [NaiveEnv(world, fspa, en, reward, togo=nt, **kw) for _ in range(n_episodes)]
    assert env.togo_dead == naive[0].togo_dead
    env.reset(list(range(seed, seed + n_episodes)))
    for ne in naive:
        ne.reset()
    policy = Policy(world, fspa, n_episodes, np.random.default_rng(seed))
    stats = {"success": 0, "trap": 0, "horizon": 0, "dead": 0, "steps": 0}
    for t in range(world.horizon + 2):  # two more: done episodes get 0
        acts = policy(t, env.sample_actions())
        trusted = t % 3 == 2   # the trainers' path: no info, the same rewards
        _, rew, done, info = env.step(acts, trusted=trusted)
        togo = None if trusted else info["terms"]["togo"]
        for b, ne in enumerate(naive):
            was_done = ne.done
            _, r2, d2, i2 = ne.step([int(a) for a in acts[b]])
            if was_done:
                assert not rew[b].any() and (togo is None or not togo[b].any())
                continue
            stats["steps"] += 1
            assert bool(done[b]) == d2
            np.testing.assert_allclose(rew[b], r2, rtol=0, atol=1e-12)
            if togo is not None:   # a team term: the same for every agent
                v = togo[b] if togo.ndim == 2 else np.full(env.n, togo[b])
                np.testing.assert_allclose(v, i2["terms"]["togo"], rtol=0, atol=1e-12)
                assert len(set(i2["terms"]["togo"])) == 1
            stats["dead"] += ne.togo_phi == ne.togo_dead
            if d2:
                q = i2["q"]
                stats["success"] += fspa.states[q].final
                stats["trap"] += fspa.states[q].trap
                stats["horizon"] += not (fspa.states[q].final or fspa.states[q].trap)
    return stats


@pytest.mark.parametrize("tables", ["joint", "direct"])
@pytest.mark.parametrize("name", ["paper", "sequence-hazard", "disjunction"])
def test_togo_term_matches_naive(name: str, tables: str) -> None:
    tk = task(name)
    nt = naive_table(name)
    total = {"success": 0, "trap": 0, "horizon": 0, "dead": 0, "steps": 0}
    for k, (reward, kw) in enumerate([
            ("original+togo", {"step_cost": 0.2}),
            ("togo", {"gamma": 0.9, "step_cost": 0.0}),
            ("togo+J", {"gamma": 1.0, "step_cost": 0.5}),
            ("original+togo", {"gamma": 0.97}),
    ]):
        s = rollouts(tk.world, tk.fspa, reward, 18, seed=31 + 7 * k, tables=tables, nt=nt,
                     **kw)
        for key in total:
            total[key] += s[key]
    # the rollouts see every way an episode ends, and the dead potential
    assert total["success"] >= 2 and total["horizon"] >= 2, total
    if any(st.trap for st in tk.fspa.states):
        assert total["trap"] >= 1 and total["dead"] >= 1, total


def test_togo_with_auto_reset_and_a_given_table() -> None:
    """With auto_reset the potential restarts at Phi(s_0) in the rows reset; a TimeToGo
    handed in is used as is."""
    tk = task("paper")
    world, fspa = tk.world, tk.fspa
    nt = naive_table("paper")
    en = energy(fspa)
    env = VecEnv.of(world, fspa, en, "togo", auto_reset=True, gamma=0.95,
                    togo=time_to_go(world, fspa))
    B = 12
    env.reset(list(range(B)))
    naive = [NaiveEnv(world, fspa, en, "togo", togo=nt, gamma=0.95) for _ in range(B)]
    for ne in naive:
        ne.reset()
    resets = 0
    for _ in range(3 * world.horizon):
        acts = env.sample_actions()
        _, rew, done, info = env.step(acts)
        for b, ne in enumerate(naive):
            _, r2, d2, _ = ne.step([int(a) for a in acts[b]])
            np.testing.assert_allclose(rew[b], r2, rtol=0, atol=1e-12)
            assert bool(done[b]) == d2
            if d2:
                ne.reset()
                resets += 1
    assert resets >= B


# ------------------------------------------------------------------ a world by hand

#  0   1   2   3   4        one robot r1 at 1; the request s at 4; never enter 0
#  X   r1          s
LINE_SPEC = "spec F do(s) & G !at(r1, 0)"
E, W, STAY, SERVE = 1, 3, 4, 5  # N E S W, stay, serve s


def line():
    world = load_world_text(LINE)
    fspa = tltlc.compile_formula(tltlc.parse_spec(LINE_SPEC).formula)
    return world, fspa


def test_hand_worked_line() -> None:
    world, fspa = line()
    trap = fspa.trap
    (final,) = fspa.finals
    q0 = initial_state(world, fspa)
    assert not fspa.states[q0].final and q0 != trap
    tg = time_to_go(world, fspa)

    def D(v: int, q: int) -> float:
        return float(tg(np.array([[v]]), np.array([q]))[0])

    # with the automaton waiting for do(s): walk to 4, then one serve step
    #   D(4) = 1, D(3) = 2, D(2) = 3, D(1) = 4, and from 0 one step back to 1 first: 5
    assert [D(v, q0) for v in range(5)] == [5, 4, 3, 2, 1]
    assert [D(v, final) for v in range(5)] == [0] * 5
    assert all(math.isinf(D(v, trap)) for v in range(5))
    assert tg.finite_max == 5
    assert plan(world, fspa).makespan == 4

    # the dead potential: -(max finite D + (1 + step_cost) * H + 1) = -(5 + 1.2 * 10 + 1)
    g = 0.9
    env = VecEnv.of(world, fspa, energy(fspa), "togo", gamma=g, step_cost=0.2)
    assert env.togo_dead == pytest.approx(-18.0, abs=1e-12)

    def run(actions: list[int]) -> list[float]:
        env.reset(1)
        out = []
        for a in actions:
            _, rew, _, _ = env.step(np.array([[a]]))
            out.append(float(rew[0, 0]))
        return out

    # Phi(s_0) = -4. The plan: E, E, E, serve; Phi = -3, -2, -1, 0 (final):
    #   0.9 * -3 + 4 = 1.3, 0.9 * -2 + 3 = 1.2, 0.9 * -1 + 2 = 1.1, 0.9 * 0 + 1 = 1.0;
    #   then the episode is over and pays 0
    assert run([E, E, E, SERVE, STAY]) == pytest.approx([1.3, 1.2, 1.1, 1.0, 0.0], abs=1e-12)
    # W enters 0: the trap, Phi = dead: 0.9 * -18 + 4 = -12.2
    assert run([W, STAY]) == pytest.approx([-12.2, 0.0], abs=1e-12)
    # waiting: 0.9 * -4 + 4 = 0.4 every step, the last one included (held, not zeroed);
    # a serve away from 4 is a wait too
    assert run([STAY] * 9 + [SERVE, STAY]) == pytest.approx([0.4] * 10 + [0.0], abs=1e-12)
    # E then W: Phi = -3, then -4 again: 0.9 * -3 + 4 = 1.3, 0.9 * -4 + 3 = -0.6
    assert run([E, W]) == pytest.approx([1.3, -0.6], abs=1e-12)

    # the naive oracle says the same
    ne = NaiveEnv(world, fspa, energy(fspa), "togo", gamma=g, step_cost=0.2)
    assert ne.togo_dead == pytest.approx(-18.0, abs=1e-12)
    ne.reset()
    got = [ne.step([a])[1][0] for a in (E, E, E, SERVE)]
    assert got == pytest.approx([1.3, 1.2, 1.1, 1.0], abs=1e-12)


@pytest.mark.parametrize("spec, kind", [("spec F at(r1, 1)", "final"),
                                        ("spec G !at(r1, 1)", "trap")])
def test_terminal_start_pays_nothing(spec: str, kind: str) -> None:
    """A start state that is already final (D = 0) or the trap (D = inf): the episode is
    over at reset and the togo term pays 0."""
    world = load_world_text(LINE)
    fspa = tltlc.compile_formula(tltlc.parse_spec(spec).formula)
    q0 = initial_state(world, fspa)
    tg = time_to_go(world, fspa)
    d0 = float(tg(np.array([[1]]), np.array([q0]))[0])
    assert d0 == (0.0 if kind == "final" else math.inf)
    env = VecEnv.of(world, fspa, energy(fspa), "togo")
    env.reset(2)
    assert env.done.all()
    _, rew, done, _ = env.step(np.array([[E], [W]]))
    assert not rew.any() and not done.any()
    ne = NaiveEnv(world, fspa, energy(fspa), "togo")
    ne.reset()
    assert ne.done and ne.step([E])[1] == [0.0]

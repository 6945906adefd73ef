"""The time-to-go bound of tltlc.product.bound: a lower bound of the planner's exact table on
every state of every suite task, its cubes sound against the letters the world really
produces, and its tables equal to a naive breadth-first search of the relaxed game."""

from __future__ import annotations

import itertools
import json
from collections import deque
from pathlib import Path

import numpy as np
import pytest

from tltlc.game.env import VecEnv
from tltlc.game.rewards import Observation, Rewards
from tltlc.product.bound import (
    agent_groups,
    own_time_to_go,
    relaxed_time_to_go,
    situations,
    time_to_go_bound,
)
from tltlc.product.dynamics import Dynamics
from tltlc.product.togo import time_to_go, togo_kind
from tltlc.task import load_task, task_from_text

ROOT = Path(__file__).resolve().parents[1]
SUITE = json.loads((ROOT / "specs/suite/suite.json").read_text())
TASKS = SUITE["tasks"] if isinstance(SUITE, dict) else SUITE


def _task(t, **kw):
    return load_task(ROOT / t["spec"], ROOT / t["world"], **kw)


@pytest.mark.parametrize("t", TASKS, ids=[t["name"] for t in TASKS])
def test_bound_never_exceeds_the_exact_time_to_go(t):
    task = _task(t)
    D = time_to_go(task.world, task.fspa, predicates=task.predicates)
    LB = time_to_go_bound(task.world, task.fspa, split=False)   # over the automaton itself
    P, Q = D.table.shape
    pos = D.graph.pos[:P]
    tight = finite = 0
    for q in range(Q):
        lb, d = LB(pos, np.full(P, q)), D.table[:, q]
        assert (lb <= d).all(), (t["name"], q)
        # where success is reachable the bound is finite; where the bound is inf, so is D
        assert np.isfinite(lb[np.isfinite(d)]).all()
        m = np.isfinite(d)
        finite += int(m.sum())
        tight += int((lb[m] == d[m]).sum())
        per = LB.per_agent(pos, np.full(P, q))
        assert per.shape == (P, len(task.world.agents))
        assert (per[np.isfinite(d)] <= d[np.isfinite(d), None]).all()
    assert tight > 0   # the bound is not trivially 0 anywhere


def test_bound_is_exact_for_one_agent_on_a_corridor():
    world = """format: tltlc.world
version: 1
name: corridor
graph: {grid: {rows: 1, cols: 6}}
requests: {a: {at: [5]}, b: {at: [0]}}
agents: {r1: {start: 2, services: [a, b]}}
horizon: 30
"""
    p = ROOT / "build" / "test-bound-corridor.yaml"
    p.parent.mkdir(exist_ok=True)
    p.write_text(world)
    task = task_from_text("spec go(a) T (do(a) & (go(b) T do(b)))", "x.tltl", p)
    H, informative = relaxed_time_to_go(task.world, task.fspa, 0)
    assert informative
    D = time_to_go(task.world, task.fspa, predicates=task.predicates)
    env = VecEnv(task.world, task.fspa, task.energy, Rewards.parse("original"), Observation(),
                 predicates=task.predicates)
    env.reset(1)
    q0 = int(env.q[0])
    # by hand: 3 steps to 5, serve a, 5 steps to 0, serve b = 10
    assert H[q0, 2] == 10 == D(np.array([[2]]), np.array([q0]))[0]


SCALE = {t["name"]: t for t in json.loads((ROOT / "specs/scale/scale.json").read_text())}


@pytest.mark.parametrize("name", ["paper", "three-shared", "handover", "four-robots",
                                  "warehouse", "twelve-robots", "bench-triples"])
def test_cubes_hold_every_letter_the_world_produces(name):
    """Every letter of random joint steps, projected on agent i's (v', served), lies in
    the cube of that situation: the relaxation's premise. The scale tasks bring in(any, z)
    and in(r, z) atoms (twelve-robots: G !in(any, hazard))."""
    t = next((t for t in TASKS if t["name"] == name), None) or SCALE[name]
    task = _task(t)
    w, fspa = task.world, task.fspa
    dyn = Dynamics.of(w)
    n = len(w.agents)
    rng = np.random.default_rng(0)
    k = len(fspa.predicates)
    weights = np.int64(1) << np.arange(k, dtype=np.int64)
    for i in range(n):
        care, val = situations(w, fspa.predicate_nodes, fspa.predicates, i)
        # random joint states and actions (every agent inside its reach)
        B = 20000
        pos = np.stack([rng.choice(np.array(a.reach), B) for a in w.agents], axis=1)
        act = np.stack([rng.integers(0, dyn.num_actions[j], B) for j in range(n)], axis=1)
        new, bits = dyn.step(pos, act)
        letters = task.predicates.truth(new, dyn.finished_bool(bits)) @ weights
        srv = dyn.serve[i][pos[:, i], act[:, i]] + 1
        c, v = care[new[:, i], srv], val[new[:, i], srv]
        assert ((letters & c) == v).all(), (name, i)
        if name == "twelve-robots":   # the hazard zone is determined where the agent is in it
            hz = [j for j, p in enumerate(fspa.predicates) if p == "in(any, hazard)"]
            assert hz and (care[list(w.zone("hazard") or ()), 0] >> hz[0] & 1).all()


def _naive_H(task, i):
    """The relaxed game of agent i by breadth-first search backwards over (q, v), each
    successor set found by enumerating every letter of the cube with Fspa.step."""
    w, fspa = task.world, task.fspa
    dyn = Dynamics.of(w)
    care, val = situations(w, fspa.predicate_nodes, fspa.predicates, i)
    k = len(fspa.predicates)
    V = w.graph.num_vertices
    finals = {s.id for s in fspa.states if s.final}
    traps = {s.id for s in fspa.states if s.trap}
    succ: dict[tuple[int, int], set[tuple[int, int]]] = {}
    for v in w.agents[i].reach:
        for a in range(int(dyn.num_actions[i])):
            v2 = int(dyn.move[i, v, a])
            s2 = int(dyn.serve[i, v, a]) + 1
            cr, vl = int(care[v2, s2]), int(val[v2, s2])
            free = [j for j in range(k) if not (cr >> j) & 1]
            for q in range(fspa.num_states):
                if q in finals or q in traps:
                    continue
                for bitsets in itertools.product((0, 1), repeat=len(free)):
                    x = vl | sum(b << j for b, j in zip(bitsets, free, strict=True))
                    q2 = fspa.diagram.step(q, x)
                    succ.setdefault((q2, v2), set()).add((q, v))
    H = np.full((fspa.num_states, V), np.inf)
    todo = deque()
    for q in finals:
        for v in range(V):
            H[q, v] = 0
            todo.append((q, v))
    while todo:
        q2, v2 = todo.popleft()
        for q, v in succ.get((q2, v2), ()):
            if H[q, v] == np.inf:
                H[q, v] = H[q2, v2] + 1
                todo.append((q, v))
    return H


@pytest.mark.parametrize("name", ["paper", "sequence-hazard", "four-robots"])
def test_tables_equal_a_naive_search(name):
    t = next(t for t in TASKS if t["name"] == name)
    task = _task(t)
    for i in range(len(task.world.agents)):
        H, _ = relaxed_time_to_go(task.world, task.fspa, i)
        reach = list(task.world.agents[i].reach)
        np.testing.assert_array_equal(H[:, reach], _naive_H(task, i)[:, reach])


def test_decomposed_bound_below_the_monolithic_exact_table():
    """sequence-hazard decomposed (2 components) against its monolithic exact table, on
    the states random rollouts reach: the same actions in both games."""
    t = next(t for t in TASKS if t["name"] == "sequence-hazard")
    mono, prod = _task(t, decompose="never"), _task(t, decompose="always")
    assert type(prod.fspa).__name__ == "ProductFspa"
    D = time_to_go(mono.world, mono.fspa, predicates=mono.predicates)
    LB = time_to_go_bound(prod.world, prod.fspa)
    e1 = VecEnv(mono.world, mono.fspa, mono.energy, Rewards.parse("original"), Observation(),
                predicates=mono.predicates)
    e2 = VecEnv(prod.world, prod.fspa, prod.energy, Rewards.parse("original"), Observation(),
                predicates=prod.predicates)
    e1.reset(256)
    e2.reset(256)
    rng = np.random.default_rng(1)
    checked = 0
    for _ in range(40):
        act = (rng.random((256, e1.n)) * e1.dyn.num_actions).astype(np.int64)
        _, _, d1, _ = e1.step(act)
        _, _, d2, _ = e2.step(act)
        np.testing.assert_array_equal(d1, d2)
        live = ~e1.done
        if live.any():
            assert (LB(e2.pos[live], e2.q[live]) <= D(e1.pos[live], e1.q[live])).all()
            checked += int(live.sum())
    assert checked > 1000


@pytest.mark.parametrize("t", TASKS, ids=[t["name"] for t in TASKS])
def test_the_bound_over_the_formulas_components_is_a_bound_too(t):
    """The default bound of a monolithic automaton is computed over its formula's
    components, which the env steps beside it (``tracked``): on the states random
    rollouts reach, it stays below the exact table, and the env's potential is its own."""
    task = _task(t)
    D = time_to_go(task.world, task.fspa, predicates=task.predicates)
    LB = time_to_go_bound(task.world, task.fspa)
    env = VecEnv(task.world, task.fspa, task.energy,
                 Rewards.parse("original+togo", togo="bound", togo_share="team"),
                 Observation(), predicates=task.predicates, togo=LB)
    env.reset(256)
    rng = np.random.default_rng(2)
    for _ in range(task.world.horizon):
        live = ~env.done
        if not live.any():
            break
        codes = env.bound_codes()
        lb = LB(env.pos[live], codes[live])
        assert (lb <= D(env.pos[live], env.q[live])).all()
        np.testing.assert_array_equal(env.togo_phi[live],
                                      np.where(np.isfinite(lb), -lb, env.togo_dead))
        act = (rng.random((256, env.n)) * env.dyn.num_actions).astype(np.int64)
        env.step(act)


def test_auto_picks_exact_on_the_suite_and_the_bound_for_products():
    for t in TASKS:
        task = _task(t)
        assert togo_kind(task.world, task.fspa, "auto") == "exact", t["name"]
    prod = _task(TASKS[2], decompose="always")
    assert togo_kind(prod.world, prod.fspa, "auto") == "bound"


def test_vectorized_look_ups_equal_a_loop_over_components_and_agents():
    """LB and per_agent gather every component, agent and group at once; a plain loop over
    them gives the same numbers (twelve-robots: 9 components, 12 agents)."""
    t = SCALE["twelve-robots"]
    task = _task(t)
    LB = time_to_go_bound(task.world, task.fspa)
    rng = np.random.default_rng(5)
    N, n = 300, len(task.world.agents)
    pos = np.stack([rng.choice(np.array(a.reach), N) for a in task.world.agents], axis=1)
    qs = np.stack([rng.integers(0, c.num_states, N) for c in task.fspa.components], axis=1)
    codes = task.fspa.encode(qs)
    team = np.zeros(N)
    per = np.zeros((N, n))
    dead = np.zeros(N, dtype=bool)
    for c, H in enumerate(LB.tables):
        for i in range(n):
            h = H[i, qs[:, c], pos[:, i]]
            team = np.maximum(team, h)
            dead |= ~np.isfinite(h)
    assert LB.agents is not None
    sizes = [c.num_states for c in task.fspa.components]
    dyn = Dynamics.of(task.world)
    # the groups' tables recomputed for three agents (r1: ordered benches, cold room and
    # hazard; r7: a pair and the hazard; r12: the last pair), the others from the tables
    check = [0, 6, 11]
    got_team, got_per = LB(pos, codes), LB.per_agent(pos, codes)
    A, V = LB.agents, task.world.graph.num_vertices
    for i, groups in enumerate(A.groups):
        for g, members in enumerate(groups):
            Q = int(np.prod([sizes[c] for c in members]))
            if i in check:
                H, own = own_time_to_go(task.world,
                                        [task.fspa.components[c] for c in members], i, dyn)
            else:   # this agent's slice of the flat tables
                lo = int(A.off[i, g])
                H = A.H[lo:lo + Q * V].reshape(Q, V)
                own = A.own[lo:lo + Q * V].reshape(Q, V)
            code = np.zeros(N, dtype=np.int64)
            stride = 1
            for c in members:
                code += qs[:, c] * stride
                stride *= sizes[c]
            team = np.maximum(team, H[code, pos[:, i]])
            per[:, i] = np.maximum(per[:, i], own[code, pos[:, i]])
    per[dead] = np.inf
    np.testing.assert_array_equal(got_team, team)
    np.testing.assert_array_equal(got_per, per)
    # r1 is constrained by the ordered benches, its cold room and the hazard: one group
    assert [[sizes[c] for c in g] for g in LB.agents.groups[0]] == [[158, 2, 2]]


def test_agent_groups_fit_the_cap():
    assert agent_groups([158, 2, 2, 6], [True, True, False, True], cap=4096) == [[0, 1, 3]]
    assert agent_groups([100, 50, 2, 3], [True] * 4, cap=400) == [[0, 2], [1, 3]]
    assert agent_groups([5, 7], [False, False]) == []
    for sizes in ([300, 300, 2], [9] * 6):
        groups = agent_groups(sizes, [True] * len(sizes), cap=1000)
        assert sorted(c for g in groups for c in g) == list(range(len(sizes)))
        assert all(np.prod([sizes[c] for c in g]) <= 1000 for g in groups)


def _naive_own(task, comps, i):
    """Agent i's relaxed game over the product of ``comps`` by plain search, each
    successor set found by enumerating every letter of the cube with ProductFspa's step: a
    state is *done* at v where some run of idle letters (the agent standing at v, serving
    nothing, the others' atoms free) reaches acceptance; ``own`` is the distance to a done
    state, ``H`` to an accepting one (Bellman-Ford over the explicit edges)."""
    from tltlc.automata.product import ProductFspa

    w = task.world
    preds = tuple(dict.fromkeys(p for c in comps for p in c.predicates))
    cols = tuple(tuple(preds.index(p) for p in c.predicates) for c in comps)
    prod = ProductFspa("naive", preds, tuple(comps), cols, tuple(() for _ in comps))
    dyn = Dynamics.of(w)
    care, val = situations(w, prod.predicate_nodes, prod.predicates, i)
    k, V, Q = len(preds), w.graph.num_vertices, prod.num_codes
    final = prod.final_of(np.arange(Q))
    trap = prod.trap_of(np.arange(Q))

    def succ_of(q, v2, s2):
        cr, vl = int(care[v2, s2]), int(val[v2, s2])
        free = [j for j in range(k) if not (cr >> j) & 1]
        xs = [vl | sum(b << j for b, j in zip(bits, free, strict=True))
              for bits in itertools.product((0, 1), repeat=len(free))]
        return set(prod.step_letters(np.full(len(xs), q), np.array(xs)).tolist())

    reach = list(w.agents[i].reach)
    edges = {}   # (q, v) -> successors (q2, v2)
    for v in reach:
        for a in range(int(dyn.num_actions[i])):
            v2, s2 = int(dyn.move[i, v, a]), int(dyn.serve[i, v, a]) + 1
            for q in range(Q):
                if not (final[q] or trap[q]):
                    edges.setdefault((q, v), set()).update(
                        (q2, v2) for q2 in succ_of(q, v2, s2))
    done = np.zeros((Q, V), dtype=bool)
    done[final] = True
    for v in reach:
        if not any(int(dyn.move[i, v, a]) == v and int(dyn.serve[i, v, a]) < 0
                   for a in range(int(dyn.num_actions[i]))):
            continue
        idle = {q: succ_of(q, v, 0) for q in range(Q) if not (final[q] or trap[q])}
        ok = set(np.flatnonzero(final).tolist())
        while True:
            more = {q for q, s in idle.items() if q not in ok and s & ok}
            if not more:
                break
            ok |= more
        done[sorted(ok), v] = True

    def distances(target):
        D = np.where(target, 0.0, np.inf)
        changed = True
        while changed:
            changed = False
            for (q, v), nxt in edges.items():
                if not target[q, v]:
                    best = min(D[q2, v2] for q2, v2 in nxt) + 1
                    if best < D[q, v]:
                        D[q, v], changed = best, True
        return D

    return distances(np.repeat(final[:, None], V, axis=1)), distances(done)


@pytest.mark.parametrize("name", ["paper", "sequence-hazard", "three-shared", "handover"])
def test_own_part_tables_equal_a_naive_search(name):
    """own_time_to_go over an agent's components (sequence-hazard: its two components
    composed) equals a naive search of the product, own <= H everywhere, and (EARLY) some
    agent's own part is done (own 0) while acceptance is still steps away (H > 0)."""
    t = next(t for t in TASKS if t["name"] == name)
    task = _task(t, decompose="always") if name == "sequence-hazard" else _task(t)
    comps = (list(task.fspa.components) if hasattr(task.fspa, "components")
             else [task.fspa])
    assert name != "sequence-hazard" or len(comps) == 2
    some_done_early = False
    dyn = Dynamics.of(task.world)
    for i in range(len(task.world.agents)):
        H, own = own_time_to_go(task.world, comps, i, dyn)
        nH, nown = _naive_own(task, comps, i)
        reach = list(task.world.agents[i].reach)
        np.testing.assert_array_equal(H[:, reach], nH[:, reach])
        np.testing.assert_array_equal(own[:, reach], nown[:, reach])
        assert (own <= H).all()
        fin = np.isfinite(H[:, reach])
        some_done_early |= bool(((own[:, reach] == 0) & fin & (H[:, reach] > 0)).any())
    assert some_done_early == (name in EARLY), name


EARLY = {"handover", "three-shared", "sequence-hazard"}   # some agent finishes first

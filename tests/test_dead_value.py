"""``togo_dead: local`` (docs/rewards.md, "togo"): on every step that enters a dead state
from a live one, the agent's return of that step is DEAD_MARGIN below what idling to the
horizon from the state before would return (summed here step by step, not by the env's
closed form), a dead state that does not end the episode is worse than idling too, and a
dead state entered from a dead one holds its value. ``start`` keeps the one value."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tltlc.game.env import VecEnv
from tltlc.game.rewards import DEAD_MARGIN
from tltlc.task import load_task

ROOT = Path(__file__).resolve().parents[1]
SUITE = json.loads((ROOT / "specs/suite/suite.json").read_text())
TASKS = {t["name"]: t for t in (SUITE["tasks"] if isinstance(SUITE, dict) else SUITE)}
COST = 0.2


def _env(name, dead, share="agent"):
    t = TASKS[name]
    task = load_task(ROOT / t["spec"], ROOT / t["world"])
    return VecEnv.of(task.world, task.fspa, task.energy, "original+togo",
                     predicates=task.predicates, step_cost=COST, togo_mode="bound",
                     togo_share=share, togo_dead=dead)


def _idle_return(phi: float, steps: int, gamma: float) -> float:
    """Idling ``steps`` steps with the potential held at ``phi``: each step pays
    ``gamma phi - phi`` less the step cost, discounted."""
    return sum(gamma ** k * (gamma * phi - phi - COST) for k in range(steps))


@pytest.mark.parametrize("name,share,least", [("sequence-hazard", "agent", 20),
                                              ("handover", "agent", 1),
                                              ("sequence-hazard", "team", 20)])
def test_entering_a_dead_state_returns_less_than_idling(name, share, least):
    env = _env(name, "auto", share)
    assert env.togo_dead_mode == "local"          # auto, with the bound
    g = env.params.gamma
    B = 512
    env.reset(B)
    rng = np.random.default_rng(3)
    entered = held = 0
    for _ in range(env.horizon):
        live = ~env.done
        if not live.any():
            break
        prev, t = env.togo_phi.copy(), env.t.copy()
        prev_dead = (env._togo_potential(env.pos, env.q, getattr(env, "bq", None))
                     == env.togo_dead)
        act = (rng.random((B, env.n)) * env.dyn.num_actions).astype(np.int64)
        _, _, _, info = env.step(act)
        now = env.togo_phi
        togo = info["terms"]["togo"]
        raw = env._togo_potential(env.pos, env.q, getattr(env, "bq", None)) == env.togo_dead
        for b in np.flatnonzero(live):
            if not raw[b].all():
                continue
            for i in range(prev.shape[1] if prev.ndim == 2 else 1):
                p = prev[b, i] if prev.ndim == 2 else prev[b]
                d = now[b, i] if now.ndim == 2 else now[b]
                if (prev_dead[b] if prev_dead.ndim == 1 else prev_dead[b].all()):
                    assert d == p           # held
                    held += 1
                    continue
                entered += 1
                L = env.horizon - int(t[b])
                step = (togo[b, i] if togo.ndim == 2 else togo[b]) - COST
                assert step == pytest.approx(g * d - p - COST)
                # a trap now, against idling from the state before
                assert step <= _idle_return(p, L, g) - DEAD_MARGIN + 1e-9
                # staying in the dead state to the horizon, against idling
                stay = step + sum(g ** k * (g * d - d - COST) for k in range(1, L))
                assert stay <= _idle_return(p, L, g) - DEAD_MARGIN + 1e-9
    assert entered >= least


def test_start_keeps_one_value():
    env = _env("sequence-hazard", "start")
    assert env.togo_dead_mode == "start"
    env.reset(256)
    rng = np.random.default_rng(4)
    seen = 0
    for _ in range(env.horizon):
        act = (rng.random((256, env.n)) * env.dyn.num_actions).astype(np.int64)
        env.step(act)
        raw = env._togo_potential(env.pos, env.q, getattr(env, "bq", None)) == env.togo_dead
        seen += int(raw.sum())
        np.testing.assert_array_equal(env.togo_phi[raw], env.togo_dead)
    assert seen > 0


def test_a_dead_state_entered_from_a_dead_one_holds_its_value():
    """r1 may not leave vertices 2-5, and the task wants it on vertex 0: success is out of
    reach from the start, the automaton never traps, and the potential stays put."""
    from tltlc.task import task_from_text

    world = """format: tltlc.world
version: 1
name: fenced
graph: {grid: {rows: 1, cols: 6}}
requests: {a: {at: [5]}}
agents: {r1: {start: 2, services: [a], reach: [2, 3, 4, 5]}}
horizon: 12
"""
    p = ROOT / "build" / "test-dead-fenced.yaml"
    p.parent.mkdir(exist_ok=True)
    p.write_text(world)
    task = task_from_text("spec F do(a) & F at(r1, 0)", "x.tltl", p)
    env = VecEnv.of(task.world, task.fspa, task.energy, "original+togo",
                    predicates=task.predicates, step_cost=COST, togo_mode="bound")
    assert env.togo_dead_mode == "local"
    env.reset(64)
    rng = np.random.default_rng(5)
    start = env.togo_phi.copy()
    assert (start == env.togo_dead).all()
    while not env.done.all():
        act = (rng.random((64, env.n)) * env.dyn.num_actions).astype(np.int64)
        env.step(act)
        np.testing.assert_array_equal(env.togo_phi, start)
    assert not env.fs.trap[env.q].any()

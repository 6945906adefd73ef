"""The order of outcomes (issue 11, item 3; docs/rewards.md, "The order of outcomes").

For the default recipe's reward (``original+togo``, with ``order`` off: the time-to-go
potential's dead value keeps the order by itself) and, with ``order: true``, every
combination a user can select that adds a step cost or a shaping term of ours, on every
task of specs/suite/: the learner's return (per agent, discounted by its gamma, with its
step cost on every step played) of any episode that enters the trap is below that of
idling to the horizon, which is below that of any success. The returns are computed here,
naively, from the rewards the env hands out, over the planner's optimal plan, the same
plan started late (success at the horizon), idling, and random rollouts (many of which end
in the trap)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tltlc.learn.config import TrainConfig
from tltlc.learn.runs import load_game
from tltlc.product.dynamics import describe_action
from tltlc.product.plan import plan

REPO = Path(__file__).resolve().parent.parent
SUITE = json.loads((REPO / "specs" / "suite" / "suite.json").read_text())
RANDOM = 192


def plan_actions(world, p) -> np.ndarray:
    """The plan as actions ``[T, n]`` (move, stay or serve)."""
    D = world.graph.max_degree if world.actions == "neighbors" else world.graph.num_vertices
    out = np.zeros((p.makespan, len(world.agents)), dtype=np.int64)
    for i, ag in enumerate(p.agents):
        for t in range(p.makespan):
            here, nxt = ag.steps[t], ag.steps[t + 1]
            if nxt.service is not None:
                out[t, i] = D + 1 + world.agents[i].services.index(
                    world.request_index(nxt.service))
            elif nxt.vertex != here.vertex:
                out[t, i] = (world.graph.neighbors[here.vertex].index(nxt.vertex)
                             if world.actions == "neighbors" else nxt.vertex)
            else:
                out[t, i] = D
    return out


def returns(env, actions: np.ndarray, gamma: float, step_cost: float
            ) -> tuple[np.ndarray, np.ndarray]:
    """Per row of ``actions [B, H, n]``: the discounted return of each agent (``[B, n]``,
    step cost on each step played) and the outcome (+1 success, -1 trap, 0 neither)."""
    B, H, n = actions.shape
    env.reset(B)
    G = np.zeros((B, n))
    for t in range(H):
        live = ~env.done
        if not live.any():
            break
        _, r, _, _ = env.step(actions[:, t])
        G += gamma ** t * (r - step_cost * live[:, None])
    q = env.q
    outcome = env.fs.final[q].astype(int) - env.fs.trap[q].astype(int)
    return G, outcome


def rows_for(game, seed: int) -> np.ndarray:
    world = game.world
    H = world.horizon
    stay = [next(a for a in range(int(k)) if describe_action(world, i, a) == "stay")
            for i, k in enumerate(game.num_actions)]
    idle = np.tile(np.array(stay), (H, 1))
    best = plan_actions(world, plan(world, game.fspa))
    on_time = idle.copy()
    on_time[:len(best)] = best
    late = idle.copy()
    late[H - len(best):] = best
    rng = np.random.default_rng(seed)
    rand = np.stack([rng.integers(0, k, size=(RANDOM, H)) for k in game.num_actions], axis=2)
    return np.concatenate([idle[None], on_time[None], late[None], rand])


# (algo, reward): the default recipe, GAPS with it, and the other terms of ours with PPO's
# step cost; the paper's rewards with PPO's step cost (a step cost of ours)
COMBOS = [("ppo", "original+phi"), ("gaps", "original+phi"), ("ppo", "original"),
          ("ppo", "original+rho+J"), ("ppo", "original+Jw"), ("gaps", "original+robustness"),
          ("ppo", "original+J+phi"), ("ppo", "original+togo"), ("ppo", "original+togo+phi"),
          ("gaps", "original+togo+rho")]
# the combinations with togo keep the order without ``order`` too (its dead value,
# docs/rewards.md): checked with order off as well
UNORDERED = [("ppo", "original+togo"), ("ppo", "togo"), ("gaps", "original+togo"),
             ("ppo", "original+togo+J")]


@pytest.mark.parametrize("task", [t["name"] for t in SUITE])
def test_trap_is_worse_than_idling_which_is_worse_than_any_success(task: str) -> None:
    t = next(x for x in SUITE if x["name"] == task)
    seen_trap = False
    default = TrainConfig.of(spec=str(REPO / t["spec"]), world=str(REPO / t["world"]))
    assert (default.algo, default.reward.terms, default.reward.order) == \
        ("ppo", "original+togo", False)
    for algo, reward, order in ([(a, r, True) for a, r in COMBOS]
                                + [(a, r, False) for a, r in UNORDERED]):
        cfg = TrainConfig.of(spec=str(REPO / t["spec"]), world=str(REPO / t["world"]),
                          algo=algo, reward=reward, order=order)
        game = load_game(cfg)
        env = game.env(cfg)
        cost = cfg.algorithm.step_cost(cfg)
        G, outcome = returns(env, rows_for(game, 3), cfg.discount, cost)
        idle = G[0]
        assert outcome[0] == 0 and outcome[1] == 1 and outcome[2] == 1, (algo, reward)
        trap, success = G[outcome == -1], G[outcome == 1]
        seen_trap |= len(trap) > 0
        assert (success > idle).all(), (algo, reward, success.min(axis=0), idle)
        if len(trap):
            assert (trap < idle).all(), (algo, reward, trap.max(axis=0), idle)
    if task in ("sequence-hazard", "detour", "warehouse"):
        assert seen_trap   # the rollouts did reach the trap where the task has hazards


def test_without_the_order_failure_is_the_best_choice_on_a_hazard_task() -> None:
    """The check above can fail: with ``order: false`` (Eq. 1's C; today's default) and
    PPO's step cost, walking into the trap returns more than idling on sequence-hazard
    (issue 11's finding, here measured)."""
    t = next(x for x in SUITE if x["name"] == "sequence-hazard")
    cfg = TrainConfig.of(spec=str(REPO / t["spec"]), world=str(REPO / t["world"]),
                      reward="original+phi")   # the former recipe's reward
    assert cfg.reward.order is False
    game = load_game(cfg)
    G, outcome = returns(game.env(cfg), rows_for(game, 3), cfg.discount, cfg.learner.step_cost)
    trap = G[outcome == -1]
    assert len(trap) and (trap.max(axis=0) > G[0]).all()

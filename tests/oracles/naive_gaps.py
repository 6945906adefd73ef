"""A naive GAPS trainer: one seed, one episode, one step, one agent at a time, in plain Python.

It is the test oracle of ``tltlc.learn.algos.gaps`` (tests/test_learn.py compares tltlc's trained
parameters with it to 1e-10) and the baseline of ``benchmarks/train.py``: GAPS on policy graphs
written the way research code usually is, on ``NaiveEnv`` (tests/oracles/naive_env.py, the
project's plain-Python oracle of the game) and sharing no code with ``tltlc.learn`` or
``tltlc.game``. The rule is docs/learning.md, "GAPS": each agent has a policy graph of ``M``
memory nodes, node 0 first; at step ``t >= 1`` it first draws its node
``n_t ~ softmax(theta_node[n_{t-1}, o_t] / tau)``, then its action
``a_t ~ softmax(theta_action[n_t, o_t] / tau)``, ``o_t`` its own vertex. After each episode,
for every recorded choice,

    theta[row] += alpha / tau * gamma^t * G_t * (onehot(choice) - P(. | row))

with ``G_t`` the discounted reward-to-go of the agent's own reward (minus ``step_cost`` on
every step played; with ``lam`` < 1, ``G_t = r_t - c + gamma * lam * G_{t+1}``). With
``baseline="mean"``, ``G_t - b_t`` replaces ``G_t``, ``b_t`` the
running mean of the seed's earlier ``G_t`` at step ``t`` for that agent (over the episodes
that played step ``t``: the plain mean over the first 20, then
``b += 0.05 * (G - b)``); with ``baseline="observation"`` the same running mean per
agent and (last node, observation), of the mean ``G_t`` of each episode's visits. Seed
``s`` draws from
``np.random.default_rng(s)`` (``rng=`` changes that; the test passes tltlc's per-seed
generators), ``H × 2 × n`` uniforms per episode.

Used as a library (the repository root importable, as under pytest and in the benchmarks)::

    from tests.oracles.naive_gaps import naive_gaps
    params, agent_steps = naive_gaps(world, fspa, energy, energy_world, "original+rho+J",
                                     seeds=2, episodes=100)
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from typing import Any

import numpy as np

from tests.oracles.naive_env import NaiveEnv
from tltlc.automata.energy import Energy
from tltlc.automata.fspa import Fspa
from tltlc.world.model import World


def softmax(x: np.ndarray, tau: float) -> np.ndarray:
    e = np.exp(x / tau - (x / tau).max())
    return e / e.sum()


def sample(p: np.ndarray, u: float) -> int:
    """Inverse CDF: the number of cumulative probabilities <= u (times their total)."""
    c = np.cumsum(p)
    return int(np.searchsorted(c, u * c[-1], side="right"))


def naive_gaps(world: World, fspa: Fspa, energy: Energy,
               energy_world: Mapping[int, float | None] | None, reward: str,
               seeds: int | Iterable[int], episodes: int, memory: int = 10,
               tau: float = 1.0, alpha: float = 0.01, gamma: float = 0.995, *,
               C: float = 1.0, step_cost: float = 0.0, baseline: str = "none",
               lam: float = 1.0,
               rng: Callable[[int], np.random.Generator] | None = None,
               **env_options: Any) -> tuple[list[dict[str, np.ndarray]], int]:
    """Train ``seeds`` (a count, meaning ``0 .. seeds-1``, or a list) one after the other,
    ``episodes`` episodes each. ``env_options`` go to ``NaiveEnv`` (``kappa``, ``phi_g``,
    ``phi_end``, ...: its defaults are not tltlc's training defaults).

    Returns ``(params, agent_steps)``: per seed ``{"theta_action": [n, M, V, A],
    "theta_node": [n, M, V, M]}`` (tltlc's layout; actions an agent does not have are
    ``-inf``), and the number of agent-steps simulated (steps × agents, over all episodes)."""
    env = NaiveEnv(world, fspa, energy, reward, energy_world, gamma=gamma, C=C,
                   **env_options)
    n, V, H, M = env.n, world.graph.num_vertices, world.horizon, memory
    num_actions = [env.base() + 1 + len(a.services) for a in world.agents]
    A = max(num_actions)
    make = rng if rng is not None else np.random.default_rng
    seed_list = range(seeds) if isinstance(seeds, int) else list(seeds)
    out = []
    agent_steps = 0
    for seed in seed_list:
        g = make(seed)
        theta_a = [np.zeros((M, V, num_actions[i])) for i in range(n)]
        theta_n = [np.zeros((M, V, M)) for _ in range(n)]
        mean = [[0.0] * n for _ in range(H)]   # baseline "mean": b_t per agent
        count = [0] * H                          # episodes that played step t
        by_row: list[dict] = [{} for _ in range(n)]   # "observation": (n_{t-1}, o) -> [b, k]
        for _ in range(episodes):
            u = g.random((H, 2, n))
            obs = env.reset()
            node = [0] * n
            trace = []     # (t, agent, table, node, observation, choice, probabilities)
            rewards = []   # [t][agent]
            rows = []      # [t][agent]: (n_{t-1}, o_t)
            t = 0
            while not env.done:
                actions = []
                rows.append([(node[i], obs[i]) for i in range(n)])
                for i in range(n):
                    if t > 0:   # n_t ~ P(. | n_{t-1}, o_t)
                        p = softmax(theta_n[i][node[i], obs[i]], tau)
                        new = sample(p, u[t, 0, i])
                        trace.append((t, i, theta_n[i], node[i], obs[i], new, p))
                        node[i] = new
                    p = softmax(theta_a[i][node[i], obs[i]], tau)   # a_t ~ P(. | n_t, o_t)
                    a = sample(p, u[t, 1, i])
                    trace.append((t, i, theta_a[i], node[i], obs[i], a, p))
                    actions.append(a)
                obs, r, _, _ = env.step(actions)
                rewards.append(r)
                t += 1
            agent_steps += t * n
            G = [[0.0] * n for _ in range(t + 1)]   # reward to go, G[t] = 0
            for k in range(t - 1, -1, -1):
                for i in range(n):
                    G[k][i] = rewards[k][i] - step_cost + gamma * lam * G[k + 1][i]
            adv = [[G[k][i] - (mean[k][i] if baseline == "mean" else
                               by_row[i].get(rows[k][i], [0.0, 0])[0]
                               if baseline == "observation" else 0.0)
                    for i in range(n)] for k in range(t)]
            for i in range(n):   # "observation": each row's mean G this episode, then b
                visits: dict = {}
                for k in range(t):
                    visits.setdefault(rows[k][i], []).append(G[k][i])
                for row, gs in visits.items():
                    b, c = by_row[i].get(row, [0.0, 0])
                    c += 1
                    by_row[i][row] = [b + (sum(gs) / len(gs) - b) / min(c, 20), c]
            for k in range(t):   # the running means, after their use in this episode
                count[k] += 1
                rate = 1.0 / min(count[k], 20)
                for i in range(n):
                    mean[k][i] += rate * (G[k][i] - mean[k][i])
            for k, i, table, nd, o, choice, p in trace:
                grad = -p
                grad[choice] += 1.0
                table[nd, o] += alpha / tau * gamma ** k * adv[k][i] * grad
        ta = np.full((n, M, V, A), -np.inf)
        for i in range(n):
            ta[i, :, :, :num_actions[i]] = theta_a[i]
        out.append({"theta_action": ta, "theta_node": np.stack(theta_n)})
    return out, agent_steps

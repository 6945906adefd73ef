"""Independent memoryless Q-learning (the paper's baseline; Matignon et al. 2012).

Every agent of every seed keeps its own table ``Q[o, a]`` over its own vertex ``o`` and
learns online, ignoring the others (docs/learning.md, "Q-learning"):

    a_t = uniform over the agent's actions          with probability epsilon,
          argmax_a Q[o_t, a], ties broken uniformly   otherwise;
    Q[o_t, a_t] += alpha * (r_t + gamma * max_a Q[o_{t+1}, a] * (1 - end_t) - Q[o_t, a_t]),

``end_t`` = the episode ends with this step (final state, trap or horizon: no bootstrap).
All seeds step together; within one step the updated cells belong to distinct
(seed, agent) tables, so the vectorized update is exactly the sequential one.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class QConfig:
    """Q-learning's settings (TrainConfig's ``q_epsilon``, ``q_alpha``; its discount is
    ``q_gamma``). The defaults here are the only ones (tests/test_defaults.py)."""

    epsilon: float = 0.1  # probability of a uniformly random action
    alpha: float = 0.1    # learning rate


class QLearning:
    name = "qlearning"
    online = True  # the parameters change during the episode
    uniforms_per_step = 2  # explore?, and the random action or the tie among the best
    episodes_per_round = 1
    shared_keys: tuple[str, ...] = ()

    @staticmethod
    def rounds(cfg: Any) -> int:
        """Episodes per seed between two updates, from a TrainConfig."""
        return 1

    @classmethod
    def build(cls, S: int, n: int, V: int, num_actions: np.ndarray, horizon: int, *,
              config: QConfig, gamma: float, **_: object) -> QLearning:
        return cls(S, n, V, num_actions, horizon, epsilon=config.epsilon,
                   alpha=config.alpha, gamma=gamma)

    def __init__(self, S: int, n: int, V: int, num_actions: np.ndarray, horizon: int, *,
                 epsilon: float, alpha: float, gamma: float):
        self.S, self.n, self.V, self.H = S, n, V, int(horizon)
        self.num_actions = np.asarray(num_actions, dtype=np.int64)
        self.A = A = int(self.num_actions.max())
        self.epsilon, self.alpha, self.gamma = float(epsilon), float(alpha), float(gamma)
        self.q = np.zeros((S * n * V, A))
        view = self.q.reshape(S, n, V, A)
        for i, k in enumerate(self.num_actions):
            view[:, i, :, k:] = -np.inf  # actions agent i does not have
        self.base = np.arange(S * n, dtype=np.int64) * V
        self.nA = np.tile(self.num_actions, S).astype(np.float64)   # [S*n]

    def arrays(self) -> dict[str, np.ndarray]:
        return {"q": self.q.reshape(self.S, self.n, self.V, self.A).copy()}

    def checkpoint_arrays(self) -> dict[str, np.ndarray]:
        return self.arrays()

    def load(self, arrays: dict[str, np.ndarray]) -> None:
        q = arrays["q"]
        if q.shape != (self.S, self.n, self.V, self.A):
            raise ValueError(f"Q table shape {q.shape} does not fit "
                             f"{(self.S, self.n, self.V, self.A)}")
        self.q[...] = q.reshape(self.q.shape)

    def update(self, T: int) -> None:
        """Nothing: Q-learning updates online, in :meth:`rollout`."""

    def rollout(self, env, u: np.ndarray) -> int:
        """One episode of every seed with online updates (``u [H, 2, S*n]``: the explore
        and the random-action uniform of each step); returns its step count."""
        S, n, A = self.S, self.n, self.A
        qf = self.q.reshape(-1)
        obs = env.reset(S).reshape(-1)
        rows = self.base + obs
        T = 0
        for t in range(self.H):
            if env.done.all():
                break
            T = t + 1
            live = np.repeat(~env.done, n)
            greedy = _greedy(self.q.take(rows, axis=0), u[t, 1])
            explore = u[t, 0] < self.epsilon
            a = np.where(explore, (u[t, 1] * self.nA).astype(np.int64), greedy)
            obs, r, ended, _ = env.step(a.reshape(S, n), trusted=True)
            nrows = self.base + obs.reshape(-1)
            boot = self.q.take(nrows, axis=0).max(axis=1)
            target = r.reshape(-1) + self.gamma * np.where(np.repeat(ended, n), 0.0, boot)
            cell = rows * A + a
            cur = qf.take(cell)
            qf[cell] = np.where(live, cur + self.alpha * (target - cur), cur)
            rows = nrows
        return T


def _greedy(q: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Per row of ``q [N, A]``, the ``floor(u * ties)``-th of its maximal entries."""
    best = q == q.max(axis=1, keepdims=True)
    rank = np.cumsum(best, axis=1)                       # 1-based rank among the ties
    k = (u * rank[:, -1]).astype(np.int64)               # 0 .. ties - 1
    return (rank <= k[:, None]).sum(axis=1)

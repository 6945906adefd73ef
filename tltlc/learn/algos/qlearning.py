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
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from ...game.rewards import RewardParams
from ...knobs import knob, like
from ...schema import Array
from ..curves import seq_sum
from ..policy_graph import Controllers
from .base import Algorithm, register

if TYPE_CHECKING:
    from ..config import TrainConfig
    from ..learner import Learner
    from ..preflight import Part, Sizes


@dataclass(frozen=True)
class QConfig:
    """Q-learning's settings (train.yaml's ``q_epsilon``, ``q_alpha``, ``q_gamma``). The
    defaults here are the only ones (tests/test_defaults.py)."""

    name: ClassVar[str] = "qlearning"

    epsilon: float = knob(0.1, ge=0, le=1)
    """Q-learning: probability of a uniformly random action (epsilon-greedy exploration)."""
    alpha: float = knob(0.1, gt=0)
    """Q-learning: learning rate."""
    gamma: float = like(RewardParams, "gamma")
    """Q-learning: discount factor; also the gamma of the ``phi`` reward term."""


class QLearning:
    name = "qlearning"
    online = True  # the parameters change during the episode
    uniforms_per_step = 2  # explore?, and the random action or the tie among the best
    episodes_per_round = 1
    shared_keys: tuple[str, ...] = ()

    def attach(self, env) -> None:
        """(No rollout outside a round.)"""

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
        # the last episode's diagnostics per (seed, agent): sums over its steps
        self._ret = np.zeros(S * n)
        self._ent = np.zeros(S * n)
        self._td2 = np.zeros(S * n)
        self._steps = np.zeros(S * n)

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

    def episode_stats(self, env, T: int, entropy: bool = True) -> dict[str, np.ndarray]:
        """The diagnostics of the episode just played (curves.npz), per seed: the shaped
        return (agents' mean), the mean entropy of the epsilon-greedy distributions the
        actions were drawn from, and as the loss the mean squared TD error of its
        updates. The entropy is cheap here (a sum per step): ``entropy`` is ignored."""
        S, n = self.S, self.n

        def per_seed(x: np.ndarray) -> np.ndarray:
            return seq_sum(x.reshape(S, n), 1)

        steps = per_seed(self._steps)
        with np.errstate(invalid="ignore", divide="ignore"):
            ent = np.where(steps > 0, per_seed(self._ent) / steps, np.nan)
            td2 = np.where(steps > 0, per_seed(self._td2) / steps, np.nan)
        return {"shaped_return": (per_seed(self._ret) / n + 0.0).astype(np.float32),
                "entropy": ent.astype(np.float32), "loss": td2.astype(np.float32)}

    def rollout(self, env, u: np.ndarray) -> int:
        """One episode of every seed with online updates (``u [H, 2, S*n]``: the explore
        and the random-action uniform of each step); returns its step count."""
        S, n, A = self.S, self.n, self.A
        qf = self.q.reshape(-1)
        obs = env.reset(S).reshape(-1)
        rows = self.base + obs
        T = 0
        for k in (self._ret, self._ent, self._td2, self._steps):
            k[:] = 0.0
        for t in range(self.H):
            if env.done.all():
                break
            T = t + 1
            live = np.repeat(~env.done, n)
            greedy, ties = _greedy(self.q.take(rows, axis=0), u[t, 1])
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
            # diagnostics only (after the update, from values it computed anyway)
            self._ret += np.where(live, r.reshape(-1), 0.0)
            self._ent += np.where(live, _epsilon_greedy_entropy(ties, self.nA, self.epsilon),
                                  0.0)
            self._td2 += np.where(live, (target - cur) ** 2, 0.0)
            self._steps += live
        return T


def _epsilon_greedy_entropy(ties: np.ndarray, nA: np.ndarray, epsilon: float) -> np.ndarray:
    """The entropy (nats) of epsilon-greedy over ``nA`` actions with ``ties`` best ones
    (the ties share ``1 - epsilon``, every action gets ``epsilon / nA``)."""
    k = ties.astype(np.float64)
    pn = epsilon / nA
    pb = pn + (1.0 - epsilon) / k
    with np.errstate(divide="ignore", invalid="ignore"):
        hn = np.where(pn > 0, -(nA - k) * pn * np.log(pn), 0.0)
    return -k * pb * np.log(pb) + hn


def _greedy(q: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per row of ``q [N, A]``, the ``floor(u * ties)``-th of its maximal entries, and the
    number of ties."""
    best = q == q.max(axis=1, keepdims=True)
    rank = np.cumsum(best, axis=1)                       # 1-based rank among the ties
    k = (u * rank[:, -1]).astype(np.int64)               # 0 .. ties - 1
    return (rank <= k[:, None]).sum(axis=1), rank[:, -1]


class QAlgorithm(Algorithm):
    """Q-learning in the registry (:mod:`tltlc.learn.algos.base`)."""

    name = "qlearning"
    title = "Q-learning"
    Config = QConfig
    prefix = "q_"
    policy_members = {"q": Array("f", "SnVA")}
    shared_keys = QLearning.shared_keys
    recorded_always = True

    def build(self, cfg: TrainConfig, num_actions: np.ndarray, num_observations: int,
              horizon: int, final: np.ndarray, period: int) -> Learner:
        c: QConfig = cfg.learner
        return QLearning(cfg.run.seeds, len(num_actions), num_observations, num_actions,
                         horizon, epsilon=c.epsilon, alpha=c.alpha, gamma=c.gamma)

    def controllers(self, policy: dict[str, np.ndarray]) -> Controllers:
        return Controllers.from_q(policy["q"], policy["num_actions"], float(policy["epsilon"]))

    def memory_parts(self, cfg: TrainConfig, sizes: Sizes) -> list[Part]:
        from ..preflight import FLOAT, Part, traces_part

        z = sizes
        return [Part("the Q tables", 3 * FLOAT * z.S * z.n * z.V * z.A,
                     f"24 bytes x seeds {z.S} x {z.n} agents x {z.V} observations x {z.A} "
                     "actions", "--seeds or the observation", "seeds"),
                traces_part(sizes, "Q-learning's", 1, None,
                            "--seeds, the world's horizon or --memory")]


ALGORITHM = register(QAlgorithm())

"""GAPS: policy-gradient learning of policy graphs (Meuleau et al. 1999; Peshkin et al. 2000).

One episode of every seed runs as one batch; after it, every agent's parameters move along
its own REINFORCE gradient of the discounted return (docs/learning.md, "GAPS"):

    w_t = sum_{k >= t} gamma^k r_k        ( = gamma^t G_t,  G_t = sum_{k >= t} gamma^{k-t} r_k )
    theta_action[n_t, o_t, b]    += alpha / tau * w_t * (1[b = a_t] - P(b | n_t, o_t))
    theta_node[n_{t-1}, o_t, b]  += alpha / tau * w_t * (1[b = n_t] - P(b | n_{t-1}, o_t))
                                                                     (t >= 1; n_0 = 0)

with ``r_t`` the agent's own reward of step ``t`` and ``P`` the probabilities the episode
was sampled with (the parameters change only between episodes). The terms are added in
the order of ``t``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from ...game.rewards import RewardParams
from ...knobs import knob, like
from ...schema import Array
from ..policy_graph import Controllers, EpisodeTraces, PolicyGraphs, boltzmann
from .base import Algorithm, register

if TYPE_CHECKING:
    from ..config import TrainConfig
    from ..learner import Learner
    from ..preflight import Part, Sizes

COMPACT_BELOW = 0.5  # below this share of live columns, compute only the live ones


@dataclass(frozen=True)
class GapsConfig:
    """GAPS's own settings (train.yaml's ``alpha`` and ``gamma``); with the policy graphs'
    (:class:`~tltlc.learn.groups.GraphConfig`). The defaults here are the only ones
    (tests/test_defaults.py)."""

    name: ClassVar[str] = "gaps"

    gamma: float = like(RewardParams, "gamma", flat="gamma", flag="--gamma",
                        help="Discount factor")
    """GAPS and PPO discount factor (the paper: 0.995); also the gamma of the ``phi`` reward
    term."""
    alpha: float = knob(0.01, gt=0, flag="--alpha", help="GAPS learning rate")
    """GAPS learning rate (the paper: 0.01)."""


class Gaps(EpisodeTraces):
    """The GAPS learner of ``S`` seeds × ``n`` agents on one environment.

    ``rollout(env, u)`` runs one episode per seed (``u [H, 2, S*n]``: ``u[t, 0]`` draws the
    node and ``u[t, 1]`` the action at step ``t``) and records the traces; ``update(T)``
    applies the GAPS step."""

    name = "gaps"
    online = False  # the parameters change only in update(), after the episode
    uniforms_per_step = 2
    episodes_per_round = 1
    shared_keys: tuple[str, ...] = ()

    def __init__(self, S: int, n: int, M: int, V: int, num_actions: np.ndarray, horizon: int,
                 *, tau: float, alpha: float, gamma: float):
        self.pg = PolicyGraphs(S, n, M, V, num_actions)
        self.S, self.n, self.M, self.V, self.H = S, n, M, V, int(horizon)
        self.tau, self.alpha, self.gamma = float(tau), float(alpha), float(gamma)
        SN, H = S * n, self.H
        self._init_traces(H, SN, self.pg.A, M)
        self.disc = self.gamma ** np.arange(H, dtype=np.float64)
        self._cols = np.arange(SN)

    def attach(self, env) -> None:
        """(No rollout outside a round.)"""

    # ------------------------------------------------------------------ state

    def arrays(self) -> dict[str, np.ndarray]:
        return {k: v.copy() for k, v in self.pg.shaped().items()}

    def checkpoint_arrays(self) -> dict[str, np.ndarray]:
        out: dict[str, np.ndarray] = {}
        self.pg.pack_into(out)   # only the rows training changed (tltlc/learn/packing.py)
        return out

    def load(self, arrays: dict[str, np.ndarray]) -> None:
        self.pg.unpack_from(arrays)

    def episode_stats(self, env, T: int, entropy: bool = True) -> dict[str, np.ndarray]:
        """The diagnostics of the episode just played (curves.npz): per seed its shaped
        return and (if ``entropy``) mean decision entropy; GAPS has no loss (NaN)."""
        return self._trace_stats(T, env.t, self.n, entropy)

    # ------------------------------------------------------------------ one episode

    def rollout(self, env, u: np.ndarray) -> int:
        """Run one episode of every seed, recording the traces; returns its step count.

        Once fewer than ``COMPACT_BELOW`` of the seeds are still playing, only their columns
        are sampled (the others' trace entries are left as they are: their rewards, hence
        their weights in the update, are zero)."""
        S, n, V, tau = self.S, self.n, self.V, self.tau
        th_a, th_n, base = self.pg.theta_action, self.pg.theta_node, self.pg.base
        obs = env.reset(S).reshape(-1)
        node = np.zeros(S * n, dtype=np.int64)    # n_0 = 0
        act = np.zeros(S * n, dtype=np.int64)
        T = 0
        for t in range(self.H):
            done = env.done
            if done.all():
                break
            playing = S - int(np.count_nonzero(done))
            if playing >= COMPACT_BELOW * S:
                node, act = self._sample_step(t, self.pg, base + obs, node, tau, u[t])
            else:
                cols = np.flatnonzero(np.repeat(~done, n))
                b, nd, o = base[cols], node[cols], obs[cols]
                if t > 0:
                    rn = b + nd * V + o
                    w = np.empty((self.M, len(cols)))
                    nd, self.z_node[t, cols] = boltzmann(th_n, rn, tau, u[t, 0, cols], w)
                    self.p_node[t][:, cols] = w
                    self.rows_n[t, cols] = rn
                    self.node[t, cols] = nd
                    node = node.copy()  # it may be a view of the last step's trace
                    node[cols] = nd
                ra = b + nd * V + o
                w = np.empty((self.pg.A, len(cols)))
                a, self.z_act[t, cols] = boltzmann(th_a, ra, tau, u[t, 1, cols], w)
                self.p_act[t][:, cols] = w
                self.rows_a[t, cols] = ra
                self.act[t, cols] = a
                act = act.copy()
                act[cols] = a
            obs, r, _, _ = env.step(act.reshape(S, n), trusted=True)
            obs = obs.reshape(-1)
            self.rew[t] = r.reshape(-1)
            T = t + 1
        return T

    def update(self, T: int) -> None:
        """The GAPS step for the episode recorded in the traces (``T`` steps).

        Rewards after the end of a seed's episode are zero, so its ``w_t`` is zero there and
        the rows it "visits" after its end are rewritten unchanged. Within one step the rows
        of different (seed, agent) are distinct, so a step's terms are applied at once."""
        if T == 0:
            return
        # w_t = sum_{k>=t} gamma^k r_k, per agent
        w = np.empty((T, self.S * self.n))
        acc = np.zeros(self.S * self.n)
        for t in range(T - 1, -1, -1):
            acc = acc + self.disc[t] * self.rew[t]
            w[t] = acc
        c = self.alpha / self.tau
        th_a, th_n, cols = self.pg.theta_action, self.pg.theta_node, self._cols
        for t in range(T):
            cw = c * w[t]
            live = np.flatnonzero(cw)
            if len(live) == 0:
                continue
            if len(live) < COMPACT_BELOW * len(cw):  # few seeds still running: their columns
                _add(th_a, self.rows_a[t, live], self.p_act[t][:, live], self.z_act[t, live],
                     self.act[t, live], cw[live])
                if t > 0:
                    _add(th_n, self.rows_n[t, live], self.p_node[t][:, live],
                         self.z_node[t, live], self.node[t, live], cw[live])
                continue
            _add(th_a, self.rows_a[t], self.p_act[t], self.z_act[t], self.act[t], cw, cols)
            if t > 0:
                _add(th_n, self.rows_n[t], self.p_node[t], self.z_node[t], self.node[t], cw,
                     cols)


def _add(theta: np.ndarray, rows: np.ndarray, weights: np.ndarray, total: np.ndarray,
         choice: np.ndarray, cw: np.ndarray, cols: np.ndarray | None = None) -> None:
    """theta[rows[j]] += cw[j] * (onehot(choice[j]) - weights[:, j] / total[j]), rows
    distinct."""
    N = len(rows)
    g = np.multiply(weights, -(cw / total), order="C")    # [K, N], C order: ravel is a view
    g.ravel()[choice * N + (cols if cols is not None else np.arange(N))] += cw
    block = theta.take(rows, axis=0)
    block += g.T
    theta[rows] = block


class GapsAlgorithm(Algorithm):
    """GAPS in the registry (:mod:`tltlc.learn.algos.base`)."""

    name = "gaps"
    title = "GAPS"
    Config = GapsConfig
    reads = ("graph",)
    policy_members = {"theta_action": Array("f", "SnMVA"),
                      "theta_node": Array("f", "SnMVM")}
    shared_keys = Gaps.shared_keys
    recorded_always = True

    def build(self, cfg: TrainConfig, num_actions: np.ndarray, num_observations: int,
              horizon: int, final: np.ndarray, period: int) -> Learner:
        c: GapsConfig = cfg.learner
        return Gaps(cfg.run.seeds, len(num_actions), cfg.graph.memory, num_observations,
                    num_actions, horizon, tau=cfg.graph.tau, alpha=c.alpha, gamma=c.gamma)

    def controllers(self, policy: dict[str, np.ndarray]) -> Controllers:
        return Controllers.from_policy_graphs(policy["theta_action"], policy["theta_node"],
                                              float(policy["tau"]))

    def memory_parts(self, cfg: TrainConfig, sizes: Sizes) -> list[Part]:
        from ..preflight import policy_tables_part, traces_part

        return [policy_tables_part(sizes),
                traces_part(sizes, "GAPS's", 1, None, "--seeds, the world's horizon or --memory")]


ALGORITHM = register(GapsAlgorithm())

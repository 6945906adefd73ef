"""GAPS: policy-gradient learning of policy graphs (Meuleau et al. 1999; Peshkin et al. 2000).

One episode of every seed runs as one batch; after it, every agent's parameters move along
its own REINFORCE gradient of the discounted return (docs/learning.md, "GAPS"):

    r'_t = r_t - c                          (every step the agent plays; c = gaps_step_cost)
    G_t  = sum_{k >= t} (gamma lambda)^{k-t} r'_k    (0 after the end; lambda = gaps_lambda)
    w_t  = gamma^t (G_t - b_t)              (b_t = 0, or the seed's running mean of G_t)
    theta_action[n_t, o_t, b]    += alpha / tau * w_t * (1[b = a_t] - P(b | n_t, o_t))
    theta_node[n_{t-1}, o_t, b]  += alpha / tau * w_t * (1[b = n_t] - P(b | n_{t-1}, o_t))
                                                                     (t >= 1; n_0 = 0)

with ``r_t`` the agent's own reward of step ``t`` and ``P`` the probabilities the episode
was sampled with (the parameters change only between episodes). The terms are added in
the order of ``t``. With ``c = 0`` and ``b = 0`` (the ``paper`` preset) this is the paper's
GAPS: ``w_t = sum_{k >= t} gamma^k r_k``. ``gaps_baseline: mean``: ``b_t`` is, per seed,
agent and step ``t``, the mean of ``G_t`` over the seed's earlier episodes that played step
``t`` (the plain mean over the first ``1 / BASELINE_RATE`` of them, then an exponential one
of rate ``BASELINE_RATE``). ``gaps_baseline: observation``: ``b_t`` is the same running
mean kept per row ``(n_{t-1}, o_t)`` instead of per step (over the episodes that visited the
row, of the mean ``G_t`` of their visits). Either depends on no decision of the episode it
is used in (the node and the action of step ``t`` come after ``(n_{t-1}, o_t)``), so the
step's expectation is still ``alpha`` times the gradient.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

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
BASELINES = ("none", "mean", "observation")
BASELINE_RATE = 0.05  # gaps_baseline: mean: the running mean's weight of a new episode
BOUND_LAMBDA = 0.5    # gaps_lambda with the time-to-go bound (as PPO's)
STEP_COST = 1.0       # gaps_step_cost with the togo reward: an optimal step's shaped reward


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
    step_cost: float | None = knob(None, ge=0, flat="gaps_step_cost", before=0.0,
                                   added="0.1.2")
    """GAPS: a cost subtracted from each agent's reward on every step it plays (the paper:
    0). Unset (the default): ``STEP_COST`` with the ``togo`` reward (its dead value keeps
    the trap below idling), 0 without it (a cost would make an early trap pay)."""
    lam: float | None = knob(None, ge=0, le=1, flat="gaps_lambda", before=1.0,
                             added="0.1.2")
    """GAPS: lambda of the reward to go, ``G_t = r'_t + gamma * lambda * G_{t+1}`` (1: the
    paper's Monte-Carlo return, whose step is the gradient; below 1 the ``togo`` term's
    potential is the critic of the later steps). Unset (the default): 0 with the ``togo``
    reward and the exact time-to-go, ``BOUND_LAMBDA`` with the bound, 1 without ``togo``
    (docs/learning.md, "GAPS")."""
    baseline: str = knob("mean", choices=BASELINES, noun="baseline", flat="gaps_baseline",
                         before="none", added="0.1.2")
    """GAPS: the baseline subtracted from each reward to go: ``none`` (the paper's),
    ``mean`` (per seed, agent and step, the running mean of the seed's earlier returns to go
    at that step) or ``observation`` (per seed, agent, last node and observation: the
    running mean of the returns to go from there); docs/learning.md, "GAPS"."""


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
                 *, tau: float, alpha: float, gamma: float, step_cost: float = 0.0,
                 baseline: str = "none", lam: float = 1.0):   # (the paper's GAPS)
        if baseline not in BASELINES:
            raise ValueError(f"unknown baseline {baseline!r}")
        self.pg = PolicyGraphs(S, n, M, V, num_actions)
        self.S, self.n, self.M, self.V, self.H = S, n, M, V, int(horizon)
        self.tau, self.alpha, self.gamma = float(tau), float(alpha), float(gamma)
        self.step_cost, self.baseline, self.lam = float(step_cost), baseline, float(lam)
        SN, H = S * n, self.H
        self._init_traces(H, SN, self.pg.A, M)
        self.disc = self.gamma ** np.arange(H, dtype=np.float64)
        self._cols = np.arange(SN)
        self.lengths = np.zeros(S, dtype=np.int64)   # the last episode's steps, per seed
        # gaps_baseline: mean: per seed, agent and step, the running mean of G_t and how
        # many episodes played that step (state: checkpointed)
        self.base_mean = np.zeros((S, n, H)) if baseline == "mean" else None
        self.base_count = np.zeros((S, H), dtype=np.int64) if baseline == "mean" else None
        # gaps_baseline: observation: per row (seed, agent, n_{t-1}, o_t) the running mean
        # of G_t from there and in how many episodes it was visited (state: checkpointed)
        R = S * n * M * V
        self.obs_mean = np.zeros(R) if baseline == "observation" else None
        self.obs_count = np.zeros(R, dtype=np.int64) if baseline == "observation" else None

    def attach(self, env) -> None:
        """(No rollout outside a round.)"""

    # ------------------------------------------------------------------ state

    def arrays(self) -> dict[str, np.ndarray]:
        return {k: v.copy() for k, v in self.pg.shaped().items()}

    def checkpoint_arrays(self) -> dict[str, np.ndarray]:
        out: dict[str, np.ndarray] = {}
        self.pg.pack_into(out)   # only the rows training changed (tltlc/learn/packing.py)
        if self.base_mean is not None and self.base_count is not None:
            out["baseline_mean"] = self.base_mean.copy()
            out["baseline_count"] = self.base_count.copy()
        if self.obs_mean is not None and self.obs_count is not None:
            sh = (self.S, self.n, self.M, self.V)
            out["baseline_mean"] = self.obs_mean.reshape(sh).copy()
            out["baseline_count"] = self.obs_count.reshape(sh).copy()
        return out

    def load(self, arrays: dict[str, np.ndarray]) -> None:
        self.pg.unpack_from(arrays)
        if self.base_mean is not None and self.base_count is not None:
            self.base_mean[...] = arrays["baseline_mean"]
            self.base_count[...] = arrays["baseline_count"]
        if self.obs_mean is not None and self.obs_count is not None:
            self.obs_mean[...] = arrays["baseline_mean"].reshape(-1)
            self.obs_count[...] = arrays["baseline_count"].reshape(-1)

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
        self.lengths[:] = env.t
        return T

    def update(self, T: int) -> None:
        """The GAPS step for the episode recorded in the traces (``T`` steps).

        Rewards after the end of a seed's episode are zero, so its ``w_t`` is zero there and
        the rows it "visits" after its end are rewritten unchanged. Within one step the rows
        of different (seed, agent) are distinct, so a step's terms are applied at once."""
        if T == 0:
            return
        w = self._weights(T)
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


    def _weights(self, T: int) -> np.ndarray:
        """``w_t`` of the module docstring, ``[T, S*n]`` (and the running means moved on)."""
        SN = self.S * self.n
        if self.step_cost == 0.0 and self.baseline == "none" and self.lam == 1.0:
            # the paper's GAPS: w_t = sum_{k>=t} gamma^k r_k, summed in this order
            w = np.empty((T, SN))
            acc = np.zeros(SN)
            for t in range(T - 1, -1, -1):
                acc = acc + self.disc[t] * self.rew[t]
                w[t] = acc
            return w
        live = np.arange(T)[:, None] < np.repeat(self.lengths, self.n)[None, :]   # [T, SN]
        rew = self.rew[:T] - self.step_cost * live
        G = np.empty((T, SN))
        acc = np.zeros(SN)
        decay = self.gamma * self.lam
        for t in range(T - 1, -1, -1):
            acc = rew[t] + decay * acc
            G[t] = acc
        if self.base_mean is not None and self.base_count is not None:
            mean = self.base_mean.reshape(SN, self.H)[:, :T].T                  # [T, SN]
            count = np.repeat(self.base_count[:, :T], self.n, axis=0).T         # [T, SN]
            A = np.where(live, G - mean, 0.0)
            rate = np.where(live, 1.0 / np.maximum(1, np.minimum(count + 1,
                                                                 round(1 / BASELINE_RATE))),
                            0.0)
            self.base_mean.reshape(SN, self.H)[:, :T] = (mean + rate * (G - mean)).T
            self.base_count[:, :T] += (np.arange(T)[None, :] < self.lengths[:, None])
        elif self.obs_mean is not None and self.obs_count is not None:
            # the row of (n_{t-1}, o_t): t >= 1 the node decision's, t = 0 the action's (n_0 = 0)
            rows = self.rows_n[:T].copy()
            rows[0] = self.rows_a[0]
            A = np.where(live, G - self.obs_mean[rows], 0.0)
            # each visited row's mean return this episode, then its running mean moved on
            seen, at = np.unique(rows[live], return_inverse=True)
            visits = np.bincount(at)
            mean = np.bincount(at, weights=G[live]) / visits
            k = np.minimum(self.obs_count[seen] + 1, round(1 / BASELINE_RATE))
            self.obs_mean[seen] += (mean - self.obs_mean[seen]) / k
            self.obs_count[seen] += 1
        else:
            A = G
        return self.disc[:T, None] * A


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


def _unset_step_cost(togo: bool) -> float:
    """An unset ``gaps_step_cost``: ``STEP_COST`` with the ``togo`` reward, else 0."""
    return STEP_COST if togo else 0.0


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
    clock = False   # its tables have no part shared across the steps: the clock splits them
    # Monte-Carlo returns carry the dead value to every earlier decision: the local one
    togo_dead = "local"
    presets = {
        # the paper's GAPS (Sec. 5): M = 10, alpha = 0.01, gamma = 0.995, temperature 1,
        # C = 1, each agent observing its vertex, the paper's best reward; none of ours
        "paper": {"reward": "original+rho+J", "C": 1.0, "observation": "vertex",
                  "memory": 10, "tau": 1.0, "gamma": 0.995, "alpha": 0.01,
                  "gaps_step_cost": 0.0, "gaps_baseline": "none", "gaps_lambda": 1.0},
    }

    def build(self, cfg: TrainConfig, num_actions: np.ndarray, num_observations: int,
              horizon: int, final: np.ndarray, period: int) -> Learner:
        c: GapsConfig = cfg.learner
        return Gaps(cfg.run.seeds, len(num_actions), cfg.graph.memory, num_observations,
                    num_actions, horizon, tau=cfg.graph.tau, alpha=c.alpha, gamma=c.gamma,
                    step_cost=self.step_cost(cfg), baseline=c.baseline,
                    lam=1.0 if c.lam is None else c.lam)

    def resolved(self, learner: GapsConfig, bound: bool, togo: bool) -> GapsConfig:
        """An unset ``gaps_lambda``: 0 with the exact time-to-go, ``BOUND_LAMBDA`` with the
        bound, 1 (the Monte-Carlo return) without the ``togo`` term; an unset
        ``gaps_step_cost``: ``STEP_COST`` with ``togo``, else 0."""
        changes: dict[str, Any] = {}
        if learner.lam is None:
            changes["lam"] = (BOUND_LAMBDA if bound else 0.0) if togo else 1.0
        if learner.step_cost is None:
            changes["step_cost"] = _unset_step_cost(togo)
        return dataclasses.replace(learner, **changes) if changes else learner

    def step_cost(self, cfg: TrainConfig) -> float:
        c = cfg.learner.step_cost
        if c is None:   # (unresolved: as resolved() would resolve it)
            return _unset_step_cost("togo" in cfg.reward.terms.split("+"))
        return float(c)

    def controllers(self, policy: dict[str, np.ndarray]) -> Controllers:
        return Controllers.from_policy_graphs(policy["theta_action"], policy["theta_node"],
                                              float(policy["tau"]))

    def memory_parts(self, cfg: TrainConfig, sizes: Sizes) -> list[Part]:
        from ..preflight import policy_tables_part, traces_part

        return [policy_tables_part(sizes),
                traces_part(sizes, "GAPS's", 1, None, "--seeds, the world's horizon or --memory")]


ALGORITHM = register(GapsAlgorithm())

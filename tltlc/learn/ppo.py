"""PPO for policy graphs: clipped-surrogate policy gradient over batches of episodes.

The paper's future work, our own learner (docs/learning.md, "PPO"). The policy graphs are
those of GAPS (:mod:`tltlc.learn.policy_graph`: Boltzmann action and node distributions,
node 0 first). Per update, every seed plays ``batch`` episodes with the current graphs
(``B`` copies of its agents side by side in one vectorized environment), then:

1. each agent's reward gets a step cost, ``r_t - c`` on every step it plays;
2. its discounted reward-to-go ``G_t = sum_{k>=t} gamma^{k-t} r_k``;
3. the baseline ``b_t`` of a copy is the mean ``G_t`` of the *other* ``B - 1`` copies of
   the same seed and agent at the same step (leave-one-out; an episode that has ended
   counts with ``G_t = 0``), and the advantage ``A_t = G_t - b_t`` is normalized per seed
   (zero mean, unit standard deviation over the seed's decisions);
4. ``epochs`` passes of Adam (``lr``) ascend, per seed, the mean over its decisions (the
   node choices at ``t >= 1`` and the actions) of

       min(ratio A, clip(ratio, 1 - eps, 1 + eps) A) + beta * H(P(. | row)),
       ratio = P_theta(choice | row) / P_old(choice | row),

   with ``P_old`` the probabilities the batch was sampled with;
5. the temperature ``tau`` and the entropy weight ``beta`` follow geometric and linear
   schedules from their start to their end values over the first ``anneal`` episodes
   (absolute episodes, not a fraction of the run: a run of E episodes is the prefix of a
   run of 2E with the same settings), and stay at their end values after that.

Everything is row-wise or per seed, so seed ``s`` alone equals seed ``s`` in a batch.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..game.rewards import DEFAULT_STEP_COST
from .policy_graph import EpisodeTraces, GraphConfig, PolicyGraphs, run_policy_graphs

ADAM_BETA1, ADAM_BETA2, ADAM_EPS = 0.9, 0.999, 1e-8
LOG_FLOOR = -1e30   # log 0 as a finite number, so that 0 * log 0 = 0
ADVANTAGES = ("auto", "mc", "td")


@dataclass(frozen=True)
class PpoConfig:
    """PPO's own settings (TrainConfig's ``ppo_*`` and ``step_cost``); with
    :class:`GraphConfig` and the discount. The defaults here are the only ones, those of the
    default recipe (docs/learning.md; tests/test_defaults.py)."""

    batch: int = 8              # episodes per seed in one update
    epochs: int = 2             # Adam steps on each batch
    lr: float = 0.02            # Adam step size (the former recipe: 0.01)
    clip: float = 0.2           # clipping range eps of the probability ratio
    entropy: float = 0.05       # entropy bonus weight at the start (linear decay)
    entropy_end: float = 0.01   # ... at the last update
    tau_end: float = 0.3        # temperature at the last update (geometric anneal from tau)
    select_every: int = 25      # greedy selection every this many updates (0: off)
    step_cost: float = DEFAULT_STEP_COST   # cost subtracted from each agent's reward per step
    anneal: int = 10_000        # episodes per seed over which tau and beta anneal
    advantage: str = "auto"     # "mc": leave-one-out Monte-Carlo; "td": lambda-returns;
    #                             "auto": "td" when the reward has the togo potential
    lam: float = 0.0            # lambda of "td" (0: the step's own shaped reward)
    lazy: bool = True           # Adam on the batch's rows only (lazy Adam)


class Ppo(EpisodeTraces):
    """The PPO learner of ``S`` seeds × ``n`` agents (module docstring)."""

    name = "ppo"
    online = False
    uniforms_per_step = 2
    shared_keys = ("tau", "updates_done", "checked")   # state that is not per seed

    @staticmethod
    def rounds(cfg: Any) -> int:
        """Episodes per seed between two updates, from a TrainConfig."""
        return int(cfg.ppo_batch)

    @classmethod
    def build(cls, S: int, n: int, V: int, num_actions: np.ndarray, horizon: int, *,
              graph: GraphConfig, config: PpoConfig, gamma: float, episodes: int,
              final: np.ndarray | None = None, period: int = 0, reward: str = "",
              **_: object) -> Ppo:
        c = config
        advantage = c.advantage
        if advantage == "auto":   # the togo potential's shaped reward is the step's advantage
            advantage = "td" if "togo" in reward.split("+") else "mc"
        return cls(S, n, graph.memory, V, num_actions, horizon, batch=c.batch,
                   updates=max(1, c.anneal // c.batch), tau=graph.tau, tau_end=c.tau_end, lr=c.lr,
                   gamma=gamma, clip=c.clip, epochs=c.epochs, entropy=c.entropy,
                   entropy_end=c.entropy_end, step_cost=c.step_cost,
                   select_every=c.select_every, final=final, advantage=advantage,
                   lam=c.lam, lazy=c.lazy, period=period)

    def __init__(self, S: int, n: int, M: int, V: int, num_actions: np.ndarray, horizon: int,
                 *, batch: int, updates: int, tau: float, tau_end: float, lr: float,
                 gamma: float, clip: float, epochs: int, entropy: float, entropy_end: float,
                 step_cost: float, select_every: int = 0, final: np.ndarray | None = None,
                 advantage: str = "mc", lam: float = 0.0, lazy: bool = False,
                 period: int = 0):
        if advantage not in ADVANTAGES[1:]:
            raise ValueError(f"unknown advantage {advantage!r} (resolve 'auto' first)")
        self.advantage, self.lam, self.lazy = advantage, float(lam), bool(lazy)
        self.pg = PolicyGraphs(S, n, M, V, num_actions, period=period)
        self.S, self.n, self.M, self.V, self.H = S, n, M, V, int(horizon)
        self.B = self.episodes_per_round = int(batch)
        self.updates = max(1, int(updates))
        self.tau0, self.tau1 = float(tau), float(tau_end)
        self.lr, self.gamma, self.clip = float(lr), float(gamma), float(clip)
        self.epochs = int(epochs)
        self.beta0, self.beta1 = float(entropy), float(entropy_end)
        self.step_cost = float(step_cost)
        C = S * self.B * n
        H, A = self.H, self.pg.A
        # columns (seed, copy, agent); their rows: the seed's and agent's block of the tables
        sa = (np.arange(S)[:, None, None] * n + np.arange(n)[None, None, :])
        self.col_base = np.broadcast_to(sa * (M * V), (S, self.B, n)).reshape(-1).copy()
        self.col_seed = np.broadcast_to(np.arange(S)[:, None, None], (S, self.B, n)
                                        ).reshape(-1).copy()
        self._init_traces(H, C, A, M)
        self.count = np.zeros(1, dtype=np.int64)   # updates done (state, for the schedules)
        self.m = {"a": np.zeros_like(self.pg.theta_action), "n": np.zeros_like(self.pg.theta_node)}
        self.v = {"a": np.zeros_like(self.pg.theta_action), "n": np.zeros_like(self.pg.theta_node)}
        if self.pg.theta_shared is not None:
            self.m["b"] = np.zeros_like(self.pg.theta_shared)
            self.v["b"] = np.zeros_like(self.pg.theta_shared)
        self.lengths = np.zeros(S * self.B, dtype=np.int64)
        # greedy selection: the best greedy rollout seen per seed, and its parameters
        self.select_every = int(select_every)
        self.final = final
        self.best_steps = np.full(S, np.inf)
        self.best_a = self.pg.theta_action.copy()
        self.best_n = self.pg.theta_node.copy()
        self.checked = np.full(1, -1, dtype=np.int64)   # the update count last checked
        self._env = None
        self.loss = np.full(S, np.nan)   # per seed: -(clipped surrogate), last epoch

    # ------------------------------------------------------------------ schedules and state

    def _frac(self) -> float:
        """How far the schedules are: updates done / updates in ``anneal`` episodes."""
        return min(1.0, float(self.count[0]) / self.updates)

    @property
    def tau(self) -> float:
        """The temperature of the next batch: ``tau0 * (tau1 / tau0) ** (k / updates)``."""
        return self.tau0 * (self.tau1 / self.tau0) ** self._frac()

    @property
    def beta(self) -> float:
        return self.beta0 + (self.beta1 - self.beta0) * self._frac()

    def attach(self, env) -> None:
        """The environment of the final greedy selection of :meth:`arrays`, for a learner
        restored at its last episode (no rollout to learn it from): the same policy as the
        run that never stopped."""
        self._env = env

    def arrays(self) -> dict[str, np.ndarray]:
        """The policy: per seed, the parameters of the best greedy rollout seen (with
        selection on; the current ones for a seed that never succeeded greedily), and the
        temperature they are meant to be used at."""
        if self.select_every and self._env is not None:
            self.select(self._env)   # the final parameters compete too
        out = {k: v.copy() for k, v in self.pg.shaped().items()}
        sh = (self.S, self.n, self.M, self.V)
        if self.pg.theta_shared is not None:   # deployed: the clocked and the shared part
            out["theta_action"] = self.pg.action_logits().reshape(sh + (-1,))
        if self.select_every:
            found = np.isfinite(self.best_steps)
            out["theta_action"][found] = self.best_a.reshape(sh + (-1,))[found]
            out["theta_node"][found] = self.best_n.reshape(sh + (-1,))[found]
        out["tau"] = np.array(self.tau)
        return out

    def checkpoint_arrays(self) -> dict[str, np.ndarray]:
        out = {k: v.copy() for k, v in self.pg.shaped().items()}
        out["tau"] = np.array(self.tau)
        sh = (self.S, self.n, self.M, self.V)
        out["best_theta_action"] = self.best_a.reshape(sh + (-1,)).copy()
        out["best_theta_node"] = self.best_n.reshape(sh + (-1,)).copy()
        out["best_steps"] = self.best_steps.copy()
        out["checked"] = self.checked.copy()
        sh = (self.S, self.n, self.M, self.V)
        for k in ("a", "n"):
            K = self.m[k].shape[1]
            out["adam_m_" + k] = self.m[k].reshape(sh + (K,)).copy()
            out["adam_v_" + k] = self.v[k].reshape(sh + (K,)).copy()
        if self.pg.theta_shared is not None:
            shb = (self.S, self.n, self.M, self.pg.period, self.pg.A)
            out["theta_shared"] = self.pg.theta_shared.reshape(shb).copy()
            out["adam_m_b"] = self.m["b"].reshape(shb).copy()
            out["adam_v_b"] = self.v["b"].reshape(shb).copy()
        out["updates_done"] = self.count.copy()
        return out

    def load(self, arrays: dict[str, np.ndarray]) -> None:
        self.pg.load(arrays["theta_action"], arrays["theta_node"])
        if "updates_done" in arrays:
            self.count[...] = arrays["updates_done"]
            self.best_a[...] = arrays["best_theta_action"].reshape(self.best_a.shape)
            self.best_n[...] = arrays["best_theta_node"].reshape(self.best_n.shape)
            self.best_steps[...] = arrays["best_steps"]
            self.checked[...] = arrays["checked"]
            for k in ("a", "n"):
                self.m[k][...] = arrays["adam_m_" + k].reshape(self.m[k].shape)
                self.v[k][...] = arrays["adam_v_" + k].reshape(self.v[k].shape)
            if self.pg.theta_shared is not None:
                self.pg.theta_shared[...] = arrays["theta_shared"].reshape(
                    self.pg.theta_shared.shape)
                self.m["b"][...] = arrays["adam_m_b"].reshape(self.m["b"].shape)
                self.v["b"][...] = arrays["adam_v_b"].reshape(self.v["b"].shape)

    def episode_stats(self, env, T: int, entropy: bool = True) -> dict[str, np.ndarray]:
        """The diagnostics of the batch just played (curves.npz): per seed and copy its
        shaped return (before the step cost) and (if ``entropy``) mean decision entropy,
        and per seed the loss of the update made from it: minus the clipped-surrogate
        objective (without the entropy term) at the last epoch, before that epoch's step."""
        out = self._trace_stats(T, self.lengths, self.n, entropy)
        out["loss"] = self.loss.astype(np.float32)
        return out

    # ------------------------------------------------------------------ selection

    def select(self, env) -> None:
        """Roll out every seed's greedy policy (argmax node, argmax action: the deployment
        rollout of ``tltlc evaluate``) and keep, per seed, the parameters of the fastest
        success so far (the latest of equally fast ones)."""
        if self.checked[0] == self.count[0]:
            return
        self.checked[0] = self.count[0]
        S, B, n, V = self.S, self.B, self.n, self.V
        pg = self.pg
        # one greedy episode per seed (a greedy rollout is the same for every copy), the
        # argmax of only the rows it visits (the clocked tables are large)
        q, steps, _ = run_policy_graphs(
            env, self.col_base.reshape(S, B, n)[:, 0], V,
            lambda _t, rows: pg.theta_node.take(rows, axis=0).argmax(axis=1),
            lambda _t, rows: pg.action_rows(rows).argmax(axis=1), trusted=True)
        assert self.final is not None
        got = np.where(self.final[q], steps.astype(np.float64), np.inf)
        better = got <= self.best_steps
        better &= np.isfinite(got)
        if better.any():
            self.best_steps[better] = got[better]
            rows = pg.theta_action.shape[0] // S
            block = np.arange(S * rows, dtype=np.int64).reshape(S, rows)[better].reshape(-1)
            self.best_a.reshape(S, rows, -1)[better] = pg.action_rows(block).reshape(
                -1, rows, pg.A)
            self.best_n.reshape(S, rows, -1)[better] = \
                pg.theta_node.reshape(S, rows, -1)[better]

    # ------------------------------------------------------------------ one batch

    def rollout(self, env, u: np.ndarray) -> int:
        """``batch`` episodes of every seed (``u [H, 2, S*B*n]``, columns (seed, copy,
        agent)); returns the step count of the longest."""
        S, B, n = self.S, self.B, self.n
        self._env = env
        if self.select_every and self.count[0] and self.count[0] % self.select_every == 0:
            self.select(env)
        tau = self.tau
        obs = env.reset(S * B).reshape(-1)
        node = np.zeros(S * B * n, dtype=np.int64)
        self.rew[:] = 0.0
        T = 0
        for t in range(self.H):
            if env.done.all():
                break
            node, act = self._sample_step(t, self.pg, self.col_base + obs, node, tau, u[t])
            obs, r, _, _ = env.step(act.reshape(S * B, n), trusted=True)
            obs = obs.reshape(-1)
            self.rew[t] = r.reshape(-1)
            T = t + 1
        self.lengths[:] = env.t
        return T

    def update(self, T: int) -> None:
        self.loss[:] = np.nan
        if T == 0:
            return
        S, B, n = self.S, self.B, self.n
        C = S * B * n
        length = np.repeat(self.lengths, n)                        # [C]
        live = np.arange(T)[:, None] < length[None, :]             # [T, C]
        rew = self.rew[:T] - self.step_cost * live
        G = np.empty((T, C))
        acc = np.zeros(C)
        disc = self.gamma * (self.lam if self.advantage == "td" else 1.0)
        for t in range(T - 1, -1, -1):
            acc = rew[t] + disc * acc
            G[t] = acc
        if self.advantage == "td":
            # the shaped reward's potential is the critic: r_t + gamma Phi' - Phi is the
            # step's advantage; lambda-returns of it, no baseline (docs/learning.md)
            adv = G * live
        else:
            G4 = G.reshape(T, S, B, n)
            if B > 1:
                base = (G4.sum(axis=2, keepdims=True) - G4) / (B - 1)
            else:
                base = np.zeros_like(G4)
            adv = ((G4 - base).reshape(T, C)) * live
        # per-seed normalization over the seed's live decisions
        seed_of = self.col_seed
        cnt = np.bincount(np.broadcast_to(seed_of, (T, C))[live], minlength=S).astype(float)
        s1 = np.zeros(S)
        np.add.at(s1, seed_of, adv.sum(axis=0))
        mean = s1 / np.maximum(cnt, 1)
        dev = (adv - mean[seed_of]) * live
        s2 = np.zeros(S)
        np.add.at(s2, seed_of, (dev * dev).sum(axis=0))
        std = np.sqrt(s2 / np.maximum(cnt, 1))
        adv = dev / (std[seed_of] + 1e-8)

        tau = self.tau
        beta = self.beta
        idx = np.flatnonzero(live.reshape(-1))                     # live decisions (t, c)
        col = idx % C
        A_live = adv.reshape(-1)[idx]
        w_seed = 1.0 / np.maximum(cnt, 1)[seed_of[col]]            # mean over the seed's
        seed_live = seed_of[col]
        heads = [("a", self.pg.theta_action, self.rows_a[:T].reshape(-1)[idx],
                  self.act[:T].reshape(-1)[idx],
                  _chosen_prob(self.p_act[:T], self.z_act[:T], self.act[:T], idx), A_live,
                  w_seed, seed_live)]
        nlive = idx >= C                                           # node choices: t >= 1
        if nlive.any() and self.M > 1:   # (one node: its gradient is 0, nothing to learn)
            jdx = idx[nlive]
            heads.append(("n", self.pg.theta_node, self.rows_n[:T].reshape(-1)[jdx],
                          self.node[:T].reshape(-1)[jdx],
                          _chosen_prob(self.p_node[:T], self.z_node[:T], self.node[:T], jdx),
                          A_live[nlive], w_seed[nlive], seed_live[nlive]))
        step = int(self.count[0]) * self.epochs
        objective = np.zeros(S)
        sparse: list[dict] = []
        for epoch in range(self.epochs):
            step += 1
            last = epoch == self.epochs - 1
            for h, (key, theta, rows, choice, p_old, A, w, seeds) in enumerate(heads):
                surr = np.empty(len(rows)) if last else None
                if self.lazy:
                    if epoch == 0:
                        sparse.append(_sparse_rows(self.pg, key, rows))
                    sp = sparse[h]
                    grads = _surrogate_gradient(theta, rows, choice, p_old, A, w, tau,
                                                self.clip, beta, surrogate=surr,
                                                out_rows=sp["out"], shared=sp["shared"])
                    assert isinstance(grads, tuple)
                    self._lazy_adam(key, theta, sp["out"][0], grads[0], step)
                    if sp["shared"] is not None:
                        assert self.pg.theta_shared is not None and grads[1] is not None
                        self._lazy_adam("b", self.pg.theta_shared, sp["shared"][2], grads[1],
                                        step)
                else:
                    grad = _surrogate_gradient(theta, rows, choice, p_old, A, w, tau,
                                               self.clip, beta, surrogate=surr)
                    assert isinstance(grad, np.ndarray)
                    self._adam(key, theta, grad, step)
                if surr is not None:   # the seed's sum over decisions, in their order
                    objective += np.bincount(seeds, weights=w * surr, minlength=S)
        self.loss[:] = -objective
        self.count[0] += 1

    def _adam(self, key: str, theta: np.ndarray, grad: np.ndarray, step: int) -> None:
        """One Adam ascent step (bias-corrected) on the whole table."""
        # the -inf entries (actions an agent lacks) get 0 and stay -inf
        theta += _adam_step(self.m[key], self.v[key], grad, step, self.lr)


    def _lazy_adam(self, key: str, theta: np.ndarray, rows: np.ndarray, grad: np.ndarray,
                   step: int) -> None:
        """:meth:`_adam` on the rows ``rows`` only (their gradient ``grad [len(rows), K]``):
        the moments of the other rows stay as they are (lazy Adam); bias correction by the
        global step count."""
        m = self.m[key].take(rows, axis=0)
        v = self.v[key].take(rows, axis=0)
        upd = _adam_step(m, v, grad, step, self.lr)
        self.m[key][rows] = m
        self.v[key][rows] = v
        theta[rows] += upd


def _adam_step(m: np.ndarray, v: np.ndarray, grad: np.ndarray, step: int, lr: float
               ) -> np.ndarray:
    """Adam's moments ``m``, ``v`` moved in place by ``grad``, and the ascent step they
    give (bias-corrected; ``step`` counts the epochs of all updates so far)."""
    m *= ADAM_BETA1
    m += (1 - ADAM_BETA1) * grad
    v *= ADAM_BETA2
    v += (1 - ADAM_BETA2) * grad * grad
    c1 = 1 - ADAM_BETA1 ** step
    c2 = 1 - ADAM_BETA2 ** step
    upd = np.sqrt(v / c2)
    upd += ADAM_EPS
    np.divide(m, upd, out=upd)
    upd *= lr / c1
    return upd


def _sparse_rows(pg: PolicyGraphs, key: str, rows: np.ndarray) -> dict:
    """For lazy Adam: the distinct rows of a head's decisions and each decision's index
    among them (``out``), and, for the action head of clocked tables, the same for the
    rows of ``theta_shared`` (``shared = (table, rows, distinct rows, index)``)."""
    urows, inv = np.unique(rows, return_inverse=True)
    out: dict = {"out": (urows, inv.reshape(-1)), "shared": None}
    if key == "a" and pg.theta_shared is not None:
        rb = pg.shared_rows(rows)
        ub, ib = np.unique(rb, return_inverse=True)
        out["shared"] = (pg.theta_shared, rb, ub, ib.reshape(-1))
    return out


def _chosen_prob(weights: np.ndarray, total: np.ndarray, choice: np.ndarray,
                 idx: np.ndarray) -> np.ndarray:
    """P_old(choice) of the decisions ``idx`` (flat indices into ``[T, C]``)."""
    T, K, C = weights.shape
    t, c = np.divmod(idx, C)
    return weights[t, choice.reshape(-1)[idx], c] / total.reshape(-1)[idx]


def _surrogate_gradient(theta: np.ndarray, rows: np.ndarray, choice: np.ndarray,
                        p_old: np.ndarray, A: np.ndarray, w: np.ndarray, tau: float,
                        clip: float, beta: float, surrogate: np.ndarray | None = None,
                        out_rows: tuple[np.ndarray, np.ndarray] | None = None,
                        shared: tuple | None = None
                        ) -> np.ndarray | tuple[np.ndarray, np.ndarray | None]:
    """The gradient, with respect to ``theta``, of ``sum_j w_j (clipped surrogate_j +
    beta * entropy_j)`` over the decisions ``j`` (rows, choices, old probabilities,
    advantages, weights). The choices lie along the leading axis (``[K, N]``), so that
    every reduction is an elementwise operation over whole rows. ``surrogate [N]``, if
    given, receives each decision's clipped surrogate (a diagnostic; the gradient is the
    same either way).

    With ``out_rows = (distinct rows, index of each decision)`` only those rows' gradient
    is returned, as ``(grad [len(distinct), K], shared_grad)``; ``shared = (table, rows,
    distinct rows, index)`` adds ``table[rows]`` to the logits and returns its gradient as
    ``shared_grad`` (else ``None``)."""
    N = len(rows)
    K = theta.shape[1]
    x = theta.take(rows, axis=0)
    if shared is not None:
        x += shared[0].take(shared[1], axis=0)
    x = np.ascontiguousarray(x.T)                                         # [K, N]
    if tau != 1.0:
        x /= tau
    x -= np.maximum.reduce(x, axis=0)
    p = np.exp(x)
    z = np.add.reduce(p, axis=0)
    p /= z
    flat_choice = choice * N + np.arange(N)
    pc = p.reshape(-1).take(flat_choice)
    ratio = pc / p_old
    active = np.where(A > 0, ratio < 1 + clip, ratio > 1 - clip)
    if surrogate is not None:
        np.minimum(ratio * A, np.clip(ratio, 1 - clip, 1 + clip) * A, out=surrogate)
    coef = w * A * ratio * active                                         # d surr / d log p_c
    g = p * -coef
    g.reshape(-1)[flat_choice] += coef
    if beta:
        logp = x
        logp -= np.log(z)
        np.maximum(logp, LOG_FLOOR, out=logp)
        plogp = p * logp
        H = -np.add.reduce(plogp, axis=0)
        logp += H
        logp *= p
        logp *= beta * w
        g -= logp                                # beta * w * dH/dx = -beta w p (log p + H)
    if tau != 1.0:
        g /= tau
    if out_rows is not None:   # the gradient of the rows ``out_rows[0]`` only
        grad = _row_gradient(g, out_rows[1], len(out_rows[0]))
        gb = None if shared is None else _row_gradient(g, shared[3], len(shared[2]))
        return grad, gb
    grad = np.zeros_like(theta)
    idx = rows[None, :] * K + np.arange(K)[:, None]                      # [K, N]
    np.add.at(grad.reshape(-1), idx.reshape(-1), g.reshape(-1))
    return grad


def _row_gradient(g: np.ndarray, inv: np.ndarray, rows: int) -> np.ndarray:
    """Per-decision gradients ``g [K, N]`` summed into ``rows`` rows by ``inv [N]``, in the
    decisions' order (``np.add.at``; a sorted ``reduceat`` sums in another order, other
    bits)."""
    K = g.shape[0]
    grad = np.zeros((rows, K))
    idx = inv[None, :] * K + np.arange(K)[:, None]
    np.add.at(grad.reshape(-1), idx.reshape(-1), g.reshape(-1))
    return grad

"""Policy graphs (finite-state controllers, Meuleau et al. 1999) for S seeds × n agents.

Agent ``i`` of seed ``s`` has ``M`` memory nodes. At step ``t`` it observes its own vertex
``o_t``; its node is ``n_0 = 0`` and, for ``t >= 1``, ``n_t ~ P(· | n_{t-1}, o_t)``; then it
acts ``a_t ~ P(· | n_t, o_t)``. Both distributions are Boltzmann:

    P(a | n, o)   = softmax(theta_action[s, i, n, o, :] / tau)[a]
    P(n' | n, o') = softmax(theta_node[s, i, n, o', :] / tau)[n']

The parameters are stored as rows: row ``((s * n_agents + i) * M + node) * V + o`` of a
``[R, A]`` (or ``[R, M]``) array, i.e. exactly ``[S, n, M, V, A]`` in C order. Actions that an
agent does not have (agents with fewer actions than the widest) are ``-inf`` for ever.

Training samples with :func:`boltzmann`: the rows of the batch are gathered, and the
softmax and the inverse-CDF draw are computed with the choices along the leading axis
(``[K, N]``), so that every reduction is an elementwise operation over whole rows of the
batch. Every operation is row-wise, so a row's numbers never depend on the other rows of
the batch (this is what makes seed ``s`` alone equal to seed ``s`` among 500 others).
Deployment (:class:`Controllers`) samples from fixed tables of cumulative probabilities
(:class:`CdfTable`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from .curves import decision_entropy, seq_sum
from .packing import pack, unpack


@dataclass(frozen=True)
class GraphConfig:
    """The policy graphs of GAPS and PPO (TrainConfig's ``memory`` and ``tau``). The defaults
    here are the only ones (tests/test_defaults.py)."""

    memory: int = 1    # memory nodes M per agent (the paper: 10; the default recipe: 1,
                       # its observation has a clock)
    tau: float = 1.0   # Boltzmann temperature, softmax(theta / tau) (the paper: 1)

BYTE_SUM = np.uint64(0x0101010101010101)  # x * BYTE_SUM >> 56: the sum of the 8 bytes of x


def boltzmann(theta: np.ndarray, rows: np.ndarray, tau: float, u: np.ndarray,
              weights: np.ndarray, choice: np.ndarray | None = None,
              shared: tuple[np.ndarray, np.ndarray] | None = None
              ) -> tuple[np.ndarray, np.ndarray]:
    """Sample ``softmax(theta[rows] / tau)`` by inverse CDF with uniforms ``u [N]``.

    Writes the unnormalized weights ``exp(theta / tau - max)``, choices along the leading
    axis, into ``weights [K, N]`` and returns ``(choice int64 [N], total [N])`` (into
    ``choice`` if given); the probabilities are ``weights / total``. The choice is the
    number of cumulative sums ``<= u * total``; as ``u < 1``, ``u * total < total``, so it
    is never a choice of probability 0 (the actions an agent does not have are ``-inf``).
    ``shared = (table, rows)`` adds that table's rows to the logits (the clock-free part of
    :class:`PolicyGraphs`)."""
    x = theta.take(rows, axis=0)
    if shared is not None:
        x += shared[0].take(shared[1], axis=0)
    x = np.ascontiguousarray(x.T)                                   # [K, N]
    if tau != 1.0:
        x /= tau
    x -= np.maximum.reduce(x, axis=0)
    np.exp(x, out=weights)
    cum = x  # reuse: cumulative sums
    cum[0] = weights[0]
    for j in range(1, x.shape[0]):
        np.add(cum[j - 1], weights[j], out=cum[j])
    total = cum[-1]
    below = cum <= u * total
    if choice is None:
        choice = np.empty(len(rows), dtype=np.int64)
    np.sum(below, axis=0, out=choice)
    return choice, total


def softmax_cdf(logits: np.ndarray) -> np.ndarray:
    """Row-wise cumulative softmax of ``[N, K]`` logits; the last column is exactly 1.0.

    Only row-wise operations (max, exp, sequential cumulative sum, division by the row's
    total), so each row's result is independent of the rest of the batch."""
    x = logits - logits.max(axis=1, keepdims=True)
    np.exp(x, out=x)
    np.cumsum(x, axis=1, out=x)
    x /= x[:, -1:]
    return x


class CdfTable:
    """Row-wise CDFs (last column exactly 1), padded to a multiple of 8 columns.

    ``sample(rows, u)`` returns, per row, the number of CDF entries ``<= u``: the inverse
    CDF of a uniform ``u`` in [0, 1). The padding columns hold 2.0 (never counted) and the
    comparisons are summed eight at a time as the bytes of one uint64.
    """

    def __init__(self, cdf: np.ndarray):
        R, K = cdf.shape
        self.K, self.W = K, -(-K // 8) * 8
        self.table = np.full((R, self.W), 2.0)
        self.table[:, :K] = cdf

    def sample(self, rows: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Inverse-CDF samples ``int64 [N]`` for ``rows [N]`` and uniforms ``u [N]``."""
        below = self.table.take(rows, axis=0) <= u[:, None]
        words = below.view(np.uint64)
        acc = words[:, 0]
        for j in range(1, words.shape[1]):
            acc = acc + words[:, j]  # bytes of 0..W: no carries
        return ((acc * BYTE_SUM) >> np.uint64(56)).view(np.int64)


class PolicyGraphs:
    """The parameters of ``S × n`` policy graphs, as rows (module docstring)."""

    def __init__(self, S: int, n: int, M: int, V: int, num_actions: np.ndarray,
                 period: int = 0):
        self.S, self.n, self.M, self.V = int(S), int(n), int(M), int(V)
        self.num_actions = np.asarray(num_actions, dtype=np.int64)
        self.A = int(self.num_actions.max())
        R = self.S * self.n * self.M * self.V
        self.R = R
        self.theta_action = np.empty((R, self.A))
        self.theta_action.reshape(self.S, self.n, self.M, self.V, self.A)[...] = \
            self.initial_action_row()   # -inf: the actions agent i does not have
        self.theta_node = np.zeros((R, self.M))
        # row of (seed, agent, node 0, observation 0), as a flat [S * n] array
        self.base = np.arange(self.S * self.n, dtype=np.int64) * (self.M * self.V)
        # observations with a clock (o = ob + period * t): the action logits are
        # theta_action[row] + theta_shared[row without t], so that what holds at every step
        # is learned once (docs/learning.md, "Observations")
        self.period = int(period) if 0 < int(period) < self.V else 0
        self.theta_shared = (np.zeros((self.S * self.n * self.M * self.period, self.A))
                             if self.period else None)

    def shared_rows(self, rows: np.ndarray) -> np.ndarray:
        """The rows of ``theta_shared`` of the rows ``rows`` of ``theta_action``."""
        return (rows // self.V) * self.period + (rows % self.V) % self.period

    def shared_of(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """``boltzmann``'s ``shared`` argument for action rows ``rows``."""
        if self.theta_shared is None:
            return None
        return self.theta_shared, self.shared_rows(rows)

    def action_rows(self, rows: np.ndarray) -> np.ndarray:
        """The deployed action logits (``theta_action`` plus ``theta_shared``) of ``rows``."""
        x = self.theta_action.take(rows, axis=0)
        if self.theta_shared is not None:
            x += self.theta_shared.take(self.shared_rows(rows), axis=0)
        return x

    def action_logits(self) -> np.ndarray:
        """The whole action table as deployed: ``theta_action`` plus ``theta_shared``."""
        if self.theta_shared is None:
            return self.theta_action
        rows = np.arange(self.R, dtype=np.int64)
        return self.theta_action + self.theta_shared.take(self.shared_rows(rows), axis=0)

    # ---------------------------------------------------------------- shapes

    def shaped(self) -> dict[str, np.ndarray]:
        """``theta_action [S, n, M, V, A]`` and ``theta_node [S, n, M, V, M]`` (views)."""
        sh = (self.S, self.n, self.M, self.V)
        return {"theta_action": self.theta_action.reshape(sh + (self.A,)),
                "theta_node": self.theta_node.reshape(sh + (self.M,))}

    def initial_action_row(self) -> np.ndarray:
        """Each agent's ``theta_action`` row before training, ``[1, n, 1, 1, A]``: 0 for
        its actions, ``-inf`` for those it does not have."""
        row = np.zeros((1, self.n, 1, 1, self.A))
        for i, k in enumerate(self.num_actions):
            row[0, i, 0, 0, k:] = -np.inf
        return row

    def pack_into(self, out: dict[str, np.ndarray]) -> None:
        """Both tables into a learner's state, row-packed against their initial rows
        (:mod:`tltlc.learn.packing`): only the rows training has changed."""
        shaped = self.shaped()
        pack(out, "theta_action", shaped["theta_action"], self.initial_action_row())
        pack(out, "theta_node", shaped["theta_node"], 0.0)

    def unpack_from(self, arrays: dict[str, np.ndarray]) -> None:
        """The tables from :meth:`pack_into`'s arrays (or from dense ones)."""
        shaped = self.shaped()
        unpack(arrays, "theta_action", shaped["theta_action"], self.initial_action_row())
        unpack(arrays, "theta_node", shaped["theta_node"], 0.0)


class EpisodeTraces:
    """What a policy-graph learner records of a batch episode, time-major over ``C``
    columns (seed, [copy,] agent): the rows drawn from, the choices, the unnormalized
    probabilities and their totals (``P(. | row) = p[t] / z[t]``), and the rewards."""

    def _init_traces(self, H: int, C: int, A: int, M: int) -> None:
        self.rows_a = np.zeros((H, C), dtype=np.int64)   # row (n_t, o_t) of theta_action
        self.rows_n = np.zeros((H, C), dtype=np.int64)   # row (n_{t-1}, o_t) of theta_node
        self.act = np.zeros((H, C), dtype=np.int64)
        self.node = np.zeros((H, C), dtype=np.int64)
        self.p_act = np.zeros((H, A, C))
        self.z_act = np.ones((H, C))
        self.p_node = np.zeros((H, M, C))
        self.z_node = np.ones((H, C))
        self.rew = np.zeros((H, C))

    def _sample_step(self, t: int, pg: PolicyGraphs, bo: np.ndarray, node: np.ndarray,
                     tau: float, u: np.ndarray, cols: np.ndarray | None = None
                     ) -> tuple[np.ndarray, np.ndarray]:
        """Step ``t`` of every column (or of the columns ``cols`` only, the other entries
        untouched): ``n_t ~ P(. | n_{t-1}, o_t)`` (``t >= 1``), then ``a_t ~ P(. | n_t,
        o_t)``, recorded; ``bo`` = each column's base row + ``o_t``, ``u [2, N]`` (``bo``,
        ``node`` and ``u`` are those of the columns stepped). Returns ``(node, action)``
        (views of the traces when every column is stepped)."""
        V = pg.V
        at = slice(None) if cols is None else cols

        def into(trace: np.ndarray) -> np.ndarray:
            """Where step t's entries are computed: the trace itself, or a buffer that
            :func:`keep` scatters into it."""
            return trace[t] if cols is None else np.empty(trace[t][..., cols].shape,
                                                          trace.dtype)

        def keep(trace: np.ndarray, value: np.ndarray) -> None:
            if cols is not None:
                trace[t][..., cols] = value

        if t > 0 and pg.M == 1:   # one node: what boltzmann would give, without the work
            self.rows_n[t][at] = bo
            self.p_node[t][..., at] = 1.0
            self.z_node[t][at] = 1.0
            self.node[t][at] = 0
        elif t > 0:
            rn = np.add(bo, node * V, out=into(self.rows_n))
            w, choice = into(self.p_node), into(self.node)
            node, self.z_node[t][at] = boltzmann(pg.theta_node, rn, tau, u[0], w, choice)
            keep(self.rows_n, rn)
            keep(self.p_node, w)
            keep(self.node, node)
        ra = np.add(bo, node * V, out=into(self.rows_a))
        w, choice = into(self.p_act), into(self.act)
        act, self.z_act[t][at] = boltzmann(pg.theta_action, ra, tau, u[1], w, choice,
                                           shared=pg.shared_of(ra))
        keep(self.rows_a, ra)
        keep(self.p_act, w)
        keep(self.act, act)
        return node, act

    def _trace_stats(self, T: int, lengths: np.ndarray, n: int, entropy: bool = True
                     ) -> dict[str, np.ndarray]:
        """The diagnostics of the episodes just played (after the update, which does not
        change the traces): one per environment row (``lengths [R]``: its steps; columns
        ``(row, agent)``), in curves.npz's ``shaped_return`` and (if ``entropy``: it costs
        a logarithm per decision) ``entropy`` (docs/learning.md, "Diagnostics"). Column by
        column, sums in order: a row's numbers do not depend on the other rows, or on
        ``T``."""
        R = len(lengths)
        length = np.repeat(np.asarray(lengths, dtype=np.int64), n)            # [C]
        live = np.arange(T)[:, None] < length[None, :]                        # [T, C]
        ret = seq_sum(np.where(live, self.rew[:T], 0.0), 0) + 0.0   # (+0.0: no -0.0)
        out = {"shaped_return": (seq_sum(ret.reshape(R, n), 1) / n).astype(np.float32)}
        if not entropy:
            return out
        ent = seq_sum(np.where(live, decision_entropy(self.p_act[:T], self.z_act[:T]), 0.0),
                      0)
        dec = length.astype(np.float64)
        if self.p_node.shape[1] > 1 and T > 1:   # node choices at t >= 1 (M > 1)
            hn = decision_entropy(self.p_node[1:T], self.z_node[1:T])
            ent = ent + seq_sum(np.where(live[1:], hn, 0.0), 0)
            dec = dec + np.maximum(length - 1, 0)
        decisions = seq_sum(dec.reshape(R, n), 1)
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = np.where(decisions > 0, seq_sum(ent.reshape(R, n), 1) / decisions, np.nan)
        out["entropy"] = mean.astype(np.float32)
        return out


# ------------------------------------------------------------------------- rollouts


Chooser = Callable[[int, np.ndarray], np.ndarray]   # (step t, table rows) -> choices


def run_policy_graphs(env: Any, base: np.ndarray, V: int, node_of: Chooser,
                      action_of: Chooser, *, record: bool = False, trusted: bool = False,
                      on_step: Callable[[Any], None] | None = None
                      ) -> tuple[np.ndarray, np.ndarray, tuple[Any, Any]]:
    """The one rollout of policy graphs in ``env``: one episode per row of ``base [B, n]``
    (each agent's first table row; its row for memory node ``m`` and observation ``o`` is
    ``base + m * V + o``). Node 0 first; at ``t >= 1`` the node is ``node_of(t, rows)``, then
    the action ``action_of(t, rows)``: argmax tables for the greedy deployment rollout
    (``tltlc evaluate``, PPO's selection), CDF samples for stochastic ones.

    Returns ``(q_end [B], steps [B], trajectory)``; with ``record`` the trajectory is
    ``(positions [B, H+1, n], finished [B, H+1, R])`` (rows frozen after their end).
    ``on_step(env)``, if given, is called after the reset and after every step (to read
    ``env.q``, say)."""
    B, n = base.shape
    flat = base.reshape(-1)
    obs = env.reset(B).reshape(-1)
    if on_step is not None:
        on_step(env)
    node = np.zeros(B * n, dtype=np.int64)
    H = env.horizon
    pos = fin = None
    if record:
        pos = np.repeat(env.pos[:, None, :], H + 1, axis=1)
        fin = np.zeros((B, H + 1, len(env.world.requests)), dtype=bool)
    for t in range(H):
        if env.done.all():
            break
        if t > 0:
            node = node_of(t, flat + node * V + obs)
        a = action_of(t, flat + node * V + obs)
        obs = env.step(a.reshape(B, n), trusted=trusted)[0].reshape(-1)
        if on_step is not None:
            on_step(env)
        if record:
            assert pos is not None and fin is not None
            pos[:, t + 1:] = env.pos[:, None, :]
            fin[:, t + 1:] = env.finished[:, None, :]
    return env.q.copy(), env.t.copy(), (pos, fin)


def greedy(table: np.ndarray) -> Chooser:
    """The chooser that reads an argmax table (one choice per row)."""
    return lambda _t, rows: table.take(rows)


# -------------------------------------------------------------------- deployment


class Controllers:
    """Deployable controllers of ``S × n`` agents (policy graphs or memoryless tables):
    probability tables for stochastic execution and argmax tables for greedy execution.

    ``action_probs [S, n, M, V, A]``, ``node_probs [S, n, M, V, M]`` (``M = 1`` for a
    memoryless policy); ``greedy_action [S, n, M, V]``, ``greedy_node [S, n, M, V]``.
    """

    def __init__(self, action_probs: np.ndarray, node_probs: np.ndarray,
                 greedy_action: np.ndarray, greedy_node: np.ndarray):
        self.S, self.n, self.M, self.V, self.A = action_probs.shape
        self.action_cdf = _cdf_of_probs(action_probs.reshape(-1, self.A))
        self.node_cdf = _cdf_of_probs(node_probs.reshape(-1, self.M))
        self.greedy_action = greedy_action.reshape(-1).astype(np.int64)
        self.greedy_node = greedy_node.reshape(-1).astype(np.int64)
        self.base = np.arange(self.S * self.n, dtype=np.int64) * (self.M * self.V)

    @classmethod
    def from_policy_graphs(cls, theta_action: np.ndarray, theta_node: np.ndarray,
                           tau: float) -> Controllers:
        A, M = theta_action.shape[-1], theta_node.shape[-1]
        pa = np.diff(softmax_cdf(theta_action.reshape(-1, A) / tau), axis=1, prepend=0.0)
        pn = np.diff(softmax_cdf(theta_node.reshape(-1, M) / tau), axis=1, prepend=0.0)
        return cls(pa.reshape(theta_action.shape), pn.reshape(theta_node.shape),
                   theta_action.argmax(axis=-1), theta_node.argmax(axis=-1))

    @classmethod
    def from_q(cls, q: np.ndarray, num_actions: np.ndarray, epsilon: float) -> Controllers:
        """Memoryless controllers from Q tables ``[S, n, V, A]``: greedy = argmax Q;
        stochastic = epsilon-greedy over the agent's own actions."""
        S, n, V, A = q.shape
        greedy = q.argmax(axis=-1)                                           # [S, n, V]
        valid = np.arange(A)[None, :] < np.asarray(num_actions)[:, None]     # [n, A]
        p = (epsilon / np.asarray(num_actions, dtype=np.float64))[None, :, None, None] * \
            valid[None, :, None, :]
        p = p + (1.0 - epsilon) * (np.arange(A) == greedy[..., None])
        return cls(p[:, :, None], np.ones((S, n, 1, V, 1)), greedy[:, :, None],
                   np.zeros((S, n, 1, V), dtype=np.int64))


def _cdf_of_probs(p: np.ndarray) -> CdfTable:
    c = np.cumsum(p, axis=1)
    c /= c[:, -1:]
    return CdfTable(c)

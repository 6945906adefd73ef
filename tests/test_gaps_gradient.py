"""The GAPS step against the exact gradient of the expected discounted return (issue 28).

On tasks small enough to list every trajectory (every joint sequence of memory nodes and
actions; the world's transitions are deterministic, the rewards are VecEnv's own), the
expected discounted return of agent ``i``

    J_i(theta) = sum over trajectories  P_theta(traj) * sum_t gamma^t r^i_t

is computed exactly, and its gradient by central finite differences (h = 1e-5). The
expected GAPS step is the same sum over trajectories of the step the learner makes
(``Gaps.rollout`` forced along each trajectory by its uniforms, then ``Gaps.update``),
divided by alpha. docs/learning.md, "GAPS" / "The gradient, checked", says what this shows.
"""

from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass

import numpy as np
import pytest

import tltlc
from tltlc.automata.energy import energy
from tltlc.game.env import VecEnv
from tltlc.learn.algos.gaps import Gaps
from tltlc.world.load import load_world_text

# a path a - b - c; "do(s1) T do(s2)": serve s1 at least once before s2
SPEC = "spec do(s1) T do(s2)\n"

# one agent on b, s1 on b, s2 on c: the fastest success is serve s1, move to c, serve s2
# (3 steps), so episodes end at 3 or at the horizon 4; actions: 2 moves, stay, 2 serves
ONE = """
format: tltlc.world
version: 1
name: one
graph: {vertices: [a, b, c], edges: [[a, b], [b, c]]}
requests: {s1: {at: [b]}, s2: {at: [c]}}
agents:
  r1: {start: b, services: [s1, s2]}
horizon: 4
"""

# two agents on b: r1 serves s1 on b (4 actions), r2 serves s2 on c or s3 on b (5 actions:
# r1's fifth is -inf); the fastest success (r1 serves while r2 moves, then r2 serves)
# takes 2 steps of the horizon 3
TWO = """
format: tltlc.world
version: 1
name: two
graph: {vertices: [a, b, c], edges: [[a, b], [b, c]]}
requests: {s1: {at: [b]}, s2: {at: [c]}, s3: {at: [b]}}
agents:
  r1: {start: b, services: [s1]}
  r2: {start: b, services: [s2, s3]}
horizon: 3
"""

GAMMA = 0.9     # far from 1, so that where gamma^t goes shows
H_FD = 1e-5     # the finite-difference step
RTOL = 1e-6     # max |E[step] / alpha - FD| over max |FD|


@dataclass
class Task:
    """Every trajectory of a task once: ``actions``, ``nodes`` and ``obs`` ``[K, H, n]``
    (``obs[k, t]`` is observed before acting at ``t``; after a trajectory's end all three
    are 0), ``length [K]``, the rewards ``rew [K, H, n]`` (VecEnv's) and
    ``ret [K, n]`` = sum_t gamma^t r^i_t."""

    env: VecEnv
    M: int
    V: int
    num_actions: np.ndarray
    actions: np.ndarray
    nodes: np.ndarray
    obs: np.ndarray
    length: np.ndarray
    rew: np.ndarray
    ret: np.ndarray

    @property
    def n(self) -> int:
        return self.env.n

    @property
    def H(self) -> int:
        return self.env.horizon

    def live(self) -> np.ndarray:
        """``[K, H]``: step ``t`` is played."""
        return np.arange(self.H)[None, :] < self.length[:, None]

    def action_rows(self) -> np.ndarray:
        """``[K, H, n]``: the row ``(i, n_t, o_t)`` of one seed's ``theta_action``."""
        agent = np.arange(self.n)[None, None, :]
        return (agent * self.M + self.nodes) * self.V + self.obs

    def node_rows(self) -> np.ndarray:
        """``[K, H, n]``: the row ``(i, n_{t-1}, o_t)`` of ``theta_node`` (t >= 1; 0 at t = 0)."""
        agent = np.arange(self.n)[None, None, :]
        prev = np.concatenate([np.zeros_like(self.nodes[:, :1]), self.nodes[:, :-1]], axis=1)
        rows = (agent * self.M + prev) * self.V + self.obs
        rows[:, 0] = 0
        return rows


def task(world_text: str, M: int, reward: str) -> Task:
    """List the trajectories: every joint action sequence of length H, stepped in one
    VecEnv; a sequence that ends early is kept once (the one with action 0 after its end);
    then every node sequence (n_0 = 0, n_t for 1 <= t < length, 0 after the end)."""
    world = load_world_text(world_text)
    fspa = tltlc.compile_formula(tltlc.parse_spec(SPEC).formula)
    env = VecEnv.of(world, fspa, energy(fspa), reward, gamma=GAMMA, observation="vertex")
    n, H = env.n, env.horizon
    num_actions = np.array([env.num_actions(i) for i in range(n)])
    joint = np.array(list(itertools.product(*[range(int(k)) for k in num_actions])))
    seq = np.array(list(itertools.product(range(len(joint)), repeat=H)))
    acts = joint[seq]                                                     # [B, H, n]
    B = len(acts)
    obs = np.zeros((B, H, n), dtype=np.int64)
    rew = np.zeros((B, H, n))
    o = env.reset(B)
    for t in range(H):
        obs[:, t] = o
        o, r, _, _ = env.step(acts[:, t])
        rew[:, t] = r
    length = env.t.copy()
    after = np.arange(H)[None, :] >= length[:, None]                      # [B, H]
    keep = ~(after[:, :, None] & (acts != 0)).any(axis=(1, 2))
    acts, obs, rew, length = acts[keep], obs[keep], rew[keep], length[keep]
    assert (rew[np.arange(H)[None, :] >= length[:, None]] == 0).all()   # nothing after the end
    obs[np.arange(H)[None, :] >= length[:, None]] = 0
    ret = (GAMMA ** np.arange(H))[None, :, None] * rew
    ret = ret.sum(axis=1)                                                 # [K_a, n]
    # node sequences: the choices at t = 1 .. H-1 of every agent
    choice = np.array(list(itertools.product(range(M), repeat=(H - 1) * n)), dtype=np.int64)
    nodes = np.zeros((len(choice), H, n), dtype=np.int64)
    nodes[:, 1:] = choice.reshape(-1, H - 1, n)
    ia, inode = np.meshgrid(np.arange(len(acts)), np.arange(len(nodes)), indexing="ij")
    ia, inode = ia.ravel(), inode.ravel()
    nd = nodes[inode]
    ok = ~((np.arange(H)[None, :] >= length[ia][:, None])[:, :, None] & (nd != 0)).any(axis=(1, 2))
    ia, nd = ia[ok], nd[ok]
    return Task(env, M, world.graph.num_vertices, num_actions, acts[ia], nd, obs[ia],
                length[ia], rew[ia], ret[ia])


# ------------------------------------------------------------------ the exact return


def log_softmax(theta: np.ndarray, tau: float) -> np.ndarray:
    x = theta / tau
    m = x.max(axis=1, keepdims=True)
    return x - m - np.log(np.exp(x - m).sum(axis=1, keepdims=True))


def log_prob(tk: Task, theta_a: np.ndarray, theta_n: np.ndarray, tau: float) -> np.ndarray:
    """``[K]``: log P_theta(trajectory) under one seed's tables ``theta_a [n*M*V, A]``,
    ``theta_n [n*M*V, M]``: its action choices and (t >= 1) node choices."""
    live = tk.live()[:, :, None]
    la = log_softmax(theta_a, tau)[tk.action_rows(), tk.actions]           # [K, H, n]
    out = np.where(live, la, 0.0).sum(axis=(1, 2))
    if tk.M > 1:
        ln = log_softmax(theta_n, tau)[tk.node_rows(), tk.nodes]
        live_n = live & (np.arange(tk.H) >= 1)[None, :, None]
        out = out + np.where(live_n, ln, 0.0).sum(axis=(1, 2))
    return out


def expected_return(tk: Task, theta_a: np.ndarray, theta_n: np.ndarray, tau: float
                    ) -> np.ndarray:
    """``J [n]``, exactly: the sum over all trajectories."""
    return np.exp(log_prob(tk, theta_a, theta_n, tau)) @ tk.ret


def finite_differences(tk: Task, theta_a: np.ndarray, theta_n: np.ndarray, tau: float
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Central differences of ``J_i`` with respect to agent ``i``'s own parameters (the rows
    ``i*M*V ..``), in the tables' shapes; 0 where a parameter is -inf (an action the agent
    does not have).

    Moving one entry of row ``r`` changes ``log P(traj)`` by the change of that row's log
    softmax at the trajectory's choices from row ``r``, so ``J(theta +- h e)`` is the exact
    sum over the trajectories with ``P(traj) * exp(delta)``; the difference of the two is
    summed as ``P * ret * (expm1(delta+) - expm1(delta-))``."""
    P = np.exp(log_prob(tk, theta_a, theta_n, tau))
    live = tk.live()[:, :, None] & np.ones(tk.n, dtype=bool)[None, None, :]
    k_of = np.broadcast_to(np.arange(len(P))[:, None, None], live.shape)
    per_agent = tk.M * tk.V
    grads = []
    for table, rows, choice, steps in (
            (theta_a, tk.action_rows(), tk.actions, live),
            (theta_n, tk.node_rows(), tk.nodes, live & (np.arange(tk.H) >= 1)[None, :, None])):
        if table is theta_n and tk.M == 1:   # one node: P = 1 whatever theta_node is
            steps = np.zeros_like(steps)
        order = np.argsort(rows[steps], kind="stable")
        kd, rd, cd = k_of[steps][order], rows[steps][order], choice[steps][order]
        start = np.searchsorted(rd, np.arange(len(table) + 1))
        base = log_softmax(table, tau)
        g = np.zeros_like(table)
        C = table.shape[1]
        for r in range(len(table)):
            i = r // per_agent
            at = slice(start[r], start[r + 1])      # the decisions made from row r
            through, which = np.unique(kd[at], return_inverse=True)   # their trajectories
            counts = np.bincount(which * C + cd[at], minlength=len(through) * C)
            counts = counts.reshape(len(through), C).astype(np.float64)
            have = np.isfinite(table[r])
            before = np.where(have, base[r], 0.0)
            for b in np.flatnonzero(have):
                diff = np.zeros(len(through))
                for sign in (1.0, -1.0):
                    moved = table[r:r + 1].copy()
                    moved[0, b] += sign * H_FD
                    delta = np.where(have, log_softmax(moved, tau)[0] - before, 0.0)
                    diff += sign * np.expm1(counts @ delta)   # the change of P / P
                g[r, b] = (P[through] * tk.ret[through, i]) @ diff / (2 * H_FD)
        grads.append(g)
    return grads[0], grads[1]


# ------------------------------------------------------------------ the learner's step


def probs(theta: np.ndarray, tau: float) -> np.ndarray:
    return np.exp(log_softmax(theta, tau))


def forced_uniforms(tk: Task, theta_a: np.ndarray, theta_n: np.ndarray, tau: float
                    ) -> np.ndarray:
    """``u [H, 2, K*n]`` that make ``Gaps.rollout`` (inverse CDF) draw trajectory ``k`` in
    seed ``k``: the middle of each choice's CDF interval (0.5 after the end)."""
    K, H, n = tk.actions.shape
    u = np.full((H, 2, K * n), 0.5)
    for j, (rows, choice, table) in enumerate(((tk.node_rows(), tk.nodes, theta_n),
                                               (tk.action_rows(), tk.actions, theta_a))):
        p = probs(table, tau)
        cum = np.cumsum(p, axis=1)
        mid = cum[rows, choice] - 0.5 * p[rows, choice]                     # [K, H, n]
        live = tk.live()[:, :, None] & ((np.arange(H) >= 1)[None, :, None] if j == 0 else True)
        u[:, j] = np.where(live, mid, 0.5).transpose(1, 0, 2).reshape(H, K * n)
    return u


def learner_steps(tk: Task, theta_a: np.ndarray, theta_n: np.ndarray, tau: float,
                  alpha: float, step_cost: float = 0.0,
                  baseline: tuple[str, np.ndarray] | None = None
                  ) -> tuple[np.ndarray, np.ndarray]:
    """The learner's step divided by alpha on every trajectory, ``[K, n*M*V, A]`` and
    ``[K, n*M*V, M]``: seed ``k`` of one batch of K seeds, all starting at ``theta``,
    forced along trajectory ``k`` (with ``baseline``: ``("mean", [n, H])`` or
    ``("observation", [n*M*V])``, that ``gaps_baseline`` whose running means are these,
    past their plain-mean episodes, in every seed)."""
    K = len(tk.actions)
    g = Gaps(K, tk.n, tk.M, tk.V, tk.num_actions, tk.H, tau=tau, alpha=alpha, gamma=GAMMA,
             step_cost=step_cost, baseline="none" if baseline is None else baseline[0])
    if baseline is not None and baseline[0] == "mean":
        assert g.base_mean is not None and g.base_count is not None
        g.base_mean[...] = baseline[1][None]
        g.base_count[...] = 100
    elif baseline is not None:
        assert g.obs_mean is not None and g.obs_count is not None
        g.obs_mean[...] = np.tile(baseline[1], K)
        g.obs_count[...] = 100
    assert (np.isneginf(g.pg.theta_action) == np.tile(np.isneginf(theta_a), (K, 1))).all()
    g.pg.theta_action[...] = np.tile(theta_a, (K, 1))
    g.pg.theta_node[...] = np.tile(theta_n, (K, 1))
    T = g.rollout(tk.env, forced_uniforms(tk, theta_a, theta_n, tau))
    assert T == tk.length.max()
    live = np.repeat(tk.live()[:, :T, None], tk.n, axis=2).transpose(1, 0, 2).reshape(T, -1)
    # the rollout played the trajectories it was meant to
    assert (g.act[:T][live] == tk.actions[:, :T].transpose(1, 0, 2).reshape(T, -1)[live]).all()
    assert (g.node[:T][live] == tk.nodes[:, :T].transpose(1, 0, 2).reshape(T, -1)[live]).all()
    g.update(T)
    rows = theta_a.shape[0]
    after = g.pg.theta_action.reshape(K, rows, -1)
    missing = np.isneginf(theta_a)
    assert np.isneginf(after[:, missing]).all()   # an action the agent lacks stays -inf
    step_a = np.where(missing, 0.0, after) - np.where(missing, 0.0, theta_a)[None]
    step_n = g.pg.theta_node.reshape(K, rows, -1) - theta_n[None]
    return step_a / alpha, step_n / alpha


def naive_step(tk: Task, k: int, theta_a: np.ndarray, theta_n: np.ndarray, tau: float
               ) -> tuple[np.ndarray, np.ndarray]:
    """The GAPS step / alpha of trajectory ``k``, written out decision by decision:
    ``w_t = sum_{s >= t} gamma^s r_s`` times ``(onehot - P) / tau`` at the decision's row."""
    pa, pn = probs(theta_a, tau), probs(theta_n, tau)
    da, dn = np.zeros_like(theta_a), np.zeros_like(theta_n)
    T = int(tk.length[k])
    for i in range(tk.n):
        for t in range(T):
            w = sum(GAMMA ** s * float(tk.rew[k, s, i]) for s in range(t, T))
            node, o = int(tk.nodes[k, t, i]), int(tk.obs[k, t, i])
            if t >= 1:
                prev = int(tk.nodes[k, t - 1, i])
                row = (i * tk.M + prev) * tk.V + o
                dn[row] += w * (np.eye(tk.M)[node] - pn[row]) / tau
            row = (i * tk.M + node) * tk.V + o
            grad = -pa[row]
            grad[int(tk.actions[k, t, i])] += 1.0
            grad[np.isneginf(theta_a[row])] = 0.0
            da[row] += w * grad / tau
    return da, dn


def expected_step(tk: Task, P: np.ndarray, theta_a: np.ndarray, theta_n: np.ndarray,
                  tau: float, weight: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``sum_k P_k * sum over decisions of weight[k, t, i] * (onehot - P(.|row)) / tau``,
    vectorized over the trajectories and written independently of the learner (np.add.at
    over the decisions); ``weight [K, H, n]`` is the weight of step ``t``'s decisions."""
    live = tk.live()[:, :, None] & np.ones(tk.n, dtype=bool)[None, None, :]
    out = []
    for rows, choice, table, steps in ((tk.action_rows(), tk.actions, theta_a, live),
                                       (tk.node_rows(), tk.nodes, theta_n,
                                        live & (np.arange(tk.H) >= 1)[None, :, None])):
        p = probs(table, tau)
        coef = (P[:, None, None] * weight / tau)[steps]                        # [D]
        r, c = rows[steps], choice[steps]
        d = np.zeros_like(table)
        np.add.at(d, (r, c), coef)
        np.add.at(d, r, -coef[:, None] * p[r])
        out.append(d)
    return out[0], out[1]


def discounted_to_go(tk: Task, from_zero: bool) -> np.ndarray:
    """``[K, H, n]``: ``w_t = sum_{s >= t} gamma^s r_s`` (``from_zero``: the gradient of
    J) or ``G_t = sum_{s >= t} gamma^(s-t) r_s``."""
    disc = GAMMA ** np.arange(tk.H)[None, :, None]
    w = np.cumsum((disc * tk.rew)[:, ::-1], axis=1)[:, ::-1]
    return w if from_zero else w / disc


def random_tables(tk: Task, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """One seed's tables with Gaussian logits (not the uniform start: every softmax
    non-uniform), -inf where an agent lacks an action."""
    rng = np.random.default_rng(seed)
    rows, A = tk.n * tk.M * tk.V, int(tk.num_actions.max())
    theta_a = rng.normal(0.0, 1.0, (rows, A))
    for i, k in enumerate(tk.num_actions):
        theta_a[i * tk.M * tk.V:(i + 1) * tk.M * tk.V, k:] = -np.inf
    theta_n = rng.normal(0.0, 1.0, (rows, tk.M))
    return theta_a, theta_n


def relative_error(got: tuple[np.ndarray, ...], want: tuple[np.ndarray, ...]) -> float:
    g = np.concatenate([x.ravel() for x in got])
    w = np.concatenate([x.ravel() for x in want])
    return float(np.abs(g - w).max() / np.abs(w).max())


# ------------------------------------------------------------------ the tests


# (world, M, tau, reward): the paper's reward, and original+phi, which pays every step;
# the largest task (two agents, M = 2: 126 736 trajectories) with the paper's reward only
CASES = [pytest.param(world, M, tau, reward, id=f"{name}-M{M}-tau{tau}-{reward}")
         for name, world, M, tau in (("one-agent", ONE, 1, 1.0), ("one-agent", ONE, 2, 0.7),
                                     ("two-agents", TWO, 1, 0.7), ("two-agents", TWO, 2, 1.0))
         for reward in ("original+rho+J", "original+phi")
         if not (world is TWO and M == 2 and reward == "original+phi")]


@pytest.mark.parametrize(("world", "M", "tau", "reward"), CASES)
def test_the_expected_gaps_step_is_the_gradient_of_the_expected_return(world, M, tau, reward):
    tk = task(world, M, reward)
    theta_a, theta_n = random_tables(tk, 28 + M)
    P = np.exp(log_prob(tk, theta_a, theta_n, tau))
    assert abs(P.sum() - 1.0) < 1e-12          # every trajectory, each once
    assert (tk.length < tk.H).any() and (tk.length == tk.H).any()   # some end early
    assert (tk.ret != 0).any(axis=0).all()     # every agent is paid on some trajectory
    fd = finite_differences(tk, theta_a, theta_n, tau)
    # the differences' shortcut against J recomputed over every trajectory, on a few entries
    for table, grad in ((theta_a, fd[0]), (theta_n, fd[1])):
        for r in (0, len(table) // 2, len(table) - 1):
            i, up, down = r // (tk.M * tk.V), table.copy(), table.copy()
            up[r, 0] += H_FD
            down[r, 0] -= H_FD
            both = [(x, theta_n) if table is theta_a else (theta_a, x) for x in (up, down)]
            direct = (expected_return(tk, *both[0], tau)[i]
                      - expected_return(tk, *both[1], tau)[i]) / (2 * H_FD)
            assert abs(direct - grad[r, 0]) < RTOL * np.abs(fd[0]).max()
    alpha = 0.37
    step_a, step_n = learner_steps(tk, theta_a, theta_n, tau, alpha)
    expected = (np.tensordot(P, step_a, axes=1), np.tensordot(P, step_n, axes=1))
    assert np.abs(fd[0]).max() > 1e-3          # a gradient worth comparing
    if M > 1:
        assert np.abs(fd[1]).max() > 1e-3      # the node table's too
    err = relative_error(expected, fd)
    assert err < RTOL, f"E[GAPS step] / alpha vs finite differences: relative error {err:.3g}"
    # a second implementation of the expected step, vectorized over the trajectories
    independent = expected_step(tk, P, theta_a, theta_n, tau, discounted_to_go(tk, True))
    assert relative_error(independent, fd) < RTOL
    # the comparison resolves the step's constants: without 1/tau, or with the return
    # discounted from the decision on (G_t in place of gamma^t G_t), it fails
    if tau != 1.0:
        assert relative_error(tuple(x * tau for x in expected), fd) > 1000 * RTOL
    from_t = expected_step(tk, P, theta_a, theta_n, tau, discounted_to_go(tk, False))
    assert relative_error(from_t, fd) > 1000 * RTOL
    # the learner's step on single trajectories is the formula written out naively
    rng = np.random.default_rng(M)
    paid = np.flatnonzero((tk.ret != 0).any(axis=1))
    picks = np.unique(np.concatenate([rng.choice(paid, 6, replace=False),
                                      rng.choice(len(P), 4, replace=False),
                                      [int(np.argmax(P))]]))
    for k in picks:
        da, dn = naive_step(tk, int(k), theta_a, theta_n, tau)
        np.testing.assert_allclose(step_a[k], da, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(step_n[k], dn, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize(("world", "M", "tau"), [
    pytest.param(ONE, 2, 0.7, id="one-agent-M2"), pytest.param(TWO, 1, 0.7, id="two-agents-M1")])
def test_a_step_cost_and_the_baselines_keep_the_step_the_gradient(world, M, tau):
    """``gaps_step_cost`` and ``gaps_baseline: mean`` or ``observation``: the expected step
    is alpha times the gradient of the expected return of the cost-charged rewards
    ``r_t - c`` (each step played), whatever the running means are (they depend on no
    decision of the episode)."""
    cost = 0.3
    tk0 = task(world, M, "original+rho+J")
    rew = tk0.rew - cost * tk0.live()[:, :, None]
    ret = ((GAMMA ** np.arange(tk0.H))[None, :, None] * rew).sum(axis=1)
    tk = dataclasses.replace(tk0, rew=rew, ret=ret)
    theta_a, theta_n = random_tables(tk, 40 + M)
    P = np.exp(log_prob(tk, theta_a, theta_n, tau))
    fd = finite_differences(tk, theta_a, theta_n, tau)
    rng = np.random.default_rng(M)
    means = rng.normal(0.0, 2.0, (tk.n, tk.H))
    by_row = rng.normal(0.0, 2.0, tk.n * tk.M * tk.V)
    alpha = 0.37
    plain = learner_steps(tk0, theta_a, theta_n, tau, alpha, step_cost=cost)
    based = learner_steps(tk0, theta_a, theta_n, tau, alpha, step_cost=cost,
                          baseline=("mean", means))
    rowed = learner_steps(tk0, theta_a, theta_n, tau, alpha, step_cost=cost,
                          baseline=("observation", by_row))
    for step_a, step_n in (plain, based, rowed):
        expected = (np.tensordot(P, step_a, axes=1), np.tensordot(P, step_n, axes=1))
        err = relative_error(expected, fd)
        assert err < RTOL, f"E[step] / alpha vs finite differences: relative error {err:.3g}"
    # the baseline changes every single step, not their mean; the cost changes the mean
    assert np.abs(np.nan_to_num(plain[0] - based[0])).max() > 1e-2
    assert np.abs(np.nan_to_num(plain[0] - rowed[0])).max() > 1e-2
    fd0 = finite_differences(tk0, theta_a, theta_n, tau)
    assert relative_error(fd0, fd) > 1000 * RTOL

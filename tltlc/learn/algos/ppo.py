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
   (zero mean, unit standard deviation over the seed's decisions); with ``td`` the
   advantage is the lambda-return of the shaped reward instead (no baseline), normalized
   the same way, except with the ``togo`` potential: there it is measured from the shaped
   reward of a step of an optimal plan, ``r_t - gamma`` instead of ``r_t - c`` (each such
   step has ``gamma + D (1 - gamma) >= gamma``), and scaled per seed to a unit root mean
   square, not centred (:func:`normalized`; docs/learning.md, "Sampling collapse");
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

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from ...game.rewards import DEFAULT_STEP_COST, RewardParams
from ...knobs import knob, like
from ...schema import Array
from ..packing import pack, unpack
from ..policy_graph import Controllers, EpisodeTraces, PolicyGraphs, run_policy_graphs
from .base import Algorithm, register

if TYPE_CHECKING:
    from ..config import TrainConfig
    from ..learner import Learner
    from ..preflight import Part, Sizes

ADAM_BETA1, ADAM_BETA2, ADAM_EPS = 0.9, 0.999, 1e-8
LOG_FLOOR = -1e30   # log 0 as a finite number, so that 0 * log 0 = 0
ADVANTAGES = ("auto", "mc", "td")


BOUND_LAMBDA = 0.5   # ppo_lambda with the time-to-go bound (docs/learning.md)

@dataclass(frozen=True)
class PpoConfig:
    """PPO's own settings (train.yaml's ``gamma``, ``ppo_*`` and ``step_cost``); with the
    policy graphs' (:class:`~tltlc.learn.groups.GraphConfig`). The defaults here are the
    only ones, those of the default recipe (docs/learning.md; tests/test_defaults.py)."""

    name: ClassVar[str] = "ppo"

    gamma: float = like(RewardParams, "gamma", flat="gamma", flag="--gamma",
                        help="Discount factor")
    """GAPS and PPO discount factor (the paper: 0.995); also the gamma of the ``phi`` reward
    term."""
    batch: int = knob(8, ge=1)
    """PPO: episodes per seed in one update (the leave-one-out baseline compares them);
    ``episodes`` must be a multiple of it."""
    epochs: int = knob(2, ge=1)
    """PPO: Adam steps on each batch."""
    lr: float = knob(0.02, gt=0, flag="--lr", help="PPO's Adam step size, ppo_lr")
    """PPO: Adam step size."""
    clip: float = knob(0.2, ge=0)
    """PPO: the clipping range eps of the probability ratio."""
    entropy: float = knob(0.05, ge=0)
    """PPO: entropy bonus weight at the start (decays linearly to ``ppo_entropy_end`` over
    ``ppo_anneal`` episodes)."""
    entropy_end: float = knob(0.01, ge=0)
    """PPO: entropy bonus weight once ``ppo_anneal`` episodes are done."""
    tau_end: float = knob(0.3, gt=0)
    """PPO: temperature once ``ppo_anneal`` episodes are done (annealed geometrically from
    ``tau``); the policy file stores the temperature the run ended at."""
    anneal: int = knob(10_000, ge=1)
    """PPO: episodes per seed over which the temperature and the entropy weight anneal
    (absolute, whatever ``episodes`` is: a run of E episodes is the prefix of a longer
    run with the same settings); constant after."""
    select_every: int = knob(25, ge=0)
    """PPO: every this many updates (and after the last), roll out each seed's greedy
    policy, as ``tltlc evaluate`` deploys it, and keep the parameters of its fastest
    success so far; ``policy.npz`` holds those (0: the last parameters)."""
    advantage: str = knob("auto", choices=ADVANTAGES, noun="advantage", before="mc")
    """PPO: the advantage of a decision: ``mc`` (its discounted return minus the mean of
    the batch's other copies of the seed, leave-one-out), ``td`` (lambda-returns of the
    shaped reward, whose potential acts as the critic; docs/learning.md) or ``auto``
    (``td`` when the reward has the ``togo`` potential, else ``mc``)."""
    lam: float | None = knob(None, flat="ppo_lambda", ge=0, le=1, before=0.0)
    """PPO: lambda of ``ppo_advantage: td`` (0: each step's own shaped reward). Unset
    (the default): 0 with the exact time-to-go (and without ``togo``), ``BOUND_LAMBDA``
    with the time-to-go bound, whose potential is a looser critic (docs/learning.md,
    "Beyond the planner"); config.json records the value used."""
    lazy: bool = knob(True, before=False)
    """PPO: Adam updates only the table rows the batch visited (lazy Adam), for large
    observation tables."""
    step_cost: float = knob(DEFAULT_STEP_COST, flat="step_cost", ge=0, flag="--step-cost",
                            help="PPO's cost per agent and step played")
    """PPO: a cost subtracted from each agent's reward on every step it plays (a time
    preference on top of the discount)."""


class Ppo(EpisodeTraces):
    """The PPO learner of ``S`` seeds × ``n`` agents (module docstring)."""

    name = "ppo"
    online = False
    uniforms_per_step = 2
    shared_keys: tuple[str, ...] = ("tau", "updates_done", "checked")   # state that is not per seed

    def __init__(self, S: int, n: int, M: int, V: int, num_actions: np.ndarray, horizon: int,
                 *, batch: int, updates: int, tau: float, tau_end: float, lr: float,
                 gamma: float, clip: float, epochs: int, entropy: float, entropy_end: float,
                 step_cost: float, select_every: int = 0, final: np.ndarray | None = None,
                 advantage: str = "mc", lam: float = 0.0, lazy: bool = False,
                 period: int = 0, optimal_step: float | None = None):
        if advantage not in ADVANTAGES[1:]:
            raise ValueError(f"unknown advantage {advantage!r} (resolve 'auto' first)")
        self.advantage, self.lam, self.lazy = advantage, float(lam), bool(lazy)
        # td with the togo potential: the least shaped reward of a step of an optimal plan
        # (gamma), which td advantages are measured from (module docstring, step 3)
        self.optimal_step = None if optimal_step is None or advantage != "td" \
            else float(optimal_step)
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
        # greedy selection: the best greedy rollout seen per seed, and its parameters (the
        # clocked action table and, with a clock, the shared one: deployed as their sum)
        self.select_every = int(select_every)
        self.final = final
        self.best_steps = np.full(S, np.inf)
        self.best_a = self.pg.theta_action.copy()
        self.best_n = self.pg.theta_node.copy()
        self.best_b = None if self.pg.theta_shared is None else self.pg.theta_shared.copy()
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
            out["theta_action"][found] = self._best_action_logits(found)
            out["theta_node"][found] = self.best_n.reshape(sh + (-1,))[found]
        out["tau"] = np.array(self.tau)
        return out

    def _best_action_logits(self, found: np.ndarray) -> np.ndarray:
        """The deployed action logits of the best parameters of the seeds ``found``
        (``[count, n, M, V, A]``): the best clocked table plus, with a clock, the best
        shared one (the same sum as :meth:`PolicyGraphs.action_rows`)."""
        pg, S = self.pg, self.S
        rows = pg.theta_action.shape[0] // S
        block = np.arange(S * rows, dtype=np.int64).reshape(S, rows)[found].reshape(-1)
        x = self.best_a.take(block, axis=0)
        if self.best_b is not None:
            x += self.best_b.take(pg.shared_rows(block), axis=0)
        return x.reshape((-1, self.n, self.M, self.V, pg.A))

    def _tables(self) -> list[tuple[str, np.ndarray, Any]]:
        """The per-row tables of the state besides the parameters, shaped ``[S, n, M, ...,
        K]``, with the reference each is packed against: Adam's moments against 0, the
        best parameters against the current ones (after the parameters: :meth:`load`
        restores in this order)."""
        pg = self.pg
        sh = (self.S, self.n, self.M, self.V)
        th = pg.shaped()
        out: list[tuple[str, np.ndarray, Any]] = [
            ("best_theta_action", self.best_a.reshape(sh + (-1,)), th["theta_action"]),
            ("best_theta_node", self.best_n.reshape(sh + (-1,)), th["theta_node"])]
        for k in ("a", "n"):
            K = self.m[k].shape[1]
            out += [("adam_m_" + k, self.m[k].reshape(sh + (K,)), 0.0),
                    ("adam_v_" + k, self.v[k].reshape(sh + (K,)), 0.0)]
        if pg.theta_shared is not None:
            assert self.best_b is not None
            shb = (self.S, self.n, self.M, pg.period, pg.A)
            shared = pg.theta_shared.reshape(shb)
            out += [("best_theta_shared", self.best_b.reshape(shb), shared),
                    ("adam_m_b", self.m["b"].reshape(shb), 0.0),
                    ("adam_v_b", self.v["b"].reshape(shb), 0.0)]
        return out

    def checkpoint_arrays(self) -> dict[str, np.ndarray]:
        """The whole state, its tables row-packed (:mod:`tltlc.learn.packing`): with a
        clock in the observation most rows are never visited, and the best parameters
        differ from the current ones in the rows trained since the last selection."""
        out: dict[str, np.ndarray] = {}
        self.pg.pack_into(out)
        if self.pg.theta_shared is not None:   # small (no clock): dense
            shb = (self.S, self.n, self.M, self.pg.period, self.pg.A)
            out["theta_shared"] = self.pg.theta_shared.reshape(shb).copy()
        for name, table, reference in self._tables():
            pack(out, name, table, reference)
        out["tau"] = np.array(self.tau)
        out["best_steps"] = self.best_steps.copy()
        out["checked"] = self.checked.copy()
        out["updates_done"] = self.count.copy()
        return out

    def load(self, arrays: dict[str, np.ndarray]) -> None:
        self.pg.unpack_from(arrays)
        if "updates_done" not in arrays:
            return
        if self.pg.theta_shared is not None:
            unpack(arrays, "theta_shared", self.pg.theta_shared.reshape(
                self.S, self.n, self.M, self.pg.period, self.pg.A), 0.0)
        self.count[...] = arrays["updates_done"]
        self.best_steps[...] = arrays["best_steps"]
        self.checked[...] = arrays["checked"]
        old_best = self.best_b is not None and "best_theta_action" in arrays
        for name, table, reference in self._tables():
            if old_best and name == "best_theta_shared":
                # a checkpoint written before packing kept the best parameters' deployed
                # sum in best_theta_action: the best shared part is then 0 (x + 0.0 = x)
                table[...] = 0.0
                continue
            unpack(arrays, name, table, reference)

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
            self.best_a.reshape(S, rows, -1)[better] = \
                pg.theta_action.reshape(S, rows, -1)[better]
            self.best_n.reshape(S, rows, -1)[better] = \
                pg.theta_node.reshape(S, rows, -1)[better]
            if self.best_b is not None:
                assert pg.theta_shared is not None
                self.best_b.reshape(S, -1, pg.A)[better] = \
                    pg.theta_shared.reshape(S, -1, pg.A)[better]

    # ------------------------------------------------------------------ one batch

    def rollout(self, env, u: np.ndarray) -> int:
        """``batch`` episodes of every seed (``u [H, 2, S*B*n]``, columns (seed, copy,
        agent)); returns the step count of the longest.

        Once a quarter of the episodes still stepped have ended, the environment is
        narrowed to the others (:meth:`VecEnv.narrow`) and only their columns are sampled:
        the ended ones' trace entries are left as they are (the update and the diagnostics
        read a column only up to its episode's length, and its rewards after that are 0)."""
        S, B, n = self.S, self.B, self.n
        self._env = env
        if self.select_every and self.count[0] and self.count[0] % self.select_every == 0:
            self.select(env)
        tau = self.tau
        obs = env.reset(S * B).reshape(-1)
        node = np.zeros(S * B * n, dtype=np.int64)
        self.rew[:] = 0.0
        base = self.col_base
        cols: np.ndarray | None = None          # the columns still stepped (None: all)
        rows = np.arange(S * B)                 # their episodes
        T = 0
        for t in range(self.H):
            done = env.done
            ended = int(np.count_nonzero(done))
            if ended == len(done):
                break
            if ended and 4 * ended >= len(done) and hasattr(env, "narrow"):
                keep = ~done
                env.narrow(keep)
                rows = rows[keep]
                cols = (rows[:, None] * n + np.arange(n)).reshape(-1)
                base = self.col_base[cols]
                obs = obs.reshape(-1, n)[keep].reshape(-1)
                node = node.reshape(-1, n)[keep].reshape(-1)
            node, act = self._sample_step(t, self.pg, base + obs, node, tau,
                                          u[t] if cols is None else u[t][:, cols], cols)
            obs, r, _, _ = env.step(act.reshape(-1, n), trusted=True)
            obs = obs.reshape(-1)
            if cols is None:
                self.rew[t] = r.reshape(-1)
            else:
                self.rew[t, cols] = r.reshape(-1)
            T = t + 1
        if cols is not None:
            env.widen()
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
        measured = self.optimal_step is not None   # td with togo: from an optimal step
        offset = self.step_cost if self.optimal_step is None else self.optimal_step
        rew = self.rew[:T] - offset * live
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
        # per-seed normalization over the seed's live decisions: centred, except for td
        # advantages measured from an optimal step, whose signs are right as they are
        # (centring them pushes down the optimal steps of a batch that succeeds:
        # docs/learning.md, "Sampling collapse")
        seed_of = self.col_seed
        adv, cnt = normalized(adv, live, seed_of, S, center=not measured)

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
        # the tables each head's gradient and Adam step work on: with lazy Adam, the
        # distinct rows of the batch's decisions (parameters and moments gathered once,
        # updated for every epoch, written back once: the same numbers as updating the
        # full tables in place, with a fraction of their memory traffic)
        work = [self._working_set(key, theta, rows) for key, theta, rows, *_ in heads]
        for epoch in range(self.epochs):
            step += 1
            last = epoch == self.epochs - 1
            for (_, _, _, choice, p_old, A, w, seeds), ws in zip(heads, work, strict=True):
                surr = np.empty(len(choice)) if last else None
                grad, grad_b = _surrogate_gradient(ws.theta, ws.rows, choice, p_old, A, w, tau,
                                                   self.clip, beta, surrogate=surr,
                                                   shared=ws.shared)
                ws.theta += _adam_step(ws.m, ws.v, grad, step, self.lr)
                if ws.shared is not None:
                    assert grad_b is not None and ws.m_b is not None and ws.v_b is not None
                    ws.shared[0][...] += _adam_step(ws.m_b, ws.v_b, grad_b, step, self.lr)
                if surr is not None:   # the seed's sum over decisions, in their order
                    objective += np.bincount(seeds, weights=w * surr, minlength=S)
        for ws in work:
            ws.write_back()
        self.loss[:] = -objective
        self.count[0] += 1

    def _working_set(self, key: str, theta: np.ndarray, rows: np.ndarray) -> _WorkingSet:
        """What head ``key``'s epochs update: the whole tables (dense Adam) or, with lazy
        Adam, copies of the rows ``rows`` touches (and, for clocked action tables, of the
        shared rows), with each decision's index into them."""
        shared = self.pg.theta_shared if key == "a" else None
        if not self.lazy:
            return _WorkingSet(theta, self.m[key], self.v[key], rows,
                               None if shared is None else (shared, self.pg.shared_rows(rows)),
                               self.m.get("b"), self.v.get("b"), None)
        urows, inv = np.unique(rows, return_inverse=True)
        inv = inv.reshape(-1)
        sh = mb = vb = None
        ub = None
        if shared is not None:   # the shared rows of the distinct rows: the same result
            # as np.unique over every decision's shared row, from fewer of them
            ub, ib = np.unique(self.pg.shared_rows(urows), return_inverse=True)
            ib = ib.reshape(-1)[inv]
            sh = (shared.take(ub, axis=0), ib)
            mb, vb = self.m["b"].take(ub, axis=0), self.v["b"].take(ub, axis=0)
        out: list[tuple[np.ndarray, ...]] = [(theta, self.m[key], self.v[key], urows)]
        if shared is not None:
            assert ub is not None
            out.append((shared, self.m["b"], self.v["b"], ub))
        return _WorkingSet(theta.take(urows, axis=0), self.m[key].take(urows, axis=0),
                           self.v[key].take(urows, axis=0), inv, sh, mb, vb, out)


def normalized(adv: np.ndarray, live: np.ndarray, seed_of: np.ndarray, S: int, *,
               center: bool) -> tuple[np.ndarray, np.ndarray]:
    """The advantages ``adv [T, C]`` (0 where not ``live``) normalized per seed over its
    live decisions (``seed_of [C]``: each column's seed), and each seed's number of them.

    ``center``: minus the seed's mean, over its standard deviation (``mc``, and ``td``
    without the ``togo`` potential). Else over their root mean square alone, the sign of
    every advantage kept (``td`` with ``togo``, measured from an optimal step: a step of
    an optimal plan has an advantage ``D (1 - gamma) >= 0``, plus C at the success, any
    other step a negative one; centred, the optimal steps of a batch that succeeds fall
    below its mean, the success's C lifting it, and become negative, and Adam turns that
    small, consistent push into full steps: docs/learning.md, "Sampling collapse").
    Either way each seed's advantages have a root mean square of 1 (0 where all are 0),
    so ``|A| <= sqrt(decisions)``: finite and bounded, also for a batch of identical
    returns."""
    T, C = adv.shape
    cnt = np.bincount(np.broadcast_to(seed_of, (T, C))[live], minlength=S).astype(float)
    if center:
        s1 = np.zeros(S)
        np.add.at(s1, seed_of, adv.sum(axis=0))
        mean = s1 / np.maximum(cnt, 1)
        adv = (adv - mean[seed_of]) * live
    s2 = np.zeros(S)
    np.add.at(s2, seed_of, (adv * adv).sum(axis=0))
    scale = np.sqrt(s2 / np.maximum(cnt, 1))
    return adv / (scale[seed_of] + 1e-8), cnt


def _adam_step(m: np.ndarray, v: np.ndarray, grad: np.ndarray, step: int, lr: float
               ) -> np.ndarray:
    """Adam's moments ``m``, ``v`` moved in place by ``grad``, and the ascent step they
    give (bias-corrected; ``step`` counts the epochs of all updates so far)."""
    tmp = np.multiply(grad, 1 - ADAM_BETA1)
    m *= ADAM_BETA1
    m += tmp
    np.multiply(grad, 1 - ADAM_BETA2, out=tmp)
    tmp *= grad                     # ((1 - beta2) * grad) * grad, as written before
    v *= ADAM_BETA2
    v += tmp
    c1 = 1 - ADAM_BETA1 ** step
    c2 = 1 - ADAM_BETA2 ** step
    upd = np.divide(v, c2, out=tmp)
    np.sqrt(upd, out=upd)
    upd += ADAM_EPS
    np.divide(m, upd, out=upd)
    upd *= lr / c1
    return upd


class _WorkingSet:
    """The tables one head's epochs read and update (:meth:`Ppo._working_set`): the
    parameters ``theta`` and Adam moments ``m``, ``v`` (the full tables, or copies of some
    of their rows), each decision's row in them (``rows``), for clocked action tables the
    shared table and each decision's row of it (``shared = (table, rows)``) with its
    moments, and where the copies go back to (``home``: (table, m, v, rows), or ``None``
    for the full tables)."""

    def __init__(self, theta: np.ndarray, m: np.ndarray, v: np.ndarray, rows: np.ndarray,
                 shared: tuple[np.ndarray, np.ndarray] | None, m_b: np.ndarray | None,
                 v_b: np.ndarray | None, home: list | None):
        self.theta, self.m, self.v, self.rows = theta, m, v, rows
        self.shared, self.m_b, self.v_b, self.home = shared, m_b, v_b, home

    def write_back(self) -> None:
        """The copies' new values into the full tables (nothing for the full tables)."""
        if self.home is None:
            return
        copies: list[tuple[Any, ...]] = [(self.theta, self.m, self.v)]
        if self.shared is not None:
            copies.append((self.shared[0], self.m_b, self.v_b))
        for (table, m, v, rows), (t_new, m_new, v_new) in zip(self.home, copies,
                                                              strict=True):
            table[rows] = t_new
            m[rows] = m_new
            v[rows] = v_new


def _chosen_prob(weights: np.ndarray, total: np.ndarray, choice: np.ndarray,
                 idx: np.ndarray) -> np.ndarray:
    """P_old(choice) of the decisions ``idx`` (flat indices into ``[T, C]``)."""
    T, K, C = weights.shape
    t, c = np.divmod(idx, C)
    return weights[t, choice.reshape(-1)[idx], c] / total.reshape(-1)[idx]


def _surrogate_gradient(theta: np.ndarray, rows: np.ndarray, choice: np.ndarray,
                        p_old: np.ndarray, A: np.ndarray, w: np.ndarray, tau: float,
                        clip: float, beta: float, surrogate: np.ndarray | None = None,
                        shared: tuple[np.ndarray, np.ndarray] | None = None
                        ) -> tuple[np.ndarray, np.ndarray | None]:
    """The gradient, with respect to ``theta``, of ``sum_j w_j (clipped surrogate_j +
    beta * entropy_j)`` over the decisions ``j`` (rows, choices, old probabilities,
    advantages, weights). The choices lie along the leading axis (``[K, N]``), so that
    every reduction is an elementwise operation over whole rows. ``surrogate [N]``, if
    given, receives each decision's clipped surrogate (a diagnostic; the gradient is the
    same either way).

    ``shared = (table, rows)`` adds ``table[rows]`` to the logits. Returns ``(grad,
    shared_grad)``, shaped like ``theta`` and the shared table (``None`` without one)."""
    N = len(rows)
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
    grad = _row_gradient(g, rows, len(theta))
    gb = None if shared is None else _row_gradient(g, shared[1], len(shared[0]))
    return grad, gb


def _row_gradient(g: np.ndarray, rows: np.ndarray, R: int) -> np.ndarray:
    """Per-decision gradients ``g [K, N]`` summed into the ``R`` rows of a table by
    ``rows [N]``. Each entry is the sum of its decisions in their order, starting from 0
    (``np.bincount`` adds its weights one by one in input order, as ``np.add.at`` does;
    a sorted ``reduceat`` sums in another order, other bits)."""
    K = g.shape[0]
    idx = rows[None, :] * K + np.arange(K)[:, None]                      # [K, N]
    return np.bincount(idx.reshape(-1), weights=g.reshape(-1), minlength=R * K
                       ).reshape(R, K)


class PpoAlgorithm(Algorithm):
    """PPO in the registry (:mod:`tltlc.learn.algos.base`)."""

    name = "ppo"
    title = "PPO"
    Config = PpoConfig
    prefix = "ppo_"
    reads = ("graph",)
    policy_members = {"theta_action": Array("f", "SnMVA"),
                      "theta_node": Array("f", "SnMVM")}
    shared_keys = Ppo.shared_keys
    loss_per_update = True
    recorded_always = True
    default = True

    def build(self, cfg: TrainConfig, num_actions: np.ndarray, num_observations: int,
              horizon: int, final: np.ndarray, period: int) -> Learner:
        c: PpoConfig = cfg.learner
        # the togo potential's shaped reward is the step's advantage, and a step of an
        # optimal plan pays gamma + D (1 - gamma) of it
        togo = "togo" in cfg.reward.terms.split("+")
        advantage = c.advantage
        if advantage == "auto":
            advantage = "td" if togo else "mc"
        return Ppo(cfg.run.seeds, len(num_actions), cfg.graph.memory, num_observations,
                   num_actions, horizon, batch=c.batch, updates=max(1, c.anneal // c.batch),
                   tau=cfg.graph.tau, tau_end=c.tau_end, lr=c.lr, gamma=c.gamma, clip=c.clip,
                   epochs=c.epochs, entropy=c.entropy, entropy_end=c.entropy_end,
                   step_cost=c.step_cost, select_every=c.select_every, final=final,
                   advantage=advantage, lam=0.0 if c.lam is None else c.lam, lazy=c.lazy,
                   period=period,
                   optimal_step=c.gamma if togo else None)

    def rounds(self, cfg: TrainConfig) -> int:
        return int(cfg.learner.batch)

    def step_cost(self, cfg: TrainConfig) -> float:
        return float(cfg.learner.step_cost)

    def resolved(self, learner: PpoConfig, bound: bool, togo: bool) -> PpoConfig:
        """An unset ``ppo_lambda``: ``BOUND_LAMBDA`` with the time-to-go bound, else 0."""
        if learner.lam is not None:
            return learner
        return dataclasses.replace(learner, lam=BOUND_LAMBDA if bound else 0.0)

    def problems(self, cfg: TrainConfig) -> list[tuple[str, str, str | None]]:
        batch = cfg.learner.batch
        if cfg.run.episodes % batch:
            return [("episodes", f"{cfg.run.episodes} is not a multiple of ppo_batch = {batch}",
                     "PPO trains in batches of ppo_batch episodes per seed")]
        return []

    def controllers(self, policy: dict[str, np.ndarray]) -> Controllers:
        return Controllers.from_policy_graphs(policy["theta_action"], policy["theta_node"],
                                              float(policy["tau"]))

    def memory_parts(self, cfg: TrainConfig, sizes: Sizes) -> list[Part]:
        from ..preflight import policy_tables_part, traces_part

        return [policy_tables_part(sizes),
                traces_part(sizes, "PPO's", cfg.learner.batch, "ppo_batch",
                            "--seeds, ppo_batch, the world's horizon or --memory",
                            PpoConfig.batch)]


ALGORITHM = register(PpoAlgorithm())

"""The FSPA-augmented POSG (paper, Def. 4.1) as a vectorized environment.

:class:`VecEnv` runs ``B`` independent episodes of ``n`` agents as numpy arrays. A step is a
handful of array operations, with no Python loop over the batch:

1. the move and serve tables of :mod:`tltlc.product.dynamics` give ``x_{t+1}`` (positions and
   the bitmask of the requests finished in this step);
2. the automaton reads the letter of ``x_{t+1}``: ``q_{t+1} = δ(q_t, x_{t+1})``;
3. the reward terms of :mod:`tltlc.game.rewards` are table look-ups, one small method per
   term, the counterfactual states ``x̂^i`` of ``rho`` (Eq. 2) being evaluated together with
   ``x_{t+1}``.

A :class:`VecEnv` is built from two typed parts (:class:`~tltlc.game.rewards.Rewards`, the
terms and their constants, and :class:`~tltlc.game.rewards.Observation`); :meth:`VecEnv.of`
builds them from the text forms and keywords (``reward="original+rho+J", gamma=...``).

Two ways to evaluate predicates (``tables=``):

- ``"joint"``: every joint state (positions inside each agent's reach × finished set) is
  numbered, and the predicate values, ``δ(q, ·)``, ``rho(·, D_q)`` and ``Phi`` are tabulated
  for all of them once; a step is then a few gathers. Chosen by ``"auto"`` when the table
  has at most ``MAX_JOINT_ENTRIES`` entries.
- ``"direct"``: the bound predicates are evaluated on the batch each step (with the ``n``
  counterfactuals stacked into one call), the transition is a ``δ[q, letter]`` look-up (or a
  vectorized DNF evaluation for more than 16 predicates).

Both give the same numbers (the tests check both against ``tests/oracles/naive_env.py``).
:class:`Episode` is the single-episode API for deployment and rendering.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..automata.energy import Energy
from ..automata.fspa import Fspa
from ..automata.product import ProductFspa
from ..logic import syntax as S
from ..logic.parse import parse_formula
from ..logic.robustness import robustness_of_prefixes
from ..product.bound import TimeToGoBound
from ..product.dynamics import Dynamics, GameError, describe_action, num_actions
from ..product.reach import world_energy
from ..product.search import bound_predicates
from ..product.togo import TimeToGo, time_to_go_of
from ..task import load_task
from ..world.graph import distances
from ..world.model import World
from .product_tables import ProductTables
from .rewards import (
    DEAD_MARGIN,
    DEFAULT_REWARD,
    ENV_OBSERVATION,
    NEEDS_ENERGY_WORLD,
    TERMS,
    FspaTables,
    Observation,
    RewardParams,
    Rewards,
    clock_every,
    dead_mode,
    parse_observation,
)

_P = RewardParams  # the one default of every reward knob (tltlc.game.rewards)

MAX_JOINT_ENTRIES = 1 << 22   # joint states × (3 FSPA states + predicates) in "auto" mode
JOINT_CHUNK = 4096            # joint states tabulated at a time
TEAM_TERMS = tuple(t for t in TERMS if t != "rho")
PAIR_TERMS = ("original", "J", "Jw")   # tables over the transition (q_t, q_{t+1})


@dataclass(slots=True)
class _Step:
    """One step of the batch in the making: the state before (``pos``, ``q``) and after it
    (``new``, ``bits``, ``qn``, ``t1``, ``ended``; the joint index ``jn`` and its positions'
    part ``jpos`` with joint tables, else the predicate values ``vals``), the episodes
    still playing (``active``), ``rho``'s values (with ``rho``), the potentials
    ``Phi(s_{t+1})`` of ``phi`` (else the current ones) and of ``togo``, and the
    own-services bitmasks (``+services``)."""

    pos: np.ndarray
    q: np.ndarray
    new: np.ndarray
    bits: np.ndarray
    qn: np.ndarray
    t1: np.ndarray
    ended: np.ndarray
    active: np.ndarray
    jn: np.ndarray | None
    jpos: np.ndarray | None
    vals: np.ndarray | None
    rho: np.ndarray | None
    phi: np.ndarray
    togo: np.ndarray | None = None
    own: np.ndarray | None = None
    bq: np.ndarray | None = None    # the time-to-go bound's own codes, where it tracks them


class VecEnv:
    """``B`` episodes of the FSPA-POSG of ``world`` and ``fspa``.

    ``reset(seeds)`` -> ``obs [B, n]``; ``step(actions [B, n])`` ->
    ``(obs [B, n], rewards [B, n], done [B], info)``. Observations are the agents' own vertex
    indices (the trainer reads the full state from ``info`` or the attributes ``pos``, ``q``,
    ``t``, ``finished``). Episodes that are done stay done, with zero rewards, until the next
    ``reset``; with ``auto_reset=True`` a finished episode restarts in the same step (its
    returned observation is the new start; ``info["final_obs"]`` holds the last one).

    ``rewards`` and ``observation`` are the typed parts of :mod:`tltlc.game.rewards` (kept as
    ``rewards`` and ``observed``; ``terms``, ``reward``, ``params`` and ``observation`` are
    their terms, text, constants and text); :meth:`of` takes the text forms and keywords.
    """

    def __init__(self, world: World, fspa: Fspa | ProductFspa, energy: Energy,
                 rewards: Rewards = Rewards(), observation: Observation = Observation(), *,
                 energy_world: Mapping[int, float | None] | None = None,
                 predicates: Any = None, togo: TimeToGo | TimeToGoBound | None = None,
                 tables: str = "auto",
                 auto_reset: bool = False):
        if not isinstance(rewards, Rewards) or not isinstance(observation, Observation):
            raise GameError("VecEnv takes a Rewards and an Observation (tltlc.game.rewards)",
                            hint="VecEnv.of(world, fspa, energy, 'original+rho+J', ...) "
                                 "takes the reward and its constants by keyword")
        self.world, self.fspa, self.energy = world, fspa, energy
        self.rewards, self.observed = rewards, observation   # the two parts
        self.observation = observation.text
        self._own, self._clock = observation.services, observation.clock
        self.terms = rewards.terms
        self.reward = rewards.text
        if predicates is None:   # (bound once: the task's, or the FSPA's parsed ones here)
            predicates = bound_predicates(world, fspa)
        if isinstance(fspa, ProductFspa):   # (before any world search: one line)
            ProductTables.refuse(fspa, rewards.params, self.terms)
        elif energy_world is None and any(t in NEEDS_ENERGY_WORLD for t in self.terms):
            # J over the edges the world can take, with the weights of ``energy``
            energy_world = dict(world_energy(world, fspa, energy.weights,
                                             predicates=predicates).J)
        self.params = rewards.params
        go_range = self.params.go_range
        step_cost = self.params.step_cost
        self.auto_reset = bool(auto_reset)
        self.dyn = Dynamics.of(world)
        self.n = self.dyn.n
        self.horizon = int(world.horizon)
        # a stochastic world's uniforms [H, B*n] for the episodes of the next reset of B
        # episodes only (columns episode-major, then agent), set by a trainer from each
        # seed's own stream; None: drawn from rng (docs/world.md, "Dynamics")
        self.noise: np.ndarray | None = None
        self._noise_now: np.ndarray | None = None
        self.predicates = predicates
        if go_range is None:
            go_range = _largest_distance(world)
        if isinstance(fspa, ProductFspa):
            if tables == "joint":
                raise GameError("joint tables need the monolithic automaton; this spec's "
                                "automaton is decomposed", hint="use tables='direct' or 'auto'")
            self.fs: Any = ProductTables(fspa, energy.trap_value, self.params, self.terms)
        else:
            self.fs = FspaTables(fspa, energy, energy_world, self.params, world.go, go_range,
                                 self.terms, self.horizon)
        self._want_rho = "rho" in self.terms
        self._want_phi = "phi" in self.terms
        self._want_rob = "robustness" in self.terms
        # the terms step sums, in this order (robustness, known only once the episodes
        # that are done have been held, last): rho, the pair terms as given, phi, togo
        order = (["rho"] * self._want_rho + [t for t in self.terms if t in PAIR_TERMS]
                 + [t for t in ("phi", "togo") if t in self.terms])
        self._step_terms = [(t, self._term_function(t)) for t in order]
        if self._want_rob:
            self._formula = parse_formula(fspa.formula)
        self._agents = np.arange(self.n)
        self._build_go_mean()
        self._build_joint(tables)
        self._build_observation()
        self._plain_obs = not (self._own or self._clock)
        self._want_togo = "togo" in self.terms
        if self._want_togo:
            self.togo = togo if togo is not None else time_to_go_of(
                world, fspa, self.params.togo, predicates=predicates)
            self.togo_kind = "bound" if isinstance(self.togo, TimeToGoBound) else "exact"
            # one potential per agent (the bound's own tables) or one for the team
            self._togo_agent = (self.togo_kind == "bound"
                                and self.params.togo_share == "agent")
            # a bound over the components of the formula, stepped beside the automaton
            self._bprod = (self.togo.product if isinstance(self.togo, TimeToGoBound)
                           and self.togo.tracked else None)
            # Phi where success cannot be reached: below every episode that ends otherwise
            # (docs/rewards.md, "togo"), so that the trap returns less than idling; with
            # togo_dead local, the value a dead state is entered with is set per row below
            # it, from the state it is entered from (_local_dead)
            self.togo_dead = -(self.togo.finite_max + (1.0 + step_cost) * self.horizon + 1.0)
            self.togo_dead_mode = dead_mode(self.params.togo_dead, self.togo_kind)
        # x_0 and q_0 = δ(q_init, x_0), the same for every episode (the starts are fixed)
        start, none = self.dyn.starts[None, :], np.zeros(1, dtype=np.int64)
        v0 = self._values(start, none)
        j0 = self._joint_of(start, none)
        self._q0 = int(self.fs.next_state(np.array([fspa.initial]), v0)[0])
        self._phi0 = (float(self._potential(np.array([self._q0]), self._pvals(start, v0),
                                            j0)[0])
                      if self._want_phi and not self.fs.terminal[self._q0] else 0.0)
        # x_0 as the history stores it: a joint index, or the predicate values
        self._x0 = v0[0] if j0 is None else int(j0[0])
        if self._want_togo:
            self._bq0 = (int(self._bprod.step_letters(np.array([self._bprod.initial]),
                                                      self.fs.letters(v0))[0])
                         if self._bprod is not None else 0)
            self._togo0: Any = (self._togo_potential(start, np.array([self._q0]),
                                                     np.array([self._bq0]))[0]
                                if not self.fs.terminal[self._q0] else 0.0)
        self.B = 0

    @classmethod
    def of(cls, world: World, fspa: Fspa | ProductFspa, energy: Energy,
           reward: str = DEFAULT_REWARD,
           energy_world: Mapping[int, float | None] | None = None, *,
           gamma: float = _P.gamma, kappa: float = _P.kappa, phi_g: str = _P.phi_g,
           go_range: float | None = None, phi_end: str = _P.phi_end, C: float = _P.C,
           robustness_scale: float = _P.robustness_scale,
           robustness_clip: float = _P.robustness_clip,
           step_cost: float = _P.step_cost, order: bool = _P.order,
           auto_reset: bool = False, tables: str = "auto", predicates: Any = None,
           observation: str = ENV_OBSERVATION, togo: TimeToGo | TimeToGoBound | None = None,
           togo_mode: str = _P.togo, togo_share: str = _P.togo_share,
           togo_dead: str = _P.togo_dead) -> VecEnv:
        """A :class:`VecEnv` from the text forms: ``reward`` (``"original+rho+J"``) and its
        constants (:class:`~tltlc.game.rewards.RewardParams`) by keyword, ``observation``
        (``"vertex+services+clock"``). :class:`Episode`, :func:`make_env` and the
        PettingZoo adapter take these keywords."""
        observed = Observation.parse(observation)
        rewards = Rewards.parse(reward, C=C, gamma=gamma, kappa=kappa, phi_g=phi_g,
                                go_range=go_range, phi_end=phi_end,
                                robustness_scale=robustness_scale,
                                robustness_clip=robustness_clip, step_cost=step_cost,
                                order=order, togo=togo_mode, togo_share=togo_share,
                                togo_dead=togo_dead)
        return cls(world, fspa, energy, rewards, observed, energy_world=energy_world,
                   predicates=predicates, togo=togo, tables=tables, auto_reset=auto_reset)

    # ------------------------------------------------------------------ observations

    def _build_observation(self) -> None:
        """The observation code ``o = v + V * (own + 2^K * t)`` (docs/learning.md,
        "Observations"): the agent's vertex; with ``services``, the bitmask ``own`` of its
        own services finished so far (bit j: the j-th request of its ``services``, set
        when a serve action of the agent finishes that request); with ``clock``, the step
        ``t`` (every robot counts its own steps)."""
        w, dyn = self.world, self.dyn
        V = w.graph.num_vertices
        self.K = max((len(a.services) for a in w.agents), default=0) if self._own else 0
        self.num_observations = num_observations(w, self.observation)
        # with a clock, o = (o without it) + observation_period * (t // every); else 0
        self._every = self.observed.every
        self.observation_period = V * (1 << self.K) if self._clock else 0
        if self._own:
            # for the flat (agent, vertex, action) index of Dynamics: the request the
            # action serves (-1: none) and the agent's own bit of it
            req = dyn.serve.copy()
            bit = np.zeros_like(req)
            for i, a in enumerate(w.agents):
                for j, s in enumerate(a.services):
                    bit[i][dyn.serve[i] == s] = 1 << j
            self._serve_req, self._own_bit = req.reshape(-1), bit.reshape(-1)

    def observe(self) -> np.ndarray:
        """The observation codes ``[B, n]`` of the current state."""
        if not (self._own or self._clock):
            return self.pos.copy()
        V = self.world.graph.num_vertices
        code = self.own if self._own else 0
        if self._clock:
            t = np.minimum(self.t, self.horizon - 1)
            if self._every > 1:
                t = t // self._every
            code = code + (t << self.K)[:, None]
        return self.pos + V * code

    def bound_codes(self) -> np.ndarray:
        """The states the time-to-go bound reads: its own components' codes where it
        tracks them (``TimeToGoBound.tracked``), else the automaton's."""
        return self.bq if getattr(self, "_bprod", None) is not None else self.q

    def _togo_potential(self, pos: np.ndarray, q: np.ndarray, bq: np.ndarray | None = None
                        ) -> np.ndarray:
        """``Phi = -D`` (``[N]``), or per agent ``-H_i`` (``[N, n]``, ``togo_share:
        agent``); ``togo_dead`` where success cannot be reached."""
        if self._bprod is not None:
            assert bq is not None
            q = bq
        if self._togo_agent:
            assert isinstance(self.togo, TimeToGoBound)
            d = self.togo.per_agent(pos, q)
        else:
            d = self.togo(pos, q)
        return np.where(np.isfinite(d), -d, self.togo_dead)

    def _local_dead(self, raw: np.ndarray) -> np.ndarray:
        """``togo_dead: local``: where a step enters a dead state (``raw`` is
        ``togo_dead``) from a live one, the potential it enters with is

            Phi_d = min((γ^L Φ - c (S_L - 1) - m) / γ,  Φ - m / γ^L)

        (``Φ`` the previous state's potential, ``L = H - t`` the steps left from it, ``S_L
        = Σ_{k<L} γ^k``, ``c`` the step cost, ``m = DEAD_MARGIN``): the first makes a trap
        now return ``m`` less than idling from that state to the horizon, the second makes
        staying in a dead state that does not end the episode return at least ``m`` less
        (docs/rewards.md, "togo"). A dead state entered from a dead one holds its value."""
        dead = raw == self.togo_dead
        if not dead.any():
            return raw
        rows = np.flatnonzero(dead.reshape(len(dead), -1).any(axis=1))
        bq = self.bq[rows] if self._bprod is not None else None
        was = self._togo_potential(self.pos[rows], self.q[rows], bq) == self.togo_dead
        p, g = self.params, float(self.params.gamma)
        L = (self.horizon - self.t[rows]).astype(np.float64)
        gL = g ** L
        S = (1.0 - gL) / (1.0 - g) if g < 1.0 else L
        if raw.ndim == 2:
            gL, S = gL[:, None], S[:, None]
        prev = self.togo_phi[rows]
        m = DEAD_MARGIN
        local = np.minimum((gL * prev - p.step_cost * (S - 1.0) - m) / g, prev - m / gL)
        out = raw.copy()
        out[rows] = np.where(dead[rows], np.where(was, prev, local), raw[rows])
        return out

    # ------------------------------------------------------------------ tables

    def _build_joint(self, tables: str) -> None:
        if tables not in ("auto", "joint", "direct"):
            raise GameError(f"tables must be 'auto', 'joint' or 'direct', got {tables!r}")
        w = self.world
        sizes = [len(a.reach) for a in w.agents]
        n_pos = math.prod(sizes)
        n_joint = n_pos << len(w.requests)
        entries = n_joint * (self.fs.Q * 3 + self.fs.k)
        self.joint = not isinstance(self.fspa, ProductFspa) and (
            tables == "joint" or (tables == "auto" and entries <= MAX_JOINT_ENTRIES))
        if not self.joint:
            return
        V = w.graph.num_vertices
        posw = np.zeros((self.n, V), dtype=np.int64)
        stride = 1
        for i, a in enumerate(w.agents):
            posw[i, list(a.reach)] = np.arange(len(a.reach), dtype=np.int64) * stride
            stride *= len(a.reach)
        self._posw, self._npos, self._nj = posw.reshape(-1), n_pos, n_joint
        self._vrow = (np.arange(self.n, dtype=np.int64) * V)[None, :]
        # enumerate every joint state: local indices -> vertices, then bits
        j = np.arange(n_joint, dtype=np.int64)
        pj, bits = j % n_pos, j // n_pos
        pos = np.empty((n_joint, self.n), dtype=np.int64)
        rest = pj
        for i, a in enumerate(w.agents):
            pos[:, i] = np.asarray(a.reach, dtype=np.int64)[rest % sizes[i]]
            rest = rest // sizes[i]
        vals = self.fs.clip(np.asarray(self.predicates.values(pos, self.dyn.finished_bool(bits)),
                                       dtype=np.float64))
        self._jvals = vals
        Q = self.fs.Q
        trans = np.empty((Q, n_joint), dtype=np.int64)
        rho = np.empty((Q, n_joint))
        phi = np.empty((Q, n_joint)) if self._want_phi else None
        for lo in range(0, n_joint, JOINT_CHUNK):  # chunks bound the [rows, cubes, ...] temps
            v = vals[lo:lo + JOINT_CHUNK]
            for q in range(Q):
                trans[q, lo:lo + len(v)] = self.fs.next_state(np.full(len(v), q), v)
                rho[q, lo:lo + len(v)] = self.fs.exit_robustness_of_state(q, v)
                if phi is not None:
                    pv = self._pvals(pos[lo:lo + JOINT_CHUNK], v)
                    phi[q, lo:lo + len(v)] = self.fs.potential_of_state(q, pv)
        self._jtrans, self._jrho = trans.reshape(-1), rho.reshape(-1)
        if phi is not None:
            self._jphi = phi.reshape(-1)

    def _build_go_mean(self) -> None:
        """phi_g = "go-mean": in the progress term g, a shared request's go(s) counts the mean
        of its owners' distances, C3 - min_v mean_i d_i(v_i, v), instead of the maximum
        (docs/rewards.md), so that each owner's own approach moves the potential."""
        self._go_mean: list[tuple[int, np.ndarray, np.ndarray]] = []
        if self.params.phi_g != "go-mean":
            return
        w = self.world
        V = w.graph.num_vertices
        d = distances(w)
        d = np.where(np.isfinite(d), d, float(V))
        names = {r.name: j for j, r in enumerate(w.requests)}
        for col, pred in enumerate(self.fspa.predicate_nodes):
            target = S.go_request(pred)
            if target is None or target not in names:
                continue
            req = w.requests[names[target]]
            if not req.shared:
                continue
            owners = np.array(req.owners, dtype=np.int64)
            # table[i, u, k] = d_i(u, k-th vertex of l(s)) for each owner
            table = d[owners][:, :, list(req.at)]                      # [m, V, |l(s)|]
            self._go_mean.append((col, owners, table))

    def _pvals(self, pos: np.ndarray, vals: np.ndarray) -> np.ndarray:
        """The predicate values the potential reads (``vals`` unless phi_g = "go-mean")."""
        if not self._go_mean:
            return vals
        out = np.array(vals, dtype=np.float64, copy=True)
        c = float(self.world.go)
        for col, owners, table in self._go_mean:
            per = table[np.arange(len(owners))[:, None], pos[:, owners].T]    # [m, N, |l|]
            out[:, col] = self.fs.clip(c - per.mean(axis=0).min(axis=1))
        return out

    def _joint_of(self, pos: np.ndarray, bits: np.ndarray) -> np.ndarray | None:
        if not self.joint:
            return None
        return self._posw.take(pos + self._vrow).sum(axis=1) + self._npos * bits

    def _values(self, pos: np.ndarray, bits: np.ndarray) -> np.ndarray:
        vals = self.predicates.values(pos, self.dyn.finished_bool(bits))
        return self.fs.clip(np.asarray(vals, dtype=np.float64))

    def _potential(self, q: np.ndarray, vals: np.ndarray | None, joint: np.ndarray | None
                   ) -> np.ndarray:
        if joint is not None:
            return self._jphi[q * self._nj + joint]
        assert vals is not None
        return self.fs.potential(q, vals)

    # ------------------------------------------------------------------ API

    def num_actions(self, i: int) -> int:
        return num_actions(self.world, i)

    def describe_action(self, i: int, a: int) -> str:
        return describe_action(self.world, i, a)

    def sample_actions(self, rng: np.random.Generator | None = None) -> np.ndarray:
        """Uniform random valid actions ``[B, n]`` (from ``self.rng``, seeded by ``reset``)."""
        if self.B == 0:
            raise GameError("call reset before sample_actions")
        rng = self.rng if rng is None else rng
        return (rng.random((self.B, self.n)) * self.dyn.num_actions).astype(np.int64)

    def reset(self, seeds: Sequence[int] | int) -> np.ndarray:
        """Start ``B`` episodes: ``seeds`` is ``B`` or one seed per episode. The dynamics are
        deterministic (every episode starts at the world's starts); the seeds seed
        ``self.rng``, which :meth:`sample_actions` uses."""
        if isinstance(seeds, (int, np.integer)):
            if seeds < 1:
                raise GameError(f"reset needs B >= 1 episodes, got {seeds}")
            self.seeds = np.arange(int(seeds), dtype=np.int64)
        else:
            self.seeds = np.asarray(list(seeds), dtype=np.int64)
            if self.seeds.ndim != 1 or len(self.seeds) == 0:
                raise GameError("reset takes B or a non-empty sequence of integer seeds")
        B = self.B = len(self.seeds)
        # the noise is for the episodes of the next reset of its size only (one-shot): a
        # reset of another size (a learner's greedy pass) and later ones draw from rng
        self._noise_now = None
        if self.noise is not None and np.shape(self.noise) == (self.horizon, B * self.n):
            self._noise_now = np.asarray(self.noise).reshape(self.horizon, B, self.n)
            self.noise = None
        self._wide: dict[str, np.ndarray] | None = None   # see narrow
        self._rng: np.random.Generator | None = None   # built on first use (see rng)
        self.pos = np.tile(self.dyn.starts, (B, 1))
        self.bits = np.zeros(B, dtype=np.int64)
        self.q = np.full(B, self._q0, dtype=np.int64)
        self.t = np.zeros(B, dtype=np.int64)
        self.done = np.full(B, bool(self.fs.terminal[self._q0]))
        self.phi = np.full(B, self._phi0)
        if self._want_togo:
            self.togo_phi = np.tile(np.asarray(self._togo0, dtype=np.float64),
                                    (B, 1) if self._togo_agent else B)
            if self._bprod is not None:
                self.bq = np.full(B, self._bq0, dtype=np.int64)
        if self._own:
            self.own = np.zeros((B, self.n), dtype=np.int64)
        if self.joint:
            self._jpos = np.full(B, self._x0, dtype=np.int64)
        if self._want_rob:
            shape = (B, self.horizon + 1) if self.joint else (B, self.horizon + 1, self.fs.k)
            self._hist = np.zeros(shape, dtype=np.int64 if self.joint else np.float64)
            self._hist[:, 0] = self._x0
        return self.observe()

    @property
    def rng(self) -> np.random.Generator:
        """The generator of :meth:`sample_actions`, seeded by the seeds of the last reset
        (built on first use: trainers that bring their own randomness never pay for it)."""
        if self.B == 0:
            raise GameError("call reset before using the environment's generator")
        if self._rng is None:
            self._rng = np.random.default_rng([int(s) & 0xFFFFFFFF for s in self.seeds])
        return self._rng

    def _uniforms(self) -> np.ndarray:
        """``[B, n]``: one uniform per agent of every row for this step's slips and failures:
        ``noise[t, row * n + i]`` at each row's own step ``t`` (so a row draws the same
        numbers whatever the other rows do, and after :meth:`narrow`), else from
        :attr:`rng`."""
        u = self._noise_now
        if u is None:
            return self.rng.random((self.B, self.n))
        rows = self._wide_rows if self._wide is not None else np.arange(self.B)
        return u[np.minimum(self.t, self.horizon - 1), rows]

    @property
    def finished(self) -> np.ndarray:
        """The requests finished in the last step, ``bool [B, R]``."""
        return self.dyn.finished_bool(self.bits)

    # the per-episode state: what narrow() and widen() move
    _ROW_STATE = ("seeds", "pos", "bits", "q", "t", "done", "phi", "togo_phi", "bq", "own",
                  "_jpos", "_hist")

    def narrow(self, keep: np.ndarray) -> None:
        """Step only the episodes ``keep`` (a mask over the current rows) from now on; the
        others must be done (they would not change any more). Rows keep their order, and
        each row's numbers are those it would have had among all: every operation of
        :meth:`step` is row-wise. :meth:`widen` brings back all the rows of the reset
        (trainers narrow to the episodes still playing, so that a batch does not step its
        finished episodes until its longest one ends)."""
        keep = np.asarray(keep, dtype=bool)
        if keep.shape != (self.B,):
            raise GameError(f"narrow takes a mask of the {self.B} rows, got {keep.shape}")
        if not self.done[~keep].all():
            raise GameError("narrow may drop only episodes that are done")
        names = [k for k in self._ROW_STATE if hasattr(self, k)]
        if self._wide is None:
            self._wide = {k: getattr(self, k) for k in names}
            self._wide_rows = np.arange(self.B)
        else:   # the dropped rows' final state, into the full arrays
            gone = self._wide_rows[~keep]
            for k in names:
                self._wide[k][gone] = getattr(self, k)[~keep]
        self._wide_rows = self._wide_rows[keep]
        for k in names:
            setattr(self, k, getattr(self, k)[keep])
        self.B = len(self._wide_rows)

    def widen(self) -> None:
        """All the rows of the last reset again (undoes :meth:`narrow`)."""
        if self._wide is None:
            return
        for k, full in self._wide.items():
            full[self._wide_rows] = getattr(self, k)
            setattr(self, k, full)
        self.B = len(self.seeds)
        self._wide = None

    def step(self, actions: np.ndarray, *, trusted: bool = False
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
        """One step of every episode. ``trusted=True`` (for trainers whose actions are valid
        int64 ``[B, n]`` by construction) skips the checks of ``actions`` and returns an
        empty ``info``; the numbers are the same."""
        if self.B == 0:
            raise GameError("call reset before step")
        act = actions if trusted else self.dyn.check_actions(actions, self.B)
        s = self._advance(act)
        terms = {term: f(s) for term, f in self._step_terms}
        if not s.active.all():
            self._hold_done(s, terms)
        if self._want_rob:
            terms["robustness"] = self._robustness(s)
        rewards = np.zeros((self.B, self.n))
        for v in terms.values():
            rewards += v if v.ndim == 2 else v[:, None]
        self._commit(s)
        if trusted and not self.auto_reset:
            return (s.new if self._plain_obs else self.observe()), rewards, s.ended, {}
        return self._report(s, terms, rewards)

    # ------------------------------------------------------------------ the parts of step

    def _advance(self, act: np.ndarray) -> _Step:
        """x_{t+1}, q_{t+1} and what the reward terms read of them (the counterfactuals of
        ``rho`` are evaluated together with x_{t+1}), before holding the episodes that are
        done."""
        pos, q = self.pos, self.q
        if self.dyn.chance is not None:   # slips and failed services: the actions that happen
            act = self.dyn.perturb(act, self._uniforms())
        new, bits = self.dyn.step(pos, act)
        jn: np.ndarray | None = None
        jpos: np.ndarray | None = None
        vals: np.ndarray | None = None
        if self.joint:
            qn, jn, jpos, rho = self._next_joint(pos, q, new, bits, act)
        else:
            qn, vals, rho = self._next_direct(pos, q, new, bits, act)
        t1 = self.t + 1
        ended = self.fs.terminal[qn] | (t1 >= self.horizon)
        s = _Step(pos, q, new, bits, qn, t1, ended, ~self.done, jn, jpos, vals, rho,
                  self.phi)
        if self._want_phi:
            phin = self._potential(qn, None if vals is None else self._pvals(new, vals), jn)
            s.phi = np.where(ended, 0.0, phin) if self.params.phi_end == "zero" else phin
        if self._want_togo:
            if self._bprod is not None:
                now = self._jvals[jn] if vals is None else vals
                s.bq = self._bprod.step_letters(self.bq, self.fs.letters(now))
            s.togo = self._togo_potential(new, qn, s.bq)
            if self.togo_dead_mode == "local":
                s.togo = self._local_dead(s.togo)
        if self._own:
            s.own = self._own_services(pos, act, bits)
        return s

    def _next_joint(self, pos: np.ndarray, q: np.ndarray, new: np.ndarray, bits: np.ndarray,
                    act: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
        """``(q_{t+1}, joint index of x_{t+1}, its positions' part, rho [B, n] or None)``
        by the joint tables."""
        pw_new = self._posw.take(new + self._vrow)
        jpos = pw_new.sum(axis=1)
        jn = jpos + self._npos * bits
        if not self._want_rho:
            return self._jtrans[q * self._nj + jn], jn, jpos, None
        pw_old = self._posw.take(pos + self._vrow)
        jhat = (jpos[:, None] - pw_new + pw_old
                + self._npos * self.dyn.without(pos, act, bits))
        jall = np.concatenate([jn[:, None], jhat], axis=1)        # [B, n+1]
        qall = self._jtrans[q[:, None] * self._nj + jall]
        rall = self._jrho[qall * self._nj + jall]
        return qall[:, 0], jn, jpos, rall[:, :1] - rall[:, 1:]

    def _next_direct(self, pos: np.ndarray, q: np.ndarray, new: np.ndarray, bits: np.ndarray,
                     act: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """``(q_{t+1}, predicate values of x_{t+1}, rho [B, n] or None)``, the predicates
        evaluated on the batch (with the ``n`` counterfactuals x̂^i of Eq. 2 stacked)."""
        fs = self.fs
        if not self._want_rho:
            vals = self._values(new, bits)
            return fs.next_state(q, vals), vals, None
        B, n = self.B, self.n
        P = np.repeat(new[None], n + 1, axis=0)                  # [n+1, B, n]
        P[1 + self._agents, :, self._agents] = pos.T
        bb = np.concatenate([bits[None], self.dyn.without(pos, act, bits).T])
        vall = self._values(P.reshape(-1, n), bb.reshape(-1))
        qall = fs.next_state(np.tile(q, n + 1), vall)
        rall = fs.exit_robustness(qall, vall).reshape(n + 1, B)
        return qall[:B], vall[:B], (rall[:1] - rall[1:]).T

    def _own_services(self, pos: np.ndarray, act: np.ndarray, bits: np.ndarray
                      ) -> np.ndarray:
        """The observation's own-services bitmasks after the step (``+services``)."""
        idx = self.dyn._offset + pos * self.dyn._amax + act
        req = self._serve_req.take(idx)
        got = (req >= 0) & (((bits[:, None] >> np.maximum(req, 0)) & 1) == 1)
        return self.own | np.where(got, self._own_bit.take(idx), 0)

    def _term_function(self, term: str) -> Callable[[_Step], np.ndarray]:
        """The function of ``step`` that gives reward term ``term`` (``[B]`` or ``[B, n]``)
        of a step; ``robustness`` is :meth:`_robustness`, after the hold of the episodes
        that are done."""
        if term in PAIR_TERMS:
            return functools.partial(self._pair_term, term)
        return {"rho": self._rho, "phi": self._phi, "togo": self._togo}[term]

    def _pair_term(self, term: str, s: _Step) -> np.ndarray:
        """``original`` (Eq. 1), ``J`` or ``Jw`` (Eq. 6): a table over ``(q_t, q_{t+1})``."""
        return self.fs.team_term(term, s.q, s.qn)

    def _rho(self, s: _Step) -> np.ndarray:
        """Eq. 2, per agent: computed with q_{t+1} (:meth:`_next_joint`, :meth:`_next_direct`)."""
        assert s.rho is not None
        return s.rho

    def _phi(self, s: _Step) -> np.ndarray:
        """``gamma * Phi(s_{t+1}) - Phi(s_t)``, Phi of :meth:`FspaTables.potential`."""
        return self.params.gamma * s.phi - self.phi

    def _togo(self, s: _Step) -> np.ndarray:
        """``gamma * Phi(s_{t+1}) - Phi(s_t)`` with ``Phi = -D(x, q)``, the time-to-go."""
        assert s.togo is not None
        return self.params.gamma * s.togo - self.togo_phi

    def _hold_done(self, s: _Step, terms: dict[str, np.ndarray]) -> None:
        """Episodes already done do not move and get nothing."""
        active = s.active
        s.new = np.where(active[:, None], s.new, s.pos)
        s.bits = np.where(active, s.bits, self.bits)
        s.qn = np.where(active, s.qn, s.q)
        s.t1 = np.where(active, s.t1, self.t)
        s.ended = s.ended & active
        for key in terms:
            v = terms[key]
            terms[key] = v * (active[:, None] if v.ndim == 2 else active)
        if self.joint:
            assert s.jpos is not None
            s.jpos = np.where(active, s.jpos, self._jpos)
        if self._want_phi:
            s.phi = np.where(active, s.phi, self.phi)
        if self._want_togo:
            assert s.togo is not None
            s.togo = np.where(active[:, None] if s.togo.ndim == 2 else active, s.togo,
                              self.togo_phi)
            if s.bq is not None:
                s.bq = np.where(active, s.bq, self.bq)
        if self._own:
            assert s.own is not None
            s.own = np.where(active[:, None], s.own, self.own)

    def _robustness(self, s: _Step) -> np.ndarray:
        """0, or at an episode's end ``scale * clip(rho(x_{0:T}, phi))``; records x_{t+1}
        in the history of the episodes still playing."""
        rows = np.flatnonzero(s.active)
        now = s.jn if s.jn is not None else s.vals
        assert now is not None
        self._hist[rows, s.t1[rows]] = now[rows]
        if s.ended.any():
            return self._end_robustness(s.ended, s.t1)
        return np.zeros(self.B)

    def _commit(self, s: _Step) -> None:
        """The state after the step becomes the current one."""
        self.pos, self.bits, self.q, self.t = s.new, s.bits, s.qn, s.t1
        self.done = self.done | s.ended
        if self.joint:
            assert s.jpos is not None
            self._jpos = s.jpos
        if self._want_phi:
            self.phi = s.phi
        if self._want_togo:
            assert s.togo is not None
            self.togo_phi = s.togo
            if s.bq is not None:
                self.bq = s.bq
        if self._own:
            assert s.own is not None
            self.own = s.own

    def _report(self, s: _Step, terms: dict[str, np.ndarray], rewards: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
        """``step``'s return with its ``info`` (and the restart of ``auto_reset``)."""
        qn, ended, fs = s.qn, s.ended, self.fs
        info = {"q": qn.copy(), "t": s.t1.copy(), "finished": self.dyn.finished_bool(s.bits),
                "terms": terms, "success": fs.final[qn], "trapped": fs.trap[qn]}
        obs = self.observe()
        if self.auto_reset and ended.any():
            info["final_obs"] = obs
            info["reset"] = ended
            self._reset_rows(ended)
            obs = self.observe()
        return obs, rewards, ended, info

    def _end_robustness(self, ended: np.ndarray, t1: np.ndarray) -> np.ndarray:
        """``scale * clip(rho(x_{0:T}, phi))`` for the episodes ending now, grouped by T."""
        out = np.zeros(self.B)
        rows = np.flatnonzero(ended)
        p = self.params

        def trace(r: np.ndarray, T: int) -> np.ndarray:
            hist: Any = self._hist[rows[r], :T + 1]   # int64 with joint tables
            return self._jvals[hist] if self.joint else hist

        rho = robustness_of_prefixes(self._formula, trace, t1[rows],
                                     list(self.fspa.predicates))
        out[rows] = p.robustness_scale * np.clip(rho, -p.robustness_clip, p.robustness_clip)
        return out

    def _reset_rows(self, rows: np.ndarray) -> None:
        self.pos = np.where(rows[:, None], self.dyn.starts, self.pos)
        self.bits = np.where(rows, 0, self.bits)
        self.q = np.where(rows, self._q0, self.q)
        self.t = np.where(rows, 0, self.t)
        self.done = np.where(rows, bool(self.fs.terminal[self._q0]), self.done)
        self.phi = np.where(rows, self._phi0, self.phi)
        if self._want_togo:
            self.togo_phi = np.where(rows[:, None] if self.togo_phi.ndim == 2 else rows,
                                     self._togo0, self.togo_phi)
            if self._bprod is not None:
                self.bq = np.where(rows, self._bq0, self.bq)
        if self._own:
            self.own = np.where(rows[:, None], 0, self.own)
        if self.joint:
            self._jpos = np.where(rows, self._x0, self._jpos)
        if self._want_rob:
            self._hist[rows, 0] = self._x0


def num_observations(world: World, observation: str = ENV_OBSERVATION) -> int:
    """The number of observation codes of ``observation`` (VecEnv's ``num_observations``):
    ``V * 2^K * T`` with ``K`` the most services of an agent (with ``+services``, else 0)
    and ``T`` the horizon (with ``+clock``; ``ceil(H / c)`` with ``+clock/c``; else 1)."""
    own, clock = parse_observation(observation)
    K = max((len(a.services) for a in world.agents), default=0) if own else 0
    T = -(-int(world.horizon) // clock_every(observation)) if clock else 1
    return world.graph.num_vertices * (1 << K) * T


def _largest_distance(world: World) -> float:
    """The largest finite hop distance inside any agent's reach (at least 1)."""

    d = distances(world)
    finite = d[np.isfinite(d)]
    return float(max(1.0, finite.max())) if finite.size else 1.0


class Episode:
    """One episode, with Python values, for deployment and rendering.

    ``policy(obs_i, i)`` or an explicit ``step(actions)``: each agent observes only its own
    vertex. ``trajectory`` keeps ``(positions, finished request names, q)`` per time step,
    starting with ``x_0``.
    """

    def __init__(self, world: World, fspa: Fspa | ProductFspa, energy: Energy,
                 reward: str = DEFAULT_REWARD, **kwargs: Any):
        kwargs.pop("auto_reset", None)
        self.env = VecEnv.of(world, fspa, energy, reward, **kwargs)
        self.world = world
        self.reset()

    def reset(self) -> tuple[int, ...]:
        obs = self.env.reset([0])
        self.done = bool(self.env.done[0])
        self.trajectory: list[tuple[tuple[int, ...], tuple[str, ...], int]] = [
            (tuple(int(v) for v in obs[0]), (), int(self.env.q[0]))]
        self.returns = [0.0] * self.env.n
        return tuple(int(v) for v in obs[0])

    def step(self, actions: Sequence[int]) -> tuple[tuple[int, ...], tuple[float, ...], bool,
                                                    dict]:
        if self.done:
            raise GameError("the episode is over; call reset")
        obs, rew, done, info = self.env.step(np.asarray([list(actions)], dtype=np.int64))
        names = tuple(r.name for r, f in zip(self.world.requests, info["finished"][0],
                                             strict=True) if f)
        q = int(info["q"][0])
        self.trajectory.append((tuple(int(v) for v in obs[0]), names, q))
        self.done = bool(done[0])
        rewards = tuple(float(r) for r in rew[0])
        self.returns = [a + b for a, b in zip(self.returns, rewards, strict=True)]
        out = {"q": q, "t": int(info["t"][0]), "finished": names,
               "terms": {k: (tuple(float(x) for x in v[0]) if v.ndim == 2 else float(v[0]))
                         for k, v in info["terms"].items()},
               "success": bool(info["success"][0]), "trapped": bool(info["trapped"][0])}
        return tuple(int(v) for v in obs[0]), rewards, self.done, out

    def run(self, policy: Callable[[int, int, int], int]) -> list:
        """Play to the end with ``policy(agent, observation, t) -> action``."""
        obs = self.reset()
        t = 0
        while not self.done:
            obs = self.step([policy(i, o, t) for i, o in enumerate(obs)])[0]
            t += 1
        return self.trajectory

    def render(self) -> str:
        """The current state as text: a grid (agents by index, requests by initial)."""
        pos, names, q = self.trajectory[-1]
        g = self.world.graph
        head = f"t={len(self.trajectory) - 1} q={q} finished={list(names)}"
        if g.grid is None:
            where = ", ".join(f"{a.name}@{g.labels[v]}" for a, v in
                              zip(self.world.agents, pos, strict=True))
            return head + "\n" + where
        rows, cols = g.grid
        cells = []
        for v in range(rows * cols):
            here = [str(i) for i, p in enumerate(pos) if p == v]
            if not g.present[v]:
                cells.append("##")
            elif here:
                cells.append("".join(here)[:2].ljust(2))
            else:
                req = [r.name for r in self.world.requests if v in r.at]
                cells.append(req[0][:2].ljust(2) if req else " .")
        lines = [" ".join(cells[r * cols:(r + 1) * cols]) for r in range(rows)]
        return head + "\n" + "\n".join(lines)


# ------------------------------------------------------------------ entry points for the CLI


def make_env(world_path: str, spec_path: str, reward: str = DEFAULT_REWARD, *,
             weights_path: str | None = None,
             energy_world: Mapping[int, float | None] | None = None, **kwargs: Any) -> VecEnv:
    """World file + spec file -> :class:`VecEnv` (compiles the spec in memory).

    A spec predicate that the world cannot evaluate is a :class:`~tltlc.errors.SpecError`
    located in the spec; a bad world file a :class:`~tltlc.errors.WorldError`.
    """
    task = load_task(spec_path, world_path, weights_path)
    return VecEnv.of(task.need_world(), task.fspa, task.energy, reward, energy_world,
                     predicates=task.predicates, **kwargs)


def simulate(env: VecEnv, episodes: int, seed: int = 0) -> dict:
    """Run ``episodes`` episodes with uniformly random actions; a JSON-ready summary."""
    if episodes < 1:
        raise GameError(f"episodes must be >= 1, got {episodes}")
    env.reset(list(range(seed, seed + episodes)))
    returns = np.zeros((episodes, env.n))
    length = np.zeros(episodes, dtype=np.int64)
    success = np.zeros(episodes, dtype=bool)
    trapped = np.zeros(episodes, dtype=bool)
    while not env.done.all():
        active = ~env.done
        _, r, done, info = env.step(env.sample_actions())
        returns += r
        length += active
        success |= done & info["success"]
        trapped |= done & info["trapped"]
    return {"episodes": episodes, "reward": env.reward, "seed": seed,
            "success_rate": float(success.mean()), "trap_rate": float(trapped.mean()),
            "mean_length": float(length.mean()),
            "mean_return": {a.name: float(returns[:, i].mean())
                            for i, a in enumerate(env.world.agents)}}

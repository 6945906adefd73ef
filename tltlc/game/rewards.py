"""Rewards of the FSPA-POSG (paper, Eqs. 1-6) and potential-based shaping, as array tables.

The terms (``reward="original+rho+J"`` sums them, per agent and per step; docs/rewards.md):

``original``    Eq. 1: +C on entering a final state, -C on entering the trap, else 0.
``robustness``  0 until the episode ends, then ``scale * clip(rho(x_{0:T}, phi), -clip, clip)``.
``rho``         Eq. 2: ``rho(x_{t+1}, D_{q_{t+1}}) - rho(x̂^i_{t+1}, D_{q̂_{t+1}})`` (per agent).
``J``           Eq. 6: ``J(q_t) - J(q_{t+1})``, the trap counting as ``trap_value``.
``Jw``          the same with a caller's energy table (over the edges the world can take).
``phi``         ``gamma * Phi(s_{t+1}) - Phi(s_t)``, ``Phi = -Jw(q) + kappa * g(x, q)``,
                ``Phi = 0`` at the end of an episode (Ng, Harada and Russell 1999).
``togo``        ``gamma * Phi(s_{t+1}) - Phi(s_t)`` with ``Phi = -D(x, q)``, the planner's
                exact time-to-go (:mod:`tltlc.product.togo`), ``Phi_dead`` where success
                cannot be reached; held at the end of an episode.

A game's reward is a :class:`Rewards` (the terms and their :class:`RewardParams`), what its
agents observe an :class:`Observation`: the two typed parts a
:class:`~tltlc.game.env.VecEnv` is built from. All terms except ``rho`` are the same for
every agent. :class:`FspaTables` turns the automaton into arrays once: the transition
``δ[q, letter]`` (letter = bitmask of the predicate truths), the exit guards ``D_q`` as
literal tables for a vectorized max-min, the energies, and the progress term ``g`` of
``phi``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..automata.energy import Energy
from ..automata.fspa import Fspa
from ..automata.tables import MAX_COLUMNS, CubeTable
from ..knobs import check_fields, knob
from ..logic import syntax as S
from ..logic.robustness import DEFAULT_RHO_MAX
from ..product.dynamics import GameError

TERMS = ("original", "robustness", "rho", "J", "Jw", "phi", "togo")
NEEDS_ENERGY_WORLD = ("Jw", "phi")
PHI_PROGRESS = ("go", "rho", "go-mean")
PHI_END = ("zero", "hold")
TOGO_KINDS = ("auto", "exact", "bound")   # the togo potential: the planner's D, or its bound
TOGO_SHARES = ("team", "agent")           # one potential for the team, or one per agent
TOGO_DEADS = ("auto", "start", "local")   # the potential where success is out of reach
DEAD_MARGIN = 2.0   # togo_dead local: entering a dead state returns this much below idling


def dead_mode(setting: str, kind: str, prefers: str | None = None) -> str:
    """``togo_dead`` resolved for the time-to-go ``kind`` (``exact`` or ``bound``):
    ``auto`` is the learner's preference ``prefers`` if it has one (its ``togo_dead``),
    else ``local`` with the bound and ``start`` with the exact table."""
    if setting != "auto":
        return setting
    if prefers is not None:
        return prefers
    return "local" if kind == "bound" else "start"
# The one default of every reward knob: VecEnv, make_env, the PettingZoo adapter and
# TrainConfig (tltlc train) all read their defaults from here (tests/test_defaults.py), so
# the game a user builds is the game `tltlc train` trains on. They are the default recipe's
# (docs/learning.md); the paper's reward is "original+rho+J" with kappa 0.3, phi_g "go".
DEFAULT_REWARD = "original+togo"
DEFAULT_STEP_COST = 0.2   # the default recipe's (PPO's) cost per agent and step
OURS = ("phi", "Jw", "robustness", "togo")   # shaping terms of ours (the paper's: rho, J)
MAX_LETTER_BITS = 16  # up to 2^16 letters the transition is one table look-up



OBSERVATION_PARTS = ("services", "clock")
# The env's observation is the paper's (Def. 4.1: O_i = V_i); the default recipe's learners
# observe more of their own history (TrainConfig's observation; docs/learning.md)
ENV_OBSERVATION = "vertex"
DEFAULT_OBSERVATION = "vertex+services+clock"


MAX_CLOCK_EVERY = 1 << 20


def parse_observation(text: str) -> tuple[bool, bool]:
    """``"vertex"``, ``"vertex+services"``, ``"vertex+clock"`` or
    ``"vertex+services+clock"`` (the clock also as ``clock/c``: the step counted in units
    of ``c`` steps) -> (services, clock): what each agent observes besides its own vertex
    (docs/learning.md, "Observations"); :func:`clock_every` reads ``c``."""
    _parse_observation(text)
    parts = [p.strip().split("/")[0] for p in text.split("+")]
    return "services" in parts, "clock" in parts


def clock_every(text: str) -> int:
    """``c`` of an observation's ``clock/c`` (1 for ``clock``, or without a clock)."""
    return _parse_observation(text)


def _parse_observation(text: str) -> int:
    if not isinstance(text, str):
        raise GameError(f"the observation must be a string like 'vertex+services', "
                        f"got {text!r}")
    parts = [p.strip() for p in text.split("+")]
    every = 1
    for k, p in enumerate(parts):
        if p.startswith("clock/"):
            n = p[len("clock/"):]
            if not n.isdigit() or not 1 <= int(n) <= MAX_CLOCK_EVERY:
                raise GameError(f"{text!r}: clock/c takes a whole number of steps c >= 1",
                                hint="e.g. vertex+services+clock/4: the step in units of 4")
            every, parts[k] = int(n), "clock"
    if not parts or parts[0] != "vertex" or any(p not in OBSERVATION_PARTS for p in parts[1:]) \
            or len(set(parts)) != len(parts):
        raise GameError(f"unknown observation {text!r}",
                        hint="write vertex, optionally followed by +services and/or +clock "
                        "(or +clock/c)")
    return every


def parse_reward(text: str) -> tuple[str, ...]:
    """``"original+rho+J"`` -> ``("original", "rho", "J")``; unknown or repeated terms fail."""
    if not isinstance(text, str):
        raise GameError(f"the reward must be a string like 'original+rho+J', got {text!r}")
    parts = [p.strip() for p in text.split("+")]
    if not text.strip() or any(not p for p in parts):
        raise GameError(f"malformed reward {text!r}: write terms joined by '+'",
                        hint="terms: " + ", ".join(TERMS))
    seen: list[str] = []
    for p in parts:
        if p not in TERMS:
            raise GameError(f"unknown reward term {p!r} in {text!r}",
                            hint="terms: " + ", ".join(TERMS) + " (case matters)")
        if p in seen:
            raise GameError(f"reward term {p!r} appears twice in {text!r}")
        seen.append(p)
    return tuple(seen)


@dataclass(frozen=True)
class RewardParams:
    """Constants of the reward terms (docs/rewards.md gives their meaning)."""

    C: float = knob(1.0, ge=0)                   # Eq. 1
    gamma: float = knob(0.995, gt=0, le=1)       # discount of the phi term (paper, Sec. 5)
    kappa: float = knob(2.0, ge=0)               # weight of g in Phi
    # progress term g of Phi: "go", "go-mean" or "rho"
    phi_g: str = knob("go-mean", choices=PHI_PROGRESS, noun="progress term")
    go_range: float | None = knob(None, gt=0)    # L of phi_g="go"; None: the world's largest
    # Phi at an episode's end: "zero" (Ng et al.) or "hold"
    phi_end: str = knob("hold", choices=PHI_END, noun="convention")
    robustness_scale: float = knob(1.0, ge=0)
    robustness_clip: float = knob(10.0, ge=0)
    rho_max: float = knob(DEFAULT_RHO_MAX, ge=0)  # predicate values are clipped to +-rho_max
    # the step cost the learner charges on top of these rewards (PPO passes its own; the
    # env does not charge it): with ``order``, it enters the bound of the terminal reward K
    step_cost: float = knob(0.0, ge=0)
    # raise original's payments to (K_s, K_t) when a step cost or our shaping is on; off by
    # default until a recipe that keeps the order is measured on the task suite
    order: bool = knob(False)
    # the time-to-go of ``togo``: ``exact`` (the planner's table), ``bound`` (the lower
    # bound of tltlc.product.bound, no joint search) or ``auto`` (exact where its table fits)
    togo: str = knob("auto", choices=TOGO_KINDS, noun="time-to-go", before="exact")
    # ``togo`` with the bound: ``team`` (Phi = -LB for every agent) or ``agent`` (agent i's
    # own bound, Phi_i = -max_c H_{c,i}: potential shaping per agent)
    togo_share: str = knob("agent", choices=TOGO_SHARES, noun="sharing", before="team")
    # Phi where success cannot be reached: ``start`` (one value below every episode's
    # return from the start), ``local`` (DEAD_MARGIN below idling from the state the dead
    # one is entered from) or ``auto`` (local with the bound, start with the exact table)
    togo_dead: str = knob("auto", choices=TOGO_DEADS, noun="dead value", before="start",
                           added="0.1.1")

    def check(self) -> None:
        """Every constant within its declared bounds (:mod:`tltlc.knobs`)."""
        problem = check_fields(self)
        if problem is not None:
            name, message, hint = problem
            raise GameError(f"{name}: {message}", hint=hint)


@dataclass(frozen=True)
class Observation:
    """What each agent observes besides its own vertex (docs/learning.md, "Observations"):
    with ``services``, the bitmask of its own services finished so far; with ``clock``, the
    step. ``Observation()`` is the paper's ``O_i = V_i`` (``ENV_OBSERVATION``)."""

    services: bool = False
    clock: bool = False
    every: int = 1   # the clock counts in units of this many steps (clock/c)

    @classmethod
    def parse(cls, text: str) -> Observation:
        """``"vertex+services+clock"`` -> ``Observation(services=True, clock=True)``."""
        return cls(*parse_observation(text), clock_every(text))

    @property
    def text(self) -> str:
        """The text form, ``"vertex"`` then ``+services`` and ``+clock`` (``+clock/c``)
        where set."""
        clock = "clock" if self.every == 1 else f"clock/{self.every}"
        return "+".join(("vertex",) + ("services",) * self.services + (clock,) * self.clock)


@dataclass(frozen=True)
class Rewards:
    """The reward of a game: its terms (summed per agent and step) and their constants.
    ``Rewards()`` is the default recipe's (``DEFAULT_REWARD``, the defaults of
    :class:`RewardParams`); ``Rewards.parse`` reads the text form. Checked when built."""

    terms: tuple[str, ...] = parse_reward(DEFAULT_REWARD)
    params: RewardParams = RewardParams()

    def __post_init__(self) -> None:
        if not (isinstance(self.terms, tuple) and all(isinstance(t, str) for t in self.terms)):
            raise GameError(f"the reward terms must be a tuple of term names, got "
                            f"{self.terms!r}",
                            hint="Rewards.parse('original+rho+J') reads the text form")
        object.__setattr__(self, "terms", parse_reward("+".join(self.terms)))
        if not isinstance(self.params, RewardParams):
            raise GameError(f"the reward constants must be a RewardParams, got "
                            f"{self.params!r}")
        self.params.check()

    @classmethod
    def parse(cls, text: str = DEFAULT_REWARD, **constants: Any) -> Rewards:
        """``Rewards.parse("original+rho+J", kappa=0.3)``: the terms of ``text``, and the
        constants of :class:`RewardParams` given by name (the others at their defaults)."""
        return cls(parse_reward(text), RewardParams(**constants))

    @property
    def text(self) -> str:
        """The terms joined by ``+`` (``"original+togo"``)."""
        return "+".join(self.terms)


def terminal_values(terms: tuple[str, ...], params: RewardParams, horizon: int,
                    J: np.ndarray, Jw: np.ndarray | None, final: np.ndarray,
                    trap: np.ndarray) -> tuple[float, float]:
    """What the ``original`` term pays on entering a final state and the trap:
    ``(C, C)`` (Eq. 1), or the order-preserving ``(K_s, K_t)``.

    With ``params.order`` and a step cost or a shaping term of ours (``phi``, ``Jw``,
    ``robustness``) in the reward, the payments are raised so that every episode that
    enters the trap returns less than any episode that neither succeeds nor fails (idling
    to the horizon among them), and every success more (per agent, discounted by gamma,
    the step cost on every step played). docs/rewards.md, "The order of outcomes", derives

        K_t = C / g^(H-1) + max_{1<=T<=H} [c (S_H - S_T) + g^T P_trap - g^H P_lo + W] / g^(T-1)
        K_s = C / g^(H-1) + max_{1<=T<=H} [g^H P_hi - g^T P_fin + W] / g^(T-1)

    with ``S_T = sum_{t<T} g^t``, ``P_*`` bounds of the potential ``Phi`` of ``phi`` at the
    trap (its upper bound), at a final state (lower) and at the other states (lower and
    upper; all 0 without ``phi`` or with ``phi_end = "zero"``), and ``W`` the spread of the
    other terms (J, Jw, robustness, rho). Otherwise (the paper's rewards without a step
    cost) ``(C, C)`` exactly."""
    C = params.C
    ours = params.step_cost > 0 or any(t in OURS for t in terms)
    if not (params.order and ours and "original" in terms):
        return C, C
    g, H, c = params.gamma, max(1, int(horizon)), params.step_cost
    T = np.arange(1, H + 1, dtype=np.float64)
    S = np.cumsum(g ** np.arange(H + 1, dtype=np.float64))       # S[k] = sum_{t<=k} g^t
    S_T, S_H = S[:H], S[H - 1]                                   # S_T for T = 1 .. H
    p_trap = p_fin = p_lo = p_hi = 0.0
    if "phi" in terms and params.phi_end == "hold":
        assert Jw is not None
        g_max = params.rho_max if params.phi_g == "rho" else 1.0
        g_min = -params.rho_max if params.phi_g == "rho" else 0.0
        other = ~(final | trap)
        p_trap = float((-Jw[trap]).max(initial=-np.inf)) + params.kappa * g_max
        p_fin = float((-Jw[final]).min(initial=np.inf)) + params.kappa * g_min
        if not np.isfinite(p_trap):
            p_trap = 0.0
        if not np.isfinite(p_fin):
            p_fin = 0.0
        if other.any():
            p_lo = float((-Jw[other]).min()) + params.kappa * g_min
            p_hi = float((-Jw[other]).max()) + params.kappa * g_max
    W = 0.0
    if "J" in terms:
        W += 4.0 * float(np.abs(J).max())
    if "Jw" in terms:
        assert Jw is not None
        W += 4.0 * float(np.abs(Jw).max())
    if "robustness" in terms:
        W += 2.0 * params.robustness_scale * params.robustness_clip
    if "rho" in terms:
        W += 4.0 * params.rho_max * S_H
    disc = g ** (T - 1)
    need_t = (c * (S_H - S_T) + g ** T * p_trap - g ** H * p_lo + W) / disc
    need_s = (g ** H * p_hi - g ** T * p_fin + W) / disc
    base = C / g ** (H - 1)
    return (base + max(0.0, float(need_s.max())), base + max(0.0, float(need_t.max())))


def energy_vector(J: Mapping[int, float | None], num_states: int, what: str,
                  none_value: float | None = None) -> np.ndarray:
    """``J`` as ``float64[Q]``; ``None`` (no final state reachable) counts as ``none_value``,
    by default 1 + the largest finite value (the convention of ``Energy.trap_value``)."""
    missing = [q for q in range(num_states) if q not in J]
    if missing:
        raise GameError(f"{what} has no value for FSPA state(s) {missing}",
                        hint="give one value (or None) per FSPA state")
    given = [J[q] for q in range(num_states)]
    finite = [float(v) for v in given if v is not None]
    if any(not math.isfinite(v) for v in finite):
        raise GameError(f"{what} holds a non-finite value; write None for unreachable states")
    if none_value is None:
        none_value = 1.0 + (max(finite) if finite else 0.0)
    return np.array([none_value if v is None else float(v) for v in given])


def _pad(rows: list[list[list[int]]], fill_lit: int, fill_cube: int) -> np.ndarray:
    """Pad a ragged [Q][cubes][literals] list to an array; pad literals are ``fill_lit``, pad
    cubes hold one literal ``fill_cube``."""
    C = max(1, max((len(r) for r in rows), default=1))
    L = max(1, max((len(c) for r in rows for c in r), default=1))
    out = np.full((len(rows), C, L), fill_lit, dtype=np.int64)
    for q, cubes in enumerate(rows):
        for c in range(C):
            if c < len(cubes):
                out[q, c, :len(cubes[c])] = cubes[c]
            else:
                out[q, c, :] = fill_lit
                out[q, c, 0] = fill_cube
    return out


class LetterTables:
    """What every automaton table of the game shares: predicate values clipped to
    ``±rho_max`` and read as letters (``params``, ``letter_weights`` set by the subclass)."""

    params: RewardParams
    letter_weights: np.ndarray

    def clip(self, vals: np.ndarray) -> np.ndarray:
        r = self.params.rho_max
        return np.clip(vals, -r, r)

    def letters(self, vals: np.ndarray) -> np.ndarray:
        """Bitmask of the predicate truths (``value > 0``), ``[N]``."""
        return (vals > 0) @ self.letter_weights


class FspaTables(LetterTables):
    """The automaton as arrays.

    Values of a batch of states come as ``vals[N, k]`` (the FSPA's predicates, in order);
    truths are ``vals > 0``. The exit robustness reads the extended row
    ``[vals, -vals, +rho_max, -rho_max, 0]`` so that a literal is one column index.
    """

    def __init__(self, fspa: Fspa, energy: Energy, energy_world: Mapping[int, float | None]
                 | None, params: RewardParams, go_constant: float, go_range: float,
                 terms: tuple[str, ...] = ("original",), horizon: int = 1):
        self.fspa = fspa
        self.params = params
        Q, k = fspa.num_states, len(fspa.predicates)
        self.Q, self.k = Q, k
        self.final = np.array([s.final for s in fspa.states])
        self.trap = np.array([s.trap for s in fspa.states])
        self.terminal = self.final | self.trap
        self.J = energy_vector(energy.J, Q, "the energy table", energy.trap_value)
        self.Jw = None if energy_world is None else energy_vector(energy_world, Q,
                                                                  "energy_world")
        # the team terms as [Q * Q] tables over (q_t, q_{t+1}), flat index q_t * Q + q_{t+1};
        # original pays C, or K_s / K_t when the order of outcomes needs it
        self.K = terminal_values(terms, params, horizon, self.J, self.Jw, self.final,
                                 self.trap)
        Ks, Kt = self.K
        entered = lambda m: (~m[:, None] & m[None, :]).astype(np.float64)  # noqa: E731
        self.pair = {"original": (Ks * entered(self.final) - Kt * entered(self.trap)
                                  ).reshape(-1),
                     "J": (self.J[:, None] - self.J[None, :]).reshape(-1)}
        if self.Jw is not None:
            self.pair["Jw"] = (self.Jw[:, None] - self.Jw[None, :]).reshape(-1)

        # transition: δ[q, letter] for k <= 16, else the cubes row by row; both from the
        # automaton's one stepping table
        if k > MAX_COLUMNS:
            raise GameError(f"the automaton reads {k} predicates; the game supports at most "
                            f"{MAX_COLUMNS}", hint="split the task, or name fewer atoms")
        self.cubes = CubeTable(fspa)
        self.letter_weights = (1 << np.arange(k, dtype=np.int64))
        self.use_letters = k <= MAX_LETTER_BITS
        if self.use_letters:
            self.delta = self._delta_table()
            self._delta_flat = self.delta.reshape(-1)

        # exit guards D_q: edges q -> q', q' != q, q' not the trap
        K = 2 * k
        exits: list[list[list[int]]] = []
        for q in range(Q):
            cubes = [[j if v else k + j for j, v in cube] or [K]
                     for cube in self.cubes.exit_literals(q)]
            exits.append(cubes if cubes else [[K + 2]])  # no exit: rho(., D_q) = 0
        self.exit_lits = _pad(exits, fill_lit=K, fill_cube=K + 1)
        self._exit_lits_T = np.ascontiguousarray(self.exit_lits.transpose(2, 1, 0))  # [L, C, Q]
        self._exit_of_state = [_pad([c], fill_lit=K, fill_cube=K + 1)[0] for c in exits]

        # progress term g of phi (go mode): downhill edges by Jw and the requests they need
        self.go_constant, self.go_range = float(go_constant), float(go_range)
        self.go_cols = np.array([j for j, p in enumerate(fspa.predicate_nodes)
                                 if S.go_request(p) is not None], dtype=np.int64)
        if self.Jw is not None:
            self._build_progress(self.cubes.column)

    # ------------------------------------------------------------------ construction

    def _delta_table(self) -> np.ndarray:
        delta = self.cubes.delta(self.cubes.all_letters())
        if (delta < 0).any():  # pragma: no cover - compiled FSPAs are complete
            q = int(np.argwhere(delta < 0)[0, 0])
            raise GameError(f"the guards of FSPA state {q} do not cover every letter")
        return delta

    def _build_progress(self, col: Mapping[str, int]) -> None:
        Jw, k = self.Jw, self.k
        nodes = self.fspa.predicate_nodes
        assert Jw is not None
        rows: list[list[tuple[list[int], float]]] = []
        for q in range(self.Q):
            edges = []
            for e in self.fspa.outgoing(q):
                if e.target == q or not Jw[e.target] < Jw[q]:
                    continue
                need = sorted({col[a] for cube in e.dnf for a, v in cube
                               if v and S.go_request(nodes[col[a]]) is not None})
                edges.append((need, 0.0 if need else 1.0))
            rows.append(edges)
        E = max(1, max(len(r) for r in rows))
        W = np.zeros((self.Q, E, k))
        bias = np.full((self.Q, E), -np.inf)
        for q, edges in enumerate(rows):
            if not edges:
                bias[q, 0] = 0.0  # no way down: g = 0
            for j, (need, b) in enumerate(edges):
                bias[q, j] = b
                if need:
                    W[q, j, need] = 1.0 / len(need)
        self._prog_W, self._prog_bias = W, bias

    # ------------------------------------------------------------------ batch evaluation

    def next_state(self, q: np.ndarray, vals: np.ndarray) -> np.ndarray:
        """δ(q, x) for rows ``q[N]``, ``vals[N, k]``."""
        if self.use_letters:
            return self._delta_flat[(q << self.k) + self.letters(vals)]
        return self.cubes.step(q, self.letters(vals))

    def _exit_row(self, vals: np.ndarray) -> np.ndarray:
        r = self.params.rho_max
        const = np.broadcast_to(np.array([r, -r, 0.0]), (len(vals), 3))
        return np.concatenate([vals, -vals, const], axis=1)

    def exit_robustness(self, q: np.ndarray, vals: np.ndarray) -> np.ndarray:
        """rho(x, D_q) = max over exit cubes of min over literals; 0 where q has no exit.

        The gathered literal values are laid out ``[L, C, N]`` so that both reductions run
        over whole rows of the batch."""
        N = len(q)
        k = self.k
        r = self.params.rho_max
        cols = np.empty((2 * k + 3, N))                # the extended row, transposed
        cols[:k] = vals.T
        np.negative(cols[:k], out=cols[k:2 * k])
        cols[2 * k], cols[2 * k + 1], cols[2 * k + 2] = r, -r, 0.0
        idx = self._exit_lits_T[:, :, q] * N + np.arange(N)   # [L, C, N]
        return cols.reshape(-1).take(idx).min(axis=0).max(axis=0)

    def exit_robustness_of_state(self, q: int, vals: np.ndarray) -> np.ndarray:
        """:meth:`exit_robustness` for one state ``q`` and many rows (table building)."""
        return self._exit_row(vals)[:, self._exit_of_state[q]].min(axis=2).max(axis=1)

    def progress(self, q: np.ndarray, vals: np.ndarray) -> np.ndarray:
        """g(x, q) of ``phi`` (docs/rewards.md): "go" or "rho" mode."""
        if self.params.phi_g == "rho":
            return self.exit_robustness(q, vals)
        c, L = self.go_constant, self.go_range
        gs = np.zeros_like(vals)
        if len(self.go_cols):
            gs[:, self.go_cols] = np.clip((vals[:, self.go_cols] - c + L) / L, 0.0, 1.0)
        per_edge = np.einsum("nk,nek->ne", gs, self._prog_W[q]) + self._prog_bias[q]
        return per_edge.max(axis=1)

    def potential(self, q: np.ndarray, vals: np.ndarray) -> np.ndarray:
        """Phi(x, q) = -Jw(q) + kappa * g(x, q) (before the terminal convention)."""
        assert self.Jw is not None
        return -self.Jw[q] + self.params.kappa * self.progress(q, vals)

    def potential_of_state(self, q: int, vals: np.ndarray) -> np.ndarray:
        """:meth:`potential` for one state ``q`` and many rows (table building)."""
        assert self.Jw is not None
        if self.params.phi_g == "rho":
            g = self.exit_robustness_of_state(q, vals)
        else:
            g = self.progress(np.full(len(vals), q, dtype=np.int64), vals)
        return -self.Jw[q] + self.params.kappa * g

    def team_term(self, term: str, q: np.ndarray, qn: np.ndarray) -> np.ndarray:
        """``original`` (Eq. 1), ``J`` or ``Jw`` (Eq. 6) of the transitions ``q -> qn``."""
        return self.pair[term].take(q * self.Q + qn)

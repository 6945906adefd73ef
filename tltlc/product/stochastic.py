"""The optimum of a stochastic world (docs/world.md, "Dynamics"; docs/check.md, "tltlc plan
on a stochastic world"): the maximum probability, over centralized, fully observed joint
policies, that the team drives the automaton into a final state within the horizon, and
the expected makespan of such a policy given success.

Finite-horizon value iteration on the product (position tuple, automaton state), on the
team's reachable position tuples (:class:`~tltlc.product.search.WorldGraph`; with ε in
every agent's actions a failure only keeps an agent where it is, so the tuples a stochastic
team can reach are those the deterministic one can). For each tuple the rows are its *joint
choices*: the product of each agent's distinct local choices (move target, served request)
at its vertex. A choice fails with ``p_i(c)`` (``slip_i`` for a move, ``fail_i`` for a
serve, 0 for ε), independently per agent, and a failed choice *is* ε
(:meth:`~tltlc.product.dynamics.Dynamics.perturb`). So the expectation over the ``2^n``
failure patterns of a joint choice factorizes, one agent at a time, over the deterministic
successors of the joint choices themselves:

    W(p, q, c) = V_{t+1}(p'(c), δ(q, letter(c)))              (the choice as chosen)
    W <- (1 - p_i(c_i)) W + p_i(c_i) W[c_i := ε]              for i = 1 .. n
    V_t(p, q) = max_c W(p, q, c);  V_t = 1 on final q, 0 on the trap;  V_H = [q final]

which is exact (the operators of different agents act on different coordinates and
commute) and costs ``O(H · R · Q · n)`` for ``R`` joint-choice rows, never ``2^n`` per row.
The makespan is the lexicographic second objective: among the choices whose success
probability is maximal (within :data:`TIE`), the one with the least
``E[T · 1{success}]``, the same backward recursion on ``U_t`` (``U_t = t`` on final states).

How it grows: ``R = sum over reachable tuples of prod_i |choices_i(v_i)|``, exponential in
the number of agents, like every exact joint search (:mod:`tltlc.product.plan`); the
memory is ``R · (12 + 5n)`` bytes of rows and ``R · Q`` doubles per row block at once, both
checked against the memory budget before they are allocated (:data:`ROW_BYTES`)."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..automata.fspa import Fspa, satisfiable
from ..errors import PlanError
from ..resources import Part, budget, search_memory
from ..world.model import World
from ..world.predicates import BoundPredicates
from .search import DEFAULT_MAX_STATES, DeltaTable, WorldGraph, world_graph

TIE = 1e-12            # success probabilities this close are equal (the makespan decides)
BLOCK_ROWS = 1 << 18   # joint-choice rows valued at once
ROW_BYTES = 40         # a stored row: next id, letter (int32), per agent a kind and an offset
_CHANGE = "--max-states (or use a smaller world, fewer agents or a shorter horizon)"


@dataclass(frozen=True)
class StochasticOptimum:
    """What :func:`optimum` says of a stochastic world: ``probability`` (the maximum
    probability of success within ``horizon``), ``makespan`` (the expected steps to success
    of an optimal policy, given success; None when the probability is 0), and the sizes."""

    world: str
    formula: str
    horizon: int
    probability: float
    makespan: float | None
    tuples: int         # reachable position tuples
    rows: int           # joint choices over them
    states: int         # product states valued: tuples x automaton states
    seconds: float
    reason: str | None = None   # a task decided at x_0: why

    def to_json(self) -> dict:
        out = {
            "format": "tltlc.plan",
            "version": 1,
            "world": self.world,
            "formula": self.formula,
            "horizon": self.horizon,
            "stochastic": True,
            "probability": self.probability,
            "makespan": self.makespan,
            "tuples": self.tuples,
            "rows": self.rows,
            "states": self.states,
            "seconds": round(self.seconds, 6),
        }
        if self.reason is not None:
            out["reason"] = self.reason
        return out


def format_optimum(o: StochasticOptimum) -> str:
    """What ``tltlc plan`` prints on a stochastic world."""
    lines = [f"world {o.world!r}: stochastic (slips and failed services), horizon {o.horizon}",
             f"optimal success probability: {o.probability:.12g}  (centralized, fully "
             "observed joint policies)"]
    if o.reason is not None:
        lines.append(f"decided at x_0: {o.reason}")
    if o.makespan is None:
        lines.append("expected makespan given success: none (no policy succeeds)")
    else:
        lines.append(f"expected makespan given success: {o.makespan:.6g} steps")
    lines.append(f"value iteration over {o.tuples} position tuples x automaton states = "
                 f"{o.states} states, {o.rows} joint choices, {o.seconds:.2f} s")
    return "\n".join(lines)


def reachable_graph(world: World, fspa: Fspa, predicates: BoundPredicates | None = None, *,
                    max_states: int = DEFAULT_MAX_STATES) -> WorldGraph:
    """The :class:`WorldGraph` with every reachable position tuple discovered."""
    g = world_graph(world, fspa, predicates, max_states=max_states)
    g.expand_all()
    return g


@dataclass(frozen=True)
class ChoiceRows:
    """The joint choices of every reachable tuple, as rows sorted by tuple: ``start[p]`` is
    the first row of tuple ``p``; ``act [R, n]`` the actions (each agent's representative
    action of its local choice), ``nid``/``letter`` the deterministic successor,
    ``chance [R, n]`` each agent's failure probability, ``eps [n, R]`` the row with that
    agent's choice replaced by ε."""

    start: np.ndarray
    act: np.ndarray
    nid: np.ndarray
    letter: np.ndarray
    chance: np.ndarray
    eps: np.ndarray

    @property
    def rows(self) -> int:
        return len(self.nid)


def choice_rows(g: WorldGraph) -> ChoiceRows:
    """:class:`ChoiceRows` of the reachable tuples of ``g`` (see :func:`reachable_graph`)."""
    dyn, n, P = g.dyn, g.n, g.num_nodes
    pos = g.pos
    cnt = np.stack([g._cnt[i][pos[:, i]] for i in range(n)], axis=1)       # [P, n]
    # the index of ε (stay, serve nothing) among each agent's local choices at each vertex
    eps_d = []
    for i in range(n):
        opt = g._opt[i]
        V = opt.shape[0]
        safe = np.maximum(opt, 0)
        mv = dyn.move[i][np.arange(V)[:, None], safe]
        sv = dyn.serve[i][np.arange(V)[:, None], safe]
        is_eps = (opt >= 0) & (mv == np.arange(V)[:, None]) & (sv < 0)
        eps_d.append(is_eps.argmax(axis=1))
    stride = np.ones((P, n), dtype=np.int64)
    for i in range(n - 2, -1, -1):
        stride[:, i] = stride[:, i + 1] * cnt[:, i + 1]
    total = stride[:, 0] * cnt[:, 0]
    R = int(total.sum())
    b = budget()
    if b is not None:
        b.check("the stochastic planner", [Part(
            "its joint-choice rows", R * (ROW_BYTES + 16 * n),
            f"{R} joint choices x {ROW_BYTES + 16 * n} bytes", _CHANGE, "--max-states")])
    start = np.concatenate([[0], np.cumsum(total)]).astype(np.int64)
    src = np.repeat(np.arange(P, dtype=np.int64), total)
    k = np.arange(R, dtype=np.int64) - start[src]
    act = np.empty((R, n), dtype=np.int64)
    eps = np.empty((n, R), dtype=np.int64)
    for i in range(n):
        d = (k // stride[src, i]) % cnt[src, i]
        v = pos[src, i]
        act[:, i] = g._opt[i][v, d]
        eps[i] = np.arange(R) + (eps_d[i][v] - d) * stride[src, i]
    rows_pos = pos[src]
    npos, bits = dyn.step(rows_pos, act)
    ids, known = g.lookup(g.encode(npos))
    if not known.all():   # pragma: no cover - every tuple was discovered
        raise PlanError("the stochastic planner met a position tuple the search did not find")
    finished = dyn.finished_bool(bits) if len(g.world.requests) else \
        np.zeros((R, 0), dtype=bool)
    letter = g._letter_ids(g._truth(npos, finished))
    chance = (dyn.chance[np.arange(n)[None, :], act] if dyn.chance is not None
              else np.zeros((R, n)))
    return ChoiceRows(start, act, ids, letter, chance, eps)


def optimum(world: World, fspa: Fspa, *, horizon: int | None = None,
            predicates: BoundPredicates | None = None,
            max_states: int = DEFAULT_MAX_STATES) -> StochasticOptimum:
    """The maximum success probability within the horizon and the expected makespan given
    success of a policy that reaches it (module docstring). Refuses (:class:`PlanError`, or
    :class:`~tltlc.resources.SearchMemoryError` over the memory budget) a product past
    ``max_states`` states."""
    if not isinstance(fspa, Fspa):
        raise PlanError("the stochastic planner searches one automaton; this spec's automaton "
                        f"is decomposed into {len(fspa.components)} components",
                        hint="compile with --decompose never to search the monolithic one")
    with search_memory():
        return _optimum(world, fspa, horizon, predicates, max_states)


def _optimum(world: World, fspa: Fspa, horizon: int | None,
             predicates: BoundPredicates | None, max_states: int) -> StochasticOptimum:
    t0 = time.perf_counter()
    H = world.horizon if horizon is None else int(horizon)
    g = reachable_graph(world, fspa, predicates, max_states=max_states)
    d = DeltaTable(fspa, g.predicates)
    P, Q = g.num_nodes, d.Q
    if P * Q > max_states:   # (before the rows are built)
        raise PlanError(f"the stochastic planner's product has {P * Q} states (position "
                        f"tuples x automaton states), more than {max_states}",
                        hint="raise --max-states, or use a smaller world")
    rows = choice_rows(g)
    d.extend(g.letter_truth)
    q0 = int(d.table[d.initial, g.initial_letter])

    def result(p: float, m: float | None, reason: str | None = None) -> StochasticOptimum:
        return StochasticOptimum(world.name, fspa.formula, H, p, m, P, rows.rows, P * Q,
                                 time.perf_counter() - t0, reason)

    if not satisfiable(fspa):
        return result(0.0, None, "unsatisfiable")
    if d.final[q0]:
        return result(1.0, 0.0, "satisfied")
    if d.trap[q0]:
        return result(0.0, None, "trap")
    b = budget()
    block = min(BLOCK_ROWS, max(rows.rows, 1))
    if b is not None:
        b.check("the stochastic planner", [Part(
            "its value tables", 8 * (4 * P * Q + 6 * block * Q),
            f"4 x {P * Q} values + 6 x {block} rows x {Q} automaton states x 8 bytes",
            _CHANGE, "--max-states")])
    final = d.final.astype(bool)
    trap = d.trap.astype(bool)
    V, U = backward(rows, d.table, final, trap, P, H)
    p = float(V[0, q0])
    return result(p, float(U[0, q0] / p) if p > 0 else None)


def backward(rows: ChoiceRows, delta: np.ndarray, final: np.ndarray, trap: np.ndarray,
             P: int, H: int, makespan: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """``(V_0, U_0)`` as ``[P, Q]`` arrays: the maximal success probability within ``H``
    steps and ``E[T · 1{success}]`` of the lexicographically optimal policy (zeros without
    ``makespan``: V alone, half the work). Only the live automaton states (neither final
    nor trap) are valued; the successors' values are read through one flat index per row
    and live state, computed once."""
    Q = delta.shape[0]
    live = np.flatnonzero(~(final | trap))
    V = np.where(final, 1.0, 0.0)[None, :].repeat(P, axis=0)
    U = np.where(final, float(H), 0.0)[None, :].repeat(P, axis=0)
    if len(live) == 0 or H == 0:
        return V, U
    flat = rows.nid[:, None] * Q + delta[live][:, rows.letter].T      # [R, live]
    starts = rows.start[:-1]
    owner = _owner(rows)
    steps = [(rows.chance[:, i:i + 1], rows.eps[i]) for i in range(rows.act.shape[1])
             if rows.chance[:, i].any()]
    for t in range(H - 1, -1, -1):
        W = V.take(flat)
        WU = U.take(flat) if makespan else None
        for c, e in steps:   # W <- (1 - c) W + c W[e], in place: W += c (W[e] - W)
            for A in (W, WU):
                if A is None:
                    continue
                d = A[e]
                d -= A
                d *= c
                A += d
        best = np.maximum.reduceat(W, starts, axis=0)                  # [P, live]
        V[:, live] = best
        if WU is not None:
            tied = W >= best[owner] - TIE
            U[:, live] = np.minimum.reduceat(np.where(tied, WU, np.inf), starts, axis=0)
            U[:, final] = float(t)
    if not makespan:
        U[:] = 0.0
    return V, U


def _owner(rows: ChoiceRows) -> np.ndarray:
    """The tuple of each row."""
    return np.repeat(np.arange(len(rows.start) - 1), np.diff(rows.start))

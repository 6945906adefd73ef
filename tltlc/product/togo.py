"""The planner's exact time-to-go: the fewest joint steps from every product state to success.

``D(p, q)`` is the minimum number of steps in which the team, from position tuple ``p`` with
the automaton in state ``q``, reaches a final FSPA state, over every joint action sequence,
ignoring the horizon (``inf`` where no sequence does: the trap, and the states the world
cannot lead out of). It is the value function of the fully observable team problem with
one unit of cost per step, and the optimal makespan of :func:`tltlc.product.plan.plan` is
``D`` at the start.

It is computed on the world graph of :class:`~tltlc.product.search.WorldGraph` (every
position tuple reachable from the starts, with the distinct outcomes of the joint actions
and their letters) and δ as a table over those letters, by Bellman iterations

    D_0(p, q) = 0 if q is final, else inf
    D_{k+1}(p, q) = min(D_k(p, q), 1 + min_{outcomes p -> p' with letter l} D_k(p', δ(q, l)))

over the whole ``[tuples, Q]`` array at once, until nothing changes (at most ``max D + 1``
sweeps). Used by the ``togo`` reward term (docs/rewards.md): the time-to-go as a potential
(the full state is known during training; the paper, Sec. 1 and 4).

A table can also be rebuilt without its world graph (:meth:`TimeToGo.arrays` and
:meth:`TimeToGo.from_arrays`, the run set-up cache of :mod:`tltlc.learn.setup_cache`): the
rows are then found by a :class:`TupleIndex`, which maps position tuples to the same rows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..automata.fspa import Fspa
from ..automata.product import ProductFspa
from ..errors import PlanError
from ..world.model import World
from ..world.predicates import BoundPredicates
from .bound import TimeToGoBound, time_to_go_bound
from .limits import DEFAULT_MAX_STATES
from .search import DeltaTable, WorldGraph, lookup_codes, world_graph

MAX_TOGO_ENTRIES = 1 << 25   # position tuples x FSPA states of the table (256 MiB as float64)
DENSE_TUPLES = 1 << 24       # a TupleIndex of up to this many codes looks rows up densely
_CHUNK = 1 << 22             # (edge, q) pairs gathered at a time


@dataclass
class TupleIndex:
    """The rows of a time-to-go table without its world graph: a position tuple's code is
    ``rindex[i, pos_i] @ mult`` (the mixed radix of :class:`WorldGraph`), and row ``r``
    holds the tuple of code ``codes[r]``."""

    rindex: np.ndarray   # int64 [n, V]: each agent's index of a vertex in its reach, else -1
    mult: np.ndarray     # int64 [n]: the radix weights
    codes: np.ndarray    # int64 [rows]: the code of each row's tuple (distinct)

    def __post_init__(self) -> None:
        total = 1
        for i in range(self.rindex.shape[0]):
            total *= int((self.rindex[i] >= 0).sum())
        # as WorldGraph: a dense code -> row array for up to DENSE_TUPLES codes (a gather
        # per look-up, as fast as the graph's), else the sorted codes
        self._dense: np.ndarray | None = None
        self._order = self._sorted = np.empty(0, dtype=np.int64)   # (unused when dense)
        if total <= DENSE_TUPLES and (len(self.codes) == 0 or int(self.codes.max()) < total):
            self._dense = np.full(total, -1, dtype=np.int64)
            self._dense[self.codes] = np.arange(len(self.codes), dtype=np.int64)
            return
        self._order = np.argsort(self.codes, kind="stable")
        self._sorted = self.codes[self._order]

    def encode(self, pos: np.ndarray) -> np.ndarray:
        idx = self.rindex[np.arange(self.rindex.shape[0])[None, :], pos]
        return idx @ self.mult

    def lookup(self, codes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The rows of position codes and whether each is known (-1 if not)."""
        return lookup_codes(self._dense, self._sorted, self._order, codes)


@dataclass
class TimeToGo:
    """``table [tuples, Q]`` (float64, ``inf`` where success cannot be reached) and the
    world graph whose tuple ids index it (or a :class:`TupleIndex` with the same rows)."""

    table: np.ndarray
    graph: WorldGraph | TupleIndex

    def arrays(self) -> dict[str, np.ndarray]:
        """What :meth:`from_arrays` rebuilds the same table from: ``table``, and the
        :class:`TupleIndex` of its rows (``rindex``, ``mult``, ``codes``)."""
        g = self.graph
        if isinstance(g, TupleIndex):
            return {"table": self.table, "rindex": g.rindex, "mult": g.mult,
                    "codes": g.codes}
        P = self.table.shape[0]
        return {"table": self.table, "rindex": g._rindex.copy(), "mult": g._mult.copy(),
                "codes": g.encode(g.pos[:P])}

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray]) -> TimeToGo:
        """The table of :meth:`arrays`: the same ``D`` of every state, without the graph."""
        return cls(arrays["table"], TupleIndex(arrays["rindex"], arrays["mult"],
                                               arrays["codes"]))

    def ids(self, pos: np.ndarray) -> np.ndarray:
        """Tuple ids of positions ``[N, n]`` (every reachable tuple has one)."""
        return self.graph.lookup(self.graph.encode(pos))[0]

    def __call__(self, pos: np.ndarray, q: np.ndarray) -> np.ndarray:
        """``D`` of the states ``(pos [N, n], q [N])``."""
        return self.table[self.ids(pos), q]

    @property
    def finite_max(self) -> float:
        fin = self.table[np.isfinite(self.table)]
        return float(fin.max()) if fin.size else 0.0


def time_to_go(world: World, fspa: Fspa, *, max_states: int = DEFAULT_MAX_STATES,
               max_entries: int = MAX_TOGO_ENTRIES,
               predicates: BoundPredicates | None = None) -> TimeToGo:
    """The table ``D`` of the module docstring; a :class:`PlanError` when the world has more
    than ``max_states`` position tuples or the table more than ``max_entries`` entries.
    ``predicates``: ``fspa``'s predicates bound to ``world`` (a Task's), else bound here."""
    g = world_graph(world, fspa, predicates, max_states=max_states)
    g.expand_all()                                # every reachable tuple, with its edges
    dt = DeltaTable(fspa, g.predicates)
    dt.extend(g.letter_truth)
    P, Q = g.num_nodes, dt.Q
    if P * Q > max_entries:
        raise PlanError(f"the time-to-go table would have {P} position tuples x {Q} "
                        f"automaton states = {P * Q} entries (at most {max_entries})",
                        hint="use a reward without 'togo' (the default recipe's fallback is "
                        "original+phi), or a smaller world")
    final = np.asarray(dt.final, dtype=bool)
    terminal = final | np.asarray(dt.trap, dtype=bool)
    D = np.full((P, Q), np.inf)
    D[:, final] = 0.0
    live = np.flatnonzero(~terminal)
    indptr, nxt, let = g.indptr[:P + 1], g.e_next, g.e_letter
    starts = indptr[:-1]
    E = len(nxt)
    if E and (np.diff(indptr) == 0).any():  # pragma: no cover - idling is always an outcome
        raise PlanError("a position tuple of the world graph has no successor")
    delta_live = dt.table[live]                                  # [Ql, letters]
    per = max(1, _CHUNK // max(1, len(live)))
    while True:
        best = np.full((P, len(live)), np.inf)
        for lo in range(0, E, per):
            hi = min(E, lo + per)
            # the chunk's edges all belong to sources [s0, s1]
            s0 = int(np.searchsorted(starts, lo, side="right") - 1)
            s1 = int(np.searchsorted(starts, hi - 1, side="right") - 1)
            cand = D[nxt[lo:hi, None], delta_live[:, let[lo:hi]].T]   # [e, Ql]
            bounds = np.clip(starts[s0:s1 + 1], lo, hi) - lo
            red = np.minimum.reduceat(cand, bounds, axis=0)
            np.minimum(best[s0:s1 + 1], red, out=best[s0:s1 + 1])
        new = np.minimum(D[:, live], best + 1.0)
        if np.array_equal(new, D[:, live]):
            break
        D[:, live] = new
    return TimeToGo(D, g)


def exact_fits(world: World, fspa: Fspa | ProductFspa, *,
               max_states: int = DEFAULT_MAX_STATES,
               max_entries: int = MAX_TOGO_ENTRIES) -> bool:
    """Does the exact table certainly fit its bounds? A monolithic automaton, and at most
    ``max_states`` position tuples (the product of the agents' reach sizes: an upper bound
    of the reachable ones) with at most ``max_entries`` table entries. It depends only on
    the task, so the choice of ``togo: auto`` is the same on every machine."""
    if isinstance(fspa, ProductFspa):
        return False
    return exact_table_fits(world, fspa.num_states, max_states=max_states,
                            max_entries=max_entries)


def exact_table_fits(world: World, Q: int, *, max_states: int = DEFAULT_MAX_STATES,
                     max_entries: int = MAX_TOGO_ENTRIES) -> bool:
    """:func:`exact_fits` for an automaton of ``Q`` states (monolithic or not)."""
    tuples = 1
    for a in world.agents:
        tuples *= len(set(a.reach) | {a.start})
        if tuples > max_states:
            return False
    return tuples * Q <= max_entries


def togo_kind(world: World, fspa: Fspa | ProductFspa, mode: str = "auto") -> str:
    """``exact`` or ``bound``: the time-to-go the ``togo`` reward of setting ``mode``
    (``auto``, ``exact``, ``bound``) uses; ``auto`` is exact where :func:`exact_fits`."""
    if mode == "auto":
        return "exact" if exact_fits(world, fspa) else "bound"
    if mode == "exact" and isinstance(fspa, ProductFspa):
        raise PlanError("togo: exact needs the monolithic automaton; this spec's automaton is "
                        f"decomposed into {len(fspa.components)} components",
                        hint="use togo: bound (or auto), or compile with --decompose never")
    return mode


def time_to_go_of(world: World, fspa: Fspa | ProductFspa, mode: str = "auto", *,
                  predicates: BoundPredicates | None = None) -> TimeToGo | TimeToGoBound:
    """The time-to-go of the ``togo`` reward: :func:`time_to_go` or the bound of
    :mod:`tltlc.product.bound`, as :func:`togo_kind` says."""
    if togo_kind(world, fspa, mode) == "exact":
        assert isinstance(fspa, Fspa)
        return time_to_go(world, fspa, predicates=predicates)
    return time_to_go_bound(world, fspa)

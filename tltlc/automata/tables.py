"""The one automaton table: an FSPA's transition diagram as arrays, and δ evaluated on it.

Every consumer that steps many letters uses this table, built once per (FSPA, column
order): the product searches (:class:`tltlc.product.search.DeltaTable`), ``tltlc check``
(automaton equivalence), and the game's rewards (:class:`tltlc.game.rewards.FspaTables`:
δ for every letter, and the exit cubes of r_ρ and of the ``phi`` progress term), each
building its own ``CubeTable(fspa)``. ``Fspa.step`` walks the same diagram itself, one
letter at a time.

A *letter* is the truth of every predicate, as an int64 bitmask over the table's columns
(bit ``j`` = column ``j``, at most 62 columns). δ walks the diagram
(:mod:`tltlc.automata.diagram`) for many letters at once: one vectorized step per level,
never building a guard. Where a consumer needs guards as cubes (r_ρ's exit sets, the
symbolic equivalence check), a cube (a conjunction of literals) is the pair ``(care,
val)``: the bits it constrains and their values; a letter ``x`` meets it iff ``(x ^ val) &
care == 0``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike

from .fspa import Fspa  # one way only: fspa.py never imports this module (it needs numpy)

MAX_COLUMNS = 62            # letters are int64 bitmasks
_CHUNK_CELLS = 1 << 22      # (letters x cubes) evaluated at once


def cube_masks(cube: tuple[tuple[str, bool], ...], column: Mapping[str, int]) -> tuple[int, int]:
    """A DNF cube as bitmasks over predicate columns: (which bits it constrains, their values).
    A letter ``x`` (bitmask of true predicates) satisfies the cube iff ``x & care == val``."""
    care = val = 0
    for name, positive in cube:
        bit = 1 << column[name]
        care |= bit
        if positive:
            val |= bit
    return care, val


class CubeTable:
    """The guards of ``fspa`` as cubes over the columns ``names`` (default: the FSPA's own
    predicates, in order). ``names`` may hold more predicates than the FSPA reads (a world
    search's letters); every predicate of the FSPA must be among them."""

    def __init__(self, fspa: Fspa, names: Sequence[str] | None = None):
        names = tuple(fspa.predicates if names is None else names)
        self.fspa, self.names = fspa, names
        self.column = {p: j for j, p in enumerate(names)}
        missing = [p for p in fspa.predicates if p not in self.column]
        if missing:
            raise KeyError(", ".join(missing))
        if len(names) > MAX_COLUMNS:
            raise ValueError(f"{len(names)} predicates are too many for letter bitmasks "
                             f"(at most {MAX_COLUMNS})")
        self.k = len(names)
        self.Q = fspa.num_states
        self.initial = fspa.initial
        self.final = np.array([s.final for s in fspa.states], dtype=bool)
        self.trap = np.array([s.trap for s in fspa.states], dtype=bool)
        self.absorbing = np.array([s.absorbing for s in fspa.states], dtype=bool)
        d = fspa.diagram
        col = np.array([self.column[p] for p in fspa.predicates] or [0], dtype=np.int64)
        nodes = np.array(d.nodes, dtype=np.int64).reshape(-1, 3)
        self.node_col = col[nodes[:, 0]] if len(nodes) else np.zeros(0, dtype=np.int64)
        self.node_lo = nodes[:, 1].copy()
        self.node_hi = nodes[:, 2].copy()
        self.roots = np.array(d.roots, dtype=np.int64)

    # ----------------------------------------------------------------- letters
    def codes(self, truth: np.ndarray) -> np.ndarray:
        """``bool [N, k]`` truths (columns in ``names`` order) -> int64 letters ``[N]``."""
        truth = np.asarray(truth, dtype=bool)
        if self.k == 0:
            return np.zeros(truth.shape[0], dtype=np.int64)
        return truth.astype(np.int64) @ (np.int64(1) << np.arange(self.k, dtype=np.int64))

    def all_letters(self) -> np.ndarray:
        """Every letter ``0 .. 2^k - 1`` (for small ``k``)."""
        return np.arange(1 << self.k, dtype=np.int64)

    # ----------------------------------------------------------------- δ
    def _walk(self, r: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Follow references ``r`` down the diagram on letters ``x`` to their leaves;
        returns the states."""
        r = r.copy()
        live = np.nonzero(r >= 0)[0]
        while len(live):
            n = r[live]
            bit = (x[live] >> self.node_col[n]) & 1
            r[live] = np.where(bit == 1, self.node_hi[n], self.node_lo[n])
            live = live[r[live] >= 0]
        return -r - 1

    def delta(self, codes: np.ndarray) -> np.ndarray:
        """``int64 [Q, L]``: δ(q, x) for every state and every letter of ``codes [L]``."""
        codes = np.asarray(codes, dtype=np.int64)
        out = np.empty((self.Q, len(codes)), dtype=np.int64)
        if len(codes) == 0:
            return out
        step = max(1, _CHUNK_CELLS // max(1, self.Q))
        for l0 in range(0, len(codes), step):
            x = codes[l0:l0 + step]
            rr = np.repeat(self.roots, len(x))
            xx = np.tile(x, self.Q)
            out[:, l0:l0 + len(x)] = self._walk(rr, xx).reshape(self.Q, len(x))
        return out

    def step(self, q: ArrayLike, codes: ArrayLike) -> np.ndarray:
        """δ(q_i, x_i) row by row, ``q [N]``, ``codes [N]`` (no table of all letters: for
        automata with too many predicates to tabulate)."""
        q = np.asarray(q, dtype=np.int64)
        x = np.asarray(codes, dtype=np.int64)
        return self._walk(self.roots[q], x)

    # ----------------------------------------------------------------- per state
    def by_state(self) -> list[list[tuple[int, list[tuple[int, int]]]]]:
        """Per state, its edges as (target, cubes over the columns); this computes guards."""
        out: list[list[tuple[int, list[tuple[int, int]]]]] = [[] for _ in range(self.Q)]
        for e in self.fspa.edges:
            out[e.source].append((e.target, [cube_masks(c, self.column) for c in e.dnf]))
        return out

    def exit_literals(self, q: int) -> list[list[tuple[int, bool]]]:
        """The cubes of ``q``'s exits (edges to another state that is not the trap), as
        (column, positive) literals in the guard's order: D_q of r_ρ (Eq. 2)."""
        out = []
        for e in self.fspa.outgoing(q):
            if e.target == q or self.fspa.states[e.target].trap:
                continue
            out += [[(self.column[a], v) for a, v in cube] for cube in e.dnf]
        return out

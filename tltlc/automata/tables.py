"""The one automaton table: an FSPA's guards as bitmask cubes, and δ evaluated on them.

Every consumer that steps an automaton uses this table, built once per (FSPA, column
order): ``Fspa.step``, the product searches (:class:`tltlc.product.search.DeltaTable`),
``tltlc check`` (automaton equivalence), and the game's rewards
(:class:`tltlc.game.rewards.FspaTables`: δ for every letter, and the exit cubes of r_ρ and
of the ``phi`` progress term).

A *letter* is the truth of every predicate, as an int64 bitmask over the table's columns
(bit ``j`` = column ``j``, at most 62 columns). A cube (a conjunction of literals) is the
pair ``(care, val)``: the bits it constrains and their values. A letter ``x`` meets it iff
``(x ^ val) & care == 0``. A guard is a disjunction of cubes (its DNF), and the guards of
a state's edges partition the letters, since compiled FSPAs are deterministic and complete.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

if TYPE_CHECKING:  # fspa.py imports this module
    from .fspa import Fspa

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
        care: list[int] = []
        val: list[int] = []
        starts: list[int] = []
        self.edge_cubes: list[list[tuple[int, int]]] = []   # per edge, its cubes
        for e in fspa.edges:
            starts.append(len(care))
            cubes = [cube_masks(cube, self.column) for cube in e.dnf]
            self.edge_cubes.append(cubes)
            for c, v in cubes:
                care.append(c)
                val.append(v)
        self.care = np.array(care, dtype=np.int64)       # per cube, all edges in file order
        self.val = np.array(val, dtype=np.int64)
        self.starts = np.array(starts, dtype=np.int64)   # each edge's first cube
        self.source = np.array([e.source for e in fspa.edges], dtype=np.int64)
        self.target = np.array([e.target for e in fspa.edges], dtype=np.int64)
        self._padded: tuple[np.ndarray, ...] | None = None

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
    def delta(self, codes: np.ndarray) -> np.ndarray:
        """``int64 [Q, L]``: δ(q, x) for every state and every letter of ``codes [L]``
        (-1 where no guard holds, which a compiled FSPA never leaves)."""
        codes = np.asarray(codes, dtype=np.int64)
        out = np.full((self.Q, len(codes)), -1, dtype=np.int64)
        if len(self.care) == 0 or len(codes) == 0:
            return out
        step = max(1, _CHUNK_CELLS // len(self.care))
        for l0 in range(0, len(codes), step):
            x = codes[l0:l0 + step]
            meets = ((x[:, None] ^ self.val[None, :]) & self.care[None, :]) == 0
            holds = np.logical_or.reduceat(meets, self.starts, axis=1)   # [L, edges]
            li, ei = np.nonzero(holds)
            out[self.source[ei], l0 + li] = self.target[ei]
        return out

    def _pad(self) -> tuple[np.ndarray, ...]:
        """Per state, its cubes padded to the widest state: care, val, target, valid."""
        if self._padded is None:
            per: list[list[tuple[int, int, int]]] = [[] for _ in range(self.Q)]
            for e, cubes in enumerate(self.edge_cubes):
                q, t = int(self.source[e]), int(self.target[e])
                per[q] += [(c, v, t) for c, v in cubes]
            width = max(1, max(len(p) for p in per))
            care = np.zeros((self.Q, width), dtype=np.int64)
            val = np.zeros((self.Q, width), dtype=np.int64)
            tgt = np.zeros((self.Q, width), dtype=np.int64)
            valid = np.zeros((self.Q, width), dtype=bool)
            for q, row in enumerate(per):
                for j, (c, v, t) in enumerate(row):
                    care[q, j], val[q, j], tgt[q, j], valid[q, j] = c, v, t, True
            self._padded = (care, val, tgt, valid)
        return self._padded

    def step(self, q: ArrayLike, codes: ArrayLike) -> np.ndarray:
        """δ(q_i, x_i) row by row, ``q [N]``, ``codes [N]`` (no table of all letters: for
        automata with too many predicates to tabulate). -1 where no guard holds."""
        care, val, tgt, valid = self._pad()
        q = np.asarray(q, dtype=np.int64)
        x = np.asarray(codes, dtype=np.int64)[:, None]
        meets = (((x ^ val[q]) & care[q]) == 0) & valid[q]
        first = meets.argmax(axis=1)
        out = tgt[q, first]
        out[~meets[np.arange(len(q)), first]] = -1
        return out

    # ----------------------------------------------------------------- per state
    def by_state(self) -> list[list[tuple[int, list[tuple[int, int]]]]]:
        """Per state, its edges as (target, cubes)."""
        out: list[list[tuple[int, list[tuple[int, int]]]]] = [[] for _ in range(self.Q)]
        for e, cubes in enumerate(self.edge_cubes):
            out[int(self.source[e])].append((int(self.target[e]), cubes))
        return out

    def exit_literals(self, q: int) -> list[list[tuple[int, bool]]]:
        """The cubes of ``q``'s exits (edges to another state that is not the trap), as
        (column, positive) literals in the guard's order: D_q of r_ρ (Eq. 2)."""
        out = []
        for e in self.fspa.edges:
            if e.source != q or e.target == q or self.fspa.states[e.target].trap:
                continue
            out += [[(self.column[a], v) for a, v in cube] for cube in e.dnf]
        return out

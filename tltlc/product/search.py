"""The team's world as a graph of position tuples, δ as a table, and the product search.

The dynamics are those of :mod:`tltlc.product.dynamics` (the env's tables, one global clock):
each step every agent moves to a neighbour inside its reach, stays (ε), or stays and serves
one of its requests; ``x_{t+1}`` = (positions, the set of requests finished *at* this step).
The FSPA reads every state: ``q_0 = δ(q_init, x_0)`` with ``x_0`` = (starts, nothing
finished) and ``q_{t+1} = δ(q_t, x_{t+1})``. An episode ends in a final state (success), in
the trap, or at the horizon.

Everything is vectorized with numpy:

- :class:`WorldGraph` explores the team's position tuples level by level (earliest arrival),
  with the joint actions of *distinct outcomes* only (each agent's actions are first reduced
  to its distinct (target, request) pairs per vertex, then joint outcomes are deduplicated by
  (next positions, finished set)). Each outcome carries its *letter*, the truth of the
  automaton's predicates as an int bitmask, numbered densely. The predicates come bound
  (a :class:`~tltlc.task.Task`'s, bound once); :func:`world_graph` binds an FSPA's own
  parsed predicates only for a caller that has none.
- :class:`DeltaTable` is δ as an array ``[Q, letters]``, filled by evaluating the guards'
  DNF cubes on the letters the world produces (never all ``2^k`` of them).
- :class:`ProductSearch` searches over (position tuple, q, ...), encoding each state as one
  int64 and deduplicating with ``np.unique``.

Its users: :mod:`tltlc.product.plan` (the minimum-makespan team plan) and
:mod:`tltlc.product.reach` (the FSPA edges the world can take, and J over only them).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from ..automata.fspa import Fspa
from ..automata.tables import CubeTable
from ..errors import PlanError
from ..limits import count_text
from ..logic import syntax as S
from ..resources import Part, budget
from ..world.model import World
from ..world.predicates import BoundPredicates, bind_atoms, bind_predicates
from .dynamics import Dynamics
from .limits import DEFAULT_MAX_STATES

if TYPE_CHECKING:
    from ..automata.product import ProductFspa

MAX_PREDICATES = 62  # letters are int64 bitmasks
_CHUNK_ROWS = 1 << 21  # rows of (frontier x joint outcome) handled at once
_DENSE_TUPLES = 1 << 24  # position tuples up to this: a dense code -> id array
_DENSE_SEEN = 1 << 26   # product codes up to this: a dense visited bitmap


# Memory of the searches, in bytes (docs/learning.md, "Resource preflight"). Up front a
# search counts what it allocates at once (the dense code table, the letter table); as it
# grows, before each level, what that level allocates: the estimate is then what the process
# holds plus the level (tltlc.resources.estimate), within [0.5, 2] of the measured peak
# (ru_maxrss) on specs/suite, specs/paper and specs/warehouse (benchmarks/preflight.py).
NODE_BYTES = 64        # + 8 per agent: a position tuple's row, its CSR pointer, its code
STATE_BYTES = 48       # a product state: the visited set, the plan's level arrays
TRANSITION_BYTES = 96  # a frontier's transition: rep, eidx, nid, letter, q', code, dedup
_SEARCH = "the world search"
_CHANGE = "--max-states (or use a smaller world or a shorter horizon)"


def _row_bytes(n: int, k: int, requests: int) -> int:
    """An outcome row of a level's expansion: source, positions, bits, truth, letter, code,
    target (8 bytes each, positions and truth per agent and predicate) and its edge."""
    return 8 * (2 * n + k) + requests + 96


def _chunk_bytes(n: int) -> int:
    """A row of one chunk of joint actions before deduplication (:meth:`WorldGraph._outcomes`)."""
    return 8 * (5 * n + 6)


def _check_memory(what: str, need: int, factors: str, held: int) -> None:
    b = budget()
    if b is not None:
        parts = [Part(what, need, factors, _CHANGE, "--max-states")]
        if held:
            parts.append(Part("the arrays the search holds", held, "so far", _CHANGE,
                              "--max-states", held=True))
        b.check(_SEARCH, parts)


def _limit_error(what: str, max_states: int) -> PlanError:
    return PlanError(f"the world search explored more than {max_states} {what}",
                     hint="raise --max-states, shorten the horizon, or use a smaller world")


# ------------------------------------------------------------------------ world graph


def bound_predicates(world: World, fspa: Fspa | ProductFspa,
                     predicates: BoundPredicates | None = None) -> BoundPredicates:
    """``fspa``'s predicates bound to ``world``: ``predicates`` where the caller has them
    (a :class:`~tltlc.task.Task`'s, bound once), else its parsed predicates bound here."""
    if predicates is not None:
        return predicates
    return bind_atoms(fspa.predicate_nodes, world, fspa.predicates)


def world_graph(world: World, fspa: Fspa, predicates: BoundPredicates | None = None, *,
                max_states: int = DEFAULT_MAX_STATES) -> WorldGraph:
    """The :class:`WorldGraph` whose letters are ``fspa``'s predicates: ``predicates`` where
    the caller has them bound (a :class:`~tltlc.task.Task`'s), else ``fspa``'s parsed
    predicates, bound by the graph."""
    if predicates is not None:
        return WorldGraph(world, predicates, max_states=max_states)
    return WorldGraph(world, fspa.predicates, max_states=max_states,
                      atoms=fspa.predicate_nodes)


class WorldGraph:
    """The team's reachable position tuples, discovered breadth-first (ids in BFS order),
    and their distinct-outcome successors ``(next id, letter id, finished bitmask)`` in
    compressed rows. Levels are expanded on demand (:meth:`ensure_level`).

    ``predicates`` are the letters' columns: bound already (:class:`BoundPredicates`), or
    texts that the graph binds to ``world``, from their parsed nodes ``atoms`` where given
    (an FSPA's ``predicate_nodes``), else from the texts parsed."""

    def __init__(self, world: World, predicates: Sequence[str] | BoundPredicates, *,
                 max_states: int = DEFAULT_MAX_STATES,
                 atoms: Sequence[S.Predicate] | None = None):

        self.world = world
        self.max_states = int(max_states)
        bound: BoundPredicates | None = None
        if isinstance(predicates, BoundPredicates):
            bound, self.predicates = predicates, tuple(predicates.names)
        else:
            self.predicates = tuple(predicates)
        self.k = len(self.predicates)
        if self.k > MAX_PREDICATES:
            raise PlanError(f"the automaton has {self.k} predicates; the world search supports "
                            f"at most {MAX_PREDICATES}")
        self.dyn = Dynamics.of(world)
        self._any_of = np.array([s for s, r in enumerate(world.requests) if r.any_of],
                                dtype=np.int64)
        if bound is None:
            bound = (bind_predicates(list(self.predicates), world) if atoms is None
                     else bind_atoms(atoms, world, self.predicates))
        self.bound = bound
        n = self.n = len(world.agents)
        if n == 0:
            raise PlanError(f"world {world.name!r} has no agents")

        V = world.graph.num_vertices
        self._init_codes(world, V)
        self._init_choices(V)
        total = self.num_tuples
        b = budget()
        if b is not None:  # before the first allocation that grows with the world
            b.check(_SEARCH, self.memory_parts())

        # letters
        self._bitw = (np.int64(1) << np.arange(self.k, dtype=np.int64)) if self.k else \
            np.zeros(0, dtype=np.int64)
        self._letter_of_code: dict[int, int] = {}
        self._letter_lut = np.full(1 << self.k, -1, dtype=np.int64) if self.k <= 20 else None
        self._letters: list[np.ndarray] = []
        self.letter_truth = np.zeros((0, self.k), dtype=bool)

        # nodes and edges
        starts = np.array([a.start for a in world.agents], dtype=np.int64)
        self.pos = starts[None, :].copy()
        self.level_start = [0, 1]  # ids of level t: [level_start[t], level_start[t + 1])
        # position code -> id: a dense array for small worlds, else sorted codes
        self._dense_ids = (np.full(total, -1, dtype=np.int64) if total <= _DENSE_TUPLES
                           else None)
        if self._dense_ids is not None:
            self._dense_ids[self.encode(self.pos)] = 0
        self._codes_sorted = self.encode(self.pos)
        self._ids_sorted = np.zeros(1, dtype=np.int64)
        self.indptr = np.zeros(1, dtype=np.int64)
        self.e_next = np.zeros(0, dtype=np.int64)
        self.e_letter = np.zeros(0, dtype=np.int64)
        self.e_bits = np.zeros(0, dtype=np.int64)
        self.expanded_levels = 0  # levels 0 .. expanded_levels-1 have their edges
        none = np.zeros((1, len(world.requests)), dtype=bool)
        self.initial_letter = int(self._letter_ids(self._truth(starts[None, :], none))[0])

    def _init_codes(self, world: World, V: int) -> None:
        """Position tuple codes: mixed radix over each agent's reach index."""
        n = self.n
        self._rindex = np.full((n, V), -1, dtype=np.int64)
        self._reach = []
        radix = []
        for i, ag in enumerate(world.agents):
            r = np.array(sorted(set(ag.reach) | {ag.start}), dtype=np.int64)
            self._reach.append(r)
            self._rindex[i, r] = np.arange(len(r))
            radix.append(len(r))
        self._radix = np.array(radix, dtype=np.int64)
        total = 1
        for size in radix:   # stops at the bound: 5000 agents' product has ~5000 digits
            total *= size
            if total >= 1 << 62:
                break
        if total >= 1 << 62:
            raise PlanError(f"world {world.name!r}: more than {count_text(total)} position "
                            "tuples are too many to index")
        self.num_tuples = total
        self._mult = np.ones(n, dtype=np.int64)
        for i in range(n - 2, -1, -1):
            self._mult[i] = self._mult[i + 1] * self._radix[i + 1]


    def _init_choices(self, V: int) -> None:
        """Each agent's distinct local choices per vertex (move target, served request)."""
        dyn, n = self.dyn, self.n
        reps: list[list[list[int]]] = []
        for i in range(n):
            per_v = []
            for v in range(V):
                seen: dict[tuple[int, int], int] = {}
                for a in range(int(dyn.num_actions[i])):
                    key = (int(dyn.move[i, v, a]), int(dyn.serve[i, v, a]))
                    seen.setdefault(key, a)
                per_v.append(sorted(seen.values()))
            reps.append(per_v)
        self._lmax = [max(len(x) for x in reps[i]) for i in range(n)]
        self._opt = [np.full((V, self._lmax[i]), -1, dtype=np.int64) for i in range(n)]
        for i in range(n):
            for v in range(V):
                self._opt[i][v, : len(reps[i][v])] = reps[i][v]
        self._cnt = [np.array([len(x) for x in reps[i]], dtype=np.int64) for i in range(n)]
        self.num_joint = int(np.prod(self._lmax))  # an upper bound of outcomes per tuple


    # -- memory
    def memory_parts(self) -> list[Part]:
        """The arrays the graph allocates at once, before its first level: the dense code ->
        id table (up to 2^24 position tuples) and the letter lookup table (up to 20
        predicates). Its levels are checked as they are expanded (:meth:`_check_level`)."""
        T = self.num_tuples
        dense = 8 * T if T <= _DENSE_TUPLES else 0
        lut = 8 << self.k if self.k <= 20 else 0
        return [Part("the world graph's code table", dense + lut,
                     f"8 bytes x {T} position tuples + 8 bytes x 2^{self.k} letters"
                     if lut else f"8 bytes x {T} position tuples", _CHANGE, "--max-states")]

    def held_bytes(self) -> int:
        """The bytes of the arrays the graph holds now."""
        arrays = (self.pos, self._dense_ids, self._codes_sorted, self._ids_sorted,
                  self.indptr, self.e_next, self.e_letter, self.e_bits, self.letter_truth)
        return sum(a.nbytes for a in arrays if a is not None)

    # -- encoding
    def lookup(self, codes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The ids of position codes (:meth:`encode`) and whether each is known (-1 if
        not)."""
        return lookup_codes(self._dense_ids, self._codes_sorted, self._ids_sorted, codes)

    @property
    def num_nodes(self) -> int:
        return self.pos.shape[0]

    def encode(self, pos: np.ndarray) -> np.ndarray:
        idx = self._rindex[np.arange(self.n)[None, :], pos]
        return idx @ self._mult

    def _truth(self, pos: np.ndarray, finished: np.ndarray) -> np.ndarray:
        t = np.asarray(self.bound.truth(pos, finished), dtype=bool)
        if t.shape != (pos.shape[0], self.k):
            raise PlanError(f"the predicates of world {self.world.name!r} gave an array of "
                            f"shape {list(t.shape)}, expected {[pos.shape[0], self.k]}")
        return t

    def _letter_ids(self, truth: np.ndarray) -> np.ndarray:
        codes = truth.astype(np.int64) @ self._bitw if self.k else \
            np.zeros(truth.shape[0], dtype=np.int64)
        lut = self._letter_lut
        if lut is not None:
            ids = lut[codes]
            missing = ids < 0
            if missing.any():
                self._register(np.unique(codes[missing]))
                ids = lut[codes]
            return ids
        uniq, inv = np.unique(codes, return_inverse=True)
        self._register(uniq)
        return np.array([self._letter_of_code[c] for c in uniq.tolist()],
                        dtype=np.int64)[inv.reshape(-1)]

    def _register(self, uniq: np.ndarray) -> None:
        """Number the new letter codes among ``uniq`` (sorted, distinct)."""
        fresh = [c for c in uniq.tolist() if c not in self._letter_of_code]
        if not fresh:
            return
        for c in fresh:
            lid = self._letter_of_code[c] = len(self._letter_of_code)
            if self._letter_lut is not None:
                self._letter_lut[c] = lid
        new_codes = np.array(fresh, dtype=np.int64)
        rows = ((new_codes[:, None] >> np.arange(self.k, dtype=np.int64)) & 1).astype(bool)
        self.letter_truth = np.concatenate([self.letter_truth, rows.reshape(len(fresh), self.k)])

    @property
    def num_letters(self) -> int:
        return len(self._letter_of_code)

    # -- expansion
    def ensure_level(self, t: int) -> None:
        """Make sure nodes of levels ``0..t`` have their successors."""
        while self.expanded_levels <= t:
            self._expand_level(self.expanded_levels)

    def expand_all(self) -> None:
        """Discover every reachable position tuple, with its successors: levels until one
        is empty."""
        level = 0
        while True:
            self.ensure_level(level)
            if self.level_start[level + 1] == self.level_start[level]:
                return
            level += 1

    def level_ids(self, t: int) -> np.ndarray:
        return np.arange(self.level_start[t], self.level_start[t + 1], dtype=np.int64)

    def _expand_level(self, t: int) -> None:
        lo, hi = self.level_start[t], self.level_start[t + 1]
        if hi == lo:  # every tuple was reached earlier: nothing new at this level
            self.level_start.append(self.num_nodes)
            self.expanded_levels = t + 1
            return
        pos = self.pos[lo:hi]
        J = self.num_joint
        per = max(1, _CHUNK_ROWS // max(J, 1))
        if budget() is not None:
            self._check_level(t, pos, per)
        srcs, nps, bits_l = [], [], []
        for c0 in range(0, pos.shape[0], per):
            s, p, b = self._outcomes(pos[c0:c0 + per])
            srcs.append(s + c0)
            nps.append(p)
            bits_l.append(b)
        src = np.concatenate(srcs)
        npos = np.concatenate(nps)
        bits = np.concatenate(bits_l)
        finished = self.dyn.finished_bool(bits) if len(self.world.requests) else \
            np.zeros((len(bits), 0), dtype=bool)
        letters = self._letter_ids(self._truth(npos, finished)) if len(src) else \
            np.zeros(0, dtype=np.int64)
        # ids of the targets; new position tuples become level t + 1
        codes = self.encode(npos)
        target, known = self.lookup(codes)
        fresh_codes, first_idx, inv = np.unique(codes[~known], return_index=True,
                                                return_inverse=True)
        base = self.num_nodes
        if len(fresh_codes):
            if base + len(fresh_codes) > self.max_states:
                raise _limit_error("team position tuples", self.max_states)
            # ids in order of first appearance, so the numbering follows the search order
            order = np.argsort(first_idx, kind="stable")
            rank = np.empty_like(order)
            rank[order] = np.arange(len(order))
            target[~known] = base + rank[inv.reshape(-1)]
            new_pos = npos[~known][first_idx[order]]
            self.pos = np.concatenate([self.pos, new_pos])
            new_ids = base + rank
            if self._dense_ids is not None:
                self._dense_ids[fresh_codes] = new_ids
            else:
                allc = np.concatenate([self._codes_sorted, fresh_codes])
                alli = np.concatenate([self._ids_sorted, new_ids])
                o = np.argsort(allc, kind="stable")
                self._codes_sorted, self._ids_sorted = allc[o], alli[o]
        self.level_start.append(self.num_nodes)
        # compressed rows (src is sorted: outcomes are produced per source in order)
        counts = np.bincount(src, minlength=hi - lo).astype(np.int64)
        self.indptr = np.concatenate([self.indptr, self.indptr[-1] + np.cumsum(counts)])
        self.e_next = np.concatenate([self.e_next, target])
        self.e_letter = np.concatenate([self.e_letter, letters])
        self.e_bits = np.concatenate([self.e_bits, bits])
        self.expanded_levels = t + 1

    def _check_level(self, t: int, pos: np.ndarray, per: int) -> None:
        """Before expanding level ``t``: what the graph holds plus what the expansion will
        allocate (its joint actions, counted exactly) must fit the budget."""
        raw = np.ones(pos.shape[0], dtype=np.float64)
        for i in range(self.n):
            raw *= self._cnt[i][pos[:, i]]
        rows = int(raw.sum())
        chunk = min(rows, per * self.num_joint)
        row = _row_bytes(self.n, self.k, len(self.world.requests))
        need = rows * row + chunk * _chunk_bytes(self.n) + 24 * len(self.e_next)
        _check_memory(f"the expansion of world level {t}", need,
                      f"{rows} joint actions x {row} bytes + a chunk of {chunk} x "
                      f"{_chunk_bytes(self.n)} + a copy of the edges", self.held_bytes())

    def _outcomes(self, pos: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Distinct (source, next positions, finished bitmask) for a batch of tuples: the
        product of each agent's valid local choices at its vertex (mixed radix per source),
        without the rows where a shared serve does not finish (the same as ε)."""
        B, n = pos.shape[0], self.n
        cnt = np.stack([self._cnt[i][pos[:, i]] for i in range(n)], axis=1)  # [B, n]
        stride = np.ones((B, n), dtype=np.int64)
        for i in range(n - 2, -1, -1):
            stride[:, i] = stride[:, i + 1] * cnt[:, i + 1]
        total = stride[:, 0] * cnt[:, 0]
        src = np.repeat(np.arange(B, dtype=np.int64), total)
        k = np.arange(len(src), dtype=np.int64) - np.repeat(np.cumsum(total) - total, total)
        rows_pos = pos[src]
        act = np.empty_like(rows_pos)
        for i in range(n):
            d = (k // stride[src, i]) % cnt[src, i]
            act[:, i] = self._opt[i][rows_pos[:, i], d]
        npos, bits = self.dyn.step(rows_pos, act)
        npos = np.asarray(npos, dtype=np.int64)
        bits = np.asarray(bits, dtype=np.int64)
        # Local choices are distinct per agent, so two rows can only have the same outcome
        # when an agent's serve of a shared request does not finish: that row equals the
        # one with the agent choosing ε instead, which is also enumerated. Drop it.
        srv = self.dyn.serve[np.arange(n)[None, :], rows_pos, act]
        failed = (srv >= 0) & (((bits[:, None] >> np.maximum(srv, 0)) & 1) == 0)
        keep = ~failed.any(axis=1)
        if self._any_of.size:
            # two owners serving one serve: any request in the same step: the same outcome
            # as the first of them serving and the others choosing ε; keep that row only
            dup = np.isin(srv, self._any_of)
            for i in range(1, n):
                keep &= ~(dup[:, i] & (srv[:, :i] == srv[:, i:i + 1]).any(axis=1))
        return src[keep], npos[keep], bits[keep]


def lookup_codes(dense: np.ndarray | None, codes_sorted: np.ndarray, ids_sorted: np.ndarray,
                 codes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The ids of position ``codes`` and whether each is known (-1 if not): from the
    ``dense`` table of ids by code where there is one, else by binary search in the sorted
    codes (``ids_sorted[k]``: the id of ``codes_sorted[k]``)."""
    if dense is not None:
        ids = dense[codes]
        return ids, ids >= 0
    at = np.minimum(np.searchsorted(codes_sorted, codes), len(codes_sorted) - 1)
    known = codes_sorted[at] == codes
    return np.where(known, ids_sorted[at], -1), known


# ------------------------------------------------------------------------ delta table


class DeltaTable:
    """δ of an FSPA as ``table[q, letter id]`` over the letters of a :class:`WorldGraph`
    (or any list of letters over ``names``), filled lazily as letters appear, from the
    automaton's one stepping table (:class:`tltlc.automata.tables.CubeTable`)."""

    def __init__(self, fspa: Fspa, names: Sequence[str]):
        self.fspa = fspa
        try:
            self.cubes = CubeTable(fspa, names)
        except KeyError as exc:
            raise PlanError(f"the automaton reads predicates the search does not evaluate: "
                            f"{exc.args[0]}") from None
        except ValueError:
            raise PlanError(f"{len(names)} predicates are too many for letter bitmasks "
                            f"(at most {MAX_PREDICATES})") from None
        t = self.cubes
        self.Q, self.initial, self.k = t.Q, t.initial, t.k
        self.final, self.trap, self.absorbing = t.final, t.trap, t.absorbing
        self.table = np.zeros((self.Q, 0), dtype=np.int64)

    def extend(self, letter_truth: np.ndarray) -> None:
        """Fill the columns of letters ``table.shape[1] .. len(letter_truth)-1``."""
        done = self.table.shape[1]
        new = np.asarray(letter_truth[done:], dtype=bool)
        if new.shape[0] == 0:
            return
        cols = self.cubes.delta(self.cubes.codes(new))
        if (cols < 0).any():  # pragma: no cover - guards of an FSPA cover every letter
            raise PlanError("the automaton's guards do not cover a letter of the world")
        self.table = np.concatenate([self.table, cols], axis=1)

    def step(self, q: np.ndarray | int, letters: np.ndarray | int) -> np.ndarray:
        return self.table[q, letters]


# ---------------------------------------------------------------------- product search


class ProductSearch:
    """Breadth-first search over (position tuple id, q_1, ..., q_m) for FSPAs on one world
    graph. States are int64 codes ``id * M + mixed(q)``; levels are earliest arrival."""

    def __init__(self, graph: WorldGraph, tables: Sequence[DeltaTable], max_states: int):
        self.g = graph
        self.tables = list(tables)
        self.max_states = int(max_states)
        self.M = 1
        for t in self.tables:
            self.M *= t.Q
        if (graph.max_states + 1) * self.M >= 1 << 62:
            raise PlanError("the product of the world and the automata is too large to index",
                            hint="lower --max-states")
        self.count = 0  # states seen
        self._seen: np.ndarray | None = np.zeros(0, dtype=bool)  # dense bitmap, or None
        self._visited = np.zeros(0, dtype=np.int64)             # else sorted codes

    @property
    def explored(self) -> int:
        return self.count

    def sync(self) -> None:
        for t in self.tables:
            t.extend(self.g.letter_truth)

    def encode(self, pid: np.ndarray, qs: Sequence[np.ndarray]) -> np.ndarray:
        code = pid.astype(np.int64)
        for t, q in zip(self.tables, qs, strict=True):
            code = code * t.Q + q
        return code

    def initial(self) -> tuple[np.ndarray, list[np.ndarray]]:
        self.sync()
        L0 = self.g.initial_letter
        pid = np.zeros(1, dtype=np.int64)
        qs = [np.array([t.table[t.initial, L0]], dtype=np.int64) for t in self.tables]
        self.new_states(self.encode(pid, qs))
        return pid, qs

    def successors(self, level: int, pid: np.ndarray, qs: Sequence[np.ndarray]):
        """All transitions out of a frontier at ``level``: (frontier index, edge index,
        next id, next qs); duplicates and visited targets included."""
        g = self.g
        g.ensure_level(level)
        self.sync()
        start = g.indptr[pid]
        deg = g.indptr[pid + 1] - start
        total = int(deg.sum())
        if budget() is not None:
            held = g.held_bytes() + self._visited.nbytes + STATE_BYTES * self.count + (
                0 if self._seen is None else self._seen.nbytes)
            _check_memory(f"the transitions of level {level}", total * TRANSITION_BYTES,
                          f"{total} transitions x {TRANSITION_BYTES} bytes", held)
        rep = np.repeat(np.arange(len(pid), dtype=np.int64), deg)
        eidx = np.repeat(start - np.cumsum(deg) + deg, deg) + np.arange(total, dtype=np.int64)
        nid = g.e_next[eidx]
        let = g.e_letter[eidx]
        nqs = [t.table[q[rep], let] for t, q in zip(self.tables, qs, strict=True)]
        return rep, eidx, nid, nqs

    def new_states(self, codes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Indices (first occurrences, in order) of the codes not seen before, and marks
        them seen; the search limit applies to the total."""
        if self._seen is not None:
            need = self.g.num_nodes * self.M
            if need > len(self._seen):
                if need > _DENSE_SEEN:  # too large for a bitmap: switch to sorted codes
                    self._visited = np.flatnonzero(self._seen).astype(np.int64)
                    self._seen = None
                else:
                    grown = np.zeros(max(need, 2 * len(self._seen)), dtype=bool)
                    grown[: len(self._seen)] = self._seen
                    self._seen = grown
        if self._seen is not None:
            cand = np.flatnonzero(~self._seen[codes])
            uniq, first = np.unique(codes[cand], return_index=True)
            first = cand[first]
        else:
            uniq, first = np.unique(codes, return_index=True)
            fresh = ~np.isin(uniq, self._visited, assume_unique=True)
            uniq, first = uniq[fresh], first[fresh]
        if self.count + len(uniq) > self.max_states:
            raise _limit_error("(positions, automaton state) pairs", self.max_states)
        if self._seen is not None:
            self._seen[uniq] = True
        else:
            self._visited = np.union1d(self._visited, uniq)
        self.count += len(uniq)
        order = np.argsort(first, kind="stable")
        return first[order], uniq[order]

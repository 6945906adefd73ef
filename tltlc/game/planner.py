"""Exact team planning in a world: breadth-first search over (team positions, FSPA state).

The dynamics are those of :mod:`tltlc.game.dynamics` (the env's tables, one global clock):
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
  automaton's predicates (``bind_predicates``) as an int bitmask, numbered densely.
- :class:`DeltaTable` is δ as an array ``[Q, letters]``, filled by evaluating the guards'
  DNF cubes on the letters the world produces (never all ``2^k`` of them).
- product searches over (position tuple, q, ...) encode each state as one int64 and
  deduplicate with ``np.unique``.

:func:`plan` is the minimum-makespan team plan (docs/check.md); :func:`world_edges` and
:func:`world_energy` are the FSPA edges the world can take and the energy J over only them
(``energy.world.json``).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..automata.energy import Energy, Weights, energy, energy_json
from ..automata.fspa import Fspa, cube_masks
from ..errors import PlanError
from ..world.model import World

DEFAULT_MAX_STATES = 2_000_000
MAX_PREDICATES = 62  # letters are int64 bitmasks
_CHUNK_ROWS = 1 << 21  # rows of (frontier x joint outcome) handled at once
_DENSE_TUPLES = 1 << 24  # position tuples up to this: a dense code -> id array
_DENSE_SEEN = 1 << 26   # product codes up to this: a dense visited bitmap


def _limit_error(what: str, max_states: int) -> PlanError:
    return PlanError(f"the world search explored more than {max_states} {what}",
                     hint="raise --max-states, shorten the horizon, or use a smaller world")


# ------------------------------------------------------------------------ world graph


class WorldGraph:
    """The team's reachable position tuples, discovered breadth-first (ids in BFS order),
    and their distinct-outcome successors ``(next id, letter id, finished bitmask)`` in
    compressed rows. Levels are expanded on demand (:meth:`ensure_level`)."""

    def __init__(self, world: World, predicates: Sequence[str], *,
                 max_states: int = DEFAULT_MAX_STATES):
        from ..world.predicates import bind_predicates
        from .dynamics import Dynamics

        self.world = world
        self.max_states = int(max_states)
        self.predicates = tuple(predicates)
        self.k = len(self.predicates)
        if self.k > MAX_PREDICATES:
            raise PlanError(f"the automaton has {self.k} predicates; the world search supports "
                            f"at most {MAX_PREDICATES}")
        self.dyn = Dynamics.of(world)
        self.bound = bind_predicates(list(self.predicates), world)
        n = self.n = len(world.agents)
        if n == 0:
            raise PlanError(f"world {world.name!r} has no agents")

        # position tuple code: mixed radix over each agent's reach index
        V = world.graph.num_vertices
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
        for size in radix:
            total *= size
        if total >= 1 << 62:
            raise PlanError(f"world {world.name!r}: {total} position tuples are too many to index")
        self.num_tuples = total
        self._mult = np.ones(n, dtype=np.int64)
        for i in range(n - 2, -1, -1):
            self._mult[i] = self._mult[i + 1] * self._radix[i + 1]

        # each agent's distinct local choices per vertex (move target, served request)
        dyn = self.dyn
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

    # -- encoding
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
        self.letter_truth = np.concatenate([self.letter_truth, rows.reshape(-1, self.k)])

    @property
    def num_letters(self) -> int:
        return len(self._letter_of_code)

    # -- expansion
    def ensure_level(self, t: int) -> None:
        """Make sure nodes of levels ``0..t`` have their successors."""
        while self.expanded_levels <= t:
            self._expand_level(self.expanded_levels)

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
        if self._dense_ids is not None:
            target = self._dense_ids[codes]
            known = target >= 0
        else:
            pos_in = np.searchsorted(self._codes_sorted, codes)
            pos_in = np.minimum(pos_in, len(self._codes_sorted) - 1)
            known = self._codes_sorted[pos_in] == codes
            target = np.where(known, self._ids_sorted[pos_in], -1)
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
        return src[keep], npos[keep], bits[keep]


# ------------------------------------------------------------------------ delta table


class DeltaTable:
    """δ of an FSPA as ``table[q, letter id]`` over the letters of a :class:`WorldGraph`
    (or any list of letters over ``names``), filled lazily as letters appear."""

    def __init__(self, fspa: Fspa, names: Sequence[str]):
        self.fspa = fspa
        col = {p: i for i, p in enumerate(names)}
        missing = [p for p in fspa.predicates if p not in col]
        if missing:
            raise PlanError(f"the automaton reads predicates the search does not evaluate: "
                            f"{', '.join(missing)}")
        if len(names) > MAX_PREDICATES:
            raise PlanError(f"{len(names)} predicates are too many for letter bitmasks "
                            f"(at most {MAX_PREDICATES})")
        self.Q = fspa.num_states
        self.initial = fspa.initial
        self.final = np.array([s.final for s in fspa.states], dtype=bool)
        self.trap = np.array([s.trap for s in fspa.states], dtype=bool)
        self.absorbing = np.array([s.absorbing for s in fspa.states], dtype=bool)
        self.k = len(names)
        care: list[int] = []
        val: list[int] = []
        starts: list[int] = []
        src: list[int] = []
        tgt: list[int] = []
        for e in fspa.edges:
            starts.append(len(care))
            src.append(e.source)
            tgt.append(e.target)
            for cube in e.dnf:
                c, v = cube_masks(cube, col)
                care.append(c)
                val.append(v)
        self._care = np.array(care, dtype=np.int64)
        self._val = np.array(val, dtype=np.int64)
        self._starts = np.array(starts, dtype=np.int64)
        self._src = np.array(src, dtype=np.int64)
        self._tgt = np.array(tgt, dtype=np.int64)
        self.table = np.zeros((self.Q, 0), dtype=np.int64)

    def extend(self, letter_truth: np.ndarray) -> None:
        """Fill the columns of letters ``table.shape[1] .. len(letter_truth)-1``: a letter
        (bitmask ``x``) meets a cube (care mask ``c``, values ``v``) iff ``(x ^ v) & c == 0``."""
        done = self.table.shape[1]
        new = np.asarray(letter_truth[done:], dtype=bool)
        if new.shape[0] == 0:
            return
        codes = new.astype(np.int64) @ (np.int64(1) << np.arange(self.k, dtype=np.int64)) \
            if self.k else np.zeros(new.shape[0], dtype=np.int64)
        cols = np.full((self.Q, new.shape[0]), -1, dtype=np.int64)
        step = max(1, (1 << 22) // max(1, len(self._care)))
        for l0 in range(0, len(codes), step):
            x = codes[l0:l0 + step]
            meets = ((x[:, None] ^ self._val[None, :]) & self._care[None, :]) == 0
            holds = np.logical_or.reduceat(meets, self._starts, axis=1)  # [L, edges]
            li, ei = np.nonzero(holds)
            cols[self._src[ei], l0 + li] = self._tgt[ei]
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


# ------------------------------------------------------------------------------ plan


@dataclass(frozen=True)
class PlanStep:
    vertex: int           # vertex index
    label: str            # vertex name as users write it
    service: str | None   # the request this agent served at this step (finished at t)


@dataclass(frozen=True)
class AgentPlan:
    agent: str
    steps: tuple[PlanStep, ...]  # z_0 .. z_T (paper, Def. 3.1): z_0 = (start, None)


@dataclass(frozen=True)
class Plan:
    """The result of :func:`plan`. ``realizable`` is False when no team plan reaches a final
    state within the horizon; then ``reason`` says why and ``needed`` is the minimum makespan
    without the horizon, when the search could find it."""

    world: str
    formula: str
    horizon: int
    realizable: bool
    makespan: int | None
    agents: tuple[AgentPlan, ...]
    fspa_states: tuple[int, ...]          # q_0 .. q_T
    finished: tuple[tuple[str, ...], ...]  # requests finished at each step t = 0 .. T
    explored: int                          # (positions, q) states the search visited
    seconds: float
    reason: str | None = None
    needed: int | None = None

    def positions(self) -> np.ndarray:
        """``int64 [T+1, n_agents]`` vertex indices of the plan's team trajectory."""
        return np.array([[a.steps[t].vertex for a in self.agents]
                         for t in range(len(self.fspa_states))], dtype=np.int64)

    def to_json(self) -> dict:
        out = {
            "format": "tltlc.plan",
            "version": 1,
            "world": self.world,
            "formula": self.formula,
            "horizon": self.horizon,
            "realizable": self.realizable,
            "makespan": self.makespan,
            "agents": [{"agent": a.agent,
                        "steps": [{"t": t, "vertex": s.label, "service": s.service}
                                  for t, s in enumerate(a.steps)]} for a in self.agents],
            "fspa_states": list(self.fspa_states),
            "finished": [list(f) for f in self.finished],
            "explored": self.explored,
            "seconds": round(self.seconds, 6),
        }
        if not self.realizable:
            out["reason"] = self.reason
            out["needed"] = self.needed
        return out


def format_plan(p: Plan) -> str:
    """A readable table: one line per step, one column per agent (``v`` or ``v+s``)."""
    if not p.realizable:
        return f"not realizable in world {p.world!r}: {p.reason}"
    head = ["t", "q"] + [a.agent for a in p.agents]
    rows = []
    for t in range(len(p.fspa_states)):
        cells = [str(t), str(p.fspa_states[t])]
        for a in p.agents:
            s = a.steps[t]
            cells.append(s.label + (f" serve {s.service}" if s.service else ""))
        rows.append(cells)
    widths = [max(len(r[c]) for r in rows + [head]) for c in range(len(head))]
    lines = [f"makespan {p.makespan} (horizon {p.horizon}) in world {p.world!r}, "
             f"{p.explored} states explored"]
    lines.append("  ".join(h.ljust(w) for h, w in zip(head, widths, strict=True)).rstrip())
    for r in rows:
        lines.append("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip())
    return "\n".join(lines)


def plan(world: World, fspa: Fspa, *, max_states: int = DEFAULT_MAX_STATES,
         horizon: int | None = None, graph: WorldGraph | None = None) -> Plan:
    """The minimum-makespan team plan whose trajectory drives ``fspa`` into a final state
    within the horizon (``world.horizon`` unless given). Raises :class:`PlanError` when the
    search needs more than ``max_states`` states."""
    t0 = time.perf_counter()
    H = world.horizon if horizon is None else int(horizon)
    g = graph if graph is not None else WorldGraph(world, fspa.predicates, max_states=max_states)
    d = DeltaTable(fspa, g.predicates)
    ps = ProductSearch(g, [d], max_states)
    pid, (q,) = ps.initial()
    levels = [(pid, q, np.full(1, -1, dtype=np.int64), np.full(1, -1, dtype=np.int64))]

    def result(**kw) -> Plan:
        return Plan(world=world.name, formula=fspa.formula, horizon=H, explored=ps.count,
                    seconds=time.perf_counter() - t0, **kw)

    def unrealizable(reason: str, needed: int | None = None) -> Plan:
        return result(realizable=False, makespan=None, agents=(), fspa_states=(),
                      finished=(), reason=reason, needed=needed)

    if d.final[q[0]]:
        return _reconstruct(world, g, levels, 0, result)
    if d.trap[q[0]]:
        return unrealizable("the first state x_0 already drives the automaton into the trap")
    t = 0
    beyond = False
    while True:
        pid, q, _, _ = levels[-1]
        keep = ~d.trap[q]  # finals end the search before they are expanded
        fi = np.flatnonzero(keep)
        if len(fi) == 0:
            break
        try:
            rep, eidx, nid, (nq,) = ps.successors(t, pid[fi], [q[fi]])
            first, _ = ps.new_states(ps.encode(nid, [nq]))
        except PlanError:
            if not beyond:
                raise
            return unrealizable(f"no team plan reaches a final state within the horizon ({H} "
                                "steps)")
        t += 1
        levels.append((nid[first], nq[first], fi[rep[first]], eidx[first]))
        hit = np.flatnonzero(d.final[nq[first]])
        if len(hit):
            if t <= H:
                return _reconstruct(world, g, levels, int(hit[0]), result)
            return unrealizable(f"the shortest team plan needs {t} steps, more than the "
                                f"horizon ({H})", needed=t)
        if t >= H and not beyond:
            beyond = True  # look further only to say how many steps a plan would need
    return unrealizable("no team plan reaches a final state, at any horizon (every "
                        "reachable state was explored)")


def _reconstruct(world: World, g: WorldGraph, levels, idx: int, result) -> Plan:
    T = len(levels) - 1
    path = []
    for t in range(T, -1, -1):
        pid, q, parent, edge = levels[t]
        path.append((int(pid[idx]), int(q[idx]), int(edge[idx])))
        idx = int(parent[idx])
    path.reverse()
    names = [r.name for r in world.requests]
    owners = [set(r.owners) for r in world.requests]
    steps: list[list[PlanStep]] = [[] for _ in world.agents]
    finished = []
    for pid, _q, edge in path:
        bits = int(g.e_bits[edge]) if edge >= 0 else 0
        done = [s for s in range(len(names)) if bits >> s & 1]
        finished.append(tuple(names[s] for s in done))
        for i, _ in enumerate(world.agents):
            v = int(g.pos[pid, i])
            served = next((names[s] for s in done if i in owners[s]), None)
            steps[i].append(PlanStep(v, world.graph.labels[v], served))
    return result(realizable=True, makespan=T,
                  agents=tuple(AgentPlan(a.name, tuple(steps[i]))
                               for i, a in enumerate(world.agents)),
                  fspa_states=tuple(q for _, q, _ in path), finished=tuple(finished))


# --------------------------------------------------------------------- world reach


@dataclass(frozen=True)
class WorldReach:
    """What runs of the world (episodes: they stop in a final state or the trap, or at the
    horizon) do to an FSPA: the states they visit (``q_init`` included) and the edges
    between distinct states they take (the first letter's edge ``q_init -> q_0`` included)."""

    states: frozenset[int]
    edges: frozenset[tuple[int, int]]
    explored: int
    letters: np.ndarray  # bool [L, k]: every letter the world produces within the horizon


def world_reach(world: World, fspa: Fspa, *, max_states: int = DEFAULT_MAX_STATES,
                graph: WorldGraph | None = None) -> WorldReach:
    g = graph if graph is not None else WorldGraph(world, fspa.predicates, max_states=max_states)
    d = DeltaTable(fspa, g.predicates)
    ps = ProductSearch(g, [d], max_states)
    pid, (q,) = ps.initial()
    states = {fspa.initial, int(q[0])}
    edges: set[tuple[int, int]] = set()
    if int(q[0]) != fspa.initial:
        edges.add((fspa.initial, int(q[0])))
    H = world.horizon
    for t in range(H):
        keep = ~(d.trap[q] | d.final[q])
        pid, q = pid[keep], q[keep]
        if len(pid) == 0:
            break
        rep, _, nid, (nq,) = ps.successors(t, pid, [q])
        src = q[rep]
        moved = src != nq
        if moved.any():
            pairs = np.unique(np.stack([src[moved], nq[moved]], axis=1), axis=0)
            edges.update((int(a), int(b)) for a, b in pairs)
        states.update(int(x) for x in np.unique(nq))
        first, _ = ps.new_states(ps.encode(nid, [nq]))
        pid, q = nid[first], nq[first]
    # the letters of every world trajectory within the horizon (for atom findings)
    used = np.zeros(g.num_letters, dtype=bool)
    if H >= 1:
        g.ensure_level(H - 1)
        used = np.zeros(g.num_letters, dtype=bool)
        used[g.e_letter[: int(g.indptr[g.level_start[H]])]] = True
    used[g.initial_letter] = True
    return WorldReach(frozenset(states), frozenset(edges), ps.count,
                      g.letter_truth[used])


def world_edges(world: World, fspa: Fspa, max_states: int = DEFAULT_MAX_STATES
                ) -> set[tuple[int, int]]:
    """The FSPA edges between distinct states that some run of the world takes within the
    horizon (runs stop in a final state or the trap)."""
    return set(world_reach(world, fspa, max_states=max_states).edges)


def world_energy(world: World, fspa: Fspa, weights: Weights | None = None, *,
                 max_states: int = DEFAULT_MAX_STATES,
                 edges: set[tuple[int, int]] | frozenset[tuple[int, int]] | None = None
                 ) -> Energy:
    """J recomputed over only the world's edges (Dijkstra as in :func:`energy`): states that
    cannot reach a final state through them get ``None``; ``trap_value = 1 + max finite``."""
    E = world_edges(world, fspa, max_states) if edges is None else edges
    sub = dataclasses.replace(fspa, edges=tuple(e for e in fspa.edges
                                                if (e.source, e.target) in E))
    return energy(sub, weights)


def energy_world_json(en: Energy, fspa_sha256: str, world_path: str, world_sha256: str) -> dict:
    """``energy.world.json``: the ``tltlc.energy`` format plus ``"world": {path, sha256}``."""
    out = energy_json(en, fspa_sha256)
    out["world"] = {"path": str(world_path), "sha256": world_sha256}
    return out

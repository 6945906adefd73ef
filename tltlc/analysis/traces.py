"""World trajectories sampled, and the Boolean verdicts of a formula on every prefix of
them: the screen that spares ``tltlc check`` most vacuity automata."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..logic import syntax as S
from ..logic.parse import deep_recursion
from ..logic.printer import predicate_text
from ..product.search import DeltaTable, ProductSearch, WorldGraph


def prefix_verdicts(formula: S.Formula, truth: np.ndarray, names: Sequence[str]) -> np.ndarray:
    """``bool [B, N]``: does the trace ``b`` cut after position ``e`` satisfy ``formula``?
    ``truth`` is ``bool [B, N, k]`` (atom ``names[j]`` at each position). Standard LTLf
    semantics (docs/semantics.md), all prefixes at once: every sub-formula is an array
    ``[B, e, t]`` (its truth at position ``t`` of the prefix ending at ``e``), False where
    ``t > e``."""

    deep_recursion()
    B, N, _ = truth.shape
    col = {p: i for i, p in enumerate(names)}
    tt = np.arange(N)
    valid = tt[None, :] <= tt[:, None]                     # [e, t]
    big = N + 1
    memo: dict[int, np.ndarray] = {}

    def first_at_or_after(x: np.ndarray) -> np.ndarray:   # min t' >= t with x (else big)
        idx = np.where(x, tt, big)
        return np.minimum.accumulate(idx[..., ::-1], axis=-1)[..., ::-1]

    def ev(f: S.Formula) -> np.ndarray:
        r = memo.get(id(f))
        if r is not None:
            return r
        if isinstance(f, S.Const):
            r = np.broadcast_to(valid if f.value else np.zeros_like(valid), (B, N, N))
        elif isinstance(f, (S.Atom, S.Compare)):
            r = truth[:, None, :, col[predicate_text(f)]] & valid
        elif isinstance(f, S.Not):
            r = ~ev(f.operand) & valid
        elif isinstance(f, S.And):
            r = ev(f.left) & ev(f.right)
        elif isinstance(f, S.Or):
            r = ev(f.left) | ev(f.right)
        elif isinstance(f, S.Implies):
            r = (~ev(f.left) | ev(f.right)) & valid
        elif isinstance(f, S.Iff):
            r = ~(ev(f.left) ^ ev(f.right)) & valid
        elif isinstance(f, S.Xor):
            r = (ev(f.left) ^ ev(f.right)) & valid
        elif isinstance(f, S.Next):  # strong: false at the last position
            a = ev(f.operand)
            r = np.zeros((B, N, N), dtype=bool)
            r[..., :-1] = a[..., 1:]
        elif isinstance(f, S.WeakNext):  # weak: true at the last position
            a = ev(f.operand)
            r = np.ones((B, N, N), dtype=bool)
            r[..., :-1] = a[..., 1:] | ~valid[:, 1:]
            r &= valid
        elif isinstance(f, S.Eventually):
            a = ev(f.operand)
            r = np.logical_or.accumulate(a[..., ::-1], axis=-1)[..., ::-1] & valid
        elif isinstance(f, S.Always):
            na = ~ev(f.operand) & valid
            r = ~np.logical_or.accumulate(na[..., ::-1], axis=-1)[..., ::-1] & valid
        elif isinstance(f, S.Until):
            # the first b at or after t comes before (or at) the first !a
            nb = first_at_or_after(ev(f.right))
            nna = first_at_or_after(~ev(f.left) & valid)
            r = (nb < big) & (nb <= nna) & valid
        elif isinstance(f, S.Release):   # !(!a U !b)
            nnb = first_at_or_after(~ev(f.right) & valid)
            na = first_at_or_after(ev(f.left))
            r = ~((nnb < big) & (nnb <= na)) & valid
        elif isinstance(f, S.WeakUntil):  # (a U b) | G a
            nb = first_at_or_after(ev(f.right))
            nna = first_at_or_after(~ev(f.left) & valid)
            r = (((nb < big) & (nb <= nna)) | (nna >= big)) & valid
        elif isinstance(f, S.Then):
            # some a at t'' >= t and some b at t' > t'' (t' <= e): the first a before the last b
            fa = first_at_or_after(ev(f.left))
            lb = np.where(ev(f.right), tt, -1).max(axis=-1)  # [B, e]
            r = (fa < lb[..., None]) & valid
        else:  # pragma: no cover
            raise TypeError(f"not a formula: {f!r}")
        memo[id(f)] = r
        return r

    return ev(formula)[:, tt, 0]


def sample_world_traces(graph: WorldGraph, table: DeltaTable, horizon: int, *,
                        per_state: int = 6, random_walks: int = 48, max_states: int,
                        seed: int = 0) -> np.ndarray:
    """Letter ids ``[B, min(horizon, 31) + 1]`` of world trajectories: for every automaton
    state the world reaches, shortest trajectories to a few (position, state) pairs that
    have it, and random walks; each is continued by a random walk to full length."""
    rng = np.random.default_rng(seed)
    N = min(horizon, 31) + 1
    ps = ProductSearch(graph, [table], max_states)
    pid, (q,) = ps.initial()
    levels = [(pid, q, np.full(1, -1), np.full(1, -1))]
    for t in range(N - 1):
        rep, eidx, nid, (nq,) = ps.successors(t, pid, [q])
        first, _ = ps.new_states(ps.encode(nid, [nq]))
        if len(first) == 0:
            break
        pid, q = nid[first], nq[first]
        levels.append((pid, q, rep[first], eidx[first]))
    graph.ensure_level(N - 1)
    # choose targets: per automaton state, a few (level, index) pairs at random
    picks: dict[int, list[tuple[int, int]]] = {}
    for t, (_, q, _, _) in enumerate(levels):
        for i in rng.permutation(len(q)):
            lst = picks.setdefault(int(q[i]), [])
            if len(lst) < per_state * 4:
                lst.append((t, int(i)))
    chosen = [(0, 0)] * random_walks
    for lst in picks.values():
        for j in rng.permutation(len(lst))[:per_state]:
            chosen.append(lst[j])
    B = len(chosen)
    letters = np.empty((B, N), dtype=np.int64)
    letters[:, 0] = graph.initial_letter
    end_pid = np.empty(B, dtype=np.int64)
    for b, (t, i) in enumerate(chosen):
        for s in range(t, 0, -1):
            pid_s, _, parent, eidx = levels[s]
            if s == t:
                end_pid[b] = pid_s[i]
            letters[b, s] = graph.e_letter[eidx[i]]
            i = int(parent[i])
        if t == 0:
            end_pid[b] = 0
    depth = np.array([t for t, _ in chosen])
    cur = end_pid.copy()
    for s in range(1, N):
        walk = depth < s
        if not walk.any():
            continue
        p = cur[walk]
        lo, hi = graph.indptr[p], graph.indptr[p + 1]
        e = lo + (rng.random(len(p)) * (hi - lo)).astype(np.int64)
        letters[walk, s] = graph.e_letter[e]
        cur[walk] = graph.e_next[e]
    return letters


def run_table(table: DeltaTable, letters: np.ndarray) -> np.ndarray:
    """``bool [B, N]``: acceptance of every prefix, by the automaton."""
    q = table.table[np.full(letters.shape[0], table.initial), letters[:, 0]]
    out = np.empty(letters.shape, dtype=bool)
    out[:, 0] = table.final[q]
    for s in range(1, letters.shape[1]):
        q = table.table[q, letters[:, s]]
        out[:, s] = table.final[q]
    return out

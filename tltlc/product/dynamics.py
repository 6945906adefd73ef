"""The team transition system of the FSPA-POSG (paper, Section 3 and Def. 4.1), as tables.

Actions of agent ``i`` are integers (docs/rewards.md, "Actions"):

- ``actions: neighbors``: ``a < D`` moves to ``graph.neighbors[v][a]`` (stays where that is
  ``None``, missing or outside the agent's reach), ``a = D`` is ε (stay), ``a = D + 1 + j``
  serves ``agent.services[j]`` (stay and serve); ``D = graph.max_degree``.
- ``actions: vertices`` (the paper's ``A_i = V_i ∪ Σ_i ∪ {ε}``): ``a < V`` goes to vertex ``a``
  if ``(v, a)`` is an edge and ``a`` is in reach, else stays; ``a = V`` is ε; ``a = V + 1 + j``
  serves.

One global clock: a request is finished at ``t+1`` iff its owner (for a shared request: every
owner, all on the same vertex; for a ``serve: any`` request: at least one of its owners) chose
to serve it standing on a vertex of ``l(s)``. The finished
set of a step is a bitmask over the requests (bit ``s`` = request ``s``); it is that step's set,
not a cumulative one.

In a stochastic world (docs/world.md, "Dynamics") each action of agent ``i`` fails with its
probability ``chance[i, a]``: ``slip_i`` for a move, ``fail_i`` for a serve, 0 for ε; a
failed action is ε (the agent stays where it is and serves nothing), so
:meth:`Dynamics.perturb` turns the chosen actions into the actions that happened, from one
uniform per agent and step, and :meth:`Dynamics.step` stays the deterministic table.

Everything here is precomputed once per world; :meth:`Dynamics.step` is a few array operations
over a batch ``[B, n]``.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import TltlcError
from ..world.model import GRID_DIRECTIONS, World

MAX_REQUESTS = 62  # finished sets are int64 bitmasks


class GameError(TltlcError):
    """A game that cannot be built or driven: bad reward string, bad action, missing table."""


def action_base(world: World) -> int:
    """The index of ε: ``D = max_degree`` for ``neighbors`` actions, ``V`` for ``vertices``."""
    if world.actions == "neighbors":
        return world.graph.max_degree
    if world.actions == "vertices":
        return world.graph.num_vertices
    raise GameError(f"unknown action mode {world.actions!r}",
                    hint="a world's `actions` is `neighbors` or `vertices`")


def num_actions(world: World, i: int) -> int:
    """|A_i|: the moves, ε, and one serve action per request of ``agent.services``."""
    return action_base(world) + 1 + len(world.agents[i].services)


def describe_action(world: World, i: int, a: int) -> str:
    """A readable name of agent ``i``'s action ``a``: ``N``, ``->12``, ``stay``, ``serve s1``."""
    base = action_base(world)
    if not 0 <= a < num_actions(world, i):
        raise GameError(f"agent {world.agents[i].name}: action {a} is out of range "
                        f"[0, {num_actions(world, i)})")
    if a < base:
        if world.actions == "vertices":
            return f"->{world.graph.labels[a]}"
        if world.graph.grid is not None and base == 4:
            return GRID_DIRECTIONS[a]
        return f"nb{a}"
    if a == base:
        return "stay"
    return f"serve {world.requests[world.agents[i].services[a - base - 1]].name}"


def _target(world: World, agent: int, v: int, a: int, reach: frozenset[int]) -> int:
    """δ_i(v, a) for a move action ``a < base``."""
    g = world.graph
    if world.actions == "neighbors":
        nbs = g.neighbors[v]
        w = nbs[a] if a < len(nbs) else None
    else:
        w = a if a in g.neighbors[v] else None
    if w is None or w not in reach or not g.present[w]:
        return v
    return w


@functools.lru_cache(maxsize=16)
def _bool_table(R: int) -> np.ndarray:
    """``bool [2^R, R]``: the bits of every mask (read-only)."""
    m = np.arange(1 << R, dtype=np.int64)
    t = ((m[:, None] >> np.arange(R, dtype=np.int64)) & 1).astype(bool)
    t.setflags(write=False)
    return t


@dataclass(frozen=True, eq=False)
class Dynamics:
    """Move and serve tables of a world.

    ``move[i, v, a]``: the vertex agent ``i`` reaches from ``v`` with action ``a``;
    ``serve[i, v, a]``: the request that ``(v, a)`` validly serves (agent ``i`` chose it and
    ``v ∈ l(s)``), else -1; ``needs[i]``: bitmask of the requests that need agent ``i``.
    Entries for ``a >= num_actions[i]`` repeat ε and are never used (actions are checked).
    """

    world: World
    n: int
    V: int
    base: int
    num_actions: np.ndarray        # int64[n]
    move: np.ndarray               # int64[n, V, Amax]
    serve: np.ndarray              # int64[n, V, Amax]
    indep_bits: np.ndarray         # int64[n, V, Amax]: bit of the request the agent alone finishes
    shared: tuple[tuple[int, np.ndarray, np.ndarray], ...]  # (s, owners, code table)
    needs: np.ndarray              # int64[n]
    starts: np.ndarray             # int64[n]
    _move: np.ndarray              # the tables above, flat: index (i * V + v) * Amax + a
    _indep: np.ndarray
    _offset: np.ndarray            # int64[1, n]: i * V * Amax
    _amax: int
    overlap: bool = False          # a serve: any request: two agents may set the same bit
    _any_mask: int = 0             # the bits of the serve: any requests
    chance: np.ndarray | None = None   # float64[n, Amax]: P(action fails), None: deterministic

    @classmethod
    def of(cls, world: World) -> Dynamics:
        n, V = len(world.agents), world.graph.num_vertices
        R = len(world.requests)
        if R > MAX_REQUESTS:
            raise GameError(f"the world has {R} requests; the game supports at most "
                            f"{MAX_REQUESTS}")
        base = action_base(world)
        nA = np.array([num_actions(world, i) for i in range(n)], dtype=np.int64)
        amax = int(nA.max()) if n else base + 1
        move = np.empty((n, V, amax), dtype=np.int64)
        serve = np.full((n, V, amax), -1, dtype=np.int64)
        indep = np.zeros((n, V, amax), dtype=np.int64)
        for i, ag in enumerate(world.agents):
            reach = frozenset(ag.reach)
            for v in range(V):
                for a in range(amax):
                    move[i, v, a] = _target(world, i, v, a, reach) if a < base else v
                for j, s in enumerate(ag.services):
                    a = base + 1 + j
                    if v in world.requests[s].at:
                        serve[i, v, a] = s
                        if not world.requests[s].shared:   # independent or serve: any
                            indep[i, v, a] = 1 << s
        needs = np.zeros(n, dtype=np.int64)
        for s, r in enumerate(world.requests):
            for i in r.owners:
                needs[i] |= 1 << s
        # a shared request s is finished iff every owner's code is the same vertex, where
        # code[s][i, v, a] = v if (v, a) validly serves s, else a negative number unique to i
        shared = []
        for s, r in enumerate(world.requests):
            if r.shared:
                code = np.where(serve == s, np.arange(V)[None, :, None],
                                -1 - np.arange(n)[:, None, None])
                shared.append((s, np.array(r.owners, dtype=np.int64), code.reshape(-1)))
        starts = np.array([a.start for a in world.agents], dtype=np.int64)
        chance = None
        if world.stochastic:
            chance = np.zeros((n, amax), dtype=np.float64)
            for i, ag in enumerate(world.agents):
                chance[i, :base] = ag.slip
                chance[i, base + 1:int(nA[i])] = ag.fail
            chance.setflags(write=False)
        return cls(world, n, V, base, nA, move, serve, indep, tuple(shared), needs, starts,
                   move.reshape(-1), indep.reshape(-1),
                   (np.arange(n, dtype=np.int64) * V * amax)[None, :], amax,
                   any(r.any_of for r in world.requests),
                   sum(1 << s for s, r in enumerate(world.requests) if r.any_of), chance)

    # ------------------------------------------------------------------ batch operations

    def check_actions(self, actions: np.ndarray, batch: int) -> np.ndarray:
        """``actions`` as int64 ``[B, n]``; a clear error for a wrong shape or range."""
        act = np.asarray(actions)
        if act.shape != (batch, self.n):
            raise GameError(f"actions must have shape [B, n] = [{batch}, {self.n}], "
                            f"got {list(act.shape)}")
        if act.dtype.kind not in "iu":
            if act.size and not np.all(np.equal(np.mod(act, 1), 0)):
                raise GameError("actions must be integers")
        act = act.astype(np.int64, copy=False)
        bad = (act < 0) | (act >= self.num_actions)
        if bad.any():
            b, i = map(int, np.argwhere(bad)[0])
            raise GameError(f"episode {b}, agent {self.world.agents[i].name}: action "
                            f"{int(act[b, i])} is out of range [0, {int(self.num_actions[i])})",
                            hint="see tltlc.product.dynamics for the action numbering")
        return act

    @property
    def stochastic(self) -> bool:
        return self.chance is not None

    def perturb(self, act: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The actions ``[B, n]`` that happen when the team chooses ``act``: agent ``i``'s
        action ``a`` becomes ε where its uniform ``u [B, n]`` is below ``chance[i, a]`` (a
        move that slips, a service that fails). A deterministic world: ``act`` itself."""
        if self.chance is None:
            return act
        p = self.chance[np.arange(self.n)[None, :], act]
        return np.where(u < p, self.base, act)

    def step(self, pos: np.ndarray, act: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Next positions ``[B, n]`` and the finished bitmask ``[B]`` of this step."""
        idx = self._offset + pos * self._amax + act
        new = self._move.take(idx)
        ib = self._indep.take(idx)
        if self.n == 1:
            bits = ib[:, 0]
        elif self.overlap:      # two owners of a serve: any request may both finish it
            bits = np.bitwise_or.reduce(ib, axis=1)
        else:
            bits = ib.sum(axis=1)
        for s, owners, code in self.shared:
            c = code.take(idx[:, owners])
            ok = c[:, 0] == c[:, 1]
            for j in range(2, len(owners)):
                ok &= c[:, 0] == c[:, j]
            bits = bits | (ok.astype(np.int64) << s)
        return new, bits

    def without(self, pos: np.ndarray, act: np.ndarray, bits: np.ndarray) -> np.ndarray:
        """``int64 [B, n]``: column ``i`` is the finished bitmask of the step had agent ``i``
        done nothing (ε) and the others what they did (the counterfactual x̂^i of Eq. 2):
        ``bits`` less the requests that need agent ``i``, plus, in a world with ``serve:
        any`` requests, those of them that another owner served in the same step."""
        hat = bits[:, None] & ~self.needs[None, :]
        if not self.overlap:
            return hat
        served = self._indep.take(self._offset + pos * self._amax + act) & self._any_mask
        for i in range(self.n):
            others = np.bitwise_or.reduce(np.delete(served, i, axis=1), axis=1)
            hat[:, i] |= others
        return hat

    def finished_bool(self, bits: np.ndarray) -> np.ndarray:
        """Bitmasks ``[...]`` as booleans ``[..., R]``."""
        R = len(self.world.requests)
        if R <= 12:
            return _bool_table(R)[bits]
        return ((bits[..., None] >> np.arange(R, dtype=np.int64)) & 1).astype(bool)

    def bits_of(self, finished: np.ndarray | Sequence[Sequence[bool]]) -> np.ndarray:
        """Booleans ``[..., R]`` as bitmasks ``[...]``."""
        f = np.asarray(finished, dtype=np.int64)
        return (f << np.arange(f.shape[-1], dtype=np.int64)).sum(axis=-1)

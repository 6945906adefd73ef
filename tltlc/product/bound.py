"""A time-to-go that needs no joint search: a lower bound of the planner's exact ``D``
composed from each agent's own distances and the automaton (docs/rewards.md, "togo").

For agent ``i`` alone, the *relaxed game* has states ``(q, v)`` (an automaton state and
the agent's vertex) and one step per world step: the agent takes one of its actions from
``v`` (a move, ε, or a serve of one of its requests where it stands), landing on ``v'``,
and the automaton reads any letter that the world *could* produce with agent ``i`` at
``v'`` having served ``s_i`` (or nothing), whatever the other agents do:

- an atom that depends on agent ``i`` only (``at(i, x)``, ``in(i, z)``, ``dist(i, .)``
  comparisons, ``go(s)``/``do(s)`` of a request whose one owner is ``i``) has the value it
  has there;
- ``go(s)`` of a shared request (``serve: all``) that ``i`` owns is false where
  ``i``'s own distance to ``l(s)`` already makes it false, else either; ``do(s)`` is
  false unless ``i`` served ``s``, else either;
- ``go(s)``/``do(s)`` of a ``serve: any`` request that ``i`` owns is true where ``i``'s own
  part makes it true, else either; ``in(any, z)`` is true where ``v'`` is in ``z``, else
  either;
- every other atom (another agent's, a comparison of several agents' terms) is either.

Each such set of letters is a cube; ``q`` may go to every state that some letter of the
cube leads to. ``H_i(q, v)`` is the fewest steps from ``(q, v)`` to a final state of this
relaxed game (``inf`` where none is reachable; 0 in a final state), computed backwards by
Bellman sweeps over the whole ``[Q, V]`` array.

**What it bounds.** A team trajectory from ``(p, q)`` that succeeds in ``D(p, q)`` steps
gives agent ``i`` a path of its own with letters inside the cubes above (the real letter is
one of the letters the cube allows), so ``H_i(q, p_i) <= D(p, q)`` for every agent, and

    LB(p, q) = max_i H_i(q, p_i) <= D(p, q).

For a decomposed automaton (:mod:`tltlc.automata.product`) every component must be final at
the success, so ``LB = max_c max_i H_{c,i}(q_c, p_i)``, the tables computed per component
over its own predicates. ``tests/test_togo_bound.py`` checks ``LB <= D`` on every state of
every suite task's exact table.

**Each agent's own part, over its components composed** (:class:`AgentTables`): agent
``i``'s relaxed game also runs over the product of the components its situations constrain
(:func:`agent_groups`, at most ``COMPOSE_MAX_STATES`` states a group), where besides ``H``
it gives ``own_i(q, v)``, the fewest steps until acceptance is reachable with the agent idle
for good (its part done; :func:`own_time_to_go`). ``own_i <= H_i`` is the per-agent
potential (``togo_share: agent``); each group's ``H`` enters ``LB`` too, which stays a bound
(the projected team trajectory is a path of the composed game). Each group adds two
``[prod Q_c, V]`` tables per agent.

**Cost.** Per component and agent one ``[Q_c, V]`` table; a sweep gathers, per class of
the agent's situations (distinct cubes, a handful), the component's edges between the
classes' vertices: time ``O(sweeps x sum_c edges_c x V x actions)`` and memory
``O(n x V x sum_c Q_c)``, linear in agents, vertices and automaton states; no position
tuple of two agents is ever formed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..automata.fspa import Fspa
from ..automata.product import ProductFspa
from ..errors import PlanError
from ..logic import syntax as S
from ..world.model import World
from ..world.predicates import bind_atoms
from .dynamics import Dynamics

_CHUNK = 1 << 22       # (edge, entry) pairs gathered at a time


def _agents_of(p: S.Predicate, world: World) -> tuple[set[int], bool]:
    """The agents whose state the atom reads (owners of the requests of its go/do, the
    agents of at/in/dist; every agent for in(any, .)), and whether it reads do()."""
    agents: set[int] = set()
    reads_do = False
    stack: list[object] = [p.term] if isinstance(p, S.Atom) else [p.left, p.right]
    n = len(world.agents)
    while stack:
        t = stack.pop()
        if isinstance(t, S.Call):
            a0 = t.args[0] if t.args else None
            if t.name in ("go", "do") and isinstance(a0, S.Name):
                r = world.request_index(a0.id)
                if r is not None:
                    agents |= set(world.requests[r].owners)
                reads_do |= t.name == "do"
            elif isinstance(a0, S.Name):
                i = world.agent_index(a0.id)
                agents |= set(range(n)) if i is None else {i}
            stack.extend(t.args[1:])
        elif isinstance(t, S.Arith):
            stack += [t.left, t.right]
        elif isinstance(t, S.Neg):
            stack.append(t.operand)
    return agents, reads_do


def _call_of(p: S.Predicate) -> tuple[str, str] | None:
    """``(name, first argument)`` of an atom that is one bare call, else None."""
    if isinstance(p, S.Atom) and isinstance(p.term, S.Call) and p.term.args \
            and isinstance(p.term.args[0], S.Name):
        return p.term.name, p.term.args[0].id
    return None


def situations(world: World, atoms: Sequence[S.Predicate], names: Sequence[str], i: int
               ) -> tuple[np.ndarray, np.ndarray]:
    """Agent ``i``'s situations ``(v', s_i)`` (every vertex, and the requests it can serve
    there) as cubes over ``atoms``: ``care [V, 1 + R]`` and ``val`` (int64 bitmasks; column
    0 of the second axis: nothing served, ``1 + s``: request ``s`` served)."""
    V, R = world.graph.num_vertices, len(world.requests)
    care = np.zeros((V, 1 + R), dtype=np.int64)
    val = np.zeros((V, 1 + R), dtype=np.int64)
    starts = np.array([a.start for a in world.agents], dtype=np.int64)
    pos = np.tile(starts, (V, 1))
    pos[:, i] = np.arange(V)
    c1 = float(world.go)
    for j, (p, name) in enumerate(zip(atoms, names, strict=True)):
        bit = np.int64(1) << j
        agents, reads_do = _agents_of(p, world)
        call = _call_of(p)
        if agents <= {i}:      # this agent's alone: its exact value
            bound = bind_atoms([p], world, [name])
            for col in range(1 + R):
                fin = np.zeros((V, R), dtype=bool)
                if col and reads_do:
                    fin[:, col - 1] = True
                truth = bound.values(pos, fin)[:, 0] > 0
                care[:, col] |= bit
                val[:, col] |= np.where(truth, bit, 0)
            continue
        if call is None or i not in agents:
            continue           # another agent's, or several agents' terms: either value
        fn, arg = call
        if fn == "in":          # in(any, z): true where this agent is in z
            assert isinstance(p, S.Atom) and isinstance(p.term, S.Call)
            zone = p.term.args[1] if len(p.term.args) > 1 else None
            mask = np.zeros(V, dtype=bool)
            if isinstance(zone, S.Name):
                mask[list(world.zone(zone.id) or ())] = True
            care[mask, :] |= bit
            val[mask, :] |= bit
            continue
        r = world.request_index(arg)
        if r is None or fn not in ("go", "do"):
            continue
        req = world.requests[r]
        if fn == "go":
            d = _own_distance(world, i, req.at)
            if req.any_of:      # true where this owner alone makes it true
                sure = c1 - d > 0
                care[sure, :] |= bit
                val[sure, :] |= bit
            else:               # shared: false where this owner is too far
                off = c1 - d <= 0
                care[off, :] |= bit
        else:                   # do(s)
            for col in range(1 + R):
                served = col == 1 + r
                if req.any_of and served:
                    care[:, col] |= bit
                    val[:, col] |= bit
                elif not req.any_of and not served:
                    care[:, col] |= bit
    return care, val


def _own_distance(world: World, i: int, at: Sequence[int]) -> np.ndarray:
    from ..world.graph import distances

    d = distances(world)[i][:, list(at)].min(axis=1)
    return np.where(np.isfinite(d), d, float(world.graph.num_vertices))


def _successor_sets(fspa: Fspa, care: np.ndarray, val: np.ndarray
                    ) -> list[list[frozenset[int]]]:
    """For each cube ``(care[c], val[c])`` and state ``q``: the states some letter of the
    cube leads to from ``q`` (a walk of ``q``'s diagram that takes both branches of the
    variables the cube leaves free)."""
    nodes = fspa.diagram.nodes
    roots = fspa.diagram.roots
    return [_leaves_of_cube(nodes, roots, cr, vl)
            for cr, vl in zip(care.tolist(), val.tolist(), strict=True)]


def _leaves_of_cube(nodes: Sequence[tuple[int, int, int]], roots: Sequence[int], cr: int,
                    vl: int) -> list[frozenset[int]]:
    """Per root, the leaves some letter of the cube ``(cr, vl)`` reaches (memoized per
    diagram node)."""
    memo: dict[int, frozenset[int]] = {}

    def leaves(r: int) -> frozenset[int]:
        if r < 0:
            return frozenset((-r - 1,))
        got = memo.get(r)
        if got is not None:
            return got
        v, lo, hi = nodes[r]
        if (cr >> v) & 1:
            got = leaves(hi if (vl >> v) & 1 else lo)
        else:
            got = leaves(lo) | leaves(hi)
        memo[r] = got
        return got

    return [leaves(r) for r in roots]


def _agent_steps(world: World, dyn: Dynamics, i: int
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Agent ``i``'s distinct steps ``(v, v', served + 1)`` from the vertices it reaches,
    sorted (0 in the third column: nothing served)."""
    V = world.graph.num_vertices
    nA = int(dyn.num_actions[i])
    src = np.repeat(np.arange(V, dtype=np.int64), nA)
    act = np.tile(np.arange(nA, dtype=np.int64), V)
    dst = dyn.move[i][src, act]
    srv = dyn.serve[i][src, act] + 1
    reach = np.zeros(V, dtype=bool)
    reach[list(world.agents[i].reach)] = True
    keep = reach[src]
    triples = np.unique(np.stack([src[keep], dst[keep], srv[keep]], axis=1), axis=0)
    return triples[:, 0], triples[:, 1], triples[:, 2]


@dataclass
class _Relaxed:
    """Agent ``i``'s relaxed game over a group of components (their product; states coded
    ``sum_c q_c * strides[c]``): per class of steps the product's edges ``q -> q'`` from
    the states that are neither final nor trapped (sorted by ``q``) and the class's steps
    ``v -> v'``; which class the agent's idle step at each vertex is (-1: none)."""

    Q: int
    final: np.ndarray
    trap: np.ndarray
    plans: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]
    plan_class: list[int]
    idle: np.ndarray
    informative: bool


def _relaxed_game(world: World, comps: Sequence[Fspa], i: int, dyn: Dynamics,
                  strides: Sequence[int]) -> _Relaxed:
    V = world.graph.num_vertices
    src, dst, srv = _agent_steps(world, dyn, i)
    classes, succs, informative = [], [], False
    for comp in comps:
        care, val = situations(world, comp.predicate_nodes, comp.predicates, i)
        informative |= bool(care.any())
        cube = np.stack([care[dst, srv], val[dst, srv]], axis=1)
        ucubes, cls = np.unique(cube, axis=0, return_inverse=True)
        classes.append(cls.reshape(-1))
        succs.append(_successor_sets(comp, ucubes[:, 0], ucubes[:, 1]))
    joint, jcls = np.unique(np.stack(classes, axis=1), axis=0, return_inverse=True)
    jcls = jcls.reshape(-1)
    Q = int(np.prod([c.num_states for c in comps]))
    codes = np.arange(Q, dtype=np.int64)
    final = np.ones(Q, dtype=bool)
    trap = np.zeros(Q, dtype=bool)
    for comp, st in zip(comps, strides, strict=True):
        qc = (codes // st) % comp.num_states
        final &= np.array([s.final for s in comp.states])[qc]
        trap |= np.array([s.trap for s in comp.states])[qc]
    plans: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]] = []
    for k, row in enumerate(joint.tolist()):
        e_src, e_dst = np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64)
        for comp, st, succ, c in zip(comps, strides, succs, row, strict=True):
            pairs = [(q, t) for q in range(comp.num_states) if not comp.states[q].trap
                     for t in sorted(succ[c][q])]
            e = np.array(pairs, dtype=np.int64).reshape(-1, 2)
            e_src = (e_src[:, None] + st * e[None, :, 0]).reshape(-1)
            e_dst = (e_dst[:, None] + st * e[None, :, 1]).reshape(-1)
        keep = ~(final[e_src] | trap[e_src])
        e_src, e_dst = e_src[keep], e_dst[keep]
        if not len(e_src):
            continue
        o = np.lexsort((e_dst, e_src))
        steps = np.flatnonzero(jcls == k)
        plans.append((e_src[o], e_dst[o], src[steps], dst[steps], k))
    idle = np.full(V, -1, dtype=np.int64)
    m = (src == dst) & (srv == 0)
    idle[src[m]] = jcls[m]
    return _Relaxed(Q, final, trap, [p[:4] for p in plans], [p[4] for p in plans], idle,
                    informative)


def _sweeps(game: _Relaxed, target: np.ndarray, V: int) -> np.ndarray:
    """The fewest relaxed steps from ``(q, v)`` to a ``target [Q, V]`` entry (0 there,
    ``inf`` where none is reachable): Bellman sweeps over the whole array."""
    H = np.where(target, 0.0, np.inf)
    free = ~target & ~game.trap[:, None]
    # per plan, what every sweep reads: the edges' runs by source state, the distinct
    # landing vertices, the steps' runs by source vertex
    prepared = []
    for eq_src, eq_dst, v_src, v_dst in game.plans:
        starts = np.flatnonzero(np.r_[True, eq_src[1:] != eq_src[:-1]])
        dests, at = np.unique(v_dst, return_inverse=True)
        vstarts = np.flatnonzero(np.r_[True, v_src[1:] != v_src[:-1]])
        prepared.append((eq_dst, starts, dests, at.reshape(-1), vstarts,
                         np.ix_(eq_src[starts], v_src[vstarts]),
                         max(1, _CHUNK // max(1, len(eq_src)))))
    while True:
        best = np.full((game.Q, V), np.inf)
        for eq_dst, starts, dests, at, vstarts, block, per in prepared:
            # G[q, v'] = min over the class's successors q' of q of H[q', v'], for the
            # class's distinct landing vertices v' (edges x vertices, chunked) ...
            G = np.empty((len(starts), len(dests)))
            for lo in range(0, len(dests), per):
                cand = H[eq_dst[:, None], dests[None, lo:lo + per]]     # [edges, vertices]
                G[:, lo:lo + per] = np.minimum.reduceat(cand, starts, axis=0)
            # ... then per source vertex the least over its steps (sorted by source)
            red = np.minimum.reduceat(G[:, at], vstarts, axis=1)
            best[block] = np.minimum(best[block], red)
        new = np.where(free, np.minimum(H, best + 1.0), H)
        if np.array_equal(new, H):
            return H
        H = new


def _done(game: _Relaxed, V: int) -> np.ndarray:
    """``[Q, V]``: the states from which the relaxed game reaches acceptance with the
    agent idle at ``v`` for good (its own part is done; the others' atoms stay free)."""
    out = np.zeros((game.Q, V), dtype=bool)
    out[game.final] = True
    by_class = dict(zip(game.plan_class, game.plans, strict=True))
    for k in np.unique(game.idle[game.idle >= 0]).tolist():
        R = game.final.copy()
        plan = by_class.get(k)
        if plan is not None:
            e_src, e_dst = plan[0], plan[1]
            while True:
                R2 = R.copy()
                R2[e_src[R[e_dst]]] = True
                if np.array_equal(R2, R):
                    break
                R = R2
        out[:, game.idle == k] = R[:, None]
    return out


def relaxed_time_to_go(world: World, fspa: Fspa, i: int, dyn: Dynamics | None = None
                       ) -> tuple[np.ndarray, bool]:
    """``H_i [Q, V]`` of the module docstring for agent ``i`` (float64, ``inf`` where no
    final state is reachable), and whether agent ``i``'s situations constrain the
    automaton at all (False: every letter is possible everywhere, ``H_i`` is the
    automaton's own distance)."""
    dyn = dyn or Dynamics.of(world)
    game = _relaxed_game(world, [fspa], i, dyn, [1])
    V = world.graph.num_vertices
    return _sweeps(game, np.repeat(game.final[:, None], V, axis=1), V), game.informative


def own_time_to_go(world: World, comps: Sequence[Fspa], i: int,
                   dyn: Dynamics | None = None, H: np.ndarray | None = None
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Agent ``i``'s relaxed game over the product of ``comps`` (state code
    ``sum_c q_c * prod_{c' < c} Q_c'``): ``(H [Q, V], own [Q, V])``, the fewest steps to
    acceptance and the fewest steps until its own part is done (docs/rewards.md, "The
    time-to-go bound"): ``own <= H``. ``H``, where given, is the first already (a
    component's own :func:`relaxed_time_to_go`) and is not computed again."""
    dyn = dyn or Dynamics.of(world)
    strides = np.cumprod([1] + [c.num_states for c in comps[:-1]]).tolist()
    game = _relaxed_game(world, comps, i, dyn, strides)
    V = world.graph.num_vertices
    if H is None:
        H = _sweeps(game, np.repeat(game.final[:, None], V, axis=1), V)
    return H, _sweeps(game, _done(game, V), V)


COMPOSE_MAX_STATES = 4096   # an agent's group of components composed up to this product


def agent_groups(sizes: Sequence[int], informative: Sequence[bool],
                 cap: int = COMPOSE_MAX_STATES) -> list[list[int]]:
    """The components (by index) that constrain one agent, in groups whose products fit
    ``cap``: the largest first, each next (ascending) into the first group it fits."""
    mine = [c for c in range(len(sizes)) if informative[c]]
    if not mine:
        return []
    big = max(mine, key=lambda c: (sizes[c], -c))
    groups, prods = [[big]], [int(sizes[big])]
    for c in sorted((c for c in mine if c != big), key=lambda c: (sizes[c], c)):
        for g in range(len(groups)):
            if prods[g] * sizes[c] <= cap:
                groups[g].append(c)
                prods[g] *= int(sizes[c])
                break
        else:
            groups.append([c])
            prods.append(int(sizes[c]))
    return [sorted(g) for g in groups]


@dataclass
class AgentTables:
    """Each agent's relaxed game over its groups of components (:func:`agent_groups`):
    the tables ``H`` (to acceptance) and ``own`` (to its own part done) of every
    ``(agent, group)`` in two flat arrays; entry ``(i, g, code, v)`` at ``off[i, g] + code
    V + v`` with ``code = sum_c q_c strides[i, g, c]`` (a padding group: ``strides`` 0 and
    an offset into a block of zeros)."""

    groups: list[list[list[int]]]
    H: np.ndarray
    own: np.ndarray
    off: np.ndarray
    strides: np.ndarray
    V: int

    @classmethod
    def build(cls, world: World, comps: Sequence[Fspa], informative: np.ndarray,
              dyn: Dynamics, tables: Sequence[np.ndarray] | None = None) -> AgentTables:
        """``tables``: the components' own ``H [n, Q_c, V]``, reused for the groups of one
        component."""
        V, n, K = world.graph.num_vertices, len(world.agents), len(comps)
        sizes = [c.num_states for c in comps]
        groups = [agent_groups(sizes, informative[:, i].tolist()) for i in range(n)]
        G = max(1, max(len(g) for g in groups))
        off = np.zeros((n, G), dtype=np.int64)
        strides = np.zeros((n, G, K), dtype=np.int64)
        Hs, owns, at = [np.zeros(V)], [np.zeros(V)], V       # the padding block first
        for i, gs in enumerate(groups):
            for g, members in enumerate(gs):
                known = tables[members[0]][i] if tables is not None and \
                    len(members) == 1 else None
                H, own = own_time_to_go(world, [comps[c] for c in members], i, dyn, known)
                st = np.cumprod([1] + [sizes[c] for c in members[:-1]])
                strides[i, g, members] = st
                off[i, g] = at
                at += H.size
                Hs.append(H.reshape(-1))
                owns.append(own.reshape(-1))
        return cls(groups, np.concatenate(Hs), np.concatenate(owns), off, strides, V)

    def look_up(self, pos: np.ndarray, qs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(H, own)``, each ``[N, n]``: the max over each agent's groups at the states
        ``pos [N, n]``, ``qs [N, K]`` (the components' states)."""
        codes = np.einsum("nk,igk->nig", qs, self.strides)            # [N, n, G]
        idx = self.off[None] + codes * self.V + pos[:, :, None]
        return self.H.take(idx).max(axis=2), self.own.take(idx).max(axis=2)


@dataclass
class TimeToGoBound:
    """``LB(p, q)`` of the module docstring: the tables ``H[c] [n, Q_c, V]`` per component
    (one for a monolithic automaton), and which agents each component's relaxation
    constrains (``informative [K, n]``). Called like the exact
    :class:`~tltlc.product.togo.TimeToGo`."""

    tables: list[np.ndarray]
    informative: np.ndarray
    product: ProductFspa | None = None
    tracked: bool = False   # product is not the game's automaton: the env steps it too
    agents: AgentTables | None = None   # each agent's composed groups (own part, shaping)

    def __post_init__(self) -> None:
        # every table in one flat array: entry (c, i, q, v) at off[c] + (i Q_c + q) V + v,
        # so that a look-up of every component and agent is one gather
        self._flat = np.concatenate([H.reshape(-1) for H in self.tables])
        sizes = [H.size for H in self.tables]
        self._off = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
        self._Q = np.array([H.shape[1] for H in self.tables], dtype=np.int64)
        self._V = int(self.tables[0].shape[2])

    def _qs(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=np.int64)
        return q[:, None] if self.product is None else self.product.decode(q)

    def _values(self, pos: np.ndarray, q: np.ndarray) -> np.ndarray:
        """``H_{c,i}(q_c, p_i)`` for every row, component and agent: ``[N, K, n]``."""
        qs = self._qs(q)                                            # [N, K]
        n = pos.shape[1]
        agents = np.arange(n, dtype=np.int64)
        idx = (self._off[None, :, None]
               + ((agents[None, None, :] * self._Q[None, :, None] + qs[:, :, None])
                  * self._V) + pos[:, None, :])                       # [N, K, n]
        return self._flat.take(idx)

    def __call__(self, pos: np.ndarray, q: np.ndarray) -> np.ndarray:
        """``LB`` of the states ``(pos [N, n], q [N])`` (``inf``: no success reachable):
        the max over components and agents, and over each agent's composed groups."""
        vals = self._values(pos, q)
        lb = vals.reshape(len(vals), -1).max(axis=1, initial=0.0)
        if self.agents is not None:
            H, _ = self.agents.look_up(np.asarray(pos, dtype=np.int64), self._qs(q))
            lb = np.maximum(lb, H.max(axis=1, initial=0.0))
        return lb

    def per_agent(self, pos: np.ndarray, q: np.ndarray) -> np.ndarray:
        """``[N, n]``: each agent's potential's time-to-go, ``max_g own_{i,g}`` over its
        groups of the components its situations constrain (:class:`AgentTables`; without
        them ``max_c H_{c,i}``; 0 where none does; ``inf`` where some component cannot
        reach acceptance)."""
        vals = self._values(pos, q)                                 # [N, K, n]
        dead = ~np.isfinite(vals).reshape(len(vals), -1).all(axis=1)
        if self.agents is not None:
            _, out = self.agents.look_up(np.asarray(pos, dtype=np.int64), self._qs(q))
        else:
            out = np.where(self.informative[None], vals, 0.0).max(axis=1)
        out[dead] = np.inf
        return out

    @property
    def finite_max(self) -> float:
        """The largest finite entry of every table (the groups' ``H`` among them, which
        bound their ``own``): ``Phi_dead`` lies below it."""
        m = 0.0
        for H in [*self.tables, *([self.agents.H] if self.agents is not None else [])]:
            fin = H[np.isfinite(H)]
            if fin.size:
                m = max(m, float(fin.max()))
        return m


def time_to_go_bound(world: World, fspa: Fspa | ProductFspa, *, split: bool = True
                     ) -> TimeToGoBound:
    """The :class:`TimeToGoBound` of ``fspa`` (or of each component of a product) in
    ``world``. ``split``: a monolithic automaton whose formula is a conjunction is bounded
    over the components of :func:`~tltlc.automata.product.decompose` (the same language),
    which the game then steps beside its own automaton (``tracked``): an agent's bound
    then counts only the components its situations constrain, where one automaton would
    add the others' remaining steps to every agent's bound."""
    dyn = Dynamics.of(world)
    tracked = False
    if split and isinstance(fspa, Fspa):
        from ..automata.product import decompose
        from ..logic.parse import parse_formula

        prod = decompose(parse_formula(fspa.formula))
        if prod is not None and prod.predicates == fspa.predicates:
            fspa, tracked = prod, True
    comps = list(fspa.components) if isinstance(fspa, ProductFspa) else [fspa]
    n = len(world.agents)
    tables, informative = [], np.zeros((len(comps), n), dtype=bool)
    for c, comp in enumerate(comps):
        per = []
        for i in range(n):
            H, inf = relaxed_time_to_go(world, comp, i, dyn)
            per.append(H)
            informative[c, i] = inf
        tables.append(np.stack(per))
    if not tables:  # pragma: no cover - an automaton has a state
        raise PlanError("no automaton to bound")
    return TimeToGoBound(tables, informative, fspa if isinstance(fspa, ProductFspa) else None,
                         tracked, AgentTables.build(world, comps, informative, dyn, tables))

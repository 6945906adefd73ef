"""What runs of the world do to an FSPA: the states and edges they take within the horizon
(:func:`world_reach`), and the energy J over only those edges (:func:`world_energy`, the
content of ``energy.world.json``).

Also the one up-front estimate of a joint world search's memory (:func:`joint_counts`,
:func:`world_graph_part`, :func:`world_search_parts`), which the world energy's search, the
world checks of ``tltlc check`` and the training's preflight (the ``togo`` table's world
graph, the ``phi`` and ``Jw`` rewards' world energy) decide before they allocate
(docs/performance.md, "Memory: every world search behind the preflight")."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..automata.energy import Energy, Weights, energy, energy_json
from ..automata.fspa import Fspa
from ..limits import count_text
from ..resources import Part, check_search, search_memory
from ..world.model import World
from ..world.predicates import BoundPredicates
from .dynamics import num_actions
from .search import (
    DEFAULT_MAX_STATES,
    STATE_BYTES,
    DeltaTable,
    ProductSearch,
    WorldGraph,
    world_graph,
)

# ------------------------------------------------------------ the up-front estimate

EDGE_BYTES = 24
"""A world-graph edge as :class:`~tltlc.product.search.WorldGraph` holds it: the next
tuple's id, the letter's id and the finished bitmask, 8 bytes each."""

WORLD_CHANGE = "the world's agents or reaches"
"""What to lower when a joint world search does not fit (the hint's words)."""


def joint_counts(world: World) -> tuple[int, int]:
    """(position tuples, joint outcomes per tuple) of ``world``'s joint search, as upper
    bounds: the product of the agents' reach sizes (start included; the reachable tuples
    are among them) and the product of their action counts (the distinct outcomes of a
    tuple are among the joint actions). Exact integers: 3000 agents make numbers of
    thousands of digits, which :func:`~tltlc.limits.count_text` shows without a float."""
    tuples, outcomes = 1, 1
    for i, a in enumerate(world.agents):
        tuples *= len(set(a.reach) | {a.start})
        outcomes *= num_actions(world, i)
    return tuples, outcomes


def world_graph_part(world: World, user: str, change: str = WORLD_CHANGE) -> Part:
    """The world graph of a search over every position tuple the team can reach (the
    ``togo`` table's, the world energy's): :data:`EDGE_BYTES` per edge, at most
    :func:`joint_counts`' tuples x outcomes edges. ``user`` completes its name (``the world
    graph of the time-to-go table``), ``change`` the hint (``lower ...``)."""
    tuples, outcomes = joint_counts(world)
    return Part(f"the world graph of {user}", EDGE_BYTES * tuples * outcomes,
                f"{EDGE_BYTES} bytes x {count_text(tuples)} position tuples x at most "
                f"{count_text(outcomes)} joint outcomes", change, "world")


def world_search_parts(world: World, Q: int, user: str, *,
                       max_states: int = DEFAULT_MAX_STATES,
                       change: str = WORLD_CHANGE) -> list[Part]:
    """The up-front estimate of a search of the product of ``world`` and an automaton of
    ``Q`` states over every tuple the world reaches (the world energy's, ``tltlc check``'s
    world checks): its world graph (:func:`world_graph_part`) and the product states it
    visits, :data:`~tltlc.product.search.STATE_BYTES` each, at most ``max_states`` (and at
    most tuples x ``Q``). The arrays of each level are checked again as the search grows
    (:mod:`tltlc.product.search`)."""
    tuples, _ = joint_counts(world)
    states = min(int(max_states), tuples * int(Q))
    return [world_graph_part(world, user, change),
            Part(f"the product states of {user}", STATE_BYTES * states,
                 f"{STATE_BYTES} bytes x min(--max-states {max_states}, "
                 f"{count_text(tuples)} position tuples x {Q} FSPA states)", change, "world")]


def check_world_search(world: World, Q: int, user: str, *,
                       max_states: int = DEFAULT_MAX_STATES) -> None:
    """Decide :func:`world_search_parts` against the open budget (inside
    :func:`~tltlc.resources.search_memory`): a :class:`~tltlc.resources.SearchMemoryError`
    over a hard limit, before anything of the search is allocated."""
    check_search(f"the world search of {user}",
                 world_search_parts(world, Q, user, max_states=max_states))


WORLD_ENERGY = "the world energy Jw"   # the search's name in messages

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
                graph: WorldGraph | None = None,
                predicates: BoundPredicates | None = None) -> WorldReach:
    """``predicates``: ``fspa``'s predicates bound to ``world`` (a Task's), else bound here
    (unless ``graph`` is given).

    Its memory is checked before it allocates (:func:`check_world_search`, unless the
    caller gives its ``graph``, whose estimate is then the caller's) and before each level,
    against the command's budget or, without one, the process's hard limits
    (:func:`~tltlc.resources.search_memory`): over one, a
    :class:`~tltlc.resources.SearchMemoryError` (also a PlanError: the training goes on
    without Jw, as past ``max_states``)."""
    with search_memory():
        if graph is None:
            check_world_search(world, fspa.num_states, WORLD_ENERGY, max_states=max_states)
        return _world_reach(world, fspa, max_states, graph, predicates)


def _world_reach(world: World, fspa: Fspa, max_states: int, graph: WorldGraph | None,
                 predicates: BoundPredicates | None) -> WorldReach:
    g = graph if graph is not None else world_graph(world, fspa, predicates,
                                                    max_states=max_states)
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


def world_edges(world: World, fspa: Fspa, max_states: int = DEFAULT_MAX_STATES, *,
                predicates: BoundPredicates | None = None) -> set[tuple[int, int]]:
    """The FSPA edges between distinct states that some run of the world takes within the
    horizon (runs stop in a final state or the trap)."""
    return set(world_reach(world, fspa, max_states=max_states, predicates=predicates).edges)


def world_energy(world: World, fspa: Fspa, weights: Weights | None = None, *,
                 max_states: int = DEFAULT_MAX_STATES,
                 edges: set[tuple[int, int]] | frozenset[tuple[int, int]] | None = None,
                 predicates: BoundPredicates | None = None) -> Energy:
    """J recomputed over only the world's edges (Dijkstra as in :func:`energy`): states that
    cannot reach a final state through them get ``None``; ``trap_value = 1 + max finite``.
    ``predicates`` as for :func:`world_reach`."""
    E = world_edges(world, fspa, max_states, predicates=predicates) if edges is None else edges
    return energy(fspa, weights, [p for p in fspa.edge_pairs() if p in E])


def energy_world_json(en: Energy, fspa_sha256: str, world_path: str, world_sha256: str) -> dict:
    """``energy.world.json``: the ``tltlc.energy`` format plus ``"world": {path, sha256}``."""
    out = energy_json(en, fspa_sha256)
    out["world"] = {"path": str(world_path), "sha256": world_sha256}
    return out

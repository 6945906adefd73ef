"""What runs of the world do to an FSPA: the states and edges they take within the horizon
(:func:`world_reach`), and the energy J over only those edges (:func:`world_energy`, the
content of ``energy.world.json``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..automata.energy import Energy, Weights, energy, energy_json
from ..automata.fspa import Fspa
from ..world.model import World
from ..world.predicates import BoundPredicates
from .search import DEFAULT_MAX_STATES, DeltaTable, ProductSearch, WorldGraph, world_graph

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
    (unless ``graph`` is given)."""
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

"""fspa.json: the compiler's artifact (docs/formats.md), version 2, and its reader (versions
1 and 2)."""

from __future__ import annotations

from .. import __version__
from .diagram import Diagram, canonical, from_cubes
from .fspa import Fspa, State
from .guards import guards_fit

FORMAT_VERSION = 2
READS = (1, 2)


def fspa_json(fspa: Fspa, source_path: str, source_sha256: str) -> dict:
    pairs = fspa.edge_pairs()
    guards = guards_fit(len(pairs), fspa.diagram)
    if guards:
        edges = [{"source": e.source, "target": e.target, "guard": e.guard,
                  "dnf": [{a: v for a, v in cube} for cube in e.dnf]} for e in fspa.edges]
    else:
        edges = [{"source": s, "target": t} for s, t in pairs]
    return {
        "format": "tltlc.fspa",
        "version": FORMAT_VERSION,
        "formula": fspa.formula,
        "predicates": list(fspa.predicates),
        "initial": fspa.initial,
        "states": [
            {"id": s.id, "final": s.final, "trap": s.trap, "absorbing": s.absorbing}
            for s in fspa.states
        ],
        "diagram": fspa.diagram.to_json(),
        "guards": guards,
        "edges": edges,
        "source": {"path": source_path, "sha256": source_sha256},
        "tltlc_version": __version__,
    }


def _states(obj: dict) -> tuple[State, ...]:
    return tuple(State(s["id"], s["final"], s["trap"], s["absorbing"]) for s in obj["states"])


def diagram_from_json(obj: dict, num_states: int, where: str = "fspa.json") -> Diagram:
    """The node table of a version-2 artifact, checked: every reference in range, children
    before parents, variables increasing downwards, no redundant node, one root per state,
    and the table in canonical order (as the compiler writes it)."""
    d = obj["diagram"]
    k = len(obj["predicates"])
    if d.get("vars") != k:
        raise ValueError(f"{where}: diagram.vars is {d.get('vars')!r}, expected {k} "
                         "(one per predicate)")
    nodes = [tuple(n) for n in d["nodes"]]
    roots = list(d["roots"])
    if len(roots) != num_states:
        raise ValueError(f"{where}: diagram.roots has {len(roots)} entries for "
                         f"{num_states} states")

    def check(ref: object, limit: int, what: str) -> int:
        if not isinstance(ref, int) or isinstance(ref, bool) or ref >= limit \
                or ref < -num_states:
            raise ValueError(f"{where}: {what} is {ref!r}, not a node below it or a leaf "
                             f"-1 .. -{num_states}")
        return ref

    var: list[int] = []
    for i, n in enumerate(nodes):
        if len(n) != 3:
            raise ValueError(f"{where}: diagram.nodes[{i}] is not [var, lo, hi]")
        v, lo, hi = n
        if not isinstance(v, int) or isinstance(v, bool) or not 0 <= v < k:
            raise ValueError(f"{where}: diagram.nodes[{i}] tests variable {v!r} "
                             f"(there are {k})")
        check(lo, i, f"diagram.nodes[{i}] lo")
        check(hi, i, f"diagram.nodes[{i}] hi")
        if lo == hi:
            raise ValueError(f"{where}: diagram.nodes[{i}] has equal children")
        for c in (lo, hi):
            if c >= 0 and var[c] <= v:
                raise ValueError(f"{where}: diagram.nodes[{i}] tests variable {v} above "
                                 f"node {c}, which tests {var[c]} (variables must increase "
                                 "downwards)")
        var.append(v)
    for q, r in enumerate(roots):
        check(r, len(nodes), f"diagram.roots[{q}]")
    diagram = Diagram(k, tuple(nodes), tuple(roots))   # type: ignore[arg-type]
    canon = canonical([n[0] for n in nodes], [n[1] for n in nodes], [n[2] for n in nodes],
                      roots, k)
    if canon != diagram:
        raise ValueError(f"{where}: the diagram is not in canonical form (unreachable, "
                         "duplicate or out-of-order nodes)")
    return diagram


def fspa_from_json(obj: dict, where: str = "fspa.json") -> Fspa:
    """Rebuild an :class:`Fspa` from a ``tltlc.fspa`` object of version 1 (its diagram is
    rebuilt from the DNF guards, which must partition the letters) or 2 (its node table).
    Malformed content raises ``ValueError`` naming the field."""
    states = _states(obj)
    preds = tuple(obj["predicates"])
    if obj.get("version") == 1:
        column = {p: j for j, p in enumerate(preds)}
        per: list[list[tuple[int, list[tuple[int, int]]]]] = [[] for _ in states]
        for i, e in enumerate(obj["edges"]):
            for end in ("source", "target"):
                x = e[end]
                if not isinstance(x, int) or isinstance(x, bool) or not 0 <= x < len(states):
                    raise ValueError(f"{where}: edges[{i}].{end} {x!r} names no state")
            cubes = []
            for cube in e["dnf"]:
                care = val = 0
                for a, v in cube.items():
                    bit = 1 << column[a]
                    care |= bit
                    val |= bit if v else 0
                cubes.append((care, val))
            per[e["source"]].append((e["target"], cubes))
        diagram = from_cubes(len(preds), per, where)
        return Fspa(formula=obj["formula"], predicates=preds, initial=obj["initial"],
                    states=states, diagram=diagram)
    fspa = Fspa(formula=obj["formula"], predicates=preds, initial=obj["initial"],
                states=states, diagram=diagram_from_json(obj, len(states), where))
    listed = [(e["source"], e["target"]) for e in obj["edges"]]
    if listed != list(fspa.edge_pairs()):
        raise ValueError(f"{where}: the edges listed are not the diagram's edges (in order)")
    return fspa

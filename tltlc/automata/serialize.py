"""fspa.json: the compiler's artifact (docs/formats.md), version 2 for one automaton and
version 3 for a decomposed one (a :class:`~tltlc.automata.product.ProductFspa`: its
components, each in version 2's automaton fields), and its reader (versions 1, 2 and 3)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from .. import __version__
from .diagram import Diagram, canonical, from_cubes
from .fspa import Fspa, State
from .guards import guards_fit

if TYPE_CHECKING:   # product.py loads numpy: imported only where a product is read or written
    from .product import ProductFspa

FORMAT_VERSION = 2
PRODUCT_VERSION = 3     # a decomposed automaton (docs/formats.md, fspa.json version 3)
READS = (1, 2, 3)
#: the keys of one automaton in version 2, and of each component in version 3
AUTOMATON_KEYS = ("formula", "predicates", "initial", "states", "diagram", "guards", "edges")
ENERGY_RULE = "max"     # J(q) = max_c J_c(q_c) (docs/semantics.md, Decomposed automata)


def fspa_json(fspa: Fspa | ProductFspa, source_path: str, source_sha256: str) -> dict:
    """The ``tltlc.fspa`` object: version 2 for one automaton (unchanged, byte for byte, by
    the decomposition), version 3 for a product."""
    if not isinstance(fspa, Fspa):
        return _product_json(fspa, source_path, source_sha256)
    return {"format": "tltlc.fspa", "version": FORMAT_VERSION, **_automaton_json(fspa),
            "source": {"path": source_path, "sha256": source_sha256},
            "tltlc_version": __version__}


def _product_json(prod: ProductFspa, source_path: str, source_sha256: str) -> dict:
    return {
        "format": "tltlc.fspa",
        "version": PRODUCT_VERSION,
        "formula": prod.formula,
        "predicates": list(prod.predicates),
        "components": [_automaton_json(c) for c in prod.components],
        "columns": [list(cols) for cols in prod.columns],
        "parts": [list(ps) for ps in prod.parts],
        "energy_rule": ENERGY_RULE,
        "source": {"path": source_path, "sha256": source_sha256},
        "tltlc_version": __version__,
    }


def _automaton_json(fspa: Fspa) -> dict:
    """The automaton fields of version 2 (:data:`AUTOMATON_KEYS`), in that order."""
    pairs = fspa.edge_pairs()
    guards = guards_fit(len(pairs), fspa.diagram)
    if guards:
        edges = [{"source": e.source, "target": e.target, "guard": e.guard,
                  "dnf": [{a: v for a, v in cube} for cube in e.dnf]} for e in fspa.edges]
    else:
        edges = [{"source": s, "target": t} for s, t in pairs]
    return {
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


def fspa_from_json(obj: dict, where: str = "fspa.json") -> Fspa | ProductFspa:
    """Rebuild an :class:`Fspa` from a ``tltlc.fspa`` object of version 1 (its diagram is
    rebuilt from the DNF guards, which must partition the letters) or 2 (its node table),
    or a :class:`~tltlc.automata.product.ProductFspa` from version 3 (each component as
    version 2). Malformed content raises ``ValueError`` naming the field."""
    if obj.get("version") == PRODUCT_VERSION:
        return product_from_json(obj, where)
    return _automaton_from_json(obj, where)


def _automaton_from_json(obj: dict, where: str) -> Fspa:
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


def _check_ids(fspa: Fspa, where: str) -> None:
    ids = [s.id for s in fspa.states]
    if ids != list(range(len(ids))) or not 0 <= fspa.initial < len(ids):
        raise ValueError(f"{where}: state ids are not 0..N-1 or the initial state is none "
                         "of them")


def _strings(value: object, what: str) -> list[str]:
    if not isinstance(value, list) or not all(isinstance(x, str) for x in value):
        raise ValueError(f"{what} is not a list of strings")
    return value


def _ints(value: object, what: str) -> list[int]:
    if not isinstance(value, list) or not all(
            isinstance(x, int) and not isinstance(x, bool) for x in value):
        raise ValueError(f"{what} is not a list of integers")
    return value


def product_from_json(obj: dict, where: str = "fspa.json") -> ProductFspa:
    """A version-3 object -> :class:`~tltlc.automata.product.ProductFspa`, checked: at
    least two components, each a valid version-2 automaton (named ``components[i]`` in
    errors); ``columns[c]`` maps component ``c``'s predicates, in order, to the same texts
    in ``predicates``; every predicate read by some component, none twice; one list of
    conjunct texts (``parts``) per component; the energy rule ``max``; fewer than 2^62
    product codes. Malformed content raises ``ValueError`` naming the field."""
    from .product import MAX_CODE, ProductFspa
    from .tables import MAX_COLUMNS

    if not isinstance(obj.get("formula"), str):
        raise ValueError(f"{where}: formula is not a string")
    preds = _strings(obj.get("predicates"), f"{where}: predicates")
    if len(set(preds)) != len(preds):
        raise ValueError(f"{where}: predicates lists a predicate twice")
    if len(preds) > MAX_COLUMNS:
        raise ValueError(f"{where}: {len(preds)} predicates; letters hold at most "
                         f"{MAX_COLUMNS}")
    if obj.get("energy_rule") != ENERGY_RULE:
        raise ValueError(f"{where}: energy_rule is {obj.get('energy_rule')!r}; this tltlc "
                         f"reads {ENERGY_RULE!r}")
    raw = obj.get("components")
    if not isinstance(raw, list) or len(raw) < 2:
        raise ValueError(f"{where}: components is not a list of two or more automata")
    columns, parts = obj.get("columns"), obj.get("parts")
    for name, value in (("columns", columns), ("parts", parts)):
        if not isinstance(value, list) or len(value) != len(raw):
            got = len(value) if isinstance(value, list) else type(value).__name__
            raise ValueError(f"{where}: {name} has {got} entries for {len(raw)} components "
                             "(one per component)")
    assert isinstance(columns, list) and isinstance(parts, list)
    comps: list[Fspa] = []
    cols: list[tuple[int, ...]] = []
    held: list[tuple[str, ...]] = []
    read: set[int] = set()
    for c, comp in enumerate(raw):
        at = f"{where}: components[{c}]"
        if not isinstance(comp, dict):
            raise ValueError(f"{at} is not an object")
        missing = [k for k in AUTOMATON_KEYS if k not in comp]
        if missing:
            raise ValueError(f"{at} lacks {', '.join(missing)}")
        extra = sorted(set(comp) - set(AUTOMATON_KEYS))
        if extra:
            raise ValueError(f"{at} has unknown keys {', '.join(map(repr, extra))}")
        cpreds = _strings(comp["predicates"], f"{at}.predicates")
        if not isinstance(comp["formula"], str):
            raise ValueError(f"{at}.formula is not a string")
        try:
            fspa = _automaton_from_json(comp, at)
        except (KeyError, TypeError, IndexError, AttributeError) as exc:
            raise ValueError(f"{at}: malformed automaton ({type(exc).__name__}: {exc})"
                             ) from None
        _check_ids(fspa, at)
        col = _ints(columns[c], f"{where}: columns[{c}]")
        if len(col) != len(cpreds):
            raise ValueError(f"{where}: columns[{c}] has {len(col)} entries for the "
                             f"{len(cpreds)} predicates of components[{c}]")
        for j, k in enumerate(col):
            if not 0 <= k < len(preds) or preds[k] != cpreds[j]:
                raise ValueError(f"{where}: columns[{c}][{j}] is {k!r}, not the column of "
                                 f"{cpreds[j]!r} in predicates")
        read |= set(col)
        ps = _strings(parts[c], f"{where}: parts[{c}]")
        if not ps:
            raise ValueError(f"{where}: parts[{c}] names no conjunct")
        comps.append(fspa)
        cols.append(tuple(col))
        held.append(tuple(ps))
    unread = [p for k, p in enumerate(preds) if k not in read]
    if unread:
        raise ValueError(f"{where}: predicates {', '.join(map(repr, unread))} are read by no "
                         "component")
    codes = 1
    for fspa in comps:
        codes *= fspa.num_states
    if codes >= MAX_CODE:
        raise ValueError(f"{where}: the components have {codes} product states, more than "
                         "int64 codes hold (2^62)")
    return ProductFspa(obj["formula"], tuple(preds), tuple(comps), tuple(cols), tuple(held))

"""Golden automata for the two paper specs, compared structurally.

``tests/data/golden/<stem>.json`` stores, per spec: the number of states, the initial state,
the sets of final / trap / absorbing states, the predicates, every edge as
(source, target, set of cubes) where a cube is a set of literals ``p`` / ``!p``, the energy
J of every state and the trap value. Nothing is compared as DOT or as raw text; the DOT file
is parsed minimally (nodes, double circles, the red trap, edge pairs).

The golden files were produced by :func:`regenerate` (run it with
``TLTLC_REGEN_GOLDEN=1 pytest tests/test_golden.py`` or ``python tests/test_golden.py``) and
then checked against the hand-verifiable facts in the ``test_*_facts`` tests below, which do
not read tltlc's energy table: they recompute J by breadth-first search, run traces through
the stored edges, and check that every state's guards partition all valuations.
"""

from __future__ import annotations

import itertools
import json
import os
import re
import sys
from collections import deque
from pathlib import Path

import pytest
from typer.testing import CliRunner

from tltlc.cli import app

ROOT = Path(__file__).resolve().parent.parent
GOLDEN = Path(__file__).resolve().parent / "data" / "golden"
SPECS = {"spec": ROOT / "specs" / "paper" / "spec.tltl",
         "literal": ROOT / "specs" / "paper" / "literal.tltl"}
REGEN = os.environ.get("TLTLC_REGEN_GOLDEN") == "1"

Cube = frozenset  # of literal strings, "p" or "!p"
EdgeKey = tuple  # (source, target, frozenset of cubes)


# ------------------------------------------------------------------------ extraction


def compile_to(spec: Path, out: Path) -> tuple[dict, dict, str]:
    result = CliRunner().invoke(app, ["compile", str(spec), "-o", str(out)])
    assert result.exit_code == 0, result.output
    return (json.loads((out / "fspa.json").read_text(encoding="utf-8")),
            json.loads((out / "energy.json").read_text(encoding="utf-8")),
            (out / "fspa.dot").read_text(encoding="utf-8"))


def cube_literals(cube: dict[str, bool]) -> list[str]:
    return sorted(p if v else "!" + p for p, v in cube.items())


def structure(fspa: dict, energy: dict) -> dict:
    """The golden record of one compiled spec (JSON-ready, canonically ordered)."""
    states = fspa["states"]
    assert [s["id"] for s in states] == list(range(len(states)))
    edges = [{"source": e["source"], "target": e["target"],
              "cubes": sorted(cube_literals(c) for c in e["dnf"])} for e in fspa["edges"]]
    edges.sort(key=lambda e: (e["source"], e["target"]))
    return {
        "states": len(states),
        "initial": fspa["initial"],
        "final": sorted(s["id"] for s in states if s["final"]),
        "trap": sorted(s["id"] for s in states if s["trap"]),
        "absorbing": sorted(s["id"] for s in states if s["absorbing"]),
        "predicates": list(fspa["predicates"]),
        "edges": edges,
        "J": {str(q): energy["J"][str(q)] for q in range(len(states))},
        "trap_value": energy["trap_value"],
    }


def edge_set(record: dict) -> set[EdgeKey]:
    return {(e["source"], e["target"], frozenset(Cube(c) for c in e["cubes"]))
            for e in record["edges"]}


def dump_golden(record: dict) -> str:
    """JSON with one edge per line, so that a regenerated golden diffs readably."""
    head = {k: v for k, v in record.items() if k != "edges"}
    text = json.dumps(head, indent=2, ensure_ascii=False)
    edges = ",\n".join("    " + json.dumps(e, ensure_ascii=False) for e in record["edges"])
    return text[:-2] + ',\n  "edges": [\n' + edges + "\n  ]\n}\n"


def regenerate(out_root: Path | None = None) -> None:
    """Rewrite tests/data/golden/*.json from the current compiler. Review the diff."""
    import tempfile

    GOLDEN.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        for stem, spec in SPECS.items():
            fspa, energy, _ = compile_to(spec, Path(out_root or tmp) / stem)
            record = {"spec": f"specs/paper/{spec.name}", **structure(fspa, energy)}
            (GOLDEN / f"{stem}.json").write_text(dump_golden(record), encoding="utf-8")


def load_golden(stem: str) -> dict:
    return json.loads((GOLDEN / f"{stem}.json").read_text(encoding="utf-8"))


# --------------------------------------------------------- independent helpers on records


def step(record: dict, state: int, letter: set[str]) -> int:
    """The successor on a letter (the set of true predicates); exactly one edge must fit."""
    fits = [e["target"] for e in outgoing(record, state)
            if any(all((lit[1:] not in letter) if lit.startswith("!") else (lit in letter)
                        for lit in cube) for cube in e["cubes"])]
    assert len(fits) == 1, f"state {state} on {sorted(letter)}: successors {fits}"
    return fits[0]


def outgoing(record: dict, state: int) -> list[dict]:
    index = record.get(("outgoing",))  # a non-JSON key: never confused with golden data
    if index is None:
        index = record[("outgoing",)] = {}
        for e in record["edges"]:
            index.setdefault(e["source"], []).append(e)
    return index.get(state, [])


def run(record: dict, trace: list[set[str]]) -> int:
    q = record["initial"]
    for letter in trace:
        q = step(record, q, letter)
    return q


def bfs_distance(record: dict) -> dict[int, int | None]:
    """Letters needed to reach a final state, over edges between distinct states."""
    back: dict[int, set[int]] = {q: set() for q in range(record["states"])}
    for e in record["edges"]:
        if e["source"] != e["target"]:
            back[e["target"]].add(e["source"])
    dist: dict[int, int | None] = {q: None for q in range(record["states"])}
    queue = deque(record["final"])
    for q in record["final"]:
        dist[q] = 0
    while queue:
        q = queue.popleft()
        for p in back[q]:
            if dist[p] is None:
                dist[p] = dist[q] + 1  # type: ignore[operator]
                queue.append(p)
    return dist


def check_complete_and_deterministic(record: dict) -> None:
    preds = record["predicates"]
    for q in range(record["states"]):
        for bits in itertools.product((False, True), repeat=len(preds)):
            step(record, q, {p for p, b in zip(preds, bits, strict=True) if b})


def check_energy_consistent(record: dict) -> None:
    j = {int(k): v for k, v in record["J"].items()}
    assert j == bfs_distance(record)
    finite = [v for v in j.values() if v is not None]
    assert record["trap_value"] == 1 + max(finite)
    for t in record["trap"]:
        assert j[t] is None
    for f in record["final"]:
        assert j[f] == 0


def only_self_loop_true(record: dict, q: int) -> bool:
    out = [e for e in record["edges"] if e["source"] == q]
    return len(out) == 1 and out[0]["target"] == q and out[0]["cubes"] == [[]]


# ----------------------------------------------------------------------------- regen


@pytest.mark.skipif(not REGEN, reason="set TLTLC_REGEN_GOLDEN=1 to rewrite the golden files")
def test_regenerate_golden():
    regenerate()


# ---------------------------------------------------------------- hand-verifiable facts

G = {"go(s1)", "go(s2)", "go(s3)"}


def L(*names: str) -> set[str]:  # noqa: N802 - a letter: the predicates that hold
    return set(names)


def test_spec_golden_facts():
    g = load_golden("spec")
    assert g["states"] == 12 and g["initial"] == 0
    assert len(g["final"]) == 1 and g["absorbing"] == g["final"]
    assert len(g["trap"]) == 1 and set(g["trap"]).isdisjoint(g["final"])
    assert only_self_loop_true(g, g["final"][0])
    assert only_self_loop_true(g, g["trap"][0])
    assert set(g["predicates"]) == {f"{a}(s{i})" for a in ("go", "do") for i in (1, 2, 3)}
    check_complete_and_deterministic(g)
    check_energy_consistent(g)
    # J(initial) = 3: via1 needs go(s1) at i, then do(s1) together with go(s3) at j > i,
    # then do(s3) at k > j (T puts its left side strictly before its right side).
    j = {int(k): v for k, v in g["J"].items()}
    assert j[g["initial"]] == 3
    assert j[g["trap"][0]] is None
    assert g["trap_value"] == 4

    final, trap = g["final"][0], g["trap"][0]
    # the shortest runs, through s1 and through s2
    assert run(g, [L("go(s1)"), L("do(s1)", "go(s3)"), L("do(s3)")]) == final
    assert run(g, [L("go(s2)"), L("do(s2)", "go(s3)"), L("do(s3)")]) == final
    # a slower run, with idle steps between; the final state is absorbing
    assert run(g, [set(), L("go(s1)"), set(), L("do(s1)"), L("go(s3)"), set(), L("do(s3)"),
                   set(), L("do(s3)")]) == final
    # serving s3 before s1 or s2 is fatal
    assert run(g, [L("do(s3)")]) == trap
    assert run(g, [L("go(s3)"), L("go(s3)", "do(s3)")]) == trap
    assert run(g, [L("go(s3)"), L("go(s3)", "do(s3)"), L("go(s1)"), L("go(s1)", "do(s1)")]) \
        == trap
    # go and do at the same step is not a service: neither accepted nor dead
    q = run(g, [L("go(s1)", "do(s1)"), L("go(s3)"), L("do(s3)")])
    assert q not in (final, trap)
    # no run of two letters is accepted (J = 3)
    letters = [set(c) for n in range(7) for c in itertools.combinations(sorted(g["predicates"]), n)]
    for a in letters:
        assert run(g, [a]) != final
        for b in letters:
            assert run(g, [a, b]) != final


def test_literal_golden_facts():
    g = load_golden("literal")
    # the spec file's comment: 90 states (MONA agrees) and no trap
    assert g["states"] == 90 and g["initial"] == 0
    assert g["trap"] == [] and g["absorbing"] == []
    assert g["final"]
    assert set(g["predicates"]) == {f"{a}(s{i})" for a in ("go", "do") for i in (1, 2, 3)}
    check_complete_and_deterministic(g)
    check_energy_consistent(g)
    j = {int(k): v for k, v in g["J"].items()}
    assert all(v is not None for v in j.values())
    # J(initial) = 2: phi1 and phi3 can both start at position 0 and finish at position 1
    assert j[g["initial"]] == 2
    finals = set(g["final"])
    assert run(g, [L("go(s1)", "go(s3)"), L("go(s1)", "do(s1)", "go(s3)", "do(s3)")]) in finals
    assert g["trap_value"] == 1 + max(j.values())
    # the flaw the spec file warns about: s3 served first, then s1, is accepted here
    # (and is fatal under spec.tltl, see above)
    assert run(g, [L("go(s3)"), L("go(s3)", "do(s3)"), L("go(s1)"), L("go(s1)", "do(s1)")]) \
        in finals
    # do(s_i) without go(s_i) breaks the G part of phi_i: not accepted
    assert run(g, [L("go(s1)", "go(s3)"), L("do(s1)", "go(s3)", "do(s3)")]) not in finals


# ------------------------------------------------------------------- golden vs compiler


@pytest.mark.parametrize("stem", sorted(SPECS))
def test_compiled_matches_golden(stem, tmp_path):
    g = load_golden(stem)
    fspa, energy, _ = compile_to(SPECS[stem], tmp_path / stem)
    got = structure(fspa, energy)
    assert got["states"] == g["states"]
    assert got["initial"] == g["initial"]
    assert set(got["final"]) == set(g["final"])
    assert set(got["trap"]) == set(g["trap"])
    assert set(got["absorbing"]) == set(g["absorbing"])
    assert got["predicates"] == g["predicates"]
    # one edge per (source, target): guards to the same target are merged
    pairs = [(e["source"], e["target"]) for e in fspa["edges"]]
    assert len(pairs) == len(set(pairs))
    got_edges, want_edges = edge_set(got), edge_set(g)
    assert got_edges == want_edges, (
        f"missing {sorted(want_edges - got_edges, key=repr)[:5]}, "
        f"extra {sorted(got_edges - want_edges, key=repr)[:5]}")
    assert got["J"] == g["J"]
    assert got["trap_value"] == g["trap_value"]


# ------------------------------------------------------------------- the DOT, structurally

_NODE = re.compile(r"^\s*(q\d+)\s*\[(.*)\];?\s*$")
_EDGE = re.compile(r"^\s*(\w+)\s*->\s*(\w+)\s*(\[.*\])?;?\s*$")


def parse_dot(text: str) -> dict:
    """A minimal reader for tltlc's DOT: node attributes and edge pairs."""
    nodes: dict[int, str] = {}
    edges: list[tuple[str, str]] = []
    for line in text.splitlines():
        m = _EDGE.match(line)
        if m:
            edges.append((m.group(1), m.group(2)))
            continue
        m = _NODE.match(line)
        if m:
            nodes[int(m.group(1)[1:])] = m.group(2)
    def has(attrs: str, pattern: str) -> bool:
        return re.search(pattern, attrs) is not None

    init = [t for s, t in edges if s == "__init"]
    state_edges = {(int(s[1:]), int(t[1:])) for s, t in edges if s != "__init"}
    return {
        "nodes": set(nodes),
        "doublecircle": {q for q, a in nodes.items() if has(a, r"shape\s*=\s*\"?doublecircle")},
        "red": {q for q, a in nodes.items() if has(a, r"(?<!font)color\s*=\s*\"?red")},
        "init": init,
        "edges": state_edges,
        # a quoted label, or an HTML-like one (<...>, the drawing's state labels)
        "labels": {q: next((g for g in (re.search(r'label\s*=\s*(?:"([^"]*)"|<(.*)>)', a)
                                        or re.match("()()", "")).groups() if g), "")
                   for q, a in nodes.items()},
    }


@pytest.mark.parametrize("stem", sorted(SPECS))
def test_dot_matches_golden(stem, tmp_path):
    g = load_golden(stem)
    _, _, dot = compile_to(SPECS[stem], tmp_path / stem)
    assert dot.lstrip().startswith("digraph")
    d = parse_dot(dot)
    assert d["nodes"] == set(range(g["states"]))
    assert d["doublecircle"] == set(g["final"])
    assert d["red"] == set(g["trap"])
    assert d["init"] == [f"q{g['initial']}"]
    assert d["edges"] == {(e["source"], e["target"]) for e in g["edges"]}
    for q, v in g["J"].items():
        label = d["labels"][int(q)]
        assert ("J=∞" in label) if v is None else (f"J={v:g}" in label), (q, label)


if __name__ == "__main__":
    regenerate()
    print(f"wrote {', '.join(str(GOLDEN / (s + '.json')) for s in SPECS)}", file=sys.stderr)

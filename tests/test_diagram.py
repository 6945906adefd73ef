"""The transition diagram (tltlc.automata.diagram) and fspa.json version 2.

Oracles: the DNF guards (``Edge.holds``, an edge-by-edge reading sharing no code with the
diagram walk), a naive reader of the JSON node table written from docs/formats.md, and the
numbering rule of docs/formats.md re-implemented on the JSON.
"""

from __future__ import annotations

import copy
import json
import random
from pathlib import Path

import pytest

import tltlc
from tests.oracles.formulas import random_formula
from tltlc.automata.fspa import Fspa
from tltlc.automata.guards import GUARDS_UP_TO_EDGES
from tltlc.automata.serialize import fspa_from_json, fspa_json
from tltlc.automata.tables import CubeTable
from tltlc.errors import CompileLimitError

ROOT = Path(__file__).resolve().parent.parent


def _automata() -> list[Fspa]:
    rng = random.Random(20261216)
    out = []
    for _ in range(40):
        atoms = ["a", "b", "c", "d", "e"][: rng.randint(1, 5)]
        f = tltlc.parse_formula(random_formula(rng, atoms, 4)[0])
        while not tltlc.compile_formula(f).predicates:   # (naive_step wants a variable)
            f = tltlc.parse_formula(random_formula(rng, atoms, 4)[0])
        out.append(tltlc.compile_formula(f))
    for spec in sorted(ROOT.glob("specs/paper/*.tltl")):
        out.append(tltlc.compile_formula(tltlc.parse_spec(spec.read_text()).formula))
    return out


AUTOMATA = _automata()


def naive_step(obj: dict, q: int, true: set[str]) -> int:
    """docs/formats.md, "Stepping by the node table", as a reader would write it."""
    index = {p: j for j, p in enumerate(obj["predicates"])}
    nodes = obj["diagram"]["nodes"]
    r = obj["diagram"]["roots"][q]
    while r >= 0:
        var, lo, hi = nodes[r]
        r = hi if obj["predicates"][var] in true else lo
    assert index  # the predicates name the variables
    return -r - 1


def naive_numbering(obj: dict) -> dict[int, int]:
    """docs/formats.md's numbering rule, applied to an artifact's own diagram: the
    renaming it implies (identity when the artifact is canonical)."""
    nodes, roots = obj["diagram"]["nodes"], obj["diagram"]["roots"]
    number = {obj["initial"]: 0}
    queue = [obj["initial"]]
    walked: set[int] = set()
    for q in queue:
        stack = [roots[q]]
        while stack:
            r = stack.pop()
            if r < 0:
                if -r - 1 not in number:
                    number[-r - 1] = len(number)
                    queue.append(-r - 1)
            elif r not in walked:
                walked.add(r)
                stack += [nodes[r][2], nodes[r][1]]
    return number


@pytest.mark.parametrize("k", range(len(AUTOMATA)))
def test_the_node_table_steps_like_the_guards(k: int) -> None:
    fspa = AUTOMATA[k]
    obj = fspa_json(fspa, "x", "0" * 64)
    rng = random.Random(k)
    for _ in range(64):
        true = {p for p in fspa.predicates if rng.random() < 0.5}
        val = {p: p in true for p in fspa.predicates}
        for q in range(fspa.num_states):
            hits = [e.target for e in fspa.outgoing(q) if e.holds(val)]
            assert hits == [naive_step(obj, q, true)]


@pytest.mark.parametrize("k", range(len(AUTOMATA)))
def test_numbering_is_the_documented_rule(k: int) -> None:
    obj = fspa_json(AUTOMATA[k], "x", "0" * 64)
    number = naive_numbering(obj)
    assert number == {q: q for q in range(len(obj["states"]))}
    assert obj["initial"] == 0


@pytest.mark.parametrize("k", range(len(AUTOMATA)))
def test_version_2_and_version_1_read_back(k: int) -> None:
    fspa = AUTOMATA[k]
    obj = json.loads(json.dumps(fspa_json(fspa, "x", "0" * 64)))
    assert obj["version"] == 2 and obj["guards"] is True
    again = fspa_from_json(obj)
    assert again == fspa and again.edges == fspa.edges
    v1 = {key: val for key, val in obj.items() if key not in ("diagram", "guards")}
    v1["version"] = 1
    old = fspa_from_json(v1)      # the diagram rebuilt from the DNFs
    assert old == fspa
    assert [e.guard for e in old.edges] == [e["guard"] for e in obj["edges"]]


def test_version_1_guards_that_do_not_partition_are_refused() -> None:
    fspa = tltlc.compile_formula(tltlc.parse_formula("F a"))
    obj = fspa_json(fspa, "x", "0" * 64)
    v1 = {key: val for key, val in obj.items() if key not in ("diagram", "guards")}
    v1["version"] = 1
    gap = copy.deepcopy(v1)
    gap["edges"] = [e for e in gap["edges"] if not (e["source"] == 0 and e["target"] != 0)]
    with pytest.raises(ValueError, match="do not cover"):
        fspa_from_json(gap)
    overlap = copy.deepcopy(v1)
    for e in overlap["edges"]:
        if e["source"] == 0:
            e["dnf"] = [{}]
    with pytest.raises(ValueError, match="overlap"):
        fspa_from_json(overlap)


def _broken(obj: dict, how: str) -> dict:
    bad = copy.deepcopy(obj)
    d = bad["diagram"]
    if how == "ref-out-of-range":
        d["nodes"][0][1] = 5
    elif how == "leaf-out-of-range":
        d["roots"][0] = -len(bad["states"]) - 1
    elif how == "equal-children":
        d["nodes"][0][2] = d["nodes"][0][1]
    elif how == "variable-order":
        d["nodes"][-1][0] = len(bad["predicates"]) - 1
    elif how == "duplicate-node":
        d["nodes"].append(list(d["nodes"][0]))
    elif how == "roots-count":
        d["roots"].pop()
    elif how == "vars":
        d["vars"] += 1
    elif how == "edges":
        bad["edges"] = bad["edges"][1:]
    return bad


@pytest.mark.parametrize("how", ["ref-out-of-range", "leaf-out-of-range", "equal-children",
                                 "variable-order", "duplicate-node", "roots-count", "vars",
                                 "edges"])
def test_malformed_diagrams_are_refused(how: str, tmp_path: Path) -> None:
    fspa = tltlc.compile_formula(tltlc.parse_formula("F(a & X F b) & G !c"))
    obj = fspa_json(fspa, "x", "0" * 64)
    bad = _broken(obj, how)
    with pytest.raises(ValueError):
        fspa_from_json(bad)
    # through a command: one line, exit 2, naming the file
    from typer.testing import CliRunner

    from tltlc.cli import app

    p = tmp_path / "fspa.json"
    p.write_text(json.dumps(bad), encoding="utf-8")
    r = CliRunner().invoke(app, ["render", "fspa", str(p), "-o", str(tmp_path / "x.dot")])
    assert r.exit_code == 2, r.output
    assert "malformed tltlc.fspa" in r.output and str(p) in r.output
    assert "Traceback" not in r.output


def test_compiling_builds_no_guard_and_stepping_needs_none() -> None:
    fspa = tltlc.compile_formula(tltlc.parse_formula("F a & F b & F c & G(d -> F e)"))
    assert "guards" not in fspa.__dict__          # compile_formula rendered no DNF
    table = CubeTable(fspa)
    table.delta(table.all_letters())
    assert fspa.step(0, {p: True for p in fspa.predicates}) >= 0
    assert "guards" not in fspa.__dict__ or not fspa.guards._state


def test_large_automata_leave_guards_out_of_the_artifacts(tmp_path: Path) -> None:
    text = " & ".join(f"F p{i}" for i in range(1, 10))          # 3^9 = 19683 edges
    fspa = tltlc.compile_formula(tltlc.parse_formula(text))
    assert len(fspa.edge_pairs()) > GUARDS_UP_TO_EDGES
    obj = json.loads(json.dumps(fspa_json(fspa, "x", "0" * 64)))
    assert obj["guards"] is False
    assert all(set(e) == {"source", "target"} for e in obj["edges"])
    assert fspa_from_json(obj) == fspa
    from tltlc.automata.dot import fspa_to_dot

    edges = [line for line in fspa_to_dot(fspa).splitlines()
             if " -> " in line and "__init" not in line]
    assert len(edges) == len(fspa.edge_pairs())
    assert not any("label=" in line for line in edges)
    jsonschema = pytest.importorskip("jsonschema")
    from importlib import resources

    schema = json.loads((resources.files("tltlc") / "schemas" / "fspa.schema.json").read_text())
    jsonschema.validate(obj, schema)
    # guards are still there on demand, and agree with stepping
    rng = random.Random(0)
    for _ in range(20):
        q = rng.randrange(fspa.num_states)
        x = rng.randrange(1 << len(fspa.predicates))
        t = fspa.diagram.step(q, x)
        covers = fspa.guards.state(q)
        assert any(all(bool(x >> (c >> 1) & 1) == (not c & 1) for c in cube)
                   for cube in covers[t])


def test_max_states_stops_a_product_before_it_is_built() -> None:
    """One state's successor function with 2^20 successors: the bound stops it while that
    function is being built (before this check it took 18 s and 1.2 GB)."""
    text = " & ".join(f"F p{i}" for i in range(1, 21))
    with pytest.raises(CompileLimitError):
        tltlc.compile_formula(tltlc.parse_formula(text), max_states=1)


# ------------------------------------------------- covers of product-shaped guards

def _random_function(b, rng, variables) -> int:
    """A random function over ``variables``: an OR of 1-3 random cubes."""
    from tltlc.automata.bdd import FALSE as F
    from tltlc.automata.bdd import TRUE as T
    f = F
    for _ in range(rng.randint(1, 3)):
        cube = T
        for v in rng.sample(variables, rng.randint(1, len(variables))):
            cube = b.and_(cube, b.literal(v, rng.random() < 0.5))
        f = b.or_(f, cube)
    return f


def test_product_guards_are_covered_factor_by_factor_as_isop_covers_them() -> None:
    """Covers.of splits a guard at cuts of the variable order (f = g & h, g above, h
    below) and multiplies the factors' covers; the oracle is Minato's recursion on the
    whole function (Covers._run), which must give the same cubes. Random products of 2-4
    factors over bands of 2-3 variables, and functions that do not split."""
    from tltlc.automata.bdd import BDD, FALSE, TRUE
    from tltlc.automata.guards import Covers, cube_key

    rng = random.Random(7)
    split = 0
    for trial in range(300):
        b = BDD()
        bands, v = [], 0
        for _ in range(rng.randint(2, 4)):
            width = rng.randint(2, 3)
            bands.append(list(range(v, v + width)))
            v += width
        for _ in range(v):
            b.new_var()
        f = TRUE
        for band in bands:
            f = b.and_(f, _random_function(b, rng, band))
        if trial % 3 == 0:  # an OR across bands usually does not split
            f = b.or_(f, _random_function(b, rng, [bands[0][0], bands[-1][-1]]))
        if f in (FALSE, TRUE):
            continue
        covers = Covers(b)
        split += covers._split(f) is not None
        expected = sorted(Covers(b)._run(f, f)[0], key=cube_key)
        assert covers.of(f) == expected, f"trial {trial}"
    assert split > 100  # the split path was taken (and the unsplit one too, trials % 3)


def test_a_guard_does_not_split_where_an_edge_crosses_the_cut_to_true() -> None:
    from tltlc.automata.bdd import BDD
    from tltlc.automata.guards import Covers

    b = BDD()
    x, y, z = (b.new_var() for _ in range(3))
    # x | (y & z): the edge x -> true crosses every cut below x
    f = b.or_(b.literal(x), b.and_(b.literal(y), b.literal(z)))
    assert Covers(b)._split(f) is None
    g = b.and_(b.or_(b.literal(x), b.literal(y)), b.literal(z, False))
    parts = Covers(b)._split(g)
    assert parts == (b.or_(b.literal(x), b.literal(y)), b.literal(z, False))
    assert Covers(b).of(g) == [(0, 5), (2, 5)]

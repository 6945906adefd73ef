"""World predicates: go/do (Eqs. 7-8), dist, at, comparisons; binding errors.

Values are checked against hand-worked numbers on the paper world, and the vectorised
``values()`` against a second, naive implementation below that evaluates one team state
at a time with its own breadth-first search (it shares no code with tltlc.world.graph).
"""

from __future__ import annotations

from collections import deque
from pathlib import Path

import numpy as np
import pytest

from tltlc.errors import SpecError, WorldError
from tltlc.logic import syntax as S
from tltlc.logic.parse import parse_formula, parse_spec
from tltlc.logic.printer import predicate_text
from tltlc.world.load import load_world, load_world_text
from tltlc.world.model import World
from tltlc.world.predicates import BoundPredicates, bind_predicates, check_spec_against_world

ROOT = Path(__file__).resolve().parents[1]
WORLDS = Path(__file__).resolve().parent / "assets" / "worlds"
PAPER = ROOT / "specs" / "paper" / "world.yaml"


@pytest.fixture(scope="module")
def paper() -> World:
    return load_world(PAPER)


def values(world: World, names: list[str], pos: list[list[int]],
           finished: list[list[bool]] | None = None) -> np.ndarray:
    b = bind_predicates(names, world)
    p = np.array(pos, dtype=np.int64)
    f = (np.zeros((len(pos), len(world.requests)), dtype=bool) if finished is None
         else np.array(finished, dtype=bool))
    return b.values(p, f)


# ------------------------------------------------------------------ hand-worked values


def test_eq7_independent_go(paper: World) -> None:
    # r1 at 4 = (0,4); s1 at 21 = (4,1): dist 4 + 3 = 7, go = 0.5 - 7
    # r2 at 18 = (3,3); s2 at 5 = (1,0): dist 2 + 3 = 5, go = 0.5 - 5
    v = values(paper, ["go(s1)", "go(s2)"], [[4, 18], [21, 5], [16, 0]])
    np.testing.assert_array_equal(v, [[-6.5, -4.5], [0.5, 0.5], [-0.5, -0.5]])


def test_eq8_shared_go(paper: World) -> None:
    # s3 at 12 = (2,2), owners r1 and r2: C3 - max(d1, d2)
    # r1 at 4: d1 = 2 + 2 = 4; r2 at 18: d2 = 1 + 1 = 2 -> 0.5 - 4
    # both at 12 -> 0.5; r1 at 12, r2 at 13 -> 0.5 - 1; r1 at 0, r2 at 24 -> 0.5 - 4
    v = values(paper, ["go(s3)"], [[4, 18], [12, 12], [12, 13], [0, 24], [7, 17]])
    np.testing.assert_array_equal(v[:, 0], [-3.5, 0.5, -0.5, -3.5, -0.5])


def test_eq8_min_over_several_vertices() -> None:
    w = load_world(WORLDS / "ok_general.yaml")  # lift at lab or hall, owners r1, r2
    # r1 at kitchen, r2 at store: lab max(1, 1) = 1, hall max(1, 3) = 3 -> 0.25 - 1
    # r1 at dock, r2 at dock: lab 1, hall 1 -> 0.25 - 1; both at hall -> 0.25
    v = values(w, ["go(lift)"], [[1, 4], [3, 3], [0, 0], [2, 2]])
    np.testing.assert_array_equal(v[:, 0], [-0.75, -0.75, 0.25, 0.25])


def test_go_true_exactly_on_the_request_vertex(paper: World) -> None:
    b = bind_predicates(["go(s1)", "go(s2)", "go(s3)"], paper)
    grid = np.array([(u, v) for u in range(25) for v in range(25)])
    t = b.truth(grid, np.zeros((len(grid), 3), dtype=bool))
    np.testing.assert_array_equal(t[:, 0], grid[:, 0] == 21)
    np.testing.assert_array_equal(t[:, 1], grid[:, 1] == 5)
    np.testing.assert_array_equal(t[:, 2], (grid[:, 0] == 12) & (grid[:, 1] == 12))


def test_do(paper: World) -> None:
    fin = [[True, False, False], [False, False, True], [False, False, False]]
    v = values(paper, ["do(s1)", "do(s2)", "do(s3)"], [[0, 0]] * 3, fin)
    np.testing.assert_array_equal(v, [[1, -1, -1], [-1, -1, 1], [-1, -1, -1]])
    w = load_world(WORLDS / "ok_general.yaml")  # do = 2
    v = values(w, ["do(clean)"], [[0, 0], [0, 0]], [[0, 1, 0], [1, 0, 1]])
    np.testing.assert_array_equal(v[:, 0], [2, -2])
    # finished given as 0/1 integers works like booleans
    assert bind_predicates(["do(s1)"], paper).values(
        np.array([[0, 0]]), np.array([[1, 0, 0]]))[0, 0] == 1


def test_dist_at_and_comparisons(paper: World) -> None:
    names = [
        "dist(r1, s3) <= 2",  # 2 - d(r1, 12)
        "dist(r2, 0) >= 3",  # d(r2, 0) - 3
        "at(r1, 21)",
        "at(r2, 21)",
        "dist(r1, s1) + 2 * dist(r2, s2) <= 10",  # 10 - (d1 + 2 d2)
        "-dist(r1, 4) >= -1.5",  # -d(r1, 4) + 1.5
        "go(s1) - do(s1) >= 0",
        "dist(r1, s2) * dist(r2, s1) <= 3",
        "3 <= 4",
        "dist(r1, 24) - dist(r1, 24) >= 0",
    ]
    pos = [[4, 18], [21, 0], [12, 12]]
    fin = [[False] * 3, [True, False, False], [False] * 3]
    v = values(paper, names, pos, fin)
    # row 0: r1 at 4, r2 at 18
    #   d(4,12) = 4 -> -2; d(18,0) = 3 + 3 = 6 -> 3; at: -1, -1
    #   d(4,21) = 7, d(18,5) = 5 -> 10 - 17 = -7; d(4,4) = 0 -> 1.5
    #   go(s1) = -6.5, do(s1) = -1 -> -5.5
    #   d(r1=4, s2=5) = 0 + 4 = 5... (0,4)->(1,0): 1 + 4 = 5; d(r2=18, s1=21): 1 + 2 = 3 -> 3 - 15
    # row 1: r1 at 21, r2 at 0
    #   d(21,12) = 2 + 1 = 3 -> -1; d(0,0) = 0 -> -3; at: 1, -1
    #   d(21,21) = 0, d(0,5) = 1 -> 10 - 2 = 8; d(21,4) = 4 + 3 = 7 -> -5.5
    #   go(s1) = 0.5, do(s1) = 1 -> -0.5
    #   d(21,5) = 3 + 1 = 4, d(0,21) = 4 + 1 = 5 -> 3 - 20
    # row 2: both at 12
    #   0 -> 2; d(12,0) = 4 -> 1; at: -1, -1
    #   d(12,21) = 2 + 1 = 3, d(12,5) = 1 + 2 = 3 -> 10 - 9 = 1; d(12,4) = 4 -> -2.5
    #   go(s1) = -2.5, do(s1) = -1 -> -1.5
    #   d(12,5) = 3, d(12,21) = 3 -> 3 - 9
    want = [
        [-2, 3, -1, -1, -7, 1.5, -5.5, -12, 1, 0],
        [-1, -3, 1, -1, 8, -5.5, -0.5, -17, 1, 0],
        [2, 1, -1, -1, 1, -2.5, -1.5, -6, 1, 0],
    ]
    np.testing.assert_array_equal(v, want)
    b = bind_predicates(names, paper)
    t = b.truth(np.array(pos), np.array(fin))
    np.testing.assert_array_equal(t, np.array(want) > 0)
    assert b.names == tuple(names) and len(b) == len(names)


def test_walls_blocked_and_unreachable_are_V() -> None:
    w = load_world(WORLDS / "ok_walls.yaml")
    # d(4, 12) = 6 around the wall and the blocked cell (see test_world)
    v = values(w, ["go(s3)", "dist(r1, s3) <= 0", "dist(r1, 12) >= 0"], [[4, 12]])
    np.testing.assert_array_equal(v, [[0.5 - 6, -6, 6]])
    # reach: r2 cannot enter the kitchen; dist to it counts as V = 5 vertices
    g = load_world(WORLDS / "ok_general.yaml")
    v = values(g, ["dist(r2, kitchen) >= 0", "dist(r1, kitchen) >= 0", "go(clean)"],
               [[0, 0], [1, 2]])
    np.testing.assert_array_equal(v, [[5, 1, 0.25 - 1], [5, 0, 0.25 - 1]])
    # an isolated vertex: go stays finite and negative
    n = load_world(WORLDS / "ok_numbered.yaml")
    v = values(n, ["dist(r2, s1) >= 0", "dist(r1, 40) <= 0", "dist(r1, s1) >= 0"],
               [[0, 3]])
    np.testing.assert_array_equal(v, [[4, -4, 2]])


def test_unreachable_go_is_c1_minus_V() -> None:
    text = """format: tltlc.world
version: 1
graph: {grid: {rows: 1, cols: 4}, walls: [[1, 2]]}
requests: {s1: {at: [0]}, s2: {at: [0, 1]}}
agents:
  r1: {start: 0, services: [s1, s2]}
  r2: {start: 1, services: [s2]}
horizon: 5
"""
    w = load_world_text(text)
    # r1 at 3 cannot get back to 0: V = 4; shared s2 with r1 cut off: max(4, .) = 4
    v = values(w, ["go(s1)", "go(s2)"], [[3, 1], [0, 1], [1, 1]])
    np.testing.assert_array_equal(v, [[0.5 - 4, 0.5 - 4], [0.5, -0.5], [-0.5, 0.5]])
    assert np.isfinite(v).all()


def test_empty_batch(paper: World) -> None:
    b = bind_predicates(["go(s1)", "do(s2)", "go(s3)"], paper)
    out = b.values(np.zeros((0, 2), dtype=np.int64), np.zeros((0, 3), dtype=bool))
    assert out.shape == (0, 3) and out.dtype == np.float64


# ------------------------------------------------------- a naive second implementation


def naive_distance(world: World, agent: int, u: int, v: int) -> float:
    reach = set(world.agents[agent].reach)
    if u not in reach:
        return float("inf")
    seen = {u: 0}
    q = deque([u])
    while q:
        x = q.popleft()
        for y in world.graph.neighbors[x]:
            if y is not None and y in reach and y not in seen:
                seen[y] = seen[x] + 1
                q.append(y)
    return float(seen.get(v, float("inf")))


def naive_value(world: World, text: str, pos: list[int], fin: list[bool]) -> float:
    big = float(world.graph.num_vertices)

    def d(i: int, u: int, v: int) -> float:
        return min(naive_distance(world, i, u, v), big)

    def target(t: S.Term) -> list[int]:
        if isinstance(t, S.Name) and world.request_index(t.id) is not None:
            return list(world.requests[world.request_index(t.id)].at)  # type: ignore[index]
        label = str(t.value) if isinstance(t, S.Num) else t.id  # type: ignore[union-attr]
        return [world.graph.labels.index(label)]

    def term(t: S.Term) -> float:
        if isinstance(t, S.Num):
            return float(t.value)
        if isinstance(t, S.Neg):
            return -term(t.operand)
        if isinstance(t, S.Arith):
            a, b = term(t.left), term(t.right)
            return a + b if t.op == "+" else a - b if t.op == "-" else a * b
        assert isinstance(t, S.Call)
        if t.name in ("go", "do"):
            r = world.request_index(t.args[0].id)  # type: ignore[union-attr]
            assert r is not None
            req = world.requests[r]
            if t.name == "do":
                return world.do if fin[r] else -world.do
            return world.go - min(max(d(i, pos[i], v) for i in req.owners) for v in req.at)
        i = world.agent_index(t.args[0].id)  # type: ignore[union-attr]
        assert i is not None
        if t.name == "at":
            return 1.0 if pos[i] == target(t.args[1])[0] else -1.0
        return min(d(i, pos[i], v) for v in target(t.args[1]))

    f = parse_formula(text)
    if isinstance(f, S.Compare):
        a, b = term(f.left), term(f.right)
        return a - b if f.op == ">=" else b - a
    assert isinstance(f, S.Atom)
    return term(f.term)


CASES = {
    "paper": (PAPER, ["go(s1)", "do(s1)", "go(s3)", "do(s3)", "go(s2)", "do(s2)",
                      "dist(r1, s3) <= 2", "at(r2, 12)", "dist(r1, 7) + dist(r2, s1) >= 4",
                      "2 * go(s3) - dist(r2, 0) <= -(1 - go(s1))"]),
    "walls": (WORLDS / "ok_walls.yaml", ["go(s1)", "go(s3)", "dist(r2, 14) >= 3",
                                         "at(r1, 12)", "do(s3)", "dist(r1, s3) * 0.5 <= 1"]),
    "general": (WORLDS / "ok_general.yaml", ["go(fetch)", "go(clean)", "go(lift)", "do(lift)",
                                             "dist(r2, kitchen) >= 1", "at(r1, lab)",
                                             "dist(r1, clean) - dist(r2, lift) >= 0"]),
    "numbered": (WORLDS / "ok_numbered.yaml", ["go(s1)", "dist(r2, 30) <= 1", "at(r1, 20)",
                                               "dist(r1, 40) + dist(r2, s1) >= 0"]),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_vectorised_values_match_naive(case: str) -> None:
    path, names = CASES[case]
    w = load_world(path)
    rng = np.random.default_rng(hash(case) % 2**32)
    n_vertices = w.graph.num_vertices
    pos = rng.integers(0, n_vertices, size=(150, len(w.agents)))
    # mostly positions inside each agent's reach, some outside (rows of inf = V)
    for i, a in enumerate(w.agents):
        inside = rng.random(len(pos)) < 0.9
        pos[inside, i] = rng.choice(a.reach, size=int(inside.sum()))
    fin = rng.random((len(pos), len(w.requests))) < 0.5
    b = bind_predicates(names, w)
    got = b.values(pos, fin)
    want = np.array([[naive_value(w, n, list(p), list(f)) for n in names]
                     for p, f in zip(pos.tolist(), fin.tolist(), strict=True)])
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(b.truth(pos, fin), want > 0)


def test_values_on_big_batches(paper: World) -> None:
    """A big batch gives the rows of small ones (speed: benchmarks/env.py, not a test)."""
    b = bind_predicates(list(CASES["paper"][1]), paper)
    rng = np.random.default_rng(0)
    pos = rng.integers(0, 25, size=(200_000, 2))
    fin = rng.random((200_000, 3)) < 0.1
    out = b.values(pos, fin)
    assert out.shape == (200_000, 10)
    np.testing.assert_array_equal(out[:10], b.values(pos[:10], fin[:10]))
    np.testing.assert_array_equal(out[-7:], b.values(pos[-7:], fin[-7:]))


def test_input_checks(paper: World) -> None:
    b = bind_predicates(["go(s1)"], paper)
    fin = np.zeros((1, 3), dtype=bool)
    with pytest.raises(WorldError, match=r"shape \[B, 2\]"):
        b.values(np.array([4, 18]), fin)
    with pytest.raises(WorldError, match="integer"):
        b.values(np.array([[4.0, 18.0]]), fin)
    with pytest.raises(WorldError, match=r"0\.\.24"):
        b.values(np.array([[4, 25]]), fin)
    with pytest.raises(WorldError, match="finished"):
        b.values(np.array([[4, 18]]), np.zeros((1, 2), dtype=bool))


# --------------------------------------------------------------------------- errors


@pytest.mark.parametrize(("name", "message"), [
    ("p", "the bare name 'p' is not a predicate"),
    ("r1 <= 2", "the bare name 'r1' has no value"),
    ("foo(s1)", "unknown predicate function 'foo'"),
    ("go(s1, s2)", "go takes 1 argument, got 2"),
    ("dist(r1) <= 1", "dist takes 2 arguments, got 1"),
    ("go(s9)", "unknown request 's9' in go"),
    ("do(3)", "unknown request '3' in do"),
    ("go(r1)", "'r1' is an agent, not a request"),
    ("at(r9, 3)", "unknown agent 'r9' in at"),
    ("dist(s1, s2) <= 1", "unknown agent 's1' in dist"),
    ("at(r1, 25)", "unknown vertex '25' in at"),
    ("at(r1, s1)", "unknown vertex 's1' in at"),
    ("dist(r1, 2.5) <= 1", "unknown request or vertex '2.5'"),
    ("dist(r1, s4) <= 1", "unknown request or vertex 's4' in dist"),
    ("dist(r1, s1)", "is a distance, not a predicate"),
    ("go(s1) & go(s2)", "is a formula, not a predicate"),
    ("go(s1", "is not a predicate"),
])
def test_binding_errors(paper: World, name: str, message: str) -> None:
    with pytest.raises(WorldError) as info:
        bind_predicates(["go(s1)", name], paper)
    exc = info.value
    assert message in exc.message, exc.message
    assert exc.hint and "Traceback" not in exc.render()
    assert exc.__cause__ is None and (exc.__context__ is None or exc.__suppress_context__)


def test_blocked_vertex_is_unknown() -> None:
    w = load_world(WORLDS / "ok_walls.yaml")
    with pytest.raises(WorldError) as info:
        bind_predicates(["at(r1, 13)"], w)
    assert "unknown vertex '13'" in info.value.message
    assert "vertex 13 is blocked" in (info.value.hint or "")


SPEC = """# a spec with a mistake inside a definition
phi1 := go(s1) T do(s1)
near := dist(r1, s3) <= 2 &
        at(r2,  s9)
spec F phi1 & F near
"""


def test_spec_error_points_into_the_spec(paper: World) -> None:
    with pytest.raises(SpecError) as info:
        check_spec_against_world(SPEC, paper, spec_path="task.tltl")
    exc = info.value
    assert exc.location is not None
    # "        at(r2,  s9)": the argument s9 starts at column 17
    assert (exc.location.path, exc.location.line, exc.location.column) == ("task.tltl", 4, 17)
    assert exc.message == "unknown vertex 's9' in at(...)"
    lines = exc.render().split("\n")
    assert lines[0] == "task.tltl:4:17: error: unknown vertex 's9' in at(...)"
    assert lines[1] == "            at(r2,  s9)"
    assert lines[2] == "    " + " " * 16 + "^^"
    assert lines[3].startswith("hint: ")
    # the same through bind_predicates with the spec's text
    names = ["go(s1)", "do(s1)", "dist(r1, s3) <= 2", "at(r2, s9)"]
    with pytest.raises(SpecError) as info2:
        bind_predicates(names, paper, spec_text=SPEC, spec_path="task.tltl")
    assert info2.value.render() == exc.render()
    # without the spec: a WorldError naming the predicate
    with pytest.raises(WorldError, match=r"predicate 'at\(r2, s9\)': unknown vertex"):
        bind_predicates(names, paper)


def test_spec_error_on_a_bare_name_and_unknown_function(paper: World) -> None:
    with pytest.raises(SpecError) as info:
        check_spec_against_world("spec F go(s1) & G !(p | foo(s2))\n", paper, spec_path="s")
    loc = info.value.location
    assert loc is not None and (loc.line, loc.column, loc.end_column) == (1, 21, 22)
    assert "bare name 'p'" in info.value.message
    with pytest.raises(SpecError) as info:
        check_spec_against_world("spec F go(s1) & G !foo(s2)\n", paper, spec_path="s")
    loc = info.value.location
    assert loc is not None and (loc.line, loc.column, loc.end_column) == (1, 20, 27)


def test_predicate_not_in_the_spec_is_a_world_error(paper: World) -> None:
    with pytest.raises(WorldError):
        bind_predicates(["go(s7)"], paper, spec_text="spec F go(s1)\n")


def test_check_paper_spec(paper: World) -> None:
    text = (ROOT / "specs" / "paper" / "spec.tltl").read_text()
    b = check_spec_against_world(text, paper, spec_path="specs/paper/spec.tltl")
    assert isinstance(b, BoundPredicates)
    spec = parse_spec(text)
    assert b.names == tuple(predicate_text(p) for p in S.predicates(spec.formula))
    assert set(b.names) == {"go(s1)", "do(s1)", "go(s2)", "do(s2)", "go(s3)", "do(s3)"}
    # a parsed Spec works too
    assert check_spec_against_world(spec, paper).names == b.names
    lit = (ROOT / "specs" / "paper" / "literal.tltl").read_text()
    assert len(check_spec_against_world(lit, paper)) == 6


def test_same_predicate_twice(paper: World) -> None:
    b = bind_predicates(["go(s1)", "go(s1)"], paper)
    v = b.values(np.array([[21, 0]]), np.zeros((1, 3), dtype=bool))
    np.testing.assert_array_equal(v, [[0.5, 0.5]])

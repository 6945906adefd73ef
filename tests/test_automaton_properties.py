"""Structural and semantic properties of compiled FSPAs (no MONA needed).

(a) For random formulas: guards of a state are pairwise disjoint and complete; every edge's
    ``dnf`` denotes its ``guard`` text; DNF cubes are prime implicants and the cover is
    irredundant; trap and absorbing flags are right; states are numbered breadth-first; the
    automaton is minimal; acceptance agrees with the direct LTLf semantics (``holds``) on
    every trace up to length 4, and the initial state's ``final`` flag is the verdict on
    the empty trace.
(b) Determinism: the same formula compiles to equal automata, also in fresh interpreters
    with other hash seeds.
(c) The paper specs.
(d) Operator letters inside names.
"""

from __future__ import annotations

import itertools
import json
import os
import random
import subprocess
import sys
from collections import deque
from collections.abc import Mapping, Sequence
from pathlib import Path

import pytest

from tests.oracles.formulas import holds, random_formula, random_formula_tree, to_tltlc
from tltlc import compile_formula, parse_formula, parse_spec, to_text
from tltlc.automata.fspa import Fspa
from tltlc.errors import SpecError
from tltlc.logic import syntax as S
from tltlc.logic.printer import predicate_text

ROOT = Path(__file__).resolve().parent.parent
ATOMS = ("a", "b", "c", "d")

# ------------------------------------------------------------------------ samples


def _structure_sample() -> list[str]:
    out = []
    for i in range(200):
        rng = random.Random(7_000 + i)
        text, _ = random_formula(rng, list(ATOMS[: 1 + i % 4]), 2 + (i // 4) % 4)
        out.append(text)
    return out


STRUCTURE_SAMPLE = _structure_sample()
# hand-written formulas with predicate calls and comparisons (guards print these as
# `!(x <= 2)`; the guard parser must read them back)
EXTRA_FORMULAS = [
    "F go(s1) & G !(dist(r1, s3) <= 2)",
    "(x + 1 >= 2 * y) U (go(r1, s2) | -x <= 0.5)",
    "G (dist(r1, s1) <= 2 -> F at(r1, 12)) & !(x >= 1) T (y <= 3)",
    "X (a <-> b >= 1) | G F (c -> !d)",
]
CHUNK = 20
STRUCTURE_CHUNKS = [STRUCTURE_SAMPLE[i : i + CHUNK] for i in range(0, len(STRUCTURE_SAMPLE), CHUNK)]


def _semantics_sample() -> list[S.Formula]:
    """Formula trees over at most 3 atoms (all traces up to length 4: <= 4680 of them)."""
    out = []
    for i in range(60):
        rng = random.Random(9_000 + i)
        out.append(random_formula_tree(rng, list(ATOMS[: 1 + i % 3]), 2 + (i // 3) % 3))
    return out


SEMANTICS_SAMPLE = _semantics_sample()

# ------------------------------------------------------------------------ helpers


def letters(preds: Sequence[str]) -> list[dict[str, bool]]:
    return [dict(zip(preds, bits, strict=True))
            for bits in itertools.product((False, True), repeat=len(preds))]


def boolean_value(f: S.Formula, valuation: Mapping[str, bool]) -> bool:
    """Propositional value of a guard formula; predicates are looked up by their text."""
    if isinstance(f, S.Const):
        return f.value
    if isinstance(f, (S.Atom, S.Compare)):
        return valuation[predicate_text(f)]
    if isinstance(f, S.Not):
        return not boolean_value(f.operand, valuation)
    if isinstance(f, S.And):
        return boolean_value(f.left, valuation) and boolean_value(f.right, valuation)
    if isinstance(f, S.Or):
        return boolean_value(f.left, valuation) or boolean_value(f.right, valuation)
    if isinstance(f, S.Implies):
        return not boolean_value(f.left, valuation) or boolean_value(f.right, valuation)
    if isinstance(f, S.Iff):
        return boolean_value(f.left, valuation) == boolean_value(f.right, valuation)
    if isinstance(f, S.Xor):
        return boolean_value(f.left, valuation) != boolean_value(f.right, valuation)
    raise AssertionError(f"a guard contains a temporal operator: {f!r}")


def empty_trace_value(f: S.Formula) -> bool:
    """Truth on the empty trace as MONA/ltlf2dfa decide it: predicates false, ``G`` true
    (vacuously), so are ``WX``, ``R`` and ``W``; ``X``/``F``/``U``/``T`` false, Boolean
    connectives classical."""
    if isinstance(f, S.Const):
        return f.value
    if isinstance(f, (S.Atom, S.Compare)):
        return False
    if isinstance(f, S.Not):
        return not empty_trace_value(f.operand)
    if isinstance(f, S.And):
        return empty_trace_value(f.left) and empty_trace_value(f.right)
    if isinstance(f, S.Or):
        return empty_trace_value(f.left) or empty_trace_value(f.right)
    if isinstance(f, S.Implies):
        return not empty_trace_value(f.left) or empty_trace_value(f.right)
    if isinstance(f, S.Iff):
        return empty_trace_value(f.left) == empty_trace_value(f.right)
    if isinstance(f, S.Xor):
        return empty_trace_value(f.left) != empty_trace_value(f.right)
    if isinstance(f, (S.Always, S.WeakNext, S.Release, S.WeakUntil)):
        return True
    assert isinstance(f, (S.Next, S.Eventually, S.Until, S.Then))
    return False


def cube_set(cube: Sequence[tuple[str, bool]], vals: Sequence[Mapping[str, bool]]) -> frozenset:
    return frozenset(i for i, v in enumerate(vals) if all(v[a] == p for a, p in cube))


def check_structure(fspa: Fspa) -> None:
    """Every structural property; raises AssertionError naming the formula."""
    name = fspa.formula
    preds = fspa.predicates
    vals = letters(preds)
    everything = frozenset(range(len(vals)))
    n = fspa.num_states

    assert len(set(preds)) == len(preds), name
    assert fspa.initial == 0, name
    assert [s.id for s in fspa.states] == list(range(n)), name
    out: dict[int, list] = {q: [] for q in range(n)}
    for e in fspa.edges:
        assert 0 <= e.source < n and 0 <= e.target < n, (name, e)
        out[e.source].append(e)

    sets: dict[tuple[int, int], frozenset] = {}
    for q in range(n):
        targets = [e.target for e in out[q]]
        assert len(targets) == len(set(targets)), f"{name}: state {q} has parallel edges"
        covered: set[int] = set()
        for e in out[q]:
            assert e.dnf, f"{name}: edge {e} has an empty (false) guard"
            # the dnf denotes the guard text
            g = parse_formula(e.guard)
            guard_set = frozenset(i for i, v in enumerate(vals) if boolean_value(g, v))
            cubes = [cube_set(c, vals) for c in e.dnf]
            dnf_set = frozenset().union(*cubes)
            assert dnf_set == guard_set, f"{name}: edge {e}: dnf and guard text differ"
            assert (e.guard == "true") == (e.dnf == ((),)), (name, e)
            for c in e.dnf:
                atoms = [a for a, _ in c]
                assert len(atoms) == len(set(atoms)) and set(atoms) <= set(preds), (name, e)
                # prime: no literal can be dropped
                for k in range(len(c)):
                    bigger = cube_set(c[:k] + c[k + 1 :], vals)
                    assert not bigger <= guard_set, (
                        f"{name}: edge {e}: cube {c} is not prime (drop {c[k]})")
            # irredundant: no cube is covered by the others
            for k, cs in enumerate(cubes):
                others = frozenset().union(*(cubes[:k] + cubes[k + 1 :]))
                assert not cs <= others, f"{name}: edge {e}: cube {e.dnf[k]} is redundant"
            # disjoint from the other edges of the state
            assert not covered & guard_set, f"{name}: guards of state {q} overlap"
            covered |= guard_set
            sets[q, e.target] = guard_set
        assert covered == everything, f"{name}: guards of state {q} are not complete"

    delta = [[0] * len(vals) for _ in range(n)]
    for (q, t), gs in sets.items():
        for i in gs:
            delta[q][i] = t

    # every state reachable; numbered breadth-first along the edge order
    order, seen = [0], {0}
    queue = deque([0])
    while queue:
        q = queue.popleft()
        for e in out[q]:
            if e.target not in seen:
                seen.add(e.target)
                order.append(e.target)
                queue.append(e.target)
    assert order == list(range(n)), f"{name}: states not numbered breadth-first: {order}"

    # trap: exactly the states from which no final state is reachable; at most one
    can_win = {q for q in range(n) if fspa.states[q].final}
    changed = True
    while changed:
        changed = False
        for q in range(n):
            if q not in can_win and any(e.target in can_win for e in out[q]):
                can_win.add(q)
                changed = True
    traps = [q for q in range(n) if q not in can_win]
    assert [q for q in range(n) if fspa.states[q].trap] == traps, f"{name}: trap flags"
    assert len(traps) <= 1, f"{name}: {len(traps)} trap states (not minimal)"
    assert fspa.trap == (traps[0] if traps else None), name
    for q in traps:
        assert [(e.target, e.guard) for e in out[q]] == [(q, "true")], (
            f"{name}: trap {q} is not a true self-loop")

    # absorbing: final with a true self-loop (and nothing else)
    for s in fspa.states:
        self_true = [(e.target, e.guard) for e in out[s.id]] == [(s.id, "true")]
        assert s.absorbing == (s.final and self_true), f"{name}: absorbing flag of {s.id}"
    assert fspa.finals == [s.id for s in fspa.states if s.final], name

    # minimal: Moore partition refinement over explicit letters separates every state
    block = [int(fspa.states[q].final) for q in range(n)]
    while True:
        sig = [(block[q], *(block[t] for t in delta[q])) for q in range(n)]
        ids = {s: i for i, s in enumerate(dict.fromkeys(sig))}
        new = [ids[s] for s in sig]
        if len(set(new)) == len(set(block)):
            break
        block = new
    assert len(set(block)) == n, (
        f"{name}: not minimal: {n} states but {len(set(block))} equivalence classes")

    # step() follows the same table
    for q in range(n):
        for i, v in enumerate(vals):
            assert fspa.step(q, v) == delta[q][i]


# ---------------------------------------------------------------------- (a) structure


@pytest.mark.parametrize("chunk", STRUCTURE_CHUNKS,
                         ids=[f"formulas{i * CHUNK}-{i * CHUNK + len(c) - 1}"
                              for i, c in enumerate(STRUCTURE_CHUNKS)])
def test_structure_of_random_formulas(chunk) -> None:
    for text in chunk:
        check_structure(compile_formula(parse_formula(text)))


@pytest.mark.parametrize("text", EXTRA_FORMULAS)
def test_structure_with_calls_and_comparisons(text) -> None:
    fspa = compile_formula(parse_formula(text))
    assert any("<=" in p or ">=" in p for p in fspa.predicates)
    check_structure(fspa)


@pytest.mark.parametrize("name", ["spec.tltl", "literal.tltl"])
def test_structure_of_paper_specs(name) -> None:
    check_structure(compile_formula(_paper(name).formula))


def test_structure_sample_uses_every_operator() -> None:
    kinds: set[str] = set()
    for text in STRUCTURE_SAMPLE:
        stack = [parse_formula(text)]
        while stack:
            g = stack.pop()
            kinds.add(f"{type(g).__name__}{g.value}" if isinstance(g, S.Const)
                      else type(g).__name__)
            stack.extend(S.children(g))
    assert kinds == {"ConstTrue", "ConstFalse", "Atom", "Not", "And", "Or", "Implies", "Iff",
                     "Next", "Eventually", "Always", "Until", "Then", "Xor", "WeakNext",
                     "Release", "WeakUntil"}


# ---------------------------------------------------------------------- (a) semantics


def _all_traces(atoms: Sequence[str], max_len: int):
    vals = letters(atoms)
    for n in range(1, max_len + 1):
        yield from itertools.product(vals, repeat=n)


@pytest.mark.parametrize("index", range(len(SEMANTICS_SAMPLE)))
def test_acceptance_agrees_with_ltlf_semantics(index) -> None:
    tree = SEMANTICS_SAMPLE[index]
    text = to_tltlc(tree)
    fspa = compile_formula(parse_formula(text))
    atoms = sorted({*fspa.predicates, *ATOMS[: 1 + index % 3]})
    for trace in _all_traces(atoms, 4):
        expected = holds(tree, trace)
        assert fspa.accepts(trace) == expected, (
            f"{text!r} on {list(trace)}: tltlc says {not expected}, LTLf says {expected}")


@pytest.mark.parametrize("chunk", STRUCTURE_CHUNKS,
                         ids=[f"formulas{i * CHUNK}-{i * CHUNK + len(c) - 1}"
                              for i, c in enumerate(STRUCTURE_CHUNKS)])
def test_initial_final_is_the_empty_trace_verdict(chunk) -> None:
    bad = []
    for text in chunk:
        f = parse_formula(text)
        fspa = compile_formula(f)
        if fspa.states[fspa.initial].final != empty_trace_value(f):
            bad.append(f"{text!r}: initial final={fspa.states[fspa.initial].final}, "
                       f"empty-trace verdict {empty_trace_value(f)}")
    assert not bad, "\n".join(bad)


# ---------------------------------------------------------------------- (b) determinism


def test_compiling_twice_gives_equal_automata() -> None:
    for text in STRUCTURE_SAMPLE + EXTRA_FORMULAS:
        a = compile_formula(parse_formula(text))
        b = compile_formula(parse_formula(text))
        assert a == b, text
        assert hash(a.edges) == hash(b.edges)


def _dump(fspa: Fspa) -> dict:
    return {
        "formula": fspa.formula,
        "predicates": list(fspa.predicates),
        "initial": fspa.initial,
        "states": [[s.id, s.final, s.trap, s.absorbing] for s in fspa.states],
        "edges": [[e.source, e.target, e.guard, [list(map(list, c)) for c in e.dnf]]
                  for e in fspa.edges],
    }


_CHILD = """
import json, sys
from tltlc import compile_formula, parse_formula, to_text
out = []
for text in json.load(sys.stdin):
    f = compile_formula(parse_formula(text))
    out.append({"text": to_text(parse_formula(text)), "formula": f.formula,
                "predicates": list(f.predicates), "initial": f.initial,
                "states": [[s.id, s.final, s.trap, s.absorbing] for s in f.states],
                "edges": [[e.source, e.target, e.guard, [list(map(list, c)) for c in e.dnf]]
                          for e in f.edges]})
json.dump(out, sys.stdout)
"""


@pytest.mark.parametrize("hash_seed", ["0", "12345"])
def test_fresh_interpreter_gives_identical_automata(hash_seed) -> None:
    texts = STRUCTURE_SAMPLE[:60] + EXTRA_FORMULAS + [to_text(_paper("spec.tltl").formula)]
    env = {**os.environ, "PYTHONHASHSEED": hash_seed}
    proc = subprocess.run([sys.executable, "-c", _CHILD], input=json.dumps(texts),
                          capture_output=True, text=True, env=env, cwd=ROOT, check=True,
                          timeout=120)
    child = json.loads(proc.stdout)
    for text, got in zip(texts, child, strict=True):
        want = {"text": to_text(parse_formula(text)), **_dump(compile_formula(parse_formula(text)))}
        assert got == want, text


# ---------------------------------------------------------------------- (c) paper specs


def _paper(name: str) -> S.Spec:
    path = ROOT / "specs" / "paper" / name
    return parse_spec(path.read_text(encoding="utf-8"), str(path))


def test_paper_spec() -> None:
    fspa = compile_formula(_paper("spec.tltl").formula)
    assert fspa.num_states == 12
    assert len(fspa.finals) == 1
    (final,) = fspa.finals
    assert fspa.states[final].absorbing
    assert sum(s.trap for s in fspa.states) == 1
    assert fspa.trap is not None and not fspa.states[fspa.trap].final
    assert set(fspa.predicates) == {"go(s1)", "do(s1)", "go(s2)", "do(s2)", "go(s3)", "do(s3)"}


def test_paper_literal_spec() -> None:
    fspa = compile_formula(_paper("literal.tltl").formula)
    assert fspa.num_states == 90
    assert fspa.trap is None
    assert not any(s.trap for s in fspa.states)


# ------------------------------------------------------------- (d) letters vs names


def A(name: str) -> S.Atom:
    return S.Atom(S.Name(name))


@pytest.mark.parametrize("name", ["Fuel", "Goal", "Xpos", "Until_x", "notify", "specs", "Tx",
                                  "Gx", "Ux", "F1", "X_", "aUb", "truex", "false_", "nota",
                                  "andy", "oracle", "iffy", "nextt", "implies2", "alwaysX",
                                  "thenF", "untilG", "eventually_", "spec_", "_X", "T0"])
def test_operator_letters_inside_names_are_atoms(name) -> None:
    assert parse_formula(name) == A(name)
    fspa = compile_formula(parse_formula(name))
    assert fspa.predicates == (name,)
    assert to_text(parse_formula(name)) == name


@pytest.mark.parametrize("text, expected", [
    ("F Goal", S.Eventually(A("Goal"))),
    ("X Xpos", S.Next(A("Xpos"))),
    ("G Fuel", S.Always(A("Fuel"))),
    ("a U b", S.Until(A("a"), A("b"))),
    ("aUb", A("aUb")),
    ("a T b", S.Then(A("a"), A("b"))),
    ("aTb", A("aTb")),
    ("Tx T xT", S.Then(A("Tx"), A("xT"))),
    ("Until_x U Goal", S.Until(A("Until_x"), A("Goal"))),
    ("XX", A("XX")),
    ("X X a", S.Next(S.Next(A("a")))),
    ("X(a)", S.Next(A("a"))),
    ("F(Goal)", S.Eventually(A("Goal"))),
    ("G(F(Fuel))", S.Always(S.Eventually(A("Fuel")))),
    ("Goal(x)", S.Atom(S.Call("Goal", (S.Name("x"),)))),
    ("not notify", S.Not(A("notify"))),
    ("notify and specs", S.And(A("notify"), A("specs"))),
    ("nota or andy", S.Or(A("nota"), A("andy"))),
    ("next Xpos", S.Next(A("Xpos"))),
    ("eventually Fuel until Goal", S.Until(S.Eventually(A("Fuel")), A("Goal"))),
    ("always Tx then Ux", S.Then(S.Always(A("Tx")), A("Ux"))),
    ("Fuel implies Goal", S.Implies(A("Fuel"), A("Goal"))),
    ("Fuel iff Goal", S.Iff(A("Fuel"), A("Goal"))),
    ("!Fuel", S.Not(A("Fuel"))),
    ("◇Goal ∧ □Fuel", S.And(S.Eventually(A("Goal")), S.Always(A("Fuel")))),
    ("○Xpos", S.Next(A("Xpos"))),
    ("Fuel >= 2", S.Compare(">=", S.Name("Fuel"), S.Num(2))),
    ("F Fuel <= X1", S.Eventually(S.Compare("<=", S.Name("Fuel"), S.Name("X1")))),
])
def test_operators_and_names(text, expected) -> None:
    f = parse_formula(text)
    assert f == expected
    assert parse_formula(to_text(f)) == f


@pytest.mark.parametrize("text", [
    "X", "F", "G", "a U", "X U b", "true(a) U b", "not", "next",
    # infix keywords in an operand position (where the parser expects a name)
    "U", "T", "until", "then", "and", "or", "implies", "iff", "spec",
    "a U T", "F T", "X U", "a & and", "G until", "f(U)",
])
def test_keywords_are_never_atoms(text) -> None:
    """Every word in KEYWORDS is reserved: it may not be an atom or a call name, even
    where the parser expects an operand (so `a U T` is a missing operand, not `a U (T)`)."""
    with pytest.raises(SpecError):
        parse_formula(text)

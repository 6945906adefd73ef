"""Differential test of the compiler against an independent oracle: MONA via ltlf2dfa.

For a fixed, reproducible sample of random formulas (and a few hand-picked ones, and the
paper specs) the FSPA that ``compile_formula`` builds is compared with MONA's minimal DFA:

* the languages must agree on every non-empty trace -- checked exactly by a breadth-first
  search over the product automaton (``find_difference``), which yields a *shortest*
  distinguishing trace when they do not;
* the state counts must be equal (both automata are minimal, and the initial state's
  ``final`` flag follows MONA's verdict on the empty trace);
* ``fspa.states[fspa.initial].final`` must equal MONA's empty-trace verdict.

MONA missing: the tests are skipped, unless ``TLTLC_REQUIRE_MONA=1`` is set (CI sets
it), in which case they fail.
"""

from __future__ import annotations

import os
import random
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import pytest

from tests.oracles.formulas import find_difference, random_formula
from tests.oracles.mona import ExplicitDFA, mona_available, mona_dfa
from tltlc import compile_formula, parse_formula, parse_spec
from tltlc.automata.fspa import Fspa
from tltlc.logic import syntax as S
from tltlc.logic.printer import predicate_text

ROOT = Path(__file__).resolve().parent.parent
ATOMS = ("a", "b", "c", "d")
NUM_FORMULAS = 336
CHUNK = 16
BASE_SEED = 20240601
MIN_OCCURRENCES = 50

# --------------------------------------------------------------------------- sample


def _sample() -> list[tuple[int, str, str]]:
    """``(seed, tltlc text, ltlf2dfa text)``; 1..4 atoms and depths 2..5, all seeded."""
    out = []
    for i in range(NUM_FORMULAS):
        seed = BASE_SEED + i
        rng = random.Random(seed)
        atoms = list(ATOMS[: 1 + i % 4])
        depth = 2 + (i // 4) % 4
        tltlc_text, ltlf_text = random_formula(rng, atoms, depth)
        out.append((seed, tltlc_text, ltlf_text))
    return out


SAMPLE = _sample()
CHUNKS = [SAMPLE[i : i + CHUNK] for i in range(0, len(SAMPLE), CHUNK)]

# Formulas whose value on the empty trace is easy to get wrong (constants under temporal
# operators, simplifications that are valid only on non-empty traces), in both syntaxes.
EDGE_CASES: list[tuple[str, str]] = [
    ("true", "true"),
    ("false", "false"),
    ("a", "a"),
    ("!a", "!(a)"),
    ("X true", "X(true)"),
    ("X false", "X(false)"),
    ("!X true", "!(X(true))"),
    ("F true", "F(true)"),
    ("F false", "F(false)"),
    ("G true", "G(true)"),
    ("G false", "G(false)"),
    ("!F true", "!(F(true))"),
    ("F G true", "F(G(true))"),
    ("G F false", "G(F(false))"),
    ("a U true", "(a U true)"),
    ("a U false", "(a U false)"),
    ("true U a", "(true U a)"),
    ("false U a", "(false U a)"),
    ("false U !a", "(false U !(a))"),
    ("!(false U !a)", "!((false U !(a)))"),
    ("!(a U true)", "!((a U true))"),
    ("!a & F true", "(!(a) & F(true))"),
    ("true T a", "F((true) & X(F(a)))"),
    ("a T true", "F((a) & X(F(true)))"),
    ("a T false", "F((a) & X(F(false)))"),
    ("!(a T b)", "!(F((a) & X(F(b))))"),
    ("G a", "G(a)"),
    ("F a", "F(a)"),
    ("X a | !X a", "(X(a) | !(X(a)))"),
    ("WX a", "WX(a)"),
    ("WX false", "WX(false)"),
    ("!WX true", "!(WX(true))"),
    ("a R b", "(a R b)"),
    ("false R a", "(false R a)"),
    ("a R false", "(a R false)"),
    ("a W b", "((a U b) | G(a))"),
    ("a W false", "((a U false) | G(a))"),
    ("false W a", "((false U a) | G(false))"),
    ("!(a W b)", "!(((a U b) | G(a)))"),
    ("a xor b", "!((a <-> b))"),
    ("a xor true", "!((a <-> true))"),
]

# ------------------------------------------------------------------------------ MONA


@pytest.fixture(scope="module")
def mona() -> Callable[[str], ExplicitDFA]:
    ok, reason = mona_available()
    if not ok:
        message = f"MONA oracle unavailable: {reason}"
        if os.environ.get("TLTLC_REQUIRE_MONA") == "1":
            pytest.fail(f"{message} (TLTLC_REQUIRE_MONA=1 forbids skipping)", pytrace=False)
        pytest.skip(message)
    return mona_dfa


# ------------------------------------------------------------------------- helpers


def _show(trace: Sequence[Mapping[str, bool]]) -> str:
    letters = []
    for v in trace:
        letters.append("{" + ", ".join(a if v[a] else f"!{a}" for a in sorted(v)) + "}")
    return " ".join(letters) or "<empty>"


def _compare(
    text: str,
    fspa: Fspa,
    dfa: ExplicitDFA,
    rename: Mapping[str, str] | None = None,
) -> list[str]:
    """Every disagreement between ``fspa`` and MONA's ``dfa``, as messages naming ``text``.

    ``rename`` maps FSPA predicate texts to the atom names given to MONA (identity if None).
    """
    rename = dict(rename or {})
    atoms = list(dict.fromkeys([*fspa.predicates, *(a for a in dfa.atoms if a not in
                                                      rename.values())]))

    def mona_step(state: int, valuation: Mapping[str, bool]) -> int:
        return dfa.step(state, {rename.get(a, a): v for a, v in valuation.items()})

    problems = []
    diff = find_difference(
        fspa.step, fspa.initial, lambda q: fspa.states[q].final,
        mona_step, dfa.initial, dfa.is_accepting,
        atoms,
    )
    if diff is not None:
        fspa_verdict = fspa.accepts(diff)
        problems.append(
            f"{text!r}: languages differ; shortest distinguishing trace "
            f"(length {len(diff)}): {_show(diff)} -- tltlc "
            f"{'accepts' if fspa_verdict else 'rejects'}, MONA "
            f"{'rejects' if fspa_verdict else 'accepts'}"
        )
    if fspa.num_states != dfa.num_states:
        problems.append(
            f"{text!r}: tltlc has {fspa.num_states} states, MONA {dfa.num_states}"
        )
    init_final = fspa.states[fspa.initial].final
    if init_final != dfa.initial_accepts_empty:
        problems.append(
            f"{text!r}: initial state final={init_final}, but MONA's verdict on the empty "
            f"trace is {dfa.initial_accepts_empty}"
        )
    return problems


def to_ltlf2dfa(f: S.Formula, name: Callable[[S.Formula], str]) -> str:
    """ltlf2dfa syntax of a tltlc AST; predicates become ``name(p)``."""
    if isinstance(f, S.Const):
        return "true" if f.value else "false"
    if isinstance(f, (S.Atom, S.Compare)):
        return name(f)
    if isinstance(f, S.Not):
        return f"!({to_ltlf2dfa(f.operand, name)})"
    if isinstance(f, S.Next):
        return f"X({to_ltlf2dfa(f.operand, name)})"
    if isinstance(f, S.WeakNext):
        return f"WX({to_ltlf2dfa(f.operand, name)})"
    if isinstance(f, S.Eventually):
        return f"F({to_ltlf2dfa(f.operand, name)})"
    if isinstance(f, S.Always):
        return f"G({to_ltlf2dfa(f.operand, name)})"
    left, right = to_ltlf2dfa(f.left, name), to_ltlf2dfa(f.right, name)
    if isinstance(f, S.Then):
        return f"F(({left}) & X(F({right})))"
    if isinstance(f, S.WeakUntil):   # ltlf2dfa has no W
        return f"(({left} U {right}) | G({left}))"
    if isinstance(f, S.Xor):         # nor xor
        return f"!(({left} <-> {right}))"
    op = {S.And: "&", S.Or: "|", S.Implies: "->", S.Iff: "<->", S.Until: "U",
          S.Release: "R"}[type(f)]
    return f"({left} {op} {right})"


_KIND = {
    S.Not: "!", S.And: "&", S.Or: "|", S.Implies: "->", S.Iff: "<->", S.Next: "X",
    S.Eventually: "F", S.Always: "G", S.Until: "U", S.Then: "T", S.Atom: "atom",
    S.WeakNext: "WX", S.Release: "R", S.WeakUntil: "W", S.Xor: "xor",
}
ALL_KINDS = ("true", "false", "atom", "!", "&", "|", "->", "<->", "X", "F", "G", "U", "T",
             "WX", "R", "W", "xor")


def _count_kinds(f: S.Formula, counts: Counter) -> None:
    stack = [f]
    while stack:
        g = stack.pop()
        counts["true" if g == S.Const(True) else "false" if g == S.Const(False)
               else _KIND[type(g)]] += 1
        stack.extend(S.children(g))


# --------------------------------------------------------------------------- tests


def test_sample_is_large_and_uses_every_operator() -> None:
    assert len(SAMPLE) >= 320
    assert len({t for _, t, _ in SAMPLE}) >= 300, "the sample repeats itself"
    counts: Counter = Counter()
    atoms_used = set()
    for _, text, _ in SAMPLE:
        f = parse_formula(text)
        _count_kinds(f, counts)
        atoms_used |= {p.term.id for p in S.predicates(f)}  # type: ignore[union-attr]
    assert atoms_used == set(ATOMS)
    rare = {k: counts[k] for k in ALL_KINDS if counts[k] < MIN_OCCURRENCES}
    assert not rare, f"operators too rare in the sample: {rare} (all counts: {dict(counts)})"


@pytest.mark.parametrize(
    "chunk", CHUNKS, ids=[f"seeds{c[0][0] - BASE_SEED}-{c[-1][0] - BASE_SEED}" for c in CHUNKS]
)
def test_random_formulas_agree_with_mona(chunk, mona) -> None:
    problems = []
    for seed, tltlc_text, ltlf_text in chunk:
        fspa = compile_formula(parse_formula(tltlc_text))
        problems += [f"[seed {seed}] {p}" for p in _compare(tltlc_text, fspa, mona(ltlf_text))]
    assert not problems, "tltlc disagrees with MONA:\n" + "\n".join(problems)


@pytest.mark.parametrize("tltlc_text, ltlf_text", EDGE_CASES, ids=[t for t, _ in EDGE_CASES])
def test_edge_cases_agree_with_mona(tltlc_text, ltlf_text, mona) -> None:
    fspa = compile_formula(parse_formula(tltlc_text))
    problems = _compare(tltlc_text, fspa, mona(ltlf_text))
    assert not problems, "tltlc disagrees with MONA:\n" + "\n".join(problems)


@pytest.mark.parametrize("name, states", [("spec.tltl", 12), ("literal.tltl", 90)])
def test_paper_specs_agree_with_mona(name, states, mona) -> None:
    spec = parse_spec((ROOT / "specs" / "paper" / name).read_text(encoding="utf-8"), name)
    fspa = compile_formula(spec.formula)
    # predicate calls such as go(s1) are not ltlf2dfa atoms: rename them p0, p1, ...
    rename = {text: f"p{i}" for i, text in enumerate(fspa.predicates)}
    ltlf_text = to_ltlf2dfa(spec.formula, lambda p: rename[predicate_text(p)])
    dfa = mona(ltlf_text)
    problems = _compare(fspa.formula, fspa, dfa, rename)
    assert not problems, "tltlc disagrees with MONA:\n" + "\n".join(problems)
    assert fspa.num_states == states

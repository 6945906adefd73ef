"""Self-checks of the test oracles: MONA via ltlf2dfa, the formula generator, find_difference."""

from __future__ import annotations

import itertools
import random
import re
from collections.abc import Callable, Sequence

import pytest

from .formulas import (
    BINARY_OPS,
    UNARY_OPS,
    Formula,
    find_difference,
    holds,
    random_formula,
    random_formula_tree,
    to_ltlf2dfa,
    to_tltlc,
    valuations,
)
from .mona import ExplicitDFA, MonaError, mona_available, mona_dfa, parse_mona_output

_AVAILABLE, _REASON = mona_available()
needs_mona = pytest.mark.skipif(
    not _AVAILABLE, reason=f"MONA oracle unavailable: {_REASON}"
)

Valuation = dict[str, bool]


def tr(*letters: str) -> list[Valuation]:
    """A trace over atoms a, b from letters like ``"a"``, ``"!a"``, ``"a b"``, ``"!a b"``."""
    trace = []
    for letter in letters:
        v = {"a": False, "b": False}
        for lit in letter.split():
            v[lit.lstrip("!")] = not lit.startswith("!")
        trace.append(v)
    return trace


def compare(
    x: ExplicitDFA, y: ExplicitDFA, atoms: Sequence[str]
) -> list[Valuation] | None:
    return find_difference(
        x.step, x.initial, x.is_accepting, y.step, y.initial, y.is_accepting, atoms
    )


def all_traces(atoms: Sequence[str], max_len: int) -> list[list[Valuation]]:
    letters = valuations(atoms)
    return [
        list(t)
        for n in range(1, max_len + 1)
        for t in itertools.product(letters, repeat=n)
    ]


# ---------------------------------------------------------------------------
# find_difference on hand-written automata (no MONA)
# ---------------------------------------------------------------------------


def _parity_of(atom: str) -> Callable[[int, Valuation], int]:
    return lambda q, v: q ^ int(v[atom])


def test_find_difference_equal_languages() -> None:
    # "a at the last position", two different encodings: a 2-state DFA and a 3-state one.
    def step2(q: int, v: Valuation) -> int:
        return int(v["a"])

    def step3(q: str, v: Valuation) -> str:
        return ("y" if q != "y" else "Y") if v["a"] else "n"

    assert (
        find_difference(
            step2, 0, lambda q: q == 1, step3, "init", lambda q: q in "yY", ["a"]
        )
        is None
    )


def test_find_difference_shortest_witness() -> None:
    # Odd number of a's versus "at least one a": first differ on [a, a].
    odd = _parity_of("a")
    some: Callable[[int, Valuation], int] = lambda q, v: q | int(v["a"])
    witness = find_difference(
        odd, 0, lambda q: q == 1, some, 0, lambda q: q == 1, ["a"]
    )
    assert witness == [{"a": True}, {"a": True}]


def test_find_difference_ignores_empty_trace_and_uses_all_atoms() -> None:
    # Both accept exactly the non-empty traces, but A also accepts the empty one.
    a_step: Callable[[int, Valuation], int] = lambda q, v: 1
    diff = find_difference(
        a_step, 1, lambda q: q == 1, a_step, 0, lambda q: q == 1, ["a", "b"]
    )
    assert diff is None
    # "b somewhere" vs "a somewhere" over {a, b}: shortest witness has length 1.
    some_a: Callable[[int, Valuation], int] = lambda q, v: q | int(v["a"])
    some_b: Callable[[int, Valuation], int] = lambda q, v: q | int(v["b"])
    witness = find_difference(some_a, 0, bool, some_b, 0, bool, ["a", "b"])
    assert witness is not None and len(witness) == 1
    assert witness[0]["a"] != witness[0]["b"]


def test_find_difference_long_witness_and_no_atoms() -> None:
    # Counting modulo 3 vs modulo 5 (letters ignored): first differ at length 3.
    step3: Callable[[int, Valuation], int] = lambda q, v: (q + 1) % 3
    step5: Callable[[int, Valuation], int] = lambda q, v: (q + 1) % 5
    witness = find_difference(
        step3, 0, lambda q: q == 0, step5, 0, lambda q: q == 0, []
    )
    assert witness == [{}, {}, {}]


# ---------------------------------------------------------------------------
# the formula generator and the reference evaluator (no MONA)
# ---------------------------------------------------------------------------


def test_random_formula_uses_every_operator_and_is_deterministic() -> None:
    rng = random.Random(0)
    seen: set[str] = set()
    for _ in range(300):
        tltlc_text, ltlf_text = random_formula(rng, ["a", "b", "c"], 3)
        seen.update(re.findall(r"<->|->|true|false|xor|WX|[!&|XFGUTRW]|\b[abc]\b",
                               tltlc_text))
        assert tltlc_text.count("(") == tltlc_text.count(")")
        assert ltlf_text.count("(") == ltlf_text.count(")")
    assert seen >= {"true", "false", "a", "b", "c", *UNARY_OPS, *BINARY_OPS}
    assert random_formula(random.Random(42), ["a", "b"], 4) == random_formula(
        random.Random(42), ["a", "b"], 4
    )


def test_renderings() -> None:
    a, b = Formula("atom", name="a"), Formula("atom", name="b")
    f = Formula("T", (Formula("!", (a,)), Formula("X", (b,))))
    assert to_tltlc(f) == "((! a) T (X b))"
    assert to_ltlf2dfa(f) == "F((!(a)) & X(F(X(b))))"
    with pytest.raises(ValueError):
        random_formula(random.Random(0), ["true"], 2)


def test_holds_hand_cases() -> None:
    a, b = Formula("atom", name="a"), Formula("atom", name="b")
    then = Formula("T", (a, b))
    assert holds(then, tr("a", "b"))
    assert not holds(then, tr("a b"))
    assert not holds(then, tr("b", "a"))
    assert holds(Formula("U", (a, b)), tr("a", "a", "b"))
    assert not holds(Formula("U", (a, b)), tr("a", "!a", "b"))
    assert not holds(Formula("X", (a,)), tr("a"))
    assert holds(Formula("G", (a,)), tr("a", "a"))


# ---------------------------------------------------------------------------
# the MONA oracle
# ---------------------------------------------------------------------------


@needs_mona
def test_ltlf2dfa_parses_500_generated_formulas() -> None:
    from ltlf2dfa.parser.ltlf import LTLfParser

    parser = LTLfParser()
    rng = random.Random(500)
    for _ in range(500):
        _, ltlf_text = random_formula(rng, ["a", "b", "c", "d"], 4)
        parser(ltlf_text)


@needs_mona
@pytest.mark.parametrize(
    ("formula", "accepted", "rejected"),
    [
        ("F(a)", [tr("a"), tr("!a", "a")], [tr("!a"), tr("!a", "!a")]),
        ("X(a)", [tr("!a", "a"), tr("a", "a", "!a")], [tr("a"), tr("a", "!a")]),
        ("G(a)", [tr("a"), tr("a", "a", "a")], [tr("!a"), tr("a", "!a")]),
        ("a", [tr("a"), tr("a", "!a")], [tr("!a"), tr("!a", "a")]),
        (
            "(a U b)",
            [tr("b"), tr("a", "a", "b"), tr("!a b")],
            [tr("a"), tr("a", "!a", "b"), tr("!a", "b")],
        ),
        (
            "F((a) & X(F(b)))",
            [tr("a", "b"), tr("!a", "a", "!b", "b")],
            [tr("a b"), tr("b", "a"), tr("a")],
        ),
        ("(a -> X(b))", [tr("!a"), tr("a", "b")], [tr("a"), tr("a", "!b")]),
        ("(a <-> b)", [tr("a b"), tr("!a !b")], [tr("a !b"), tr("!a b")]),
        ("true", [tr("a"), tr("!a", "b")], []),
        ("false", [], [tr("a"), tr("!a", "b")]),
    ],
)
def test_mona_hand_cases(
    formula: str, accepted: list[list[Valuation]], rejected: list[list[Valuation]]
) -> None:
    dfa = mona_dfa(formula)
    for trace in accepted:
        assert dfa.accepts(trace), (formula, trace)
    for trace in rejected:
        assert not dfa.accepts(trace), (formula, trace)


@needs_mona
@pytest.mark.parametrize(
    ("formula", "atoms", "num_states", "accepts_empty"),
    [
        ("G(a)", ("a",), 2, True),
        ("F(a)", ("a",), 2, False),
        ("a", ("a",), 3, False),
        ("!(a)", ("a",), 3, True),
        ("X(a)", ("a",), 4, False),
        ("(a U b)", ("a", "b"), 3, False),
        ("true", (), 1, True),
        ("false", (), 1, False),
        ("(G(a) & F(!(a)))", ("a",), 1, False),
    ],
)
def test_mona_shapes_and_empty_trace(
    formula: str, atoms: tuple[str, ...], num_states: int, accepts_empty: bool
) -> None:
    dfa = mona_dfa(formula)
    assert dfa.atoms == atoms
    assert dfa.num_states == num_states == len(dfa.states())
    assert dfa.initial_accepts_empty is accepts_empty
    assert dfa.accepts([]) is accepts_empty
    assert len(dfa.delta()) == num_states * 2 ** len(atoms)


@needs_mona
def test_mona_language_equality_and_difference() -> None:
    g, not_f_not = mona_dfa("G(a)"), mona_dfa("!(F(!(a)))")
    assert compare(g, not_f_not, ["a"]) is None
    assert (
        compare(mona_dfa("(a U b)"), mona_dfa("(b | (a & X((a U b))))"), ["a", "b"])
        is None
    )
    assert (
        compare(mona_dfa("F((a) & X(F(b)))"), mona_dfa("F(a & X(F(b)))"), ["a", "b"])
        is None
    )
    # F a vs G a: [!a] is rejected by both, [a] accepted by both; [a, !a] or [!a, a] separate them.
    witness = compare(mona_dfa("F(a)"), g, ["a"])
    assert witness is not None and len(witness) == 2
    assert mona_dfa("F(a)").accepts(witness) != g.accepts(witness)
    # a vs !a differ already on traces of length 1.
    witness = compare(mona_dfa("a"), mona_dfa("!(a)"), ["a"])
    assert witness is not None and len(witness) == 1
    # Comparing over a larger alphabet: atoms unknown to one automaton are ignored.
    assert compare(mona_dfa("true"), mona_dfa("(a | !(a))"), ["a", "b"]) is None


@needs_mona
def test_mona_agrees_with_ltlf_semantics_on_random_formulas() -> None:
    rng = random.Random(2024)
    atoms = ["a", "b"]
    traces = all_traces(atoms, 4)
    for _ in range(40):
        tree = random_formula_tree(rng, atoms, 3)
        dfa = mona_dfa(to_ltlf2dfa(tree))
        for trace in traces:
            assert dfa.accepts(trace) == holds(tree, trace), (to_ltlf2dfa(tree), trace)


@needs_mona
def test_mona_dfa_matches_ltlf2dfa_dot() -> None:
    """Our reading of MONA's output agrees with ltlf2dfa's own DOT conversion."""
    import sympy
    from ltlf2dfa.ltlf2dfa import output2dot

    rng = random.Random(7)
    atoms = ["a", "b", "c"]
    for _ in range(30):
        dfa = mona_dfa(random_formula(rng, atoms, 3)[1])
        dot = output2dot(dfa.mona_output)
        edges = re.findall(r"^ (\d+) -> (\d+) \[label=\"(.*)\"\];$", dot, re.MULTILINE)
        (accepting,) = re.findall(r"doublecircle\];(.*);?$", dot, re.MULTILINE)
        nodes = {int(s) for e in edges for s in e[:2]} | {1}
        assert len(nodes) == dfa.num_states
        dot_accepting = {int(s) for s in accepting.replace(";", " ").split()}
        names = {a: sympy.Symbol(a) for a in atoms}
        guards = [
            (
                int(src),
                int(dst),
                sympy.parse_expr(
                    label,
                    local_dict={"true": sympy.true, "false": sympy.false, **names},
                ),
            )
            for src, dst, label in edges
        ]
        # DOT renumbers nothing, except that an unsatisfiable formula becomes state 1.
        rename = {dfa.initial: 1}
        for state in dfa.states():
            assert (rename.get(state, state) in dot_accepting) == dfa.is_accepting(
                state
            )
            for v in valuations(atoms):
                targets = [
                    dst
                    for src, dst, g in guards
                    if src == rename.get(state, state) and bool(g.subs(v))
                ]
                assert targets == [rename.get(dfa.step(state, v), dfa.step(state, v))]


def test_parse_mona_output_handles_dropped_variables() -> None:
    text = """
DFA for formula with free variables: B
Initial state: 0
Accepting states: 2
Rejecting states: 0 1

Automaton has 3 states and 3 BDD-nodes
Transitions:
State 0: X -> state 1
State 1: 0 -> state 1
State 1: 1 -> state 2
State 2: X -> state 2
A satisfying example of least length (1) is:
"""
    dfa = parse_mona_output(text, ["a", "b"])
    assert dfa.atoms == ("a", "b") and dfa.num_states == 2 and dfa.initial == 1
    assert dfa.accepts(tr("a !b", "!a b")) and not dfa.accepts(tr("a !b", "a !b"))
    with pytest.raises(MonaError):
        parse_mona_output(
            text.replace("State 0: X -> state 1", "State 0: 1 -> state 1"), ["b"]
        )


@needs_mona
def test_mona_errors() -> None:
    from lark.exceptions import LarkError

    with pytest.raises(LarkError):
        mona_dfa("F(")

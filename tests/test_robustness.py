"""Robustness of TLTL formulas on finite traces, against a naive oracle and by hand.

The oracle (``tests/oracles/naive_robustness.py``) is written straight from the equations of the
quantitative semantics; it shares no code with tltlc. Random formulas use every operator
and comparisons with arithmetic; traces mix small integers (ties, exact zeros), uniform
floats and huge values (1e12, +-inf) to exercise clipping.
"""

from __future__ import annotations

import functools
import math
import random
from dataclasses import dataclass

import numpy as np
import pytest

from tests.oracles.naive_robustness import (
    ALL_OPS,
    Undefined,
    leaves,
    naive_rho,
    ops_used,
    predicate_value,
    random_formula,
    random_leaf_pool,
    random_trace,
    term_vars,
    text,
)
from tltlc import compile_formula, parse_formula, robustness, robustness_batch, to_text
from tltlc.errors import TraceError

DEFAULT = 1.0e6
TOL = 1e-9


# ---------------------------------------------------------------------- random cases


@dataclass
class Case:
    node: tuple
    text: str
    trace: dict[str, list[float]]
    rho_max: float | None  # None: use the default (1e6)
    direct: dict[tuple, str]  # comparison node -> trace key holding its value directly

    @property
    def r(self) -> float:
        return DEFAULT if self.rho_max is None else self.rho_max

    def tltlc(self) -> float:
        f = parse_formula(self.text)
        if self.rho_max is None:
            return robustness(f, self.trace)
        return robustness(f, self.trace, rho_max=self.rho_max)

    def naive(self, t: int = 0) -> float:
        return naive_rho(self.node, self.trace, t, self.r, self.direct)

    def describe(self) -> str:
        extra = f", rho_max={self.rho_max}" if self.rho_max is not None else ""
        return f"formula {self.text!r}{extra}\n  trace {self.trace!r}"


def _canonical(leaf: tuple) -> str:
    """tltlc's name of a predicate (the text fspa.predicates and trace keys use)."""
    return to_text(parse_formula(text(leaf)))


def _trace_keys(pool_used: list[tuple], direct: dict[tuple, str]) -> list[str]:
    keys: list[str] = []
    for leaf in pool_used:
        if leaf[0] == "atom":
            new = [leaf[1]]
        elif leaf in direct:
            new = [direct[leaf]]
        else:
            new = sorted(term_vars(leaf[2]) | term_vars(leaf[3]))
        keys += [k for k in new if k not in keys]
    return keys


@functools.cache
def _formulas(seed: int, count: int) -> list[tuple[tuple, dict[tuple, str]]]:
    rng = random.Random(seed)
    out = []
    for _ in range(count):
        pool = random_leaf_pool(rng)
        node = random_formula(rng, pool, rng.randint(1, 4))
        direct = {leaf: _canonical(leaf) for leaf in leaves(node)
                  if leaf[0] == "cmp" and rng.random() < 0.2}
        out.append((node, direct))
    return out


@functools.cache
def _cases(seed: int, n_formulas: int, per_formula: int) -> list[Case]:
    rng = random.Random(seed * 7919 + 1)
    cases = []
    for node, direct in _formulas(seed, n_formulas):
        keys = _trace_keys(leaves(node), direct)
        if not keys:  # a formula of constants only: still give one (unused) sequence
            keys = ["p"]
        for _ in range(per_formula):
            length = rng.randint(1, 8)
            rho_max = rng.choice([None, None, 5.0, 2.5, 1000.0])
            cases.append(Case(node, text(node), random_trace(rng, keys, length), rho_max,
                              direct))
    return cases


def _split(cases: list[Case]) -> tuple[list[tuple[Case, float]], list[Case]]:
    """Cases where the equations give a number (with it), and those where they don't."""
    defined, undefined = [], []
    for c in cases:
        try:
            # any NaN predicate value, even one the formula never looks at, is undefined
            n1 = len(next(iter(c.trace.values())))
            for leaf in leaves(c.node):
                for t in range(n1):
                    predicate_value(leaf, c.trace, t, c.r, c.direct)
            defined.append((c, c.naive()))
        except Undefined:
            undefined.append(c)
    return defined, undefined


def _report(failures: list[str], total: int) -> str:
    head = "\n".join(sorted(failures, key=len)[:6])  # shortest (most minimal) first
    return f"{len(failures)} of {total} cases differ; first ones:\n{head}"


# ------------------------------------------------------------------- 1. vs the oracle


def test_generator_covers_every_operator_and_value_kind():
    used = set()
    for node, _ in _formulas(11, 400):
        used |= ops_used(node)
    assert used >= set(ALL_OPS)
    values = [v for c in _cases(11, 400, 4) for seq in c.trace.values() for v in seq]
    assert 0.0 in values and math.inf in values and -math.inf in values and 1e12 in values
    assert any(0 < abs(v) < 5 and v != int(v) for v in values)
    assert any(c.direct for c in _cases(11, 400, 4))
    assert any(c.rho_max == 2.5 for c in _cases(11, 400, 4))


def test_random_formulas_match_naive_oracle():
    cases = _cases(11, 400, 4)
    defined, _ = _split(cases)
    assert len(defined) >= 1200
    failures = []
    for c, want in defined:
        try:
            got = c.tltlc()
        except Exception as exc:  # noqa: BLE001 - report, don't stop at the first
            failures.append(f"{c.describe()}\n  raised {exc!r}, naive {want!r}")
            continue
        if not abs(got - want) <= TOL:
            failures.append(f"{c.describe()}\n  tltlc {got!r}, naive {want!r}")
    assert not failures, _report(failures, len(defined))


def test_random_formulas_never_return_inf_or_nan():
    """Every input without NaN gives a finite value in [-rho_max, rho_max]; this includes
    comparisons whose arithmetic meets inf - inf or 0 * inf."""
    cases = _cases(11, 400, 4) + _cases(12, 200, 4)
    failures = []
    for c in cases:
        got = c.tltlc()
        if not (math.isfinite(got) and -c.r <= got <= c.r):
            failures.append(f"{c.describe()}\n  tltlc {got!r}")
    assert not failures, _report(failures, len(cases))


def _groups(cases: list[Case]) -> dict[tuple, list[Case]]:
    groups: dict[tuple, list[Case]] = {}
    for c in cases:
        n1 = len(next(iter(c.trace.values())))
        groups.setdefault((c.text, n1, c.r), []).append(c)
    return groups


def test_batch_matches_single_trace_robustness():
    # more traces per formula so that batches of equal length form
    cases = [c for c, _ in _split(_cases(21, 120, 10))[0]]
    checked = 0
    failures = []
    for (txt, _n1, r), group in _groups(cases).items():
        f = parse_formula(txt)
        names = list(group[0].trace)
        values = np.array([[[c.trace[k][t] for k in names] for t in range(_n1)]
                           for c in group])
        got = robustness_batch(f, values, names, rho_max=r)
        assert got.shape == (len(group),)
        for c, g in zip(group, got, strict=True):
            single = robustness(f, c.trace, rho_max=r)
            want = c.naive()
            checked += 1
            if not (abs(g - single) <= TOL and abs(g - want) <= TOL):
                failures.append(f"{c.describe()}\n  batch {g!r}, single {single!r}, "
                                f"naive {want!r}")
    assert checked >= 600
    assert not failures, _report(failures, checked)


def test_batch_names_default_to_fspa_predicates():
    """With names=None the columns are the formula's predicates, as compile_formula lists
    them; a comparison column holds that comparison's value directly."""
    rng = random.Random(5)
    failures = []
    checked = 0
    for node, _ in _formulas(31, 150):
        f = parse_formula(text(node))
        preds = compile_formula(f).predicates
        nodes = leaves(node)
        assert list(preds) == [_canonical(leaf) for leaf in nodes]
        if not preds:
            continue
        direct = {leaf: _canonical(leaf) for leaf in nodes if leaf[0] == "cmp"}
        n1 = rng.randint(1, 8)
        traces = [random_trace(rng, list(preds), n1) for _ in range(3)]
        values = np.array([[[tr[k][t] for k in preds] for t in range(n1)] for tr in traces])
        got = robustness_batch(f, values)
        for tr, g in zip(traces, got, strict=True):
            want = naive_rho(node, tr, 0, DEFAULT, direct)
            checked += 1
            if not abs(g - want) <= TOL:
                failures.append(f"formula {text(node)!r} trace {tr!r}: batch {g!r}, "
                                f"naive {want!r}")
    assert checked >= 300
    assert not failures, _report(failures, checked)


def test_all_positions_match_naive_at_every_position():
    cases = [c for c, _ in _split(_cases(41, 150, 8))[0]]
    failures = []
    checked = 0
    for (txt, n1, r), group in _groups(cases).items():
        f = parse_formula(txt)
        names = list(group[0].trace)
        values = np.array([[[c.trace[k][t] for k in names] for t in range(n1)]
                           for c in group])
        got = robustness_batch(f, values, names, rho_max=r, all_positions=True)
        assert got.shape == (len(group), n1)
        for c, row in zip(group, got, strict=True):
            for t in range(n1):
                want = c.naive(t)
                checked += 1
                if not abs(row[t] - want) <= TOL:
                    failures.append(f"{c.describe()}\n  position {t}: tltlc {row[t]!r}, "
                                    f"naive {want!r}")
    assert checked >= 2000
    assert not failures, _report(failures, checked)


# ------------------------------------------------------------------ 2. sign property


@functools.cache
def _fspa(txt: str):
    return compile_formula(parse_formula(txt))


def test_sign_of_robustness_agrees_with_fspa_acceptance():
    cases = _cases(51, 300, 5)
    checked = positive = negative = 0
    failures = []
    for c in cases:
        nodes = leaves(c.node)
        n1 = len(next(iter(c.trace.values())))
        try:
            vals = [[predicate_value(leaf, c.trace, t, c.r, c.direct) for leaf in nodes]
                    for t in range(n1)]
        except Undefined:
            continue
        rho = c.tltlc()
        if rho == 0:
            continue
        fspa = _fspa(c.text)
        names = [_canonical(leaf) for leaf in nodes]
        assert list(fspa.predicates) == names
        word = [{k: v > 0 for k, v in zip(names, row, strict=True)} for row in vals]
        accepted = fspa.accepts(word)
        checked += 1
        positive += rho > 0
        negative += rho < 0
        if accepted != (rho > 0):
            failures.append(f"{c.describe()}\n  rho {rho!r} but accepts={accepted} on {word}")
    assert checked >= 1000 and positive >= 200 and negative >= 200
    assert not failures, _report(failures, checked)


# ------------------------------------------------------------- 3. worked by hand


def rho(txt: str, trace: dict, **kw) -> float:
    return robustness(parse_formula(txt), trace, **kw)


HAND = [
    # F p = max(1, -2, 3) = 3
    ("F p", {"p": [1, -2, 3]}, 3.0),
    # G p = min(1, -2, 3) = -2
    ("G p", {"p": [1, -2, 3]}, -2.0),
    # G p on one position = p(0) = 0.5
    ("G p", {"p": [0.5]}, 0.5),
    # X p at 0 = p(1) = -2
    ("X p", {"p": [1, -2, 3]}, -2.0),
    # X X p at 0 = p(2) = 3
    ("X X p", {"p": [1, -2, 3]}, 3.0),
    # X X X p: position 2 is the last one, so X p there is -rho_max
    ("X X X p", {"p": [1, -2, 3]}, -DEFAULT),
    # X p on a 1-step trace: -rho_max
    ("X p", {"p": [7]}, -DEFAULT),
    # !X p on a 1-step trace: +rho_max (strong next negated)
    ("!X p", {"p": [7]}, DEFAULT),
    # F X p: max(p(1), p(2), -rho_max) = max(-2, 3, -1e6) = 3
    ("F X p", {"p": [1, -2, 3]}, 3.0),
    # G X p: min(-2, 3, -rho_max) = -rho_max
    ("G X p", {"p": [1, -2, 3]}, -DEFAULT),
    # p U q, p = [2, 3, -1], q = [-5, -4, 6]
    #   t'=0: min(q0=-5, empty=+R) = -5
    #   t'=1: min(q1=-4, p0=2) = -4
    #   t'=2: min(q2=6, min(p0, p1)=2) = 2        -> max = 2
    ("p U q", {"p": [2, 3, -1], "q": [-5, -4, 6]}, 2.0),
    # p U q with p0 = 0.5: t'=2 gives min(6, min(0.5, 3)) = 0.5  -> 0.5
    ("p U q", {"p": [0.5, 3, -1], "q": [-5, -4, 6]}, 0.5),
    # p U q when q holds at once: t'=0: min(q0=4, +R) = 4; t'=1: min(1, p0=-3) = -3 -> 4
    ("p U q", {"p": [-3, 9], "q": [4, 1]}, 4.0),
    # p T q, p = [-1, 2, -3], q = [5, -1, 4]
    #   t'=0: min(q0=5, empty max=-R) = -R
    #   t'=1: min(q1=-1, p0=-1) = -1
    #   t'=2: min(q2=4, max(p0, p1)=2) = 2        -> max = 2
    ("p T q", {"p": [-1, 2, -3], "q": [5, -1, 4]}, 2.0),
    # p T q on one position: only t'=0 with an empty max -> -rho_max
    ("p T q", {"p": [9], "q": [9]}, -DEFAULT),
    # p T q where b only holds together with a: p = [3, -1], q = [4, -2]
    #   t'=0: -R ; t'=1: min(-2, 3) = -2  -> -2
    ("p T q", {"p": [3, -1], "q": [4, -2]}, -2.0),
    # comparisons: x <= 2 -> 2 - x ; F over x = [5, 1.5] -> max(-3, 0.5) = 0.5
    ("F x <= 2", {"x": [5, 1.5]}, 0.5),
    # x >= 2 -> x - 2 = 3 at position 0
    ("x >= 2", {"x": [5, 1.5]}, 3.0),
    # x + 2 * y <= 3 at 0: 3 - (1 + 2*0.5) = 1
    ("x + 2 * y <= 3", {"x": [1], "y": [0.5]}, 1.0),
    # -z >= 0.5: -z - 0.5 = -(-2) - 0.5 = 1.5
    ("-z >= 0.5", {"z": [-2]}, 1.5),
    # a call as a term: dist(r1, s3) <= 2 -> 2 - 0.75 = 1.25
    ("dist(r1, s3) <= 2", {"dist(r1, s3)": [0.75]}, 1.25),
    # the whole predicate text as a key: its value is used directly (-4)
    ("dist(r1, s3) <= 2", {"dist(r1, s3) <= 2": [-4]}, -4.0),
    # x * y - 1 >= 0: 2*3 - 1 - 0 = 5 ; G over [5, (-1)*2-1=-3] -> -3
    ("G x * y - 1 >= 0", {"x": [2, -1], "y": [3, 2]}, -3.0),
    # iff: a=2, b=-3: min(max(-2, -3), max(3, 2)) = min(-2, 3) = -2
    ("p <-> q", {"p": [2], "q": [-3]}, -2.0),
    # iff: a=2, b=5: min(max(-2, 5), max(-5, 2)) = min(5, 2) = 2
    ("p <-> q", {"p": [2], "q": [5]}, 2.0),
    # iff: a=-1, b=-4: min(max(1, -4), max(4, -1)) = min(1, 4) = 1
    ("p <-> q", {"p": [-1], "q": [-4]}, 1.0),
    # implies: max(-a, b) = max(-2, -3) = -2
    ("p -> q", {"p": [2], "q": [-3]}, -2.0),
    # and/or/not: min(2, -3) = -3 ; max(2, -3) = 2 ; -(2) = -2
    ("p & q", {"p": [2], "q": [-3]}, -3.0),
    ("p | q", {"p": [2], "q": [-3]}, 2.0),
    ("!p", {"p": [2]}, -2.0),
    # constants
    ("true", {"p": [0]}, DEFAULT),
    ("false", {"p": [0]}, -DEFAULT),
    ("p | true", {"p": [3]}, DEFAULT),
    # ties and zeros: F p over [0, 0] = 0
    ("F p", {"p": [0, 0]}, 0.0),
    # clipping: an atom at 1e12 counts as rho_max
    ("p", {"p": [1e12]}, DEFAULT),
    ("G p", {"p": [1e12, -math.inf]}, -DEFAULT),
    ("p", {"p": [math.inf]}, DEFAULT),
    # trace values are clipped before the arithmetic: x = 1e12 -> 1e6, so 2 - 1e6
    ("x <= 2", {"x": [1e12]}, 2 - DEFAULT),
    # ... and the comparison's value after it: 1e6 + 1e6 -> rho_max
    ("x + y >= 0", {"x": [1e12], "y": [math.inf]}, DEFAULT),
    # no inf - inf: both clip to 1e6 first, so x - y = 0
    ("x - y >= 0", {"x": [math.inf], "y": [math.inf]}, 0.0),
]


@pytest.mark.parametrize("formula, trace, want", HAND,
                         ids=[f"{i}:{h[0]}" for i, h in enumerate(HAND)])
def test_worked_by_hand(formula, trace, want):
    assert rho(formula, trace) == pytest.approx(want, abs=TOL)


def test_hand_examples_agree_with_oracle_nodes():
    # the same two until/then examples through the oracle, to check the oracle itself
    p, q = ("atom", "p"), ("atom", "q")
    assert naive_rho(("U", p, q), {"p": [2, 3, -1], "q": [-5, -4, 6]}) == 2.0
    assert naive_rho(("T", p, q), {"p": [-1, 2, -3], "q": [5, -1, 4]}) == 2.0
    assert naive_rho(("X", p), {"p": [1]}, rho_max=5.0) == -5.0


@pytest.mark.parametrize("r", [5.0, 0.25, 123.5, 1e9])
def test_rho_max_is_configurable(r):
    assert rho("X p", {"p": [1.0]}, rho_max=r) == -r
    assert rho("true", {"p": [1.0]}, rho_max=r) == r
    assert rho("false", {"p": [1.0]}, rho_max=r) == -r
    assert rho("p", {"p": [1e300]}, rho_max=r) == r
    assert rho("p", {"p": [-math.inf]}, rho_max=r) == -r
    # p T q on one position is an empty max
    assert rho("p T q", {"p": [1.0], "q": [1.0]}, rho_max=r) == -r
    # G over an atom below the bound is unchanged
    assert rho("G p", {"p": [0.125, 0.2]}, rho_max=r) == 0.125
    f = parse_formula("X p")
    got = robustness_batch(f, np.ones((3, 1, 1)), rho_max=r)
    assert got.tolist() == [-r, -r, -r]


def test_rho_max_clips_atoms_and_comparisons():
    # rho_max = 5: p = 7 counts as 5, x <= 2 with x = -10 gives 12, clipped to 5
    assert rho("p", {"p": [7]}, rho_max=5) == 5
    assert rho("x <= 2", {"x": [-10]}, rho_max=5) == 5
    # G (p & x <= 2) over p = [7, 3], x = [-10, 1]: min(min(5, 5), min(3, 1)) = 1
    assert rho("G (p & x <= 2)", {"p": [7, 3], "x": [-10, 1]}, rho_max=5) == 1


INF_CASES = [
    ("p", {"p": [math.inf]}),
    ("G p", {"p": [-math.inf, math.inf]}),
    ("p U q", {"p": [math.inf, -math.inf], "q": [-math.inf, math.inf]}),
    ("x <= 2", {"x": [math.inf]}),
    ("x + 2 * y <= 3", {"x": [-math.inf], "y": [math.inf]}),  # -inf + inf
    ("x - y >= 0", {"x": [math.inf], "y": [math.inf]}),       # inf - inf
    ("x * y >= 1", {"x": [0.0], "y": [math.inf]}),           # 0 * inf
    ("F (x * 0 <= 1)", {"x": [1.0, math.inf]}),                # inf * 0
]


@pytest.mark.parametrize("formula, trace", INF_CASES, ids=[c[0] for c in INF_CASES])
def test_no_inf_or_nan_is_returned_for_infinite_inputs(formula, trace):
    for r in (DEFAULT, 3.0):
        got = rho(formula, trace, rho_max=r)
        assert math.isfinite(got) and -r <= got <= r, (formula, trace, r, got)
        names = list(trace)
        n1 = len(trace[names[0]])
        values = np.array([[[trace[k][t] for k in names] for t in range(n1)]])
        out = robustness_batch(parse_formula(formula), values, names, rho_max=r,
                               all_positions=True)
        assert np.isfinite(out).all(), (formula, trace, r, out)


# ------------------------------------------------------------------------- errors


def test_nan_input_raises_trace_error():
    with pytest.raises(TraceError):
        rho("F p", {"p": [1.0, math.nan]})
    with pytest.raises(TraceError):
        rho("x <= 2", {"x": [math.nan]})
    with pytest.raises(TraceError):
        rho("p | q", {"p": [1.0], "q": [math.nan]})
    with pytest.raises(TraceError):
        robustness_batch(parse_formula("G p"), np.array([[[1.0], [math.nan]]]))


def test_missing_atom_raises_trace_error():
    with pytest.raises(TraceError):
        rho("p & q", {"p": [1.0, 2.0]})
    with pytest.raises(TraceError):
        rho("F go(s1)", {"go(s2)": [1.0]})
    # a comparison with neither its own text nor its terms in the trace
    with pytest.raises(TraceError):
        rho("x + y <= 2", {"x": [1.0]})
    with pytest.raises(TraceError):
        robustness_batch(parse_formula("p U q"), np.zeros((2, 3, 2)), ["p", "r"])


def test_mismatched_sequence_lengths_raise_trace_error():
    with pytest.raises(TraceError):
        rho("p U q", {"p": [1.0, 2.0, 3.0], "q": [1.0, 2.0]})
    with pytest.raises(TraceError):
        rho("x + y <= 2", {"x": [1.0], "y": [1.0, 2.0]})


@pytest.mark.parametrize("text, want", [
    # a = (1, -1, 2), b = (-3, 2, -1); values worked by hand from docs/semantics.md
    ("WX a", -1.0),                 # a(1)
    ("X X WX a", 1.0e6),            # at the last position: +rho_max
    ("a R b", -3.0),                # min(max(-3, -inf), max(2, 1), max(-1, max(1, -1)))
    ("a W b", 1.0),                 # max(a U b = 1, G a = -1)
    ("b W a", 1.0),                 # b U a = max(1, min(2, -3), ...) = 1
    ("a xor b", 1.0),               # max(min(1, 3), min(-1, -3))
    ("a xor a", -1.0),              # max(min(1, -1), min(-1, 1))
])
def test_new_operators_by_hand(text: str, want: float) -> None:
    assert robustness(parse_formula(text), {"a": [1, -1, 2], "b": [-3, 2, -1]}) == want

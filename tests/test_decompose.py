"""Conjunctions kept apart (docs/semantics.md, "Decomposed automata"): the product of the
conjuncts' automata against the monolithic automaton and MONA, its energy against the
monolithic J, the grouping by shared atoms, fspa.json version 3, and the CLI's
``--decompose``.

The differential test draws seeded random conjunctions of 2 to 4 conjuncts (every operator
of the grammar, over atoms some conjuncts share and some do not) and checks, for each, that
the decomposed automaton (``decompose``) and the monolithic one (``compile_formula``):

* accept the same traces, exactly: a breadth-first search over the pairs (monolithic
  state, product code) the two reach together, on every letter, finds no pair where one
  accepts and the other does not (every trace of every length);
* give the same verdict on every trace up to length 4 over all letters (fewer where the
  alphabet is large: as long as the traces stay under ~70 000) and on 200 random traces
  of lengths 1 to 16 (every prefix), and the reference LTLf evaluator agrees;
* agree with MONA (ltlf2dfa) on the whole conjunction, where MONA is installed.

It can fail: the same checks with a wrong product rule (accept where *any* component is
final) find disagreements (``test_a_wrong_product_rule_fails_the_check``).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import random
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from tests.oracles.formulas import (
    find_difference,
    holds,
    random_formula_tree,
    to_ltlf2dfa,
    to_tltlc,
)
from tltlc.artifacts import json_bytes
from tltlc.automata.decomposed import product_satisfiable
from tltlc.automata.energy import energy
from tltlc.automata.fspa import Fspa, compile_formula, satisfiable
from tltlc.automata.product import (
    AUTO_MONOLITHIC,
    ProductFspa,
    atom_groups,
    compile_spec,
    conjuncts,
    decompose,
)
from tltlc.automata.serialize import fspa_from_json, fspa_json
from tltlc.automata.tables import CubeTable
from tltlc.cli import app
from tltlc.logic import syntax as S
from tltlc.logic.parse import parse_formula, parse_spec
from tltlc.logic.printer import predicate_text, to_text
from tltlc.task import fspa_sha256

ROOT = Path(__file__).resolve().parent.parent
SEED = 20261224
NUM_CONJUNCTIONS = 120
MAX_EXHAUSTIVE = 70_000    # traces of one length checked letter by letter
RANDOM_TRACES, RANDOM_LENGTH = 200, 16

# --------------------------------------------------------------------------- sample


def _conjunction(rng: random.Random) -> tuple[str, str, list]:
    """``(tltlc text, ltlf2dfa text, conjunct trees)``: 2-4 conjuncts over a pool of 2-5
    atoms, each reading 1 or 2 of them (so some share atoms and some do not)."""
    pool = ["a", "b", "c", "d", "e"][: rng.randint(2, 5)]
    trees = []
    for _ in range(rng.randint(2, 4)):
        atoms = rng.sample(pool, rng.randint(1, min(2, len(pool))))
        trees.append(random_formula_tree(rng, atoms, rng.randint(1, 3)))
    return (" & ".join(to_tltlc(t) for t in trees),
            " & ".join(f"({to_ltlf2dfa(t)})" for t in trees), trees)


def _sample() -> list[tuple[int, str, str, list]]:
    rng = random.Random(SEED)
    out = []
    for i in range(NUM_CONJUNCTIONS):
        out.append((i, *_conjunction(rng)))
    return out


SAMPLE = _sample()


def _compiled(text: str) -> tuple[Fspa, ProductFspa | None]:
    f = parse_formula(text)
    return compile_formula(f), decompose(f)


COMPILED = {}


def compiled(i: int) -> tuple[Fspa, ProductFspa | None]:
    if i not in COMPILED:
        COMPILED[i] = _compiled(SAMPLE[i][1])
    return COMPILED[i]


# ------------------------------------------------------------------------- checking

Accept = Callable[[ProductFspa, np.ndarray], np.ndarray]


def every_final(prod: ProductFspa, q: np.ndarray) -> np.ndarray:
    return prod.final_of(q)


def any_final(prod: ProductFspa, q: np.ndarray) -> np.ndarray:
    """A wrong rule: accept where some component is final."""
    qs = prod.decode(q)
    out = np.zeros(len(q), dtype=bool)
    for c, comp in enumerate(prod.components):
        out |= np.array([s.final for s in comp.states])[qs[:, c]]
    return out


def _mono_table(mono: Fspa, prod: ProductFspa) -> tuple[CubeTable, np.ndarray, np.ndarray]:
    """The monolithic automaton's δ over the product's letters (its columns), its finals
    and its J (inf where None)."""
    assert set(mono.predicates) == set(prod.predicates)
    table = CubeTable(mono, prod.predicates)
    final = np.array([s.final for s in mono.states])
    en = energy(mono)
    J = np.array([math.inf if en.J[q] is None else en.J[q] for q in range(mono.num_states)])
    return table, final, J


def joint_pairs(mono: Fspa, prod: ProductFspa, accept: Accept = every_final
                ) -> tuple[np.ndarray, np.ndarray, int]:
    """Breadth-first over the pairs (monolithic state, product code) reached together from
    the initial pair on every letter: the pairs reached after at least one letter, and
    how many of them disagree on acceptance (0: the same language, exactly)."""
    table, final, _ = _mono_table(mono, prod)
    letters = np.arange(1 << len(prod.predicates), dtype=np.int64)
    n = np.int64(prod.num_codes)
    seen: set[int] = set()
    fm = np.array([mono.initial], dtype=np.int64)
    fp = np.array([prod.initial], dtype=np.int64)
    bad = 0
    allm, allp = [], []
    while len(fm):
        qm = table.step(np.repeat(fm, len(letters)), np.tile(letters, len(fm)))
        qp = prod.step_letters(np.repeat(fp, len(letters)), np.tile(letters, len(fp)))
        key = np.unique(qm * n + qp)
        new = np.array([k for k in key.tolist() if k not in seen], dtype=np.int64)
        seen.update(new.tolist())
        fm, fp = new // n, new % n
        if len(new):
            bad += int(np.sum(final[fm] != accept(prod, fp)))
            allm.append(fm)
            allp.append(fp)
    return (np.concatenate(allm) if allm else np.zeros(0, np.int64),
            np.concatenate(allp) if allp else np.zeros(0, np.int64), bad)


def trace_mismatches(mono: Fspa, prod: ProductFspa, rng: random.Random,
                     accept: Accept = every_final) -> tuple[int, int, list[float]]:
    """Verdicts of every trace up to length 4 over all letters (shorter where the traces
    would pass MAX_EXHAUSTIVE) and of every prefix of RANDOM_TRACES random traces:
    (traces checked, disagreements, the largest J_product - J_mono seen, over states
    both reach with finite J_mono)."""
    table, final, Jm = _mono_table(mono, prod)
    nl = 1 << len(prod.predicates)
    letters = np.arange(nl, dtype=np.int64)
    checked = bad = 0
    worst: list[float] = []

    def look(qm: np.ndarray, qp: np.ndarray) -> None:
        nonlocal checked, bad
        checked += len(qm)
        bad += int(np.sum(final[qm] != accept(prod, qp)))
        Jp = prod.energy_of(qp)
        finite = np.isfinite(Jm[qm])
        if finite.any():
            worst.append(float(np.max(Jp[finite] - Jm[qm][finite])))

    qm = np.array([mono.initial], dtype=np.int64)
    qp = np.array([prod.initial], dtype=np.int64)
    for _ in range(4):
        if len(qm) * nl > MAX_EXHAUSTIVE:
            break
        qm = table.step(np.repeat(qm, nl), np.tile(letters, len(qm)))
        qp = prod.step_letters(np.repeat(qp, nl), np.tile(letters, len(qp)))
        look(qm, qp)
    qm = np.full(RANDOM_TRACES, mono.initial, dtype=np.int64)
    qp = np.full(RANDOM_TRACES, prod.initial, dtype=np.int64)
    xs = np.array([[rng.randrange(nl) for _ in range(RANDOM_LENGTH)]
                   for _ in range(RANDOM_TRACES)], dtype=np.int64)
    for t in range(RANDOM_LENGTH):
        qm = table.step(qm, xs[:, t])
        qp = prod.step_letters(qp, xs[:, t])
        look(qm, qp)
    return checked, bad, worst


# ------------------------------------------------------------------------- the sample


def test_the_sample_is_varied():
    """Most conjunctions decompose into 2+ components, some share atoms (one group of
    several conjuncts), and the conjuncts use U, T, F, G, X, ! and |."""
    products = groups_shared = 0
    ops: set[str] = set()

    def walk(t) -> None:
        ops.add(t.op)
        for a in t.args:
            walk(a)

    for i, _, _, trees in SAMPLE:
        for t in trees:
            walk(t)
        mono, prod = compiled(i)
        if prod is not None:
            products += 1
            groups_shared += any(len(p) > 1 for p in prod.parts)
    assert products >= 0.6 * NUM_CONJUNCTIONS, products
    assert groups_shared >= 10, groups_shared
    assert {"U", "T", "F", "G", "X", "!", "|"} <= ops, ops


@pytest.mark.parametrize("chunk", range(4))
def test_decomposed_and_monolithic_automata_accept_the_same_traces(chunk):
    rng = random.Random(SEED + chunk)
    problems = []
    total = 0
    for i, text, _, trees in SAMPLE[chunk::4]:
        mono, prod = compiled(i)
        if prod is None:
            continue
        _, _, bad = joint_pairs(mono, prod)
        if bad:
            problems.append(f"[{i}] {text}: {bad} joint states disagree on acceptance")
        checked, wrong, _ = trace_mismatches(mono, prod, rng)
        total += checked
        if wrong:
            problems.append(f"[{i}] {text}: {wrong} of {checked} traces get other verdicts")
        # the reference LTLf evaluator on a few random traces (every prefix)
        atoms = list(prod.predicates)
        for _ in range(5):
            trace = [{a: rng.random() < 0.5 for a in atoms} for _ in range(rng.randint(1, 6))]
            want = all(holds(t, trace) for t in trees)
            if prod.accepts(trace) != want:
                problems.append(f"[{i}] {text}: {trace} is {want} by the LTLf semantics")
    assert not problems, "\n".join(problems)
    assert total > 10_000


def test_a_wrong_product_rule_fails_the_check():
    """The checks can fail: accepting where *any* component is final (instead of every
    one) is caught, by the joint search and by the traces, on most products."""
    rng = random.Random(SEED)
    caught_joint = caught_traces = products = 0
    for i, _, _, _ in SAMPLE[:40]:
        mono, prod = compiled(i)
        if prod is None:
            continue
        products += 1
        caught_joint += joint_pairs(mono, prod, any_final)[2] > 0
        caught_traces += trace_mismatches(mono, prod, rng, any_final)[1] > 0
    assert products >= 20
    assert caught_joint >= products // 2, (caught_joint, products)
    assert caught_traces >= products // 2, (caught_traces, products)


def test_product_energy_is_a_lower_bound_of_the_monolithic_J():
    """J_product(q) = max_c J_c(q_c) <= J_mono of the monolithic state reached by the same
    trace, on every pair both reach together (and on the traces of the differential
    test); it is equal at the initial state of most products."""
    problems = []
    equal_at_start = products = 0
    rng = random.Random(SEED + 7)
    for i, text, _, _ in SAMPLE:
        mono, prod = compiled(i)
        if prod is None:
            continue
        products += 1
        _, _, Jm = _mono_table(mono, prod)
        qm, qp, _ = joint_pairs(mono, prod)
        Jp = prod.energy_of(qp)
        over = (Jp > Jm[qm]) & np.isfinite(Jm[qm])
        if over.any():
            k = int(np.argmax(over))
            problems.append(f"[{i}] {text}: J_product {Jp[k]} > J_mono {Jm[qm[k]]} at "
                            f"monolithic state {qm[k]}, product {prod.decode(qp[k:k+1])[0]}")
        worst = trace_mismatches(mono, prod, rng)[2]
        if worst and max(worst) > 0:
            problems.append(f"[{i}] {text}: J_product exceeds J_mono on a trace")
        j0 = prod.energy_of(np.array([prod.initial]))[0]
        equal_at_start += j0 == Jm[mono.initial] or not np.isfinite(Jm[mono.initial])
    assert not problems, "\n".join(problems)
    assert equal_at_start >= products // 2, (equal_at_start, products)


@pytest.fixture(scope="module")
def mona():
    from tests.oracles.mona import mona_available, mona_dfa

    ok, reason = mona_available()
    if not ok:
        message = f"MONA oracle unavailable: {reason}"
        if os.environ.get("TLTLC_REQUIRE_MONA") == "1":
            pytest.fail(f"{message} (TLTLC_REQUIRE_MONA=1 forbids skipping)", pytrace=False)
        pytest.skip(message)
    return mona_dfa


def _product_step(prod: ProductFspa) -> Callable[[int, dict[str, bool]], int]:
    cache: dict[tuple[int, int], int] = {}

    def step(q: int, v: dict[str, bool]) -> int:
        x = sum(1 << j for j, p in enumerate(prod.predicates) if v[p])
        if (q, x) not in cache:
            cache[(q, x)] = int(prod.step_letters(np.array([q]), np.array([x]))[0])
        return cache[(q, x)]
    return step


def test_decomposed_automata_agree_with_mona(mona):
    """MONA's DFA of the whole conjunction and the product accept the same traces (a
    breadth-first search over the pairs they reach together)."""
    from tests.oracles.mona import MonaError

    problems = []
    done = 0
    for i, text, ltlf, _ in SAMPLE[::3]:
        mono, prod = compiled(i)
        if prod is None:
            continue
        try:
            dfa = mona(ltlf)
        except MonaError:
            continue   # MONA did not finish: the monolithic comparison stands
        done += 1
        atoms = list(dict.fromkeys([*prod.predicates, *dfa.atoms]))
        diff = find_difference(_product_step(prod), prod.initial,
                               lambda q, prod=prod: bool(prod.final_of(np.array([q]))[0]),
                               dfa.step, dfa.initial, dfa.is_accepting, atoms)
        if diff is not None:
            problems.append(f"[{i}] {text}: differs from MONA on {diff}")
    assert done >= 15, done
    assert not problems, "\n".join(problems)


def test_satisfiability_of_a_product_is_the_monolithic_one():
    """product_satisfiable (componentwise, walking the lengths each component accepts)
    says what the monolithic automaton says, wherever it answers; and the lengths matter:
    ``X X a`` and ``b & !X true`` read disjoint atoms and are each satisfiable, but no
    trace has both lengths."""
    answered = 0
    for i, text, _, _ in SAMPLE:
        mono, prod = compiled(i)
        if prod is None:
            continue
        got = product_satisfiable(prod)
        if got is not None:
            answered += 1
            assert got == satisfiable(mono), text
    assert answered >= 40
    prod = compile_spec(parse_formula("X X a & (b & !X true)"), "always")
    assert isinstance(prod, ProductFspa)
    assert all(satisfiable(c) for c in prod.components)
    assert product_satisfiable(prod) is False
    assert not satisfiable(compile_formula(parse_formula("X X a & (b & !X true)")))
    assert product_satisfiable(compile_spec(parse_formula("X X a & (b & X X true)"),
                                            "always")) is True


# ------------------------------------------------------------------- grouping by atoms


def _expected_groups(parts: list[S.Formula]) -> list[list[int]]:
    """Conjuncts joined while two groups share an atom (brute force)."""
    groups = [[i] for i in range(len(parts))]
    atoms = [set(map(predicate_text, S.predicates(f))) for f in parts]
    merged = True
    while merged:
        merged = False
        for x in range(len(groups)):
            for y in range(x + 1, len(groups)):
                ax = set().union(*(atoms[i] for i in groups[x]))
                ay = set().union(*(atoms[i] for i in groups[y]))
                if ax & ay:
                    groups[x] = sorted(groups[x] + groups[y])
                    del groups[y]
                    merged = True
                    break
            if merged:
                break
    return sorted(groups)


def test_atom_groups_join_exactly_the_conjuncts_that_share_atoms():
    rng = random.Random(SEED + 1)
    for _ in range(200):
        pool = [f"p{k}" for k in range(rng.randint(2, 8))]
        parts = [parse_formula(" | ".join(rng.sample(pool, rng.randint(1, 2))))
                 for _ in range(rng.randint(1, 7))]
        got = atom_groups(parts)
        assert sorted(got) == _expected_groups(parts)
        assert [g[0] for g in got] == sorted(g[0] for g in got)   # order of first conjunct
        assert sorted(i for g in got for i in g) == list(range(len(parts)))


def _text(f: str) -> str:
    return to_text(parse_formula(f))


def test_components_read_disjoint_atoms_and_hold_their_groups():
    f = parse_formula("F (a & X b) & G (b -> X c) & (d U e) & F f & G !f")
    prod = decompose(f)
    assert prod is not None
    assert prod.parts == ((_text("F (a & X b)"), _text("G (b -> X c)")), ("d U e",),
                          ("F f", "G !f"))
    cols = [set(c) for c in prod.columns]
    assert sum(map(len, cols)) == len(set().union(*cols)) == len(prod.predicates)


def test_group_max_keeps_a_big_groups_conjuncts_apart():
    """A group whose automaton would pass ``group_max`` states is not compiled together:
    its conjuncts become components of their own, sharing columns, and the product still
    accepts exactly the conjunction's traces."""
    text = "F (a & X b) & G (a -> X !b) & (c U a) & F d"
    f = parse_formula(text)
    together = decompose(f)
    assert together is not None and len(together.components) == 2
    apart = decompose(f, group_max=2)
    assert apart is not None
    assert apart.parts == tuple((_text(to),) for to in ("F (a & X b)", "G (a -> X !b)",
                                                         "c U a", "F d"))
    a = apart.predicates.index("a")
    assert sum(a in c for c in apart.columns) == 3   # one column, read by three components
    mono = compile_formula(f)
    assert joint_pairs(mono, apart)[2] == 0
    assert joint_pairs(mono, together)[2] == 0
    assert product_satisfiable(apart) is None   # shared columns: no length argument


def test_auto_decomposes_past_the_bound_only():
    """``auto``: the monolithic automaton while the components' product has at most
    AUTO_MONOLITHIC codes, the product past it; ``never`` and ``always`` as they say."""
    n = int(math.log2(AUTO_MONOLITHIC))   # n independent F's: 2^n codes
    small = parse_formula(" & ".join(f"F p{k}" for k in range(n)))
    big = parse_formula(" & ".join(f"F p{k}" for k in range(n + 1)))
    assert isinstance(compile_spec(small, "auto"), Fspa)
    assert isinstance(compile_spec(small, "always"), ProductFspa)
    prod = compile_spec(big, "auto")
    assert isinstance(prod, ProductFspa) and prod.num_codes == 2 ** (n + 1)
    assert isinstance(compile_spec(big, "never"), Fspa)
    assert isinstance(compile_spec(parse_formula("F a"), "always"), Fspa)  # one conjunct
    assert len(conjuncts(big)) == n + 1


# -------------------------------------------------------------------------- fspa.json


def _roundtrip(prod: ProductFspa) -> ProductFspa:
    obj = json.loads(json_bytes(fspa_json(prod, "x.tltl", "0" * 64)))
    back = fspa_from_json(obj)
    assert isinstance(back, ProductFspa)
    return back


def test_fspa_json_version_3_round_trip():
    """Written, read back: an equal product, the same bytes when written again, the same
    language (a joint search between the two), a hash that does not depend on the path."""
    rng = random.Random(SEED + 3)
    done = 0
    for i, _, _, _ in SAMPLE[:60]:
        _, prod = compiled(i)
        if prod is None:
            continue
        obj = fspa_json(prod, "x.tltl", "0" * 64)
        assert obj["version"] == 3 and obj["energy_rule"] == "max"
        assert [list(c) for c in prod.columns] == obj["columns"]
        back = _roundtrip(prod)
        assert back == prod
        assert json_bytes(fspa_json(back, "x.tltl", "0" * 64)) == json_bytes(obj)
        assert fspa_sha256(back) == fspa_sha256(prod)
        # the same verdicts on random traces, stepped on the read-back components
        xs = np.array([rng.randrange(1 << len(prod.predicates)) for _ in range(64)])
        qa = np.full(64, prod.initial)
        qb = np.full(64, back.initial)
        for x in xs:
            qa = prod.step_letters(qa, np.full(64, x))
            qb = back.step_letters(qb, np.full(64, x))
            assert (prod.final_of(qa) == back.final_of(qb)).all()
        done += 1
    assert done >= 25
    prod = compiled(next(i for i, *_ in SAMPLE if compiled(i)[1] is not None))[1]
    assert prod is not None
    assert fspa_sha256(prod) == fspa_sha256(compile_spec(parse_formula(prod.formula),
                                                         "always"))   # deterministic


#: sha256 of each committed spec's automaton (fspa.json without source and tltlc version,
#: :func:`tltlc.task.fspa_sha256`), as the compiler wrote them before decomposition existed
#: (tree d541967): a monolithic automaton's fspa.json is still version 2, byte for byte.
V2_SHA256 = {
    "specs/paper/spec.tltl":
        "10ef8d05e265d3e4af20b9dcbee4d151a9c28f16097965572b2f54f9a481ca96",
    "specs/paper/literal.tltl":
        "fabb44d3012b375710631022861cc619de7a8e80bd816fe41eb80ba9f1ae89c3",
    "specs/suite/warehouse/spec.tltl":
        "e473d8ede0f11c65703619a66cf74be0c7d3686e79a800b194fdc7a33ddbd555",
    "specs/suite/detour/spec.tltl":     # 3 components under --decompose always
        "ac1ebd963fcba19df02ed78f9060a62b35e836982dab93bab2fabea6a59d5e9b",
}


def test_monolithic_fspa_json_is_version_2_unchanged(tmp_path):
    for spec, sha in V2_SHA256.items():
        out = tmp_path / Path(spec).parent.name / Path(spec).stem
        result = CliRunner().invoke(app, ["compile", str(ROOT / spec), "-o", str(out)])
        assert result.exit_code == 0, result.output
        obj = json.loads((out / "fspa.json").read_text(encoding="utf-8"))
        assert obj["version"] == 2
        assert json.loads((out / "energy.json").read_text(encoding="utf-8"))["version"] == 1
        text = (ROOT / spec).read_text(encoding="utf-8")
        fspa = compile_formula(parse_spec(text, spec).formula)
        assert fspa_sha256(fspa) == sha, spec
        obj.pop("source")
        obj.pop("tltlc_version")
        assert hashlib.sha256(json_bytes(obj)).hexdigest() == sha, spec


def _v3(tmp_path: Path) -> tuple[Path, dict]:
    out = tmp_path / "b"
    result = CliRunner().invoke(app, ["compile", "-f", "F (a & X b) & G (c -> X c) & d U e",
                                      "--decompose", "always", "-o", str(out)])
    assert result.exit_code == 0, result.output
    return out, json.loads((out / "fspa.json").read_text(encoding="utf-8"))


def _hostile(obj: dict) -> list[tuple[str, dict, str]]:
    c0 = obj["components"][0]
    twin = {**c0}
    return [
        ("columns short", {**obj, "columns": obj["columns"][:-1]}, "columns has 2 entries"),
        ("columns length", {**obj, "columns": [obj["columns"][0] + [0]] + obj["columns"][1:]},
         "columns[0] has"),
        ("column wrong", {**obj, "columns": [[9] + obj["columns"][0][1:]]
                          + obj["columns"][1:]}, "columns[0][0]"),
        ("column bool", {**obj, "columns": [[True] + obj["columns"][0][1:]]
                         + obj["columns"][1:]}, "not a list of integers"),
        ("parts count", {**obj, "parts": obj["parts"] + [["x"]]}, "parts has 4 entries"),
        ("parts empty", {**obj, "parts": [[]] + obj["parts"][1:]}, "parts[0] names no"),
        ("one component", {**obj, "components": obj["components"][:1],
                           "columns": obj["columns"][:1], "parts": obj["parts"][:1]},
         "two or more"),
        ("components not a list", {**obj, "components": {"a": 1}}, "two or more"),
        ("component not an object", {**obj, "components": [7] + obj["components"][1:]},
         "components[0] is not an object"),
        ("component lacks states", {**obj, "components": [
            {k: v for k, v in c0.items() if k != "states"}] + obj["components"][1:]},
         "components[0] lacks states"),
        ("component extra key", {**obj, "components": [{**c0, "version": 2}]
                                 + obj["components"][1:]}, "unknown keys"),
        ("component diagram", {**obj, "components": [
            {**c0, "diagram": {**c0["diagram"], "roots": c0["diagram"]["roots"][:-1]}}]
            + obj["components"][1:]}, "components[0]: diagram.roots"),
        ("component ids", {**obj, "components": [
            {**c0, "states": [{**c0["states"][0], "id": 5}] + c0["states"][1:]}]
            + obj["components"][1:]}, "components[0]"),
        ("energy rule", {**obj, "energy_rule": "sum"}, "energy_rule"),
        ("duplicate predicate", {**obj, "predicates": obj["predicates"]
                                 + obj["predicates"][:1]}, "twice"),
        ("unread predicate", {**obj, "predicates": obj["predicates"] + ["zz"]},
         "read by no component"),
        ("formula", {**obj, "formula": 3}, "formula is not a string"),
        ("too many codes", {**obj, "components": [twin] * 61 + obj["components"][1:],
                            "columns": [obj["columns"][0]] * 61 + obj["columns"][1:],
                            "parts": [["F a"]] * 61 + obj["parts"][1:]}, "2^62"),
    ]


def test_hostile_version_3_files_are_one_line_errors(tmp_path):
    out, obj = _v3(tmp_path)
    assert obj["version"] == 3 and len(obj["components"]) == 3
    ok = CliRunner().invoke(app, ["render", "fspa", str(out), "-o", str(tmp_path / "ok.dot")])
    assert ok.exit_code == 0, ok.output
    for name, bad, says in _hostile(obj):
        (out / "fspa.json").write_text(json.dumps(bad), encoding="utf-8")
        r = CliRunner().invoke(app, ["render", "fspa", str(out), "-o",
                                     str(tmp_path / "f.dot")])
        text = r.stdout + r.stderr
        assert r.exit_code == 2, (name, text)
        assert "Traceback" not in text, (name, text)
        lines = r.stderr.strip().splitlines()
        assert lines[0].startswith("error: ") and "fspa.json" in lines[0], (name, lines)
        assert len(lines) <= 2 and says in lines[0], (name, lines)


# ------------------------------------------------------------------------------- CLI

SPEC = "F (a & X b) & G (c -> X c) & d U e"


def test_compile_decompose_modes(tmp_path):
    runner = CliRunner()
    for mode, version, comps in (("never", 2, None), ("auto", 2, None), ("always", 3, 3)):
        out = tmp_path / mode
        r = runner.invoke(app, ["compile", "-f", SPEC, "--decompose", mode, "-o", str(out),
                                "--json"])
        assert r.exit_code == 0, r.output
        summary = json.loads(r.stdout)
        assert summary["decompose"] == mode
        fspa = json.loads((out / "fspa.json").read_text(encoding="utf-8"))
        en = json.loads((out / "energy.json").read_text(encoding="utf-8"))
        assert fspa["version"] == version
        if comps is None:
            assert summary["automaton"].startswith("one automaton")
            assert en["version"] == 1 and "components" not in summary
            continue
        assert summary["automaton"].startswith(f"{comps} components of ")
        assert "never multiplied out" in summary["automaton"]
        assert summary["states"] == math.prod(c["states"] for c in summary["components"])
        assert en["version"] == 2 and en["rule"] == "max" and len(en["components"]) == comps
        assert en["fspa_sha256"] == hashlib.sha256(
            (out / "fspa.json").read_bytes()).hexdigest()
        dot = (out / "fspa.dot").read_text(encoding="utf-8")
        assert [f"subgraph cluster_c{k} {{" in dot for k in range(comps)] == [True] * comps
        table = runner.invoke(app, ["compile", "-f", SPEC, "--decompose", mode, "-o",
                                    str(out)])
        assert "never multiplied out" in " ".join(table.stderr.split())
    r = runner.invoke(app, ["compile", "-f", SPEC, "--decompose", "sometimes"])
    assert r.exit_code == 2 and "unknown --decompose 'sometimes'" in r.stderr
    r = runner.invoke(app, ["compile", "-f", SPEC, "--decompose", "always", "--format",
                            "hoa"])
    assert r.exit_code == 2 and "Traceback" not in r.output
    assert r.stderr.splitlines()[0].startswith("error: <formula>: HOA holds one automaton")
    assert "--decompose never" in r.stderr
    r = runner.invoke(app, ["compile", "-f", SPEC, "--decompose", "never", "--format",
                            "hoa"])
    assert r.exit_code == 0 and r.stdout.startswith("HOA: v1")
    r = runner.invoke(app, ["compile", "-f", "X X a & (b & !X true)", "--decompose",
                            "always", "-o", str(tmp_path / "unsat")])
    assert r.exit_code == 0 and "unsatisfiable" in r.stderr


DETOUR = ROOT / "specs" / "suite" / "detour"


def test_plan_check_and_compile_world_on_a_decomposed_automaton(tmp_path):
    """plan and check search one automaton: a decomposed one is refused in one line (exit
    2) that says what to write; --decompose never plans. compile --world skips
    energy.world.json with a note."""
    runner = CliRunner()
    spec, world = str(DETOUR / "spec.tltl"), str(DETOUR / "world.yaml")
    for cmd in ("plan", "check"):
        r = runner.invoke(app, [cmd, spec, "--world", world, "--decompose", "always"])
        assert r.exit_code == 2, r.output
        lines = r.stderr.strip().splitlines()
        assert lines[0] == (f"error: {spec}: {cmd} searches the monolithic automaton: the "
                            "spec's 3 components multiply out to 28 product states")
        assert lines[1] == "hint: write --decompose never to try it"
    r = runner.invoke(app, ["plan", spec, "--world", world, "--decompose", "never"])
    assert r.exit_code == 0, r.output
    out = tmp_path / "w"
    (out).mkdir()
    (out / "energy.world.json").write_text("{}", encoding="utf-8")   # an older compile's
    r = runner.invoke(app, ["compile", spec, "--world", world, "--decompose", "always", "-o",
                            str(out)])
    assert r.exit_code == 0, r.output
    assert "energy.world.json is not written: the automaton is decomposed" in r.stderr
    assert not (out / "energy.world.json").exists()
    assert json.loads((out / "fspa.json").read_text(encoding="utf-8"))["version"] == 3


def test_product_energy_can_be_strictly_below_the_monolithic_J():
    """The bound is not always tight (found by the sample above, seed 17): where the
    components' shortest paths cannot be walked by the same trace, J_mono is larger."""
    f = parse_formula("(F (G d)) & (WX (c T c)) & ((WX false) R (c U a))")
    mono, prod = compile_formula(f), decompose(f)
    assert prod is not None
    qm, qp, bad = joint_pairs(mono, prod)
    assert bad == 0
    _, _, Jm = _mono_table(mono, prod)
    Jp = prod.energy_of(qp)
    finite = np.isfinite(Jm[qm])
    assert (Jp[finite] <= Jm[qm][finite]).all()
    assert (Jp[finite] < Jm[qm][finite]).any()

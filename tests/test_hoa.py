"""HOA v1 output (``tltlc compile --format hoa``) read back by an independent parser, and the
single-artifact modes of ``tltlc compile`` (``-f FORMULA``, ``--format``, ``-o -``).

The oracle is hoa-utils (the HOA parser of the ltlf2dfa/lydia authors), as its maintained
fork ``hoa-utils-redux`` (test-only: the original pins lark-parser < 0.10 and click < 8,
which clash with lark 1 and typer). Its AST is run by the small interpreter below, which
knows nothing of tltlc: a letter is the set of true AP indices, each state's labels must
hold for exactly one edge (deterministic, complete), and a non-empty finite word is
accepted when its run ends in a state of acceptance set 0 (docs/formats.md, "HOA").
That automaton is compared with the :class:`~tltlc.automata.fspa.Fspa`, state by state
and letter by letter (the state ids are the same), on the random formulas of the
differential test, its edge cases and the paper specs; and on random traces.
"""

from __future__ import annotations

import itertools
import json
import random
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

import pytest
from typer.testing import CliRunner

from tests.test_differential import EDGE_CASES, SAMPLE
from tltlc import compile_formula, parse_formula, parse_spec
from tltlc.automata.fspa import Fspa
from tltlc.automata.guards import GUARDS_UP_TO_EDGES
from tltlc.automata.hoa import fspa_to_hoa
from tltlc.cli import app

hoa_parsers = pytest.importorskip(
    "hoa.parsers", reason="the HOA oracle is missing: pip install 'tltlc[dev]' "
    "(hoa-utils-redux)")
from hoa.ast.boolean_expression import (  # noqa: E402  (after the skip)
    BinaryOp,
    FalseFormula,
    TrueFormula,
    UnaryOp,
)
from hoa.ast.label import LabelAlias, LabelAtom  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
SPEC = ROOT / "specs" / "paper" / "spec.tltl"
LITERAL = ROOT / "specs" / "paper" / "literal.tltl"


# ------------------------------------------------------------------ the HOA interpreter


def holds(label: object, letter: frozenset[int]) -> bool:
    """A hoa-utils label expression on a letter (the set of true AP indices)."""
    if isinstance(label, TrueFormula):
        return True
    if isinstance(label, FalseFormula):
        return False
    if isinstance(label, LabelAtom):
        return label.proposition in letter
    if isinstance(label, LabelAlias):
        return holds(label.expression, letter)
    if isinstance(label, UnaryOp):
        assert label.SYMBOL == "!"
        return not holds(label.argument, letter)
    if isinstance(label, BinaryOp):
        values = [holds(x, letter) for x in label.operands]
        return all(values) if label.SYMBOL == "&" else any(values)
    raise AssertionError(f"unexpected label {label!r}")


@dataclass(frozen=True)
class HoaDfa:
    """A deterministic complete HOA automaton with state-based acceptance set 0, read over
    finite words."""

    aps: tuple[str, ...]
    start: int
    finals: frozenset[int]
    edges: dict[int, list[tuple[object, int]]]
    names: dict[int, str]

    @classmethod
    def parse(cls, text: str) -> HoaDfa:
        aut = PARSER(text)
        h = aut.header
        assert h.format_version == "v1"
        assert h.acceptance.name == "Buchi" and str(h.acceptance.condition.atom_type) == "Inf"
        assert h.acceptance.condition.acceptance_set == 0
        assert {"trans-labels", "explicit-labels", "state-acc", "deterministic",
                "complete"} <= set(h.properties)
        (start,) = h.start_states
        (q0,) = start
        edges: dict[int, list[tuple[object, int]]] = {}
        finals, names = set(), {}
        for state, out in aut.body.state2edges.items():
            assert state.index not in edges, f"state {state.index} twice"
            if state.acc_sig and 0 in state.acc_sig:
                finals.add(state.index)
            if state.name is not None:
                names[state.index] = state.name
            rows = []
            for e in out:
                assert e.label is not None and not e.acc_sig
                (target,) = e.state_conj
                rows.append((e.label, target))
            edges[state.index] = rows
        assert sorted(edges) == list(range(h.nb_states))
        return cls(tuple(h.propositions or ()), q0, frozenset(finals), edges, names)

    def step(self, q: int, letter: frozenset[int]) -> int:
        targets = [t for label, t in self.edges[q] if holds(label, letter)]
        assert len(targets) == 1, f"state {q}: {len(targets)} edges hold on {set(letter)}"
        return targets[0]

    def accepts(self, word: Iterable[frozenset[int]]) -> bool:
        q = self.start
        for letter in word:
            q = self.step(q, letter)
        return q in self.finals


PARSER = hoa_parsers.HOAParser()


def letters(n: int) -> list[frozenset[int]]:
    return [frozenset(j for j in range(n) if bits >> j & 1) for bits in range(1 << n)]


def valuation(fspa: Fspa, letter: frozenset[int]) -> Mapping[str, bool]:
    return {p: j in letter for j, p in enumerate(fspa.predicates)}


def assert_same_automaton(fspa: Fspa, hoa_text: str) -> HoaDfa:
    """The HOA automaton is the FSPA: same APs (in order), start, finals, and the same
    successor for every state and letter; so the same language."""
    dfa = HoaDfa.parse(hoa_text)
    assert dfa.aps == fspa.predicates
    assert dfa.start == fspa.initial
    assert dfa.finals == frozenset(fspa.finals)
    assert len(dfa.edges) == fspa.num_states
    for q in range(fspa.num_states):
        for letter in letters(len(fspa.predicates)):
            assert dfa.step(q, letter) == fspa.step(q, valuation(fspa, letter)), (q, letter)
        assert [t for _, t in dfa.edges[q]] == [t for s, t in fspa.edge_pairs() if s == q]
    trap = fspa.trap
    assert dfa.names == ({} if trap is None else {trap: "trap"})
    return dfa


# ------------------------------------------------------------------------------ the tests


@pytest.mark.parametrize("chunk", range(0, len(SAMPLE), 48))
def test_random_formulas_read_back_as_the_same_automaton(chunk: int) -> None:
    for seed, text, _ in SAMPLE[chunk:chunk + 48]:
        fspa = compile_formula(parse_formula(text))
        dfa = assert_same_automaton(fspa, fspa_to_hoa(fspa))
        rng = random.Random(seed)             # and random finite traces, end to end
        alphabet = letters(len(fspa.predicates))
        for _ in range(20):
            word = [rng.choice(alphabet) for _ in range(rng.randint(1, 8))]
            assert dfa.accepts(word) == fspa.accepts([valuation(fspa, x) for x in word]), (
                seed, text, word)


def test_edge_cases_read_back_as_the_same_automaton() -> None:
    for text, _ in EDGE_CASES:
        fspa = compile_formula(parse_formula(text))
        assert_same_automaton(fspa, fspa_to_hoa(fspa))


@pytest.mark.parametrize("spec", [SPEC, LITERAL], ids=["spec", "literal"])
def test_paper_specs_read_back_as_the_same_automaton(spec: Path) -> None:
    fspa = compile_formula(parse_spec(spec.read_text(encoding="utf-8")).formula)
    assert_same_automaton(fspa, fspa_to_hoa(fspa))


def test_the_text_of_f_a_and_g_b() -> None:
    text = fspa_to_hoa(compile_formula(parse_formula("F a & G b")))
    assert text == """HOA: v1
name: "F a & G b"
tool: "tltlc" "0.1.0"
States: 3
Start: 0
AP: 2 "a" "b"
acc-name: Buchi
Acceptance: 1 Inf(0)
properties: trans-labels explicit-labels state-acc deterministic complete
--BODY--
State: 0
[!1] 1
[!0&1] 0
[0&1] 2
State: 1 "trap"
[t] 1
State: 2 {0}
[!1] 1
[1] 2
--END--
"""


def test_comparisons_are_aps_and_strings_are_escaped() -> None:
    from tltlc.automata.hoa import _string

    fspa = compile_formula(parse_formula("F (dist(r1, s1) <= 3) & G !at(r2, v4)"))
    dfa = assert_same_automaton(fspa, fspa_to_hoa(fspa))
    assert dfa.aps == ("dist(r1, s1) <= 3", "at(r2, v4)")
    assert _string('a "b" \\ c') == '"a \\"b\\" \\\\ c"'   # (no atom has quotes)


def _label_holds(label: str, letter: frozenset[int]) -> bool:
    """tltlc's own label shape (a DNF over AP indices, ``t``/``f``), for a text too large
    for the oracle's parser to read quickly."""
    if label in ("t", "f"):
        return label == "t"
    return any(all((int(lit[1:]) not in letter) if lit.startswith("!") else
                   (int(lit) in letter) for lit in cube.split("&"))
               for cube in label.split(" | "))


def test_guards_past_the_fspa_json_threshold_come_from_the_diagram() -> None:
    """fspa.json leaves guards out past GUARDS_UP_TO_EDGES; the HOA text has them all."""
    fspa = compile_formula(parse_formula(" & ".join(f"F p{i}" for i in range(1, 10))))
    assert len(fspa.edge_pairs()) > GUARDS_UP_TO_EDGES
    text = fspa_to_hoa(fspa)
    body = text.split("--BODY--\n")[1].split("--END--")[0]
    state = -1
    edges: dict[int, list[tuple[str, int]]] = {}
    for line in body.splitlines():
        m = re.fullmatch(r"State: (\d+)( \{0\})?", line)
        if m:
            state = int(m[1])
            assert (m[2] is not None) == fspa.states[state].final
            edges[state] = []
            continue
        m = re.fullmatch(r"\[(.*)\] (\d+)", line)
        assert m, line
        edges[state].append((m[1], int(m[2])))
    assert sum(map(len, edges.values())) == len(fspa.edge_pairs())
    rng = random.Random(7)
    alphabet = letters(len(fspa.predicates))
    for q in rng.sample(range(fspa.num_states), 40):
        for letter in rng.sample(alphabet, 16):
            (target,) = [t for label, t in edges[q] if _label_holds(label, letter)]
            assert target == fspa.step(q, valuation(fspa, letter))


# ----------------------------------------------------------------------------- the CLI


def invoke(args: list[str], input: str | None = None):
    result = CliRunner().invoke(app, [str(a) for a in args], input=input)
    assert result.exception is None or isinstance(result.exception, SystemExit), (
        f"uncaught {type(result.exception).__name__}: {result.exception}")
    assert "Traceback" not in result.output
    return result


def ok(args: list[str], input: str | None = None):
    result = invoke(args, input)
    assert result.exit_code == 0, result.output
    return result


def fails(args: list[str], *needles: str, input: str | None = None) -> list[str]:
    """Exit 2, an ``error:`` headline holding every needle (then a hint), nothing on
    stdout."""
    result = invoke(args, input)
    assert result.exit_code == 2, result.output
    lines = result.stderr.splitlines()
    assert re.match(r"(\S.*: )?error: \S", lines[0]), result.stderr
    for needle in needles:
        assert needle in lines[0], lines[0]
    assert result.stdout == ""
    return lines


def test_compile_f_format_hoa_prints_hoa_alone(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    res = ok(["compile", "-f", "F a & G b", "--format", "hoa"])
    assert res.stderr == ""                         # no summary around the artifact
    fspa = compile_formula(parse_formula("F a & G b"))
    assert res.stdout == fspa_to_hoa(fspa)
    assert_same_automaton(fspa, res.stdout)
    assert list(tmp_path.iterdir()) == []           # and nothing written
    assert ok(["compile", "-f", "F a & G b", "--format", "hoa", "-o", "-"]).stdout == res.stdout


def test_compile_format_json_and_dot_on_stdout(tmp_path: Path) -> None:
    obj = json.loads(ok(["compile", "-f", "F a & G b", "--format", "json"]).stdout)
    assert obj["format"] == "tltlc.fspa" and obj["predicates"] == ["a", "b"]
    assert obj["source"]["path"] == "<formula>"
    dot = ok(["compile", "-f", "F a & G b", "--format", "dot"]).stdout
    assert dot.startswith("digraph fspa {") and "doublecircle" in dot
    # a spec file: the same bytes as the artifacts of a compile into a folder
    ok(["compile", SPEC, "-o", tmp_path / "all"])
    for fmt, name in (("json", "fspa.json"), ("dot", "fspa.dot")):
        out = ok(["compile", SPEC, "--format", fmt]).stdout
        assert out == (tmp_path / "all" / name).read_text(encoding="utf-8")
    hoa = ok(["compile", "-", "--format", "hoa"], input=SPEC.read_text()).stdout
    assert HoaDfa.parse(hoa).aps == tuple(obj_preds(tmp_path / "all" / "fspa.json"))


def obj_preds(path: Path) -> list[str]:
    return json.loads(path.read_text(encoding="utf-8"))["predicates"]


def test_compile_format_to_a_file_or_a_folder(tmp_path: Path) -> None:
    res = ok(["compile", "-f", "F a", "--format", "hoa", "-o", tmp_path / "x" / "a.hoa",
              "--json"])
    assert json.loads(res.stdout)["files"] == {"hoa": str(tmp_path / "x" / "a.hoa")}
    assert (tmp_path / "x" / "a.hoa").read_text().startswith("HOA: v1\n")
    ok(["compile", "-f", "F a", "--format", "json", "-o", tmp_path / "x"])
    assert sorted(p.name for p in (tmp_path / "x").iterdir()) == ["a.hoa", "fspa.json"]


def test_compile_f_writes_a_folder_by_default(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    ok(["compile", "-f", "F a & G b"])
    assert sorted(p.name for p in (tmp_path / "build" / "formula").iterdir()) == [
        "energy.json", "fspa.dot", "fspa.json"]
    # text with definitions and a `spec` line is a spec
    res = ok(["compile", "-f", "x := F a\nspec x & G b", "--format", "hoa"])
    assert res.stdout == fspa_to_hoa(compile_formula(parse_formula("F a & G b")))


def test_compile_f_errors_are_one_line_with_a_hint(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    lines = fails(["compile", "-f", "F (a &", "--format", "hoa"], "<formula>:1:3: error:")
    assert lines[-1].startswith("hint: ")
    lines = fails(["compile", "-f", "F a &"], "<formula>:1:")
    assert lines[-1].startswith("hint: ")
    fails(["compile", "-f", "  "], "empty formula")
    fails(["compile"], "no spec to compile")
    fails(["compile", SPEC, "-f", "F a"], "both a spec file and -f")
    fails(["compile", "-f", "F a", "--format", "xml"], "unknown --format 'xml'")
    fails(["compile", "-f", "F a", "--format", "hoa", "--json"], "--json and --format")
    assert list(tmp_path.iterdir()) == []


def test_compile_o_dash_is_stdout_and_never_a_folder(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    lines = fails(["compile", SPEC, "-o", "-"], "-o - prints one artifact")
    assert "--format" in lines[-1]
    assert not (tmp_path / "-").exists()
    res = ok(["compile", SPEC, "-o", "-", "--format", "json"])
    assert json.loads(res.stdout)["format"] == "tltlc.fspa"
    assert list(tmp_path.iterdir()) == []


def test_compile_format_checks_atoms_against_a_world(tmp_path: Path) -> None:
    world = ROOT / "specs" / "paper" / "world.yaml"
    ok(["compile", SPEC, "--world", world, "--format", "hoa"])
    fails(["compile", "-f", "F do(s9)", "--world", world, "--format", "hoa"], "<formula>:1:")


def test_letters_cover_all_valuations() -> None:   # the interpreter's own alphabet
    assert len(set(letters(3))) == 8
    assert set(itertools.chain.from_iterable(letters(3))) == {0, 1, 2}


def test_the_example_in_formats_md_is_current() -> None:
    doc = (ROOT / "docs" / "formats.md").read_text(encoding="utf-8")
    block = doc.split("$ tltlc compile -f 'F a & G b' --format hoa\n", 1)[1].split("```", 1)[0]
    assert block == ok(["compile", "-f", "F a & G b", "--format", "hoa"]).stdout

"""HOA v1 output (``tltlc compile --format hoa``) read back by an independent parser, and the
single-artifact modes of ``tltlc compile`` (``-f FORMULA``, ``--format``, ``-o -``).

The oracle is hoa-utils (the HOA parser of the ltlf2dfa/lydia authors), as its maintained
fork ``hoa-utils-redux`` (test-only: the original pins lark-parser < 0.10 and click < 8,
which clash with lark 1 and typer). Spot itself is not on PyPI, so its reading is checked by
what it means (docs/formats.md, "HOA"): the text is a Büchi automaton over infinite words in
Spot's ``alive`` encoding of finite words (``ltlfilt --from-ltlf``, ``autfilt
--to-finite``), in which the finite trace ``w`` is the infinite word ``w+alive ·
(!alive)^ω``. The small interpreter below knows nothing of tltlc: it reads the parsed
automaton as a (possibly nondeterministic) state-based Büchi automaton and decides whether
a lasso ``u · v^ω`` is accepted (some run over ``u`` reaches a state from which, reading
``v`` forever, an accepting state lies on a cycle). Two checks use it:

- the language: on every trace up to a length bound (and on random longer ones), the FSPA
  accepts ``w`` iff the automaton accepts ``w+alive · v^ω``, for ``v`` = ``!alive`` with
  the other APs all false and with them all true; the empty trace never is, nor a word
  in which ``alive`` holds forever or comes back after ``!alive``;
- the structure: the states ``0 … n-1`` read on ``alive`` letters are the FSPA's states,
  letter by letter, and a ``!alive`` letter leads from exactly the final ones to the
  accepting sink ``"end"`` (what ``autfilt --to-finite`` undoes).
"""

from __future__ import annotations

import itertools
import json
import random
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import pytest
from typer.testing import CliRunner

from tests.test_differential import EDGE_CASES, SAMPLE
from tltlc import compile_formula, parse_formula, parse_spec
from tltlc.automata.fspa import Fspa
from tltlc.automata.guards import GUARDS_UP_TO_EDGES
from tltlc.automata.hoa import alive_name, fspa_to_hoa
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


def letters(n: int) -> list[frozenset[int]]:
    return [frozenset(j for j in range(n) if bits >> j & 1) for bits in range(1 << n)]


@dataclass(frozen=True)
class HoaNba:
    """A state-based Büchi automaton (acceptance ``Inf(0)``) read by hoa-utils, with its
    successor sets tabulated for every letter over its APs."""

    aps: tuple[str, ...]
    starts: frozenset[int]
    accepting: frozenset[int]
    succ: dict[tuple[int, frozenset[int]], frozenset[int]]
    targets: dict[int, list[int]]
    names: dict[int, str]
    properties: frozenset[str]

    @classmethod
    def parse(cls, text: str) -> HoaNba:
        aut = PARSER(text)
        h = aut.header
        assert h.format_version == "v1"
        assert h.acceptance.name == "Buchi" and str(h.acceptance.condition.atom_type) == "Inf"
        assert h.acceptance.condition.acceptance_set == 0
        starts = frozenset(q for conj in h.start_states for q in conj)
        aps = tuple(h.propositions or ())
        accepting, names = set(), {}
        edges: dict[int, list[tuple[object, int]]] = {}
        for state, out in aut.body.state2edges.items():
            assert state.index not in edges, f"state {state.index} twice"
            if state.acc_sig and 0 in state.acc_sig:
                accepting.add(state.index)
            if state.name is not None:
                names[state.index] = state.name
            rows = []
            for e in out:
                assert e.label is not None and not e.acc_sig   # state-based acceptance
                (target,) = e.state_conj                       # no alternation
                rows.append((e.label, target))
            edges[state.index] = rows
        assert sorted(edges) == list(range(h.nb_states))
        succ = {(q, x): frozenset(t for label, t in rows if holds(label, x))
                for q, rows in edges.items() for x in letters(len(aps))}
        return cls(aps, starts, frozenset(accepting), succ,
                   {q: [t for _, t in rows] for q, rows in edges.items()}, names,
                   frozenset(h.properties or ()))

    def step(self, qs: frozenset[int], letter: frozenset[int]) -> frozenset[int]:
        return frozenset().union(*(self.succ[q, letter] for q in qs))

    def lasso_states(self, v: frozenset[int]) -> frozenset[int]:
        """The states from which ``v^ω`` has an accepting run: those that reach, reading
        ``v``, an accepting state that reaches itself in one or more ``v`` steps."""
        def reach(q: int) -> set[int]:            # states reachable in >= 1 step
            seen: set[int] = set()
            todo = list(self.succ[q, v])
            while todo:
                s = todo.pop()
                if s not in seen:
                    seen.add(s)
                    todo.extend(self.succ[s, v])
            return seen
        states = {q for q, _ in self.succ}
        cyclic = {f for f in self.accepting if f in reach(f)}
        return frozenset(q for q in states if q in cyclic or reach(q) & cyclic)

    def accepts_lasso(self, u: list[frozenset[int]], v: frozenset[int]) -> bool:
        """Whether ``u · v^ω`` is accepted."""
        qs = self.starts
        for x in u:
            qs = self.step(qs, x)
        return bool(qs & self.lasso_states(v))


PARSER = hoa_parsers.HOAParser()


def valuation(fspa: Fspa, letter: frozenset[int]) -> Mapping[str, bool]:
    return {p: j in letter for j, p in enumerate(fspa.predicates)}


def word_length(alphabet: int, budget: int = 400) -> int:
    """The longest length ``k`` (3 at least, 6 at most) for which all words up to ``k``
    number ``budget`` at most."""
    k = 3
    while k < 6 and sum(alphabet ** i for i in range(k + 2)) <= budget:
        k += 1
    return k


def assert_same_language(fspa: Fspa, nba: HoaNba, rng: random.Random) -> None:
    """The oracle of Spot's encoding: ``w`` is accepted by the FSPA iff ``w+alive ·
    v^ω`` is accepted by the Büchi automaton, ``v`` a ``!alive`` letter (the other APs
    all false, then all true); the empty trace never is. On every trace up to
    :func:`word_length`, then on 30 random longer ones."""
    n = len(fspa.predicates)
    alive = n
    alphabet = letters(n)
    fspa_step = {(q, x): fspa.step(q, valuation(fspa, x))
                 for q in range(fspa.num_states) for x in alphabet}
    ends = [frozenset(), frozenset(range(n))]
    good = [nba.lasso_states(v) for v in ends]
    forever = nba.lasso_states(frozenset({alive})) | nba.lasso_states(frozenset(range(n + 1)))

    def check(w: list[frozenset[int]], q: int, qs: frozenset[int]) -> None:
        want = bool(w) and fspa.states[q].final
        for v, states in zip(ends, good, strict=True):
            assert bool(qs & states) == want, (fspa.formula, w, sorted(v))
        # no other infinite word: alive forever, or alive again after !alive
        assert not qs & forever, (fspa.formula, w)
        resumed = nba.step(nba.step(qs, frozenset()), frozenset({alive}))
        assert not resumed & (good[0] | good[1] | forever), (fspa.formula, w)

    def walk(w: list[frozenset[int]], q: int, qs: frozenset[int], depth: int) -> None:
        check(w, q, qs)
        if depth:
            for x in alphabet:
                walk([*w, x], fspa_step[q, x], nba.step(qs, x | {alive}), depth - 1)

    walk([], fspa.initial, nba.starts, word_length(len(alphabet)))
    for _ in range(30):
        w = [rng.choice(alphabet) for _ in range(rng.randint(4, 10))]
        qs = nba.starts
        for x in w:
            qs = nba.step(qs, x | {alive})
        assert fspa.accepts([valuation(fspa, x) for x in w]) == bool(qs & good[0]), w
        check(w, fspa.run([valuation(fspa, x) for x in w])[-1], qs)


def assert_same_automaton(fspa: Fspa, hoa_text: str) -> HoaNba:
    """The structure of the encoding: states ``0 … n-1`` are the FSPA's states on
    ``alive`` letters (same successor for every state and letter, edges in fspa.json
    order); on ``!alive`` letters the final ones go to the accepting sink ``end``, the
    others nowhere; ``end`` loops on ``!alive``; a final initial state gets a fresh
    ``start`` copy without the ``!alive`` edge."""
    nba = HoaNba.parse(hoa_text)
    n, k = fspa.num_states, len(fspa.predicates)
    assert nba.aps == (*fspa.predicates, "alive")
    assert {"trans-labels", "explicit-labels", "state-acc", "deterministic"} <= nba.properties
    assert "complete" not in nba.properties
    end = n
    fresh = fspa.states[fspa.initial].final
    assert len(nba.targets) == n + 1 + fresh
    assert nba.accepting == {end}
    assert nba.starts == {n + 1 if fresh else fspa.initial}
    for x in letters(k):
        for q in range(n):
            assert nba.succ[q, x | {k}] == {fspa.step(q, valuation(fspa, x))}, (q, x)
            assert nba.succ[q, x] == ({end} if fspa.states[q].final else set()), (q, x)
        assert nba.succ[end, x] == {end} and nba.succ[end, x | {k}] == set()
        if fresh:
            assert nba.succ[n + 1, x | {k}] == nba.succ[fspa.initial, x | {k}]
            assert nba.succ[n + 1, x] == set()
    for q in range(n):
        assert [t for t in nba.targets[q] if t != end] == [
            t for s, t in fspa.edge_pairs() if s == q]
    trap = fspa.trap
    assert nba.names == ({} if trap is None else {trap: "trap"}) | {end: "end"} | (
        {n + 1: "start"} if fresh else {})
    return nba


# ------------------------------------------------------------------------------ the tests


@pytest.mark.parametrize("chunk", range(0, len(SAMPLE), 48))
def test_random_formulas_read_back_as_the_same_language(chunk: int) -> None:
    for seed, text, _ in SAMPLE[chunk:chunk + 48]:
        fspa = compile_formula(parse_formula(text))
        nba = assert_same_automaton(fspa, fspa_to_hoa(fspa))
        assert_same_language(fspa, nba, random.Random(seed))


def test_edge_cases_read_back_as_the_same_language() -> None:
    for text, _ in EDGE_CASES:
        fspa = compile_formula(parse_formula(text))
        nba = assert_same_automaton(fspa, fspa_to_hoa(fspa))
        assert_same_language(fspa, nba, random.Random(text))


@pytest.mark.parametrize("spec", [SPEC, LITERAL], ids=["spec", "literal"])
def test_paper_specs_read_back_as_the_same_automaton(spec: Path) -> None:
    fspa = compile_formula(parse_spec(spec.read_text(encoding="utf-8")).formula)
    assert_same_automaton(fspa, fspa_to_hoa(fspa))


def test_lassos_of_g_a_by_hand() -> None:
    """``G a``: its initial state is final, so the text starts in a fresh copy; the lassos
    worked by hand (AP 0 = a, AP 1 = alive)."""
    nba = HoaNba.parse(fspa_to_hoa(compile_formula(parse_formula("G a"))))
    a, live, dead = frozenset({0, 1}), frozenset({1}), frozenset()
    assert not nba.accepts_lasso([], dead)            # the empty trace
    assert nba.accepts_lasso([a], dead)               # a
    assert nba.accepts_lasso([a, a, a], frozenset({0}))   # a a a, then !alive (a free)
    assert not nba.accepts_lasso([a, live], dead)     # a !a
    assert not nba.accepts_lasso([], a)               # alive forever: no finite trace
    assert not nba.accepts_lasso([a, dead, a], dead)  # alive again after !alive


def test_the_text_of_f_a_and_g_b() -> None:
    text = fspa_to_hoa(compile_formula(parse_formula("F a & G b")))
    assert text == """HOA: v1
name: "F a & G b"
tool: "tltlc" "0.1.2"
States: 4
Start: 0
AP: 3 "a" "b" "alive"
acc-name: Buchi
Acceptance: 1 Inf(0)
properties: trans-labels explicit-labels state-acc deterministic
--BODY--
State: 0
[!1&2] 1
[!0&1&2] 0
[0&1&2] 2
State: 1 "trap"
[2] 1
State: 2
[!1&2] 1
[1&2] 2
[!2] 3
State: 3 "end" {0}
[!2] 3
--END--
"""


def test_the_text_of_true_has_a_fresh_start() -> None:
    text = fspa_to_hoa(compile_formula(parse_formula("true")))
    assert text.split("--BODY--\n")[1] == """State: 0
[0] 0
[!0] 1
State: 1 "end" {0}
[!0] 1
State: 2 "start"
[0] 0
--END--
"""
    assert "Start: 2\nAP: 1 \"alive\"\n" in text


def test_an_atom_named_alive_gets_another_alive() -> None:
    assert alive_name(("a", "b")) == "alive"
    assert alive_name(("alive", "alive_", "b")) == "alive__"
    fspa = compile_formula(parse_formula("F alive & G alive_"))
    nba = HoaNba.parse(fspa_to_hoa(fspa))
    assert nba.aps == ("alive", "alive_", "alive__")
    assert_same_language(fspa, nba, random.Random(3))


def test_comparisons_are_aps_and_strings_are_escaped() -> None:
    from tltlc.automata.hoa import _string

    fspa = compile_formula(parse_formula("F (dist(r1, s1) <= 3) & G !at(r2, v4)"))
    nba = assert_same_automaton(fspa, fspa_to_hoa(fspa))
    assert nba.aps == ("dist(r1, s1) <= 3", "at(r2, v4)", "alive")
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
    n, alive = fspa.num_states, len(fspa.predicates)
    for line in body.splitlines():
        m = re.fullmatch(r'State: (\d+)( "\w+")?( \{0\})?', line)
        if m:
            state = int(m[1])
            assert (m[3] is not None) == (state == n)
            edges[state] = []
            continue
        m = re.fullmatch(r"\[(.*)\] (\d+)", line)
        assert m, line
        edges[state].append((m[1], int(m[2])))
    assert sum(len(edges[q]) for q in range(n)) == len(fspa.edge_pairs()) + len(fspa.finals)
    rng = random.Random(7)
    alphabet = letters(len(fspa.predicates))
    for q in rng.sample(range(n), 40):
        for letter in rng.sample(alphabet, 16):
            (target,) = [t for label, t in edges[q] if _label_holds(label, letter | {alive})]
            assert target == fspa.step(q, valuation(fspa, letter))
            ends = [t for label, t in edges[q] if _label_holds(label, letter)]
            assert ends == ([n] if fspa.states[q].final else [])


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
    assert HoaNba.parse(hoa).aps == (*obj_preds(tmp_path / "all" / "fspa.json"), "alive")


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
    # with --json the error is also one JSON object on stdout (docs/cli.md, Scripts and CI)
    clash = invoke(["compile", "-f", "F a", "--format", "hoa", "--json"])
    assert clash.exit_code == 2 and "--json and --format" in clash.stderr.splitlines()[0]
    assert "--json and --format" in json.loads(clash.stdout)["error"]["message"]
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

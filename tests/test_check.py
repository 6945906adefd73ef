"""``tltlc check`` (tltlc.analysis.check): findings on the paper's specs, vacuity in logic and in
a world, language equality, the output formats and exit codes."""

from __future__ import annotations

import dataclasses
import itertools
import json
import random
import re
from pathlib import Path

import pytest

from tltlc.analysis.check import check, check_files
from tltlc.analysis.equivalence import _equivalent_cubes, _equivalent_letters, equivalent
from tltlc.analysis.report import Finding, exit_code, format_github, format_json, format_text
from tltlc.automata.fspa import compile_formula
from tltlc.errors import TltlcError
from tltlc.logic import syntax as S
from tltlc.logic.parse import parse_formula, parse_spec
from tltlc.world.model import World

ROOT = Path(__file__).resolve().parent.parent
WORLD = ROOT / "specs" / "paper" / "world.yaml"
SPEC = ROOT / "specs" / "paper" / "spec.tltl"
LITERAL = ROOT / "specs" / "paper" / "literal.tltl"


@pytest.fixture(scope="module")
def spec_report():
    return check_files(str(SPEC), str(WORLD))


@pytest.fixture(scope="module")
def literal_report():
    return check_files(str(LITERAL), str(WORLD))


def run(text: str, world: World) -> list[Finding]:
    spec = parse_spec(text, "t.tltl")
    return check(spec, world)


def codes(findings, severity=None) -> list[str]:
    return [f.code for f in findings if severity is None or f.severity == severity]


def at(findings, line, column, code=None) -> list[Finding]:
    return [f for f in findings if f.line == line and f.column == column
            and (code is None or f.code == code)]


# ------------------------------------------------------------------ paper specs


def test_spec_is_clean_even_strict(spec_report):
    fs = spec_report.findings
    assert exit_code(fs) == 0 and exit_code(fs, strict=True) == 0
    assert spec_report.exit_code(strict=True) == 0
    assert not [f for f in fs if f.severity != "info"]
    assert "makespan" in codes(fs)
    mk = next(f for f in fs if f.code == "makespan")
    assert "10 steps" in mk.message
    # the only vacuity found is of atoms, and only as info
    for f in fs:
        if "vacuous" in f.code:
            assert f.code == "vacuous-atom-in-world" and f.severity == "info"
    assert "no-trap" not in codes(fs)
    assert spec_report.seconds < 60


def test_literal_names_the_until_operand_and_the_G_conjuncts(literal_report):
    fs = literal_report.findings
    assert exit_code(fs) == 0
    assert exit_code(fs, strict=True) == 1
    # the U's left operand `!phi3` (line 14, columns 36-41): vacuous in the world only
    left = at(fs, 14, 36, "vacuous-in-world")
    assert [f.subformula for f in left if f.end_column == 41] == ["!phi3"]
    assert not at(fs, 14, 36, "vacuous")  # in pure logic the languages differ (MONA agrees)
    # the G conjuncts of phi1, phi2, phi3 (lines 10-12, column 29): always true here
    for line, i in ((10, 1), (11, 2), (12, 3)):
        g = at(fs, line, 29, "vacuous-in-world")
        assert len(g) == 1 and g[0].severity == "warning", line
        assert g[0].subformula == f"G !(!go(s{i}) & do(s{i}))"
        assert g[0].replacement is True
        assert "vacuous in world 'paper-example'" in g[0].message
    assert "no-trap" in codes(fs, "info")
    # `F phi1 | F phi2` is implied by the until conjunct: vacuous in logic already
    assert [f.subformula for f in fs if f.code == "vacuous"] == ["F phi1 | F phi2"]
    # every sub-formula at most once per source position and code
    keys = [(f.line, f.column, f.end_line, f.end_column, f.code) for f in fs]
    assert len(keys) == len(set(keys))
    assert literal_report.seconds < 60


def test_text_format_of_the_literal_report(literal_report):
    out = literal_report.render("text")
    assert re.search(r"^.*literal\.tltl:14:36: warning: `!phi3` is vacuous in world "
                     r"'paper-example'.*\[vacuous-in-world\]$", out, re.M)
    assert "    spec (F phi1 | F phi2) & F phi3 & (!phi3 U (phi1 | phi2))\n" + " " * 39 + \
        "^^^^^\n" in out
    assert out.rstrip().splitlines()[-1].startswith("0 errors, 6 warnings, ")


def test_json_format(literal_report):
    obj = json.loads(literal_report.render("json"))
    assert obj["format"] == "tltlc.check" and obj["version"] == 1
    assert obj["spec"].endswith("literal.tltl") and obj["world"].endswith("world.yaml")
    assert obj["summary"]["errors"] == 0 and obj["summary"]["warnings"] == 6
    f0 = obj["findings"][0]
    assert set(f0) == {"severity", "code", "message", "file", "line", "column", "end_line",
                       "end_column", "subformula", "replacement"}
    assert [f["severity"] for f in obj["findings"]] == sorted(
        (f["severity"] for f in obj["findings"]), key=["error", "warning", "info"].index)


def test_github_format(literal_report):
    out = literal_report.render("github")
    lines = out.splitlines()
    assert len(lines) == len(literal_report.findings)
    pat = re.compile(r"^::(error|warning|notice) file=[^,:]+,line=\d+,col=\d+,endLine=\d+,"
                     r"endColumn=\d+,title=tltlc [a-z-]+::\S.*$")
    for line in lines:
        assert pat.match(line), line
    assert any(line.startswith("::warning ") and "line=14,col=36,endLine=14,endColumn=41,"
               in line for line in lines)
    assert any(line.startswith("::notice ") for line in lines)
    weird = Finding("error", "x", "100% sure\nnext, line", "a,b:c.tltl", 1, 2, 1, 3)
    assert format_github([weird]) == ("::error file=a%2Cb%3Ac.tltl,line=1,col=2,endLine=1,"
                                      "endColumn=3,title=tltlc x::100%25 sure%0Anext, line\n")
    with pytest.raises(ValueError):
        literal_report.render("xml")


def test_exit_codes():
    info = Finding("info", "i", "m", "f")
    warn = Finding("warning", "w", "m", "f")
    err = Finding("error", "e", "m", "f")
    assert exit_code([]) == 0 and exit_code([], strict=True) == 0
    assert exit_code([info], strict=True) == 0
    assert exit_code([warn]) == 0 and exit_code([warn], strict=True) == 1
    assert exit_code([err]) == 1 and exit_code([info, err], strict=False) == 1
    assert format_text([]) == "0 errors, 0 warnings, 0 infos\n"
    assert json.loads(format_json([]))["findings"] == []
    assert format_github([]) == ""


# ----------------------------------------------------------------- other findings


def test_unsatisfiable_is_an_error(world):
    fs = run("spec F do(s1) & G !do(s1)", world)
    assert codes(fs, "error") == ["unsatisfiable"]
    assert exit_code(fs) == 1
    assert not [c for c in codes(fs) if "vacuous" in c]  # everything is vacuous: say nothing
    assert fs[0].line == 1 and fs[0].column == 6


def test_valid_is_a_warning(world):
    fs = run("spec do(s1) | !do(s1)", world)
    assert codes(fs, "warning") == ["valid"]
    assert exit_code(fs, strict=True) == 1


def test_unrealizable_within_the_horizon(world):
    short = dataclasses.replace(world, horizon=9)
    fs = check(parse_spec(SPEC.read_text(), str(SPEC)), short)
    err = [f for f in fs if f.severity == "error"]
    assert [f.code for f in err] == ["unrealizable"]
    assert "needs 10 steps" in err[0].message and "horizon (9)" in err[0].message
    assert "world-vacuity-skipped" in codes(fs, "info")
    assert exit_code(fs) == 1


def test_logic_vacuity_reported_once(world):
    text = "spec F do(s1) & F (do(s1) | do(s2))"
    fs = run(text, world)
    vac = [f for f in fs if f.code == "vacuous"]
    assert [(f.subformula, f.replacement, f.column, f.end_column) for f in vac] == [
        ("F (do(s1) | do(s2))", True, 17, 36)]
    assert exit_code(fs, strict=True) == 1


def test_sites_polarity_and_shared_definitions():
    from tltlc.analysis.check import _sites

    sites = _sites(parse_formula("!p -> (q <-> X r)"))
    pol = {S_text(s.node): s.polarity for s in sites}
    assert pol == {"!p": {False}, "p": {True}, "q <-> X r": {True}, "q": {True, False},
                   "X r": {True, False}, "r": {True, False}}
    # a definition used twice is one source position with both uses (and polarities)
    spec = parse_spec("d := F a\nspec d & !d U b\n")
    d = [s for s in _sites(spec.formula) if s.node.span.line == 1]
    assert [S_text(s.node) for s in d] == ["F a", "a"]
    assert len(d[0].paths) == 2 and d[0].polarity == {True, False}


def S_text(f) -> str:
    from tltlc.logic.printer import to_text

    return to_text(f)


def test_atoms_never_true_and_unreachable_trap(world):
    r1 = world.agents[0]
    w = dataclasses.replace(world, agents=(
        dataclasses.replace(r1, reach=tuple(v for v in r1.reach if v != 0)), world.agents[1]))
    fs = run("spec F do(s2) & G !at(r1, 0)", w)
    never = [f for f in fs if f.code == "atom-never-true"]
    assert [(f.subformula, f.line, f.column, f.end_column) for f in never] == [
        ("at(r1, 0)", 1, 20, 29)]
    assert "trap-unreachable" in codes(fs, "info")
    assert [f.subformula for f in fs if f.code == "vacuous-in-world"] == ["G !at(r1, 0)"]


def test_unreached_states_are_listed(spec_report):
    f = next(f for f in spec_report.findings if f.code == "unreached-states")
    assert f.message.endswith(": 1, 3, 6, 8")


def test_unknown_predicate_is_a_located_spec_error(tmp_path):
    p = tmp_path / "bad.tltl"
    p.write_text("spec F do(s9)\n")
    with pytest.raises(TltlcError) as info:
        check_files(str(p), str(WORLD))
    assert info.value.location.line == 1 and info.value.location.column is not None


# ------------------------------------------------------------ language equality


ATOMS = ["p", "q", "r"]


def random_formula(rng: random.Random, depth: int) -> str:
    if depth == 0 or rng.random() < 0.25:
        return rng.choice(ATOMS + ["true"] if rng.random() < 0.1 else ATOMS)
    op = rng.choice(["!", "X", "F", "G", "&", "|", "->", "U", "T"])
    if op in ("!", "X", "F", "G"):
        return f"{op}({random_formula(rng, depth - 1)})"
    return f"({random_formula(rng, depth - 1)}) {op} ({random_formula(rng, depth - 1)})"


def accepts(fspa, trace) -> bool:
    return fspa.accepts([{p: let[p] for p in fspa.predicates} for let in trace])


def test_equivalence_letters_and_cubes_agree_with_traces():
    rng = random.Random(7)
    letters = [dict(zip(ATOMS, bits, strict=True))
               for bits in itertools.product([False, True], repeat=3)]
    traces = [list(t) for n in range(1, 4) for t in itertools.product(letters, repeat=n)]
    same = 0
    for _ in range(150):
        f = parse_formula(random_formula(rng, 3))
        g = parse_formula(random_formula(rng, 3)) if rng.random() < 0.6 else \
            S.Or(f, S.And(f, parse_formula(rng.choice(ATOMS))))  # equal to f
        a, b = compile_formula(f), compile_formula(g)
        names = list(a.predicates) + [p for p in b.predicates if p not in a.predicates]
        e1 = _equivalent_letters(a, b, names)
        e2 = _equivalent_cubes(a, b, names)
        assert e1 == e2 == equivalent(a, b) == equivalent(b, a)
        if e1:
            same += 1
            assert all(accepts(a, t) == accepts(b, t) for t in traces[:200])
        else:
            # a short distinguishing trace exists for these small formulas, most of the time
            pass
    assert same >= 30


def test_equivalence_with_many_predicates_is_symbolic():
    names = [f"a{i}" for i in range(14)]
    f = parse_formula("G (" + " | ".join(names) + ") U b")
    g = parse_formula("G (" + " | ".join(reversed(names)) + ") U b")
    h = parse_formula("G (" + " | ".join(names[:-1]) + ") U b")
    a, b, c = compile_formula(f), compile_formula(g), compile_formula(h)
    assert len(a.predicates) == 15 and a.num_states < 10
    assert equivalent(a, b) and not equivalent(a, c)


def test_prefix_verdicts_agree_with_the_automaton():
    from tltlc.analysis.traces import prefix_verdicts

    rng = random.Random(11)
    nrng = __import__("numpy").random.default_rng(3)
    for _ in range(120):
        f = parse_formula(random_formula(rng, 4))
        a = compile_formula(f)
        names = ["p", "q", "r"]
        truth = nrng.random((24, 7, 3)) < nrng.random()
        got = prefix_verdicts(f, truth, names)
        for b in range(truth.shape[0]):
            trace = [dict(zip(names, map(bool, truth[b, t]), strict=True))
                     for t in range(truth.shape[1])]
            qs = a.run([{p: let[p] for p in a.predicates} for let in trace])
            want = [a.states[q].final for q in qs]
            assert list(got[b]) == want, (f, b)


def test_sampled_world_traces_are_world_trajectories(world):
    from tltlc.analysis.traces import sample_world_traces
    from tltlc.product.search import DeltaTable, WorldGraph

    fspa = compile_formula(parse_spec(SPEC.read_text()).formula)
    g = WorldGraph(world, fspa.predicates)
    letters = sample_world_traces(g, DeltaTable(fspa, g.predicates), world.horizon,
                                  max_states=10**6)
    assert letters.shape[1] == 32 and letters.shape[0] > 48
    assert (letters[:, 0] == g.initial_letter).all()
    # some sample reaches the final state (the witnesses cover every reachable state)
    t = DeltaTable(fspa, g.predicates)
    t.extend(g.letter_truth)
    q = t.table[fspa.initial, letters[:, 0]]
    hit = t.final[q].copy()
    for s in range(1, letters.shape[1]):
        q = t.table[q, letters[:, s]]
        hit |= t.final[q]
    assert hit.any()


def test_prefix_verdicts_of_the_weak_operators_agree_with_the_automaton():
    """WX, R, W and xor (issue 26): the vectorized verdicts of analysis/traces.py against
    the compiled automaton, itself checked against MONA (tests/test_differential.py)."""
    from tltlc.analysis.traces import prefix_verdicts

    nrng = __import__("numpy").random.default_rng(5)
    names = ["p", "q", "r"]
    for text in ["WX p", "WX false", "p R q", "false R q", "p W q", "(p W q) xor r",
                 "!(p R X q) W WX r", "G (p xor q)", "F (p W false)", "q R (p U r)"]:
        f = parse_formula(text)
        a = compile_formula(f)
        truth = nrng.random((16, 6, 3)) < 0.5
        got = prefix_verdicts(f, truth, names)
        for b in range(truth.shape[0]):
            trace = [dict(zip(names, map(bool, truth[b, t]), strict=True))
                     for t in range(truth.shape[1])]
            qs = a.run([{p: let[p] for p in a.predicates} for let in trace])
            assert list(got[b]) == [a.states[q].final for q in qs], (text, b)

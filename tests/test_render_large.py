"""``tltlc render fspa`` of large automata: the summary drawn by default past
LARGE_PAST_EDGES, the layout along a breadth-first tree, ``--style``, ``--timeout`` (a
Graphviz that runs too long is a one-line timeout error) and ``-o -``.

No test measures time: the layout's speed is checked by its shape (only the tree's edges
constrain the ranks, so the literal spec's states sit on 4 ranks, not 50), and the timeout
path with a stand-in ``dot`` that sleeps.
"""

from __future__ import annotations

import json
import re
import shutil
import stat
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from typer.testing import CliRunner

from tltlc.automata.dot import LARGE_PAST_EDGES, fspa_to_dot, tree_parents
from tltlc.cli import app
from tltlc.render.fspa import load_fspa

ROOT = Path(__file__).resolve().parent.parent
SPEC = ROOT / "specs" / "paper" / "spec.tltl"
LITERAL = ROOT / "specs" / "paper" / "literal.tltl"
SVG = "{http://www.w3.org/2000/svg}"
needs_dot = pytest.mark.skipif(shutil.which("dot") is None,
                               reason="Graphviz `dot` is not installed")
_EDGE = re.compile(r"^  q(\d+) -> q(\d+) \[(.*)\];$")


def invoke(args: list) -> object:
    result = CliRunner().invoke(app, [str(a) for a in args])
    assert result.exception is None or isinstance(result.exception, SystemExit), (
        f"uncaught {type(result.exception).__name__}: {result.exception}")
    assert "Traceback" not in result.output
    return result


def ok(args: list):
    result = invoke(args)
    assert result.exit_code == 0, result.output
    return result


def fails(args: list, *needles: str) -> list[str]:
    result = invoke(args)
    assert result.exit_code == 2, result.output
    lines = result.stderr.splitlines()
    assert "error:" in lines[0] and lines[-1].startswith("hint: "), result.stderr
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines


def edges(dot: str) -> list[tuple[int, int, str]]:
    return [(int(m[1]), int(m[2]), m[3]) for m in map(_EDGE.match, dot.splitlines()) if m]


def ranks(dot: str, initial: int) -> dict[int, int]:
    """The rank of each state along the edges that constrain the ranks (one per state but
    the initial one, by the tree's construction)."""
    into = {}
    for q, t, attrs in edges(dot):
        if q != t and "constraint=false" not in attrs:
            assert t not in into, f"two constraining edges into q{t}"
            into[t] = q
    rank = {initial: 0}

    def of(q: int) -> int:
        if q not in rank:
            rank[q] = of(into[q]) + 1
        return rank[q]

    for q in into:
        of(q)
    return rank


@pytest.fixture(scope="module")
def literal(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("literal")
    ok(["compile", LITERAL, "-o", out])
    return out


@pytest.fixture(scope="module")
def paper(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("paper")
    ok(["compile", SPEC, "-o", out])
    return out


def test_the_literal_automaton_is_large_and_drawn_as_a_summary(literal: Path,
                                                               tmp_path: Path) -> None:
    fspa = load_fspa(literal / "fspa.json")[0]
    pairs = fspa.edge_pairs()
    assert len(pairs) > LARGE_PAST_EDGES and fspa.num_states == 90
    res = ok(["render", "fspa", literal, "-o", tmp_path / "s.dot"])
    assert res.stdout.strip() == f"wrote {tmp_path / 's.dot'} (summary)"
    dot = (tmp_path / "s.dot").read_text()
    assert "label=\"90 states, 1292 edges: a summary" in dot and "nodesep=0.02" in dot
    drawn = edges(dot)
    assert not any("label=" in a for _, _, a in drawn)           # no guards
    assert all(q != t for q, t, _ in drawn)                      # no self-loops
    unordered = {frozenset((q, t)) for q, t in pairs if q != t}
    assert len(drawn) == len(unordered) == len({frozenset((q, t)) for q, t, _ in drawn})
    both = {frozenset((q, t)) for q, t in pairs if (t, q) in set(pairs) and q != t}
    assert {frozenset((q, t)) for q, t, a in drawn if "dir=both" in a} == both
    # the ranks follow the breadth-first tree: 4 ranks (dot's own ranking made 50)
    rank = ranks(dot, fspa.initial)
    assert sorted(rank) == list(range(90)) and max(rank.values()) == 3
    parent = tree_parents(fspa)
    assert all(rank[t] == rank[parent[t]] + 1 for t in parent)


def test_full_style_keeps_every_guard_along_the_tree(literal: Path, tmp_path: Path) -> None:
    ok(["render", "fspa", literal / "fspa.json", "-o", tmp_path / "f.dot", "--style", "full"])
    dot = (tmp_path / "f.dot").read_text()
    fspa = load_fspa(literal / "fspa.json")[0]
    drawn = edges(dot)
    assert [(q, t) for q, t, _ in drawn] == list(fspa.edge_pairs())
    assert all("label=" in a for _, _, a in drawn)
    assert max(ranks(dot, fspa.initial).values()) == 3
    # compile's fspa.dot is this full drawing (J from energy.json)
    J = {int(k): v for k, v in json.loads((literal / "energy.json").read_text())["J"].items()}
    assert (literal / "fspa.dot").read_text() == fspa_to_dot(fspa, J)
    assert (literal / "fspa.dot").read_text() == dot


def test_small_automata_are_drawn_as_before(paper: Path, tmp_path: Path) -> None:
    ok(["render", "fspa", paper, "-o", tmp_path / "a.dot"])
    dot = (tmp_path / "a.dot").read_text()
    assert dot == (paper / "fspa.dot").read_text()
    assert "constraint=false" not in dot and "summary" not in dot
    ok(["render", "fspa", paper, "-o", tmp_path / "s.dot", "--style", "summary"])
    summary = (tmp_path / "s.dot").read_text()
    assert "12 states, 48 edges: a summary" in summary and "constraint=false" not in summary


@needs_dot
def test_the_literal_summary_renders(literal: Path, tmp_path: Path) -> None:
    ok(["render", "fspa", literal, "-o", tmp_path / "s.svg"])
    root = ET.parse(tmp_path / "s.svg").getroot()
    nodes = [g for g in root.iter(SVG + "g") if g.get("class") == "node"]
    assert len(nodes) == 90 + 1                                  # + the initial point
    res = ok(["render", "fspa", literal, "-o", "-"])            # -o -: the SVG on stdout
    assert res.stdout.lstrip().startswith("<?xml") and res.stdout.rstrip().endswith("</svg>")
    assert not Path("-").exists()


def _fake_dot(tmp_path: Path, body: str, monkeypatch) -> None:
    import tltlc.render.fspa as rf

    script = tmp_path / "fake-dot"
    script.write_text("#!/bin/sh\n" + body + "\n")
    script.chmod(script.stat().st_mode | stat.S_IXUSR)
    real = shutil.which
    monkeypatch.setattr(rf.shutil, "which", lambda name, *a, **k:
                        str(script) if name == "dot" else real(name, *a, **k))


def test_a_graphviz_timeout_is_reported_as_a_timeout(literal: Path, tmp_path: Path,
                                                     monkeypatch) -> None:
    _fake_dot(tmp_path, "exec sleep 30", monkeypatch)
    lines = fails(["render", "fspa", literal, "-o", tmp_path / "x.svg", "--timeout", "0.2"],
                  "timed out after 0.2 s", "90 states and 1292 edges (summary)")
    assert len(lines) == 2 and "--timeout" in lines[1]
    assert not (tmp_path / "x.svg").exists()
    lines = fails(["render", "fspa", literal, "-o", tmp_path / "x.svg", "--timeout", "0.2",
                   "--style", "full"], "timed out", "(full)")
    assert "--style summary" in lines[1]


def test_o_dash_prints_what_dot_draws(paper: Path, tmp_path: Path, monkeypatch) -> None:
    _fake_dot(tmp_path, 'cat >/dev/null; printf "<svg>%s</svg>" "$1"', monkeypatch)
    res = ok(["render", "fspa", paper, "-o", "-"])
    assert res.stdout == "<svg>-Tsvg</svg>"


def test_bad_style_and_timeout_exit_2(paper: Path) -> None:
    fails(["render", "fspa", paper, "--style", "tiny"], "unknown --style 'tiny'")
    fails(["render", "fspa", paper, "--timeout", "0"], "--timeout 0")

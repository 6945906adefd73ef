"""What a compile says besides its artifacts (issue 26, item 10): the atoms checked against
nothing when there is no world (a typo'd atom compiles), an unsatisfiable spec, and the
cells of a world that no agent can reach; `tltlc check` names those cells too."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from tltlc.analysis.check import check
from tltlc.automata.fspa import satisfiable
from tltlc.compile import compile_text
from tltlc.task import load_task
from tltlc.world.graph import unreachable_cells
from tltlc.world.load import load_world_text

ROOT = Path(__file__).resolve().parents[1]
WALLED = """format: tltlc.world
version: 1
graph:
  grid: {rows: 3, cols: 3}
  walls: [[1, 2], [4, 5], [7, 8]]
requests:
  s1: {at: [4]}
agents:
  r1: {start: 0, services: [s1]}
horizon: 10
"""


def tltlc(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "tltlc", *args], capture_output=True,
                          text=True, timeout=120, cwd=cwd)


def test_a_compile_without_a_world_names_its_free_atoms(tmp_path: Path):
    (tmp_path / "s.tltl").write_text("spec F do(s1) & G !at(r1, 7) & F tpyo\n")
    result = compile_text((tmp_path / "s.tltl").read_text(), str(tmp_path / "s.tltl"),
                          tmp_path / "out")
    assert set(result.free_atoms or ()) == {"do(s1)", "at(r1, 7)", "tpyo"}
    assert result.summary()["free_atoms"] == list(result.free_atoms or ())
    done = tltlc("compile", "s.tltl", "-o", "out2", "--json", cwd=tmp_path)
    assert done.returncode == 0
    assert "compiled without a world, so its 3 atoms are checked against nothing" in \
        done.stderr and "tpyo" in done.stderr, done.stderr
    assert json.loads(done.stdout)["warnings"] == []
    # with a world every atom is checked, and nothing is said about them
    paper = ROOT / "specs" / "paper"
    with_world = compile_text((paper / "spec.tltl").read_text(), str(paper / "spec.tltl"),
                              tmp_path / "paper", world_path=str(paper / "world.yaml"))
    assert with_world.free_atoms is None and with_world.free_atoms_note() is None
    assert with_world.warnings == ()


def test_an_unsatisfiable_spec_compiles_with_a_warning(tmp_path: Path):
    done = tltlc("compile", "-f", "F a & G !a", "-o", "out", cwd=tmp_path)
    assert done.returncode == 0   # it compiles: its automaton is the trap
    first = done.stderr.splitlines()[0]
    assert first.startswith("warning: <formula>: the spec is unsatisfiable"), done.stderr
    # and one that is satisfiable says nothing of the kind
    ok = tltlc("compile", "-f", "F a", "--format", "json", cwd=tmp_path)
    assert ok.returncode == 0 and "unsatisfiable" not in ok.stderr
    assert ok.stderr == ""   # the artifact alone on stdout: no note either


def test_satisfiable_is_the_automatons_language_not_empty():
    from tltlc.automata.fspa import compile_formula
    from tltlc.logic.parse import parse_formula

    for text, want in (("F a", True), ("a & !a", False), ("G a", True), ("F a & G !a", False),
                       ("X false", False), ("WX false", True)):
        assert satisfiable(compile_formula(parse_formula(text))) is want, text


def test_walled_off_cells_are_said_by_compile_and_check(tmp_path: Path):
    world = load_world_text(WALLED, "w.yaml")
    # the walls cut column 2 off (cells 2, 5, 8): no agent reaches it
    assert unreachable_cells(world) == [2, 5, 8]
    (tmp_path / "w.yaml").write_text(WALLED)
    (tmp_path / "s.tltl").write_text("spec F do(s1)\n")
    done = tltlc("compile", "s.tltl", "--world", "w.yaml", "-o", "out", cwd=tmp_path)
    assert done.returncode == 0
    assert "warning: w.yaml: 3 cells no agent can reach (walled off): 2, 5, 8" in \
        done.stderr, done.stderr
    task = load_task(tmp_path / "s.tltl", tmp_path / "w.yaml")
    findings = check(task.spec, task.need_world(), task.fspa, predicates=task.predicates)
    cells = [f for f in findings if f.code == "unreachable-cells"]
    assert len(cells) == 1 and cells[0].severity == "warning"
    assert "3 cells" in cells[0].message and "2, 5, 8" in cells[0].message
    # opening one wall joins the column again: nothing to say
    opened = WALLED.replace("[[1, 2], [4, 5], [7, 8]]", "[[1, 2], [4, 5]]")
    assert unreachable_cells(load_world_text(opened, "w.yaml")) == []

"""The world-facing commands through the CLI: compile --world, plan, check, bad worlds."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from tltlc.cli import app

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "specs/paper/spec.tltl"
LITERAL = ROOT / "specs/paper/literal.tltl"
WORLD = ROOT / "specs/paper/world.yaml"
WORLDS = ROOT / "tests/assets/worlds"


def run(*args: str, input: str | None = None):
    return CliRunner().invoke(app, list(args), input=input)


def test_plan_json_reports_makespan_10() -> None:
    r = run("plan", str(SPEC), "--world", str(WORLD), "--json")
    assert r.exit_code == 0, r.stderr
    plan = json.loads(r.stdout)
    assert plan["realizable"] is True and plan["makespan"] == 10
    r2 = next(a for a in plan["agents"] if a["agent"] == "r2")
    served = [(s["t"], s["service"]) for s in r2["steps"] if s["service"]]
    # r2 serves s2 at step 6 and s3 (with r1) at step 10
    assert served == [(6, "s2"), (10, "s3")]


def test_plan_text() -> None:
    r = run("plan", str(SPEC), "--world", str(WORLD))
    assert r.exit_code == 0 and "makespan 10" in r.stdout


def test_compile_with_world_writes_world_energy(tmp_path: Path) -> None:
    r = run("compile", str(SPEC), "--world", str(WORLD), "-o", str(tmp_path), "--json")
    assert r.exit_code == 0, r.stderr
    pure = json.loads((tmp_path / "energy.json").read_text())
    world = json.loads((tmp_path / "energy.world.json").read_text())
    assert world["format"] == "tltlc.energy" and world["world"]["path"] == str(WORLD)
    # the pure automaton gives the first service no credit (J 3 -> 2 via an edge on
    # go(s3) & do(s2) that no world state produces); over the world's edges it does
    assert pure["J"]["0"] == 3 and world["J"]["0"] == 4
    assert world["J"]["11"] == 0 and world["J"]["4"] is None


def test_compile_with_world_unknown_atom_points_into_spec(tmp_path: Path) -> None:
    spec = tmp_path / "bad.tltl"
    spec.write_text("# a request the world lacks\nspec F do(s9)\n")
    r = run("compile", str(spec), "--world", str(WORLD), "-o", str(tmp_path / "o"))
    assert r.exit_code == 2
    first = r.stderr.splitlines()[0]
    assert first.startswith(f"{spec}:2:") and "s9" in first
    assert "Traceback" not in r.output


def test_check_literal_strict_exits_1_and_names_vacuous_parts() -> None:
    r = run("check", str(LITERAL), "--world", str(WORLD), "--strict", "--format", "json")
    assert r.exit_code == 1
    report = json.loads(r.stdout)
    found = [f for f in report["findings"] if f["code"] == "vacuous-in-world"]
    vacuous = {f["subformula"] for f in found}
    # the U's left operand: `!phi3` on line 14, column 36 of literal.tltl
    assert any(f["line"] == 14 and f["column"] == 36 and f["end_column"] == 41 for f in found)
    assert {"G !(!go(s1) & do(s1))", "G !(!go(s2) & do(s2))",
            "G !(!go(s3) & do(s3))"} <= vacuous
    assert any(f["code"] == "no-trap" for f in report["findings"])


def test_check_spec_clean() -> None:
    r = run("check", str(SPEC), "--world", str(WORLD), "--strict")
    assert r.exit_code == 0, r.stdout
    assert r.stdout.splitlines()[-1].startswith("0 errors, 0 warnings")
    assert ": warning:" not in r.stdout and ": error:" not in r.stdout


def test_check_github_format() -> None:
    r = run("check", str(LITERAL), "--world", str(WORLD), "--format", "github")
    assert r.exit_code == 0  # warnings only, not strict
    lines = [ln for ln in r.stdout.splitlines() if ln]
    assert lines and all(ln.startswith(("::error", "::warning", "::notice")) for ln in lines)
    assert any(f"file={LITERAL}" in ln and ",line=14," in ln for ln in lines)


@pytest.mark.parametrize("name", ["start_outside_grid.yaml", "unknown_service.yaml",
                                  "yaml_syntax.yaml", "unreachable_request.yaml"])
def test_bad_world_exit_2_no_traceback(name: str) -> None:
    path = WORLDS / name
    proc = subprocess.run([sys.executable, "-m", "tltlc", "plan", str(SPEC), "--world",
                           str(path)], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 2
    first = proc.stderr.splitlines()[0]
    assert first.startswith(f"{path}:") and ": error: " in first
    assert "hint:" in proc.stderr and "Traceback" not in proc.stderr


def test_unknown_format_is_bad_input() -> None:
    r = run("check", str(SPEC), "--world", str(WORLD), "--format", "xml")
    assert r.exit_code == 2


def test_world_energy_validates_against_schema(tmp_path: Path) -> None:
    from importlib.resources import files

    import jsonschema

    run("compile", str(SPEC), "--world", str(WORLD), "-o", str(tmp_path))
    schema = json.loads((files("tltlc") / "schemas" / "energy.schema.json").read_text())
    jsonschema.validate(json.loads((tmp_path / "energy.world.json").read_text()), schema)


MALFORMED_WORLDS = sorted(p.name for p in WORLDS.glob("*.yaml") if not p.name.startswith("ok_"))


@pytest.mark.parametrize("name", MALFORMED_WORLDS)
def test_every_malformed_world_through_the_cli(name: str) -> None:
    path = WORLDS / name
    r = run("plan", str(SPEC), "--world", str(path))
    assert r.exit_code == 2, (name, r.output)
    lines = r.stderr.splitlines()
    # file:line: error: <yaml path>: message, then a hint line
    assert lines[0].startswith(f"{path}:") and ": error: " in lines[0], lines[0]
    assert lines[0].split(":")[1].isdigit() or name in ("empty.yaml",), lines[0]
    assert any(ln.startswith("hint: ") for ln in lines[1:]), r.stderr
    assert "Traceback" not in r.output
    assert r.exception is None or isinstance(r.exception, SystemExit)


def test_at_least_15_malformed_worlds() -> None:
    assert len(MALFORMED_WORLDS) >= 15

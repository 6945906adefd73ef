"""User-facing errors of ``tltlc compile`` for malformed spec files.

Every file in ``tests/assets/malformed/`` is one mistake. The expected line, column and
message of each is written down by hand in ``CASES`` below (never derived from tltlc's own
output). Each case is checked through Typer's ``CliRunner`` and a few through a real
``python -m tltlc`` subprocess:

* exit code 2 and no traceback anywhere;
* the first line of stderr is exactly ``<path>:<line>:<col>: error: <message>``;
* the next line is the offending source line (indented), then a caret line whose first
  caret sits under the offending character (tabs expanded the way a terminal shows them);
* a ``hint: ...`` line;
* nothing is written to the output folder.

Note on CliRunner: with this Typer/Click (click >= 8.2) ``CliRunner`` has no ``mix_stderr``;
``result.stdout`` and ``result.stderr`` are always separate and ``result.output`` is both.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest
from typer.testing import CliRunner

from tltlc.cli import app

ROOT = Path(__file__).resolve().parent.parent
MALFORMED = Path(__file__).resolve().parent / "assets" / "malformed"
INDENT = "    "  # tltlc indents the quoted source line and the caret line by four spaces


@dataclass(frozen=True)
class Case:
    line: int
    col: int
    char: str | None  # the character at (line, col) in the file: a check on this table itself
    message: str  # a regular expression searched in the message after "error: "
    hint: str | None = None  # a regular expression searched in the hint line, when given
    also: tuple[tuple[int, int], ...] = ()  # other acceptable (line, col), when two are fair


# file stem -> expectation. Columns are 1-based and count characters (a tab is one).
CASES: dict[str, Case] = {
    # unbalanced parentheses
    "unbalanced_extra_rparen": Case(1, 14, ")", r"unbalanced parenthesis"),
    "unbalanced_unclosed_lparen": Case(1, 8, "(", r"unbalanced parenthesis"),
    # unknown operators
    "unknown_op_eqeq": Case(2, 21, "=", r"unknown operator", hint=r"<=|>="),
    "unknown_op_ampamp": Case(1, 16, "&", r"'&'|&&", hint=r"&&"),
    "unknown_op_tilde": Case(1, 6, "~", r"unknown operator", hint=r"!|not"),
    "unknown_op_lt": Case(1, 21, "<", r"unknown operator", hint=r"<=|>="),
    "unknown_op_percent": Case(1, 15, "%", r"unknown operator"),
    # missing operands: the caret goes under the operator that lacks one
    "missing_operand_rhs": Case(1, 8, "&", r"missing operand"),
    "missing_operand_lhs": Case(1, 6, "&", r"missing operand"),
    "missing_operand_double_or": Case(1, 10, "|", r"missing operand"),
    "missing_operand_lone_F": Case(1, 6, "F", r"missing operand"),
    "missing_operand_arrow": Case(1, 13, "-", r"missing operand"),
    "missing_operand_trailing_comment": Case(1, 8, "&", r"missing operand"),
    "missing_operand_then_comment_line": Case(1, 8, "&", r"missing operand"),
    "spec_without_formula": Case(1, 1, "s", r"missing|formula|operand"),
    "definition_without_body": Case(1, 5, ":", r"phi|spec|formula|operand", also=((2, 1),)),
    # definitions
    "use_before_definition": Case(1, 8, "p", r"'psi' is used before its definition"),
    "redefinition": Case(2, 1, "p", r"'phi' is defined twice", hint=r"line 1"),
    "self_reference": Case(1, 12, "p", r"definition of 'phi' refers to itself"),
    "define_keyword": Case(1, 1, "X", r"'X' is a keyword"),
    # the spec line
    "no_spec_line": Case(1, 1, "#", r"no `spec` line"),
    "two_spec_lines": Case(2, 1, "s", r"second `spec` line", hint=r"line 1"),
    "empty": Case(1, 1, None, r"no `spec` line"),
    # formulas vs arithmetic
    "number_as_formula": Case(1, 8, "3", r"a number is not a formula"),
    "arithmetic_as_formula": Case(1, 8, "(", r"arithmetic term is not a formula"),
    "formula_in_arithmetic": Case(1, 21, "(", r"formula cannot be used inside an arithmetic"),
    "formula_in_arithmetic_bare": Case(1, 21, "F", r"formula.*arithmetic|arithmetic.*formula"),
    "keyword_in_arithmetic": Case(1, 21, "F", r"'F'|keyword|formula|operator"),
    "formula_in_negation": Case(1, 7, "F", r"formula.*arithmetic|arithmetic.*formula"),
    "chained_comparison": Case(1, 26, "<", r"comparisons do not chain"),
    # two formulas side by side: the caret goes under the start of the second one
    "side_by_side_parens": Case(1, 10, "(", r"missing operator"),
    "side_by_side_names": Case(1, 10, "b", r"missing operator"),
    "side_by_side_temporal": Case(1, 10, "G", r"missing operator"),
    "side_by_side_calls": Case(1, 13, "d", r"missing operator"),
    # multi-line formulas with the error on line 3 or later
    "multiline_ampamp_line4": Case(4, 10, "&", r"'&'|&&", hint=r"&&"),
    "multiline_unknown_op_line3": Case(3, 16, "=", r"unknown operator"),
    "multiline_unclosed_line3": Case(3, 8, "(", r"unbalanced parenthesis"),
    "multiline_use_before_def_line5": Case(5, 5, "p", r"'phi2' is used before its definition"),
    "multiline_missing_operand_line3": Case(3, 3, "|", r"missing operand"),
    "multiline_number_line3": Case(3, 5, "2", r"a number is not a formula"),
    "multiline_self_reference_line3": Case(3, 12, "p", r"definition of 'phi' refers to itself"),
    # what sits before the error must not shift its column or its quoted line
    "unicode_before_error": Case(1, 27, "~", r"unknown operator"),
    "crlf_line_endings": Case(3, 12, "~", r"unknown operator"),
    "tab_before_error": Case(1, 15, "=", r"unknown operator"),
    "formfeed_in_comment": Case(2, 15, "%", r"unknown operator"),
}

# the cases also run through a real `python -m tltlc` process
SUBPROCESS_CASES = [
    "unbalanced_extra_rparen",
    "unknown_op_percent",
    "missing_operand_double_or",
    "redefinition",
    "no_spec_line",
    "chained_comparison",
    "multiline_unknown_op_line3",
    "crlf_line_endings",
    "empty",
]


def source_lines(text: str) -> list[str]:
    """The file's lines as an editor shows them: split at newlines only, CR dropped."""
    return [ln[:-1] if ln.endswith("\r") else ln for ln in text.split("\n")]


def check_rendered(stderr: str, display_path: str, text: str, case: Case) -> None:
    """The error block on stderr fits the hand-written expectation."""
    assert "Traceback" not in stderr, stderr
    lines = stderr.splitlines()
    assert lines, "nothing on stderr"
    m = re.fullmatch(re.escape(display_path) + r":(\d+):(\d+): error: (.+)", lines[0])
    assert m, f"first stderr line is not `{display_path}:LINE:COL: error: ...`:\n{stderr}"
    got = (int(m.group(1)), int(m.group(2)))
    allowed = {(case.line, case.col), *case.also}
    assert got in allowed, f"position {got}, expected {sorted(allowed)}:\n{stderr}"
    assert re.search(case.message, m.group(3)), (
        f"message {m.group(3)!r} does not match {case.message!r}:\n{stderr}")
    line, col = got

    # the quoted source line, then the caret line under it
    src = source_lines(text)[line - 1] if line <= len(source_lines(text)) else ""
    assert len(lines) >= 3, stderr
    assert lines[1].expandtabs() == (INDENT + src).expandtabs(), (
        f"quoted line {lines[1]!r} is not line {line} of the file {src!r}:\n{stderr}")
    caret = lines[2]
    assert re.fullmatch(r"[ \t]*\^+", caret), f"no caret line:\n{stderr}"
    want = len((INDENT + src[: col - 1]).expandtabs())
    have = len(caret[: caret.index("^")].expandtabs())
    assert have == want, (
        f"caret at screen column {have}, the offending character is at {want}:\n{stderr}")

    hints = [ln for ln in lines[3:] if ln.startswith("hint: ")]
    assert len(hints) == 1 and len(hints[0]) > len("hint: "), f"no hint line:\n{stderr}"
    if case.hint is not None:
        assert re.search(case.hint, hints[0]), f"hint does not match {case.hint!r}:\n{stderr}"


def asset(stem: str) -> Path:
    return MALFORMED / f"{stem}.tltl"


def read_asset(stem: str) -> str:
    return asset(stem).read_bytes().decode("utf-8")


# ----------------------------------------------------------------------- the table itself


def test_every_asset_has_a_case_and_back():
    on_disk = {p.stem for p in MALFORMED.glob("*.tltl")}
    assert on_disk == set(CASES)
    assert len(on_disk) >= 20
    assert set(SUBPROCESS_CASES) <= set(CASES)


@pytest.mark.parametrize("stem", sorted(CASES))
def test_table_points_at_the_intended_character(stem):
    """Guards the hand-written table against miscounted columns."""
    case = CASES[stem]
    lines = source_lines(read_asset(stem))
    if case.char is None:
        assert read_asset(stem) == ""
        return
    assert lines[case.line - 1][case.col - 1] == case.char


# ---------------------------------------------------------------------------- CliRunner


@pytest.mark.parametrize("stem", sorted(CASES))
def test_malformed_spec_cli(stem, tmp_path):
    path = str(asset(stem))
    out = tmp_path / "out"
    result = CliRunner().invoke(app, ["compile", path, "-o", str(out)])
    assert result.exception is None or isinstance(result.exception, SystemExit), (
        f"{type(result.exception).__name__}: {result.exception}")
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    assert result.stdout == "", "errors go to stderr only"
    check_rendered(result.stderr, path, read_asset(stem), CASES[stem])
    assert not out.exists(), "a failed compile must not write artifacts"


# ---------------------------------------------------------------------------- subprocess


def run_tltlc(args: list[str], cwd: Path, stdin: str | None = None) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONIOENCODING="utf-8", NO_COLOR="1", COLUMNS="100")
    return subprocess.run([sys.executable, "-m", "tltlc", *args], cwd=cwd, input=stdin,
                          capture_output=True, text=True, encoding="utf-8", env=env,
                          timeout=120)


@pytest.mark.parametrize("stem", SUBPROCESS_CASES)
def test_malformed_spec_subprocess(stem, tmp_path):
    path = str(asset(stem))
    proc = run_tltlc(["compile", path, "-o", str(tmp_path / "out")], cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stdout + proc.stderr
    assert proc.stdout == ""
    check_rendered(proc.stderr, path, read_asset(stem), CASES[stem])
    assert not (tmp_path / "out").exists()


def test_relative_path_is_shown_as_given(tmp_path):
    (tmp_path / "specs").mkdir()
    (tmp_path / "specs" / "bad.tltl").write_text("phi := a\nspec F phi ~ b\n", encoding="utf-8")
    proc = run_tltlc(["compile", "specs/bad.tltl", "-o", "out"], cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stderr.splitlines()[0].startswith("specs/bad.tltl:2:12: error: ")


# --------------------------------------------------------------------------------- stdin

STDIN_CASES = {
    # text -> Case (positions by hand)
    "phi := a\n\n  & b ~\nspec F phi\n": Case(3, 7, "~", r"unknown operator"),
    "# comment\nspec F (a\n  & b\n": Case(2, 8, "(", r"unbalanced parenthesis"),
    "phi := a\nphi := b\nspec F phi\n": Case(2, 1, "p", r"defined twice"),
}


@pytest.mark.parametrize("text", list(STDIN_CASES))
def test_stdin_positions_cli(text, tmp_path):
    case = STDIN_CASES[text]
    assert source_lines(text)[case.line - 1][case.col - 1] == case.char
    result = CliRunner().invoke(app, ["compile", "-", "-o", str(tmp_path / "out")], input=text)
    assert result.exception is None or isinstance(result.exception, SystemExit)
    assert result.exit_code == 2, result.output
    check_rendered(result.stderr, "<stdin>", text, case)


def test_stdin_position_subprocess(tmp_path):
    text = next(iter(STDIN_CASES))
    proc = run_tltlc(["compile", "-", "-o", str(tmp_path / "out")], cwd=tmp_path, stdin=text)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    check_rendered(proc.stderr, "<stdin>", text, STDIN_CASES[text])


# ------------------------------------------------------------------- big but valid input


@pytest.mark.parametrize("text", [
    "spec " + "!" * 1500 + "go(s1)\n",
    "spec " + "(" * 1000 + "go(s1)" + ")" * 1000 + "\n",
    "spec F (" + " & ".join(["go(s1)", "do(s1)"] * 400) + ")\n",
    "spec F (dist(r1, s1)" + " + 1" * 800 + " >= 0)\n",
], ids=["deep-negation", "deep-parentheses", "long-conjunction", "long-sum"])
def test_deep_or_long_formula_has_no_traceback(text, tmp_path):
    """Nesting depth is not a user error worth a crash: compile it, or refuse it cleanly."""
    spec = tmp_path / "deep.tltl"
    spec.write_text(text, encoding="utf-8")
    proc = run_tltlc(["compile", str(spec), "-o", "out", "--max-states", "50"], cwd=tmp_path)
    assert "Traceback" not in proc.stderr, proc.stderr[-2000:]
    assert proc.returncode in (0, 2), proc.stderr[-2000:]
    if proc.returncode == 2:
        assert re.match(r"\S+: error: |error: ", proc.stderr), proc.stderr[-2000:]

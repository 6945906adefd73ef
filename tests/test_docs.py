"""Every example in the docs runs: tltl blocks compile, python blocks execute."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

import tltlc

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def blocks(lang: str) -> list[tuple[str, str]]:
    out = []
    for doc in DOCS:
        for i, m in enumerate(re.finditer(rf"```{lang}\n(.*?)```", doc.read_text(), re.S)):
            out.append((f"{doc.name}#{i}", m.group(1)))
    return out


@pytest.mark.parametrize(("where", "text"), blocks("tltl"), ids=lambda x: x if "#" in x else "")
def test_tltl_blocks_compile(where: str, text: str) -> None:
    spec = tltlc.parse_spec(text, where)
    fspa = tltlc.compile_formula(spec.formula)
    assert fspa.num_states >= 1


@pytest.mark.parametrize(("where", "text"), blocks("python"), ids=lambda x: x if "#" in x else "")
def test_python_blocks_run(where: str, text: str) -> None:
    exec(compile(text, where, "exec"), {})


def test_readme_example_values() -> None:
    f = tltlc.parse_formula("F(a & X F b)")
    assert tltlc.compile_formula(f).num_states == 3
    assert tltlc.robustness(f, {"a": [1, -1, -1], "b": [-1, -1, 3]}) == 1.0


def test_blocks_found() -> None:
    assert len(blocks("tltl")) >= 2 and len(blocks("python")) >= 1


def test_cli_reference_is_current() -> None:
    from tltlc.docs_cli import cli_reference

    assert (ROOT / "docs" / "cli.md").read_text() == cli_reference(), (
        "docs/cli.md is stale: run `python -m tltlc.docs_cli > docs/cli.md` (make docs-img)")

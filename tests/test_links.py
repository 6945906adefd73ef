"""Every relative link in README.md, docs/*.md and specs/**/README.md resolves in a fresh
clone: to a file or folder that git tracks, or that is new and not ignored (so a link to a
gitignored file, such as something under build/, fails). Without git (no git binary, or not
a work tree) the test falls back to the file system.

Links are Markdown inline links ``[text](target)`` and images ``![alt](target)`` (and
reference definitions ``[ref]: target``) outside code blocks and code spans; http(s) and
mailto links and pure ``#anchors`` are left out, and a ``#fragment`` is stripped. A target is
relative to the folder of the file that holds it (``/path`` to the repository root).
"""

from __future__ import annotations

import functools
import re
import subprocess
from pathlib import Path, PurePosixPath
from urllib.parse import unquote

import pytest

ROOT = Path(__file__).resolve().parent.parent

FENCE = re.compile(r"^ {0,3}(`{3,}|~{3,}).*?^ {0,3}\1[`~]*[ \t]*$", re.M | re.S)
CODE_SPAN = re.compile(r"(`+)(?!`).+?(?<!`)\1(?!`)", re.S)
INLINE = re.compile(r"!?\[(?:[^\[\]]|\[[^\[\]]*\])*\]\(\s*(<[^>]*>|[^)\s]+)(?:\s+[\"'(][^)]*)?\)")
REFDEF = re.compile(r"^ {0,3}\[[^\]]+\]:\s*(<[^>]*>|\S+)", re.M)
EXTERNAL = re.compile(r"^[a-zA-Z][a-zA-Z0-9+.-]*:")  # http:, https:, mailto:, ...


def markdown_files() -> list[Path]:
    files = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")),
             *sorted((ROOT / "specs").rglob("README.md"))]
    return [f for f in files if f.is_file()]


def links(text: str) -> list[str]:
    """The link targets of a Markdown text, code blocks and code spans left out."""
    text = FENCE.sub("", text)
    text = CODE_SPAN.sub("", text)
    found = [m.group(1) for m in INLINE.finditer(text)]
    found += [m.group(1) for m in REFDEF.finditer(text)]
    return [t[1:-1] if t.startswith("<") and t.endswith(">") else t for t in found]


def relative_target(target: str) -> str | None:
    """The path part of a relative link, or None for external links and pure anchors."""
    if EXTERNAL.match(target) or target.startswith("//"):
        return None
    path = unquote(target.split("#", 1)[0].split("?", 1)[0])
    return path or None


@functools.lru_cache(maxsize=1)
def repository_paths() -> frozenset[str] | None:
    """Files git tracks plus new files it does not ignore, and every folder above them, as
    POSIX paths from the root; None when git is not available here."""
    try:
        out = subprocess.run(
            ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
            cwd=ROOT, capture_output=True, check=True, timeout=60).stdout
    except (OSError, subprocess.SubprocessError):
        return None
    paths = set()
    for name in out.decode("utf-8", "surrogateescape").split("\0"):
        if not name:
            continue
        p = PurePosixPath(name)
        paths.add(str(p))
        paths.update(str(parent) for parent in p.parents if str(parent) != ".")
    return frozenset(paths)


def resolves(md: Path, path: str) -> bool:
    base = ROOT if path.startswith("/") else md.parent
    target = (base / path.lstrip("/")).resolve()
    try:
        rel = target.relative_to(ROOT)
    except ValueError:
        return False  # outside the repository
    if not target.exists():
        return False
    known = repository_paths()
    if known is None:
        return True
    return rel.as_posix() == "." or rel.as_posix() in known


def dead_links(md: Path) -> list[str]:
    dead = []
    for target in links(md.read_text(encoding="utf-8")):
        path = relative_target(target)
        if path is not None and not resolves(md, path):
            dead.append(target)
    return dead


@pytest.mark.parametrize("md", markdown_files(), ids=lambda p: p.relative_to(ROOT).as_posix())
def test_relative_links_resolve(md):
    dead = dead_links(md)
    assert not dead, f"{md.relative_to(ROOT)}: dead links: {dead}"


def test_the_files_are_found():
    names = {p.relative_to(ROOT).as_posix() for p in markdown_files()}
    assert {"README.md", "docs/world.md", "specs/suite/README.md"} <= names


def test_link_extraction():
    text = (
        "See [world](docs/world.md#keys), ![pic](img/a.svg \"title\") and [x](<a b.md>).\n"
        "Not [web](https://example.org), [mail](mailto:a@b.c), [here](#anchor), `[no](code.md)`.\n"
        "```\n[no](fenced.md)\n```\n"
        "[ref]: other.md\n"
    )
    found = [relative_target(t) for t in links(text)]
    assert [t for t in found if t] == ["docs/world.md", "img/a.svg", "a b.md", "other.md"]


def test_dead_and_ignored_links_fail(tmp_path):
    md = ROOT / "docs" / "x.md"  # resolved relative to docs/, never written
    assert resolves(md, "world.md") and resolves(md, "../README.md") and resolves(md, "img")
    assert not resolves(md, "no-such-file.md")
    assert not resolves(md, "../../outside.md")
    if repository_paths() is not None:
        # a gitignored file that exists on disk does not count
        ignored = ROOT / ".pytest_cache"
        if ignored.exists():
            assert not resolves(md, "../.pytest_cache")


def test_without_git_the_file_system_decides(monkeypatch):
    def no_git(*args, **kwargs):
        raise FileNotFoundError("git")

    monkeypatch.setattr(subprocess, "run", no_git)
    assert repository_paths.__wrapped__() is None
    monkeypatch.setitem(globals(), "repository_paths", lambda: None)
    md = ROOT / "docs" / "x.md"
    assert resolves(md, "world.md") and not resolves(md, "no-such-file.md")

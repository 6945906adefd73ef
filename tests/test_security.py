"""Security: no unpickling of planted files, and no writes outside the intended folder.

docs/security.md states what these tests check:

1. A planted pickle at every place a Lark parser cache could be read from (the temp
   folder, the cache folders, the working folder, under the names Lark uses) never runs
   when tltlc parses a spec, whatever the command. A control run shows that the same plant
   *does* run under Lark's ``cache=True``, so the test can fail.
2. Names from input files (a world's ``name``, a spec's or world's file stem; agent and
   request names) never choose a path outside the folder an output was meant for, through
   every command that derives a path from a name; each ends in a sanitized name or a clear
   one-line error (exit 2, no traceback).
"""

from __future__ import annotations

import ast
import os
import pickle
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from tltlc.cli import app
from tltlc.errors import ArtifactError
from tltlc.filenames import MAX_BYTES, path_under, safe_filename
from tltlc.logic import parser_tables as tables
from tltlc.logic.parse import parse_spec

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "specs" / "paper"
SPEC = PAPER / "spec.tltl"
WORLD = PAPER / "world.yaml"


# --------------------------------------------------------------------- 1. the pickle


class _Payload:
    """Unpickling this creates the folder ``marker`` (a harmless stand-in for os.system)."""

    def __init__(self, marker: Path) -> None:
        self.marker = str(marker)

    def __reduce__(self):
        return (os.mkdir, (self.marker,))


def _sandbox_env(tmp: Path) -> dict[str, str]:
    env = dict(os.environ)
    for var in ("TMPDIR", "TEMP", "TMP"):
        env[var] = str(tmp / "tmp")
    env["XDG_CACHE_HOME"] = str(tmp / "xdg-cache")
    env["HOME"] = str(tmp / "home")
    env["PYTHONPATH"] = str(ROOT)
    env.pop("TLTLC_REGEN_GOLDEN", None)
    return env


def _lark_cache_names(env: dict[str, str], cwd: Path) -> list[str]:
    """The cache file names Lark itself writes for tltlc's grammar and options (found by
    letting Lark write them in the sandbox's temp folder), plus the ``cache_grammar``
    variant of each."""
    code = (
        "import tempfile; from lark import Lark; from tltlc.logic import parser_tables as T\n"
        "Lark(T.grammar_text(), cache=True, **T.OPTIONS)\n"
        "Lark(T.grammar_text(), cache=True, cache_grammar=True, **T.OPTIONS)\n"
    )
    subprocess.run([sys.executable, "-c", code], env=env, cwd=cwd, check=True)
    tmp = Path(env["TMPDIR"])
    names = sorted(p.name for p in tmp.iterdir() if p.name.startswith(".lark_"))
    assert len(names) == 2, names
    for p in tmp.iterdir():
        p.unlink()
    return names


def _plant(folders: list[Path], names: list[str], marker: Path) -> list[Path]:
    """Lark's cache files start with a sha256 line, then a pickle (loaded before the sha
    is checked): put the payload in both places."""
    blob = b"0" * 64 + b"\n" + pickle.dumps(_Payload(marker)) + pickle.dumps(_Payload(marker))
    planted = []
    for folder in folders:
        folder.mkdir(parents=True, exist_ok=True)
        for name in names:
            (folder / name).write_bytes(blob)
            planted.append(folder / name)
    return planted


def test_planted_parser_cache_pickle_never_runs(tmp_path: Path) -> None:
    env = _sandbox_env(tmp_path)
    work = tmp_path / "work"
    work.mkdir()
    (tmp_path / "tmp").mkdir()
    names = _lark_cache_names(env, work)
    marker = tmp_path / "PAYLOAD-RAN"
    folders = [tmp_path / "tmp", tmp_path / "xdg-cache", tmp_path / "xdg-cache" / "tltlc",
               tmp_path / "xdg-cache" / "lark", tmp_path / "home" / ".cache",
               tmp_path / "home" / ".cache" / "tltlc", work]
    planted = _plant(folders, names, marker)
    assert len(planted) == 2 * len(folders)

    # control: the plant is live, Lark's own cache=True runs it
    code = ("from lark import Lark; from tltlc.logic import parser_tables as T\n"
            "try:\n    Lark(T.grammar_text(), cache=True, **T.OPTIONS)\nexcept Exception:\n"
            "    pass\n")
    subprocess.run([sys.executable, "-c", code], env=env, cwd=work, check=False,
                   capture_output=True)
    assert marker.exists(), "the planted pickle should run under Lark's cache=True"
    marker.rmdir()
    _plant(folders, names, marker)  # Lark may have rewritten the file it loaded

    tl = [sys.executable, "-m", "tltlc"]
    commands = [
        tl + ["compile", str(SPEC), "-o", str(tmp_path / "out")],
        tl + ["compile", "-", "-o", str(tmp_path / "out2")],
        tl + ["check", str(SPEC), "--world", str(WORLD)],
        tl + ["plan", str(SPEC), "--world", str(WORLD)],
        tl + ["train", "--spec", str(SPEC), "--world", str(WORLD), "--episodes", "8",
              "--seeds", "1", "--out", str(tmp_path / "run"), "--quiet"],
        tl + ["evaluate", str(tmp_path / "run"), "--episodes", "1"],
        [sys.executable, "-c", "import tltlc; tltlc.parse_formula('F a & G b')"],
    ]
    for argv in commands:
        done = subprocess.run(argv, env=env, cwd=work, input="spec F a\n", text=True,
                              capture_output=True)
        assert done.returncode in (0, 1), (argv, done.stderr)
        assert not marker.exists(), f"the planted pickle ran during {argv[2:]}"
    # and nothing was written next to the plants
    for folder in folders:
        assert sorted(p.name for p in folder.iterdir() if p.name.startswith(".lark")) == names


def test_package_never_unpickles_or_loads_unsafely() -> None:
    """No pickle, no allow_pickle=True, no Lark cache, YAML only through the safe loader:
    checked on the syntax tree of every module of the package."""
    bad: list[str] = []
    for path in sorted((ROOT / "tltlc").rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            where = f"{path.relative_to(ROOT)}:{getattr(node, 'lineno', '?')}"
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                mods = [a.name for a in node.names] + [getattr(node, "module", "") or ""]
                if any(m.split(".")[0] in ("pickle", "cPickle", "dill", "shelve", "marshal")
                       for m in mods):
                    bad.append(f"{where}: imports {mods}")
            if isinstance(node, ast.keyword):
                value = node.value
                if node.arg == "allow_pickle" and not (
                        isinstance(value, ast.Constant) and value.value is False):
                    bad.append(f"{where}: allow_pickle")
                if node.arg in ("cache", "cache_grammar") and not (
                        isinstance(value, ast.Constant) and value.value in (False, None)):
                    bad.append(f"{where}: {node.arg}=")
                if node.arg == "Loader" and not (
                        isinstance(value, ast.Attribute) and value.attr == "SafeLoader"):
                    bad.append(f"{where}: a YAML loader other than SafeLoader")
            if isinstance(node, ast.Attribute) and node.attr in (
                    "unsafe_load", "full_load", "load_all", "unsafe_load_all"):
                bad.append(f"{where}: yaml.{node.attr}")
            if (isinstance(node, ast.Attribute) and node.attr == "load"
                    and isinstance(node.value, ast.Name) and node.value.id == "yaml"):
                bad.append(f"{where}: yaml.load")
            if isinstance(node, ast.Name) and node.id in ("eval", "exec"):
                bad.append(f"{where}: {node.id}")
    assert not bad, bad


# ------------------------------------------------------------- the shipped tables


CORPUS = sorted((ROOT / "tests" / "assets" / "malformed").glob("*.tltl"))
GOOD = sorted(ROOT.glob("specs/*/*.tltl"))


def test_shipped_tables_are_current_and_load() -> None:
    """parser_tables.json fits this grammar and this Lark (else every CLI call pays the
    build): regenerate with `python -m tltlc.logic.parser_tables` after editing the grammar."""
    assert tables.load_shipped() is not None


def test_shipped_tables_parse_like_the_grammar(monkeypatch: pytest.MonkeyPatch) -> None:
    """The parser from the tables and one built from grammar.lark give the same trees on
    every spec, and the same errors on the malformed corpus."""
    from tltlc.errors import SpecError
    from tltlc.logic import parse as P

    def outcomes() -> list[str]:
        out = []
        for path in GOOD + CORPUS:
            text = path.read_text(encoding="utf-8")
            try:
                out.append(repr(parse_spec(text, str(path))))
            except SpecError as err:
                out.append(err.render())
        return out

    P._lark.cache_clear()
    shipped = outcomes()
    monkeypatch.setattr(tables, "load_shipped", lambda: None)
    P._lark.cache_clear()
    try:
        built = outcomes()
    finally:
        P._lark.cache_clear()
    assert len(shipped) == len(GOOD) + len(CORPUS) > 40
    assert shipped == built


@pytest.mark.parametrize("damage", ["garbage", "other-grammar", "other-lark", "bad-data"])
def test_unfit_tables_fall_back_to_the_grammar(tmp_path: Path, damage: str,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    import json

    real = Path(tables.__file__).with_name(tables.TABLES_FILE).read_text(encoding="utf-8")
    doc = json.loads(real)
    if damage == "garbage":
        text = "\x00not json"
    else:
        if damage == "other-grammar":
            doc["grammar_sha256"] = "0" * 64
        elif damage == "other-lark":
            doc["lark"] = "0.0.1"
        else:
            doc["data"] = {"nonsense": 1}
        text = json.dumps(doc)
    fake = tmp_path / "pkg"
    fake.mkdir()
    (fake / tables.TABLES_FILE).write_text(text, encoding="utf-8")
    (fake / "grammar.lark").write_text(tables.grammar_text(), encoding="utf-8")
    monkeypatch.setattr(tables.resources, "files", lambda _pkg: fake)
    assert tables.load_shipped() is None
    parser = tables.parser()  # built from the grammar instead
    assert parser.parse("spec F a\n", start="start") is not None


# ------------------------------------------------------------- 2. names and paths


def test_safe_filename_examples() -> None:
    hint = "pass -o"
    assert safe_filename("paper-example", what="x", hint=hint) == "paper-example"
    assert safe_filename("../../escaped", what="x", hint=hint) == "escaped"
    assert safe_filename("a/b\\c", what="x", hint=hint) == "a_b_c"
    assert safe_filename("a\x00b\x1b[31mc", what="x", hint=hint) == "a_b_31mc"
    assert safe_filename("my world: v2", what="x", hint=hint) == "my_world_v2"
    assert safe_filename(".hidden", what="x", hint=hint) == "hidden"
    assert safe_filename("-rf", what="x", hint=hint) == "rf"
    assert safe_filename("CON", what="x", hint=hint) == "CON_"
    assert safe_filename("nul.txt", what="x", hint=hint) == "nul_.txt"
    assert safe_filename("Küche", what="x", hint=hint) == "Küche"
    long_a = safe_filename("a" * 10_000, what="x", hint=hint)
    long_b = safe_filename("a" * 9_999 + "b", what="x", hint=hint)
    assert len(long_a.encode()) <= MAX_BYTES and long_a != long_b
    for empty in ("", "..", ".", "///", "\x00\x01", "...", " "):
        with pytest.raises(ArtifactError) as info:
            safe_filename(empty, what="the world's name", hint=hint)
        assert "no usable file name" in info.value.message and info.value.hint == hint


@settings(max_examples=400, deadline=None, derandomize=True, database=None)
@given(st.text(min_size=0, max_size=300))
def test_safe_filename_is_one_plain_component(name: str) -> None:
    try:
        out = safe_filename(name, what="x", hint="h")
    except ArtifactError:
        return
    assert out and len(out.encode("utf-8")) <= MAX_BYTES
    assert "/" not in out and "\\" not in out and "\x00" not in out
    assert not out.startswith((".", "-"))
    assert all(ch.isprintable() and not ch.isspace() for ch in out)
    assert safe_filename(out, what="x", hint="h") == out
    assert Path(out).name == out


def test_path_under_refuses_links_out(tmp_path: Path) -> None:
    base = tmp_path / "build"
    base.mkdir()
    (tmp_path / "victim").write_text("keep")
    (base / "w.png").symlink_to(tmp_path / "victim")
    with pytest.raises(ArtifactError):
        path_under(base, "w.png")
    with pytest.raises(ArtifactError):
        path_under(base, "..")
    with pytest.raises(ArtifactError):
        path_under(base, "a/../../x")
    assert path_under(base, "ok.png") == base / "ok.png"


HOSTILE = ["../../escaped", "/abs/olute", "a/b/c", "..", "...", "a\\..\\b", "a\x00b",
           "bell\x07\x1b[2J", "line\nbreak", "\u202eevil", "x" * 10_000, "." * 300,
           "-rf", "CON"]


def _snapshot(root: Path) -> set[Path]:
    return {p for p in root.rglob("*")}


def _world_text(name: str | None = None, agent: str = "r1", request: str = "s1") -> str:
    text = WORLD.read_text(encoding="utf-8")
    if name is not None:
        text = text.replace("name: paper-example", f"name: {_yaml_str(name)}")
    return (text.replace("  s1: {at: [21]}", f"  {_yaml_key(request)}: {{at: [21]}}")
            .replace("services: [s1, s3]", f"services: [{_yaml_key(request)}, s3]")
            .replace("  r1: {start", f"  {_yaml_key(agent)}: {{start"))


def _yaml_str(s: str) -> str:
    out = []
    for ch in s:
        if ch in '"\\':
            out.append("\\" + ch)
        elif not ch.isprintable():
            out.append(f"\\u{ord(ch):04x}" if ord(ch) > 0xFF else f"\\x{ord(ch):02x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


_yaml_key = _yaml_str


def _invoke(tmp: Path, *args: str):
    """The CLI in process, run from ``tmp/work`` (where default outputs go)."""
    result = CliRunner().invoke(app, list(args), catch_exceptions=True)
    return result


def _check_outcome(result, tmp: Path, before: set[Path], allowed: list[Path]) -> None:
    """Exit 0 (a sanitized name) or 2 (a one-line error, no traceback); every new file
    lies under one of ``allowed``."""
    assert result.exception is None or isinstance(result.exception, SystemExit), (
        repr(result.exception))
    assert result.exit_code in (0, 2), result.output
    out = result.output
    assert "Traceback" not in out
    if result.exit_code == 2:
        errors = [ln for ln in out.splitlines() if "error:" in ln]
        assert len(errors) == 1 and len(errors[0]) < 300, out[:500]
    new = _snapshot(tmp) - before
    roots = [a.resolve() for a in allowed]
    for p in new:
        rp = p.resolve()
        assert any(rp == r or r in rp.parents for r in roots), f"{p} written outside {allowed}"


@pytest.fixture
def sandbox(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """tmp/a/b/work: two levels of parent folders to catch ../../ escapes."""
    work = tmp_path / "a" / "b" / "work"
    work.mkdir(parents=True)
    monkeypatch.chdir(work)
    return work


@pytest.mark.parametrize("name", HOSTILE, ids=lambda s: repr(s[:20]))
def test_render_world_name(sandbox: Path, name: str) -> None:
    top = sandbox.parent.parent.parent
    world = sandbox / "w.yaml"
    world.write_text(_world_text(name), encoding="utf-8")
    before = _snapshot(top)
    result = _invoke(top, "render", "world", str(world))
    _check_outcome(result, top, before, [sandbox / "build"])
    if result.exit_code == 0:
        written = [p for p in _snapshot(top) - before if p.is_file()]
        assert len(written) == 1 and written[0].parent == sandbox / "build"
        assert written[0].name in result.output


@pytest.mark.parametrize("name", HOSTILE, ids=lambda s: repr(s[:20]))
@pytest.mark.parametrize("which", ["agent", "request"])
def test_agent_and_request_names(sandbox: Path, name: str, which: str) -> None:
    """Agent and request names must be identifiers: each hostile one is a clear error from
    every command that reads the world, and nothing is written (``CON`` is an identifier:
    accepted or refused, nothing lands outside build/ and runs/)."""
    top = sandbox.parent.parent.parent
    world = sandbox / "w.yaml"
    kw = {which: name}
    world.write_text(_world_text(None, **kw), encoding="utf-8")
    for args in (["render", "world", str(world)],
                 ["train", "--spec", str(SPEC), "--world", str(world), "--episodes", "8",
                  "--seeds", "1", "--quiet"],
                 ["compile", str(SPEC), "--world", str(world)]):
        before = _snapshot(top)
        result = _invoke(top, *args)
        _check_outcome(result, top, before, [sandbox / "build", sandbox / "runs"])
        if not name.isidentifier():
            assert result.exit_code == 2


# file names: what a file system allows in a spec's or a world's name (no NUL, no '/')
HOSTILE_FILES = ["...", "..", ".hidden", "-rf", "bell\x07\x1b[2J", "line\nbreak",
                 "\u202eevil", "a\\..\\b", "x" * 240, "CON", "sp ace"]


@pytest.mark.parametrize("stem", HOSTILE_FILES, ids=lambda s: repr(s[:20]))
def test_compile_default_out(sandbox: Path, stem: str) -> None:
    top = sandbox.parent.parent.parent
    spec = sandbox / f"{stem}.tltl"
    shutil.copy(SPEC, spec)
    before = _snapshot(top)
    result = _invoke(top, "compile", str(spec))
    _check_outcome(result, top, before, [sandbox / "build"])
    if result.exit_code == 0:
        folders = {p.parent for p in _snapshot(top) - before if p.is_file()}
        assert len(folders) == 1 and folders.pop().parent == sandbox / "build"


@pytest.mark.parametrize("stem", HOSTILE_FILES, ids=lambda s: repr(s[:20]))
def test_train_default_out(sandbox: Path, stem: str) -> None:
    top = sandbox.parent.parent.parent
    world = sandbox / f"{stem}.yaml"
    shutil.copy(WORLD, world)
    before = _snapshot(top)
    result = _invoke(top, "train", "--spec", str(SPEC), "--world", str(world),
                     "--episodes", "8", "--seeds", "1", "--quiet")
    _check_outcome(result, top, before, [sandbox / "runs"])
    if result.exit_code == 0:
        runs = {p.relative_to(sandbox / "runs").parts[0] for p in _snapshot(top) - before
                if p.is_file()}
        assert len(runs) == 1


@pytest.mark.parametrize("name", HOSTILE, ids=lambda s: repr(s[:20]))
def test_render_fspa_default_out(sandbox: Path, name: str) -> None:
    """render fspa writes next to fspa.json whatever names the world or spec hold: compile
    with the hostile world (refused or accepted), then draw what was compiled."""
    top = sandbox.parent.parent.parent
    world = sandbox / "w.yaml"
    world.write_text(_world_text(name), encoding="utf-8")
    out = sandbox / "compiled"
    before = _snapshot(top)
    result = _invoke(top, "compile", str(SPEC), "--world", str(world), "-o", str(out))
    _check_outcome(result, top, before, [out])
    if result.exit_code != 0:
        result = _invoke(top, "compile", str(SPEC), "-o", str(out))
        assert result.exit_code == 0
    before = _snapshot(top)
    result = _invoke(top, "render", "fspa", str(out / "fspa.json"))
    _check_outcome(result, top, before, [out])
    assert result.exit_code == 0

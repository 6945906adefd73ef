"""The ``tltlc compile`` command: artifacts, options, determinism, clean failures.

CliRunner note: with this Typer/Click (click >= 8.2) ``CliRunner`` has no ``mix_stderr``;
``result.stdout`` and ``result.stderr`` are separate and ``result.output`` holds both.
"""

from __future__ import annotations

import hashlib
import heapq
import json
import math
import os
import re
import shutil
import subprocess
import sys
from importlib import resources
from pathlib import Path

import pytest
from typer.testing import CliRunner

import tltlc
from tltlc.cli import app

ROOT = Path(__file__).resolve().parent.parent
SPEC = ROOT / "specs" / "paper" / "spec.tltl"
LITERAL = ROOT / "specs" / "paper" / "literal.tltl"
ARTIFACTS = ("fspa.json", "energy.json", "fspa.dot")


def invoke(args: list[str], input: str | None = None):
    result = CliRunner().invoke(app, args, input=input)
    assert result.exception is None or isinstance(result.exception, SystemExit), (
        f"uncaught {type(result.exception).__name__}: {result.exception}")
    assert "Traceback" not in result.output
    return result


def run_tltlc(args: list[str], cwd: Path, stdin: str | None = None,
              env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    full_env = dict(os.environ, PYTHONIOENCODING="utf-8", NO_COLOR="1", COLUMNS="100")
    full_env.update(env or {})
    return subprocess.run([sys.executable, "-m", "tltlc", *args], cwd=cwd, input=stdin,
                          capture_output=True, text=True, encoding="utf-8", env=full_env,
                          timeout=300)


def compile_ok(args: list[str], input: str | None = None):
    result = invoke(["compile", *args], input=input)
    assert result.exit_code == 0, result.output
    return result


def load(out: Path) -> tuple[dict, dict, str]:
    return (json.loads((out / "fspa.json").read_text(encoding="utf-8")),
            json.loads((out / "energy.json").read_text(encoding="utf-8")),
            (out / "fspa.dot").read_text(encoding="utf-8"))


def dijkstra(fspa: dict, weights: dict[tuple[int, int], float] | None = None,
             default: float = 1.0) -> dict[int, float | None]:
    """Independent J: weighted distance to a final state over edges between distinct states."""
    weights = weights or {}
    incoming: dict[int, list[tuple[int, float]]] = {s["id"]: [] for s in fspa["states"]}
    for e in fspa["edges"]:
        if e["source"] != e["target"]:
            w = weights.get((e["source"], e["target"]), default)
            incoming[e["target"]].append((e["source"], w))
    dist = {s["id"]: math.inf for s in fspa["states"]}
    heap = [(0.0, s["id"]) for s in fspa["states"] if s["final"]]
    for _, q in heap:
        dist[q] = 0.0
    heapq.heapify(heap)
    while heap:
        d, q = heapq.heappop(heap)
        if d > dist[q]:
            continue
        for p, w in incoming[q]:
            if d + w < dist[p]:
                dist[p] = d + w
                heapq.heappush(heap, (d + w, p))
    return {q: (None if math.isinf(d) else d) for q, d in dist.items()}


def j_table(energy_obj: dict) -> dict[int, float | None]:
    return {int(k): v for k, v in energy_obj["J"].items()}


def check_clean_failure(result_or_proc, *, names: str | None = None) -> str:
    """Exit 2, a one-line `error:` headline on stderr, no traceback; returns stderr."""
    code = getattr(result_or_proc, "exit_code", None)
    if code is None:
        code = result_or_proc.returncode
    stderr = result_or_proc.stderr
    assert code == 2, stderr
    assert "Traceback" not in stderr + result_or_proc.stdout
    lines = stderr.splitlines()
    assert lines and re.match(r"(\S.*: )?error: \S", lines[0]), stderr
    if names is not None:
        assert names in lines[0], f"the error does not name {names}:\n{stderr}"
    return stderr


# ------------------------------------------------------------------------- artifacts


def test_compile_writes_three_artifacts_into_out_dir(tmp_path):
    out = tmp_path / "deep" / "out"
    compile_ok([str(SPEC), "-o", str(out)])
    assert sorted(p.name for p in out.iterdir()) == sorted(ARTIFACTS)
    fspa, en, dot = load(out)
    assert fspa["format"] == "tltlc.fspa" and fspa["version"] == 2
    assert en["format"] == "tltlc.energy" and en["version"] == 1
    assert dot.startswith("digraph")
    # the artifacts are tied together by hashes
    assert en["fspa_sha256"] == hashlib.sha256((out / "fspa.json").read_bytes()).hexdigest()
    assert fspa["source"]["sha256"] == hashlib.sha256(SPEC.read_bytes()).hexdigest()
    assert fspa["source"]["path"] == str(SPEC)


def test_compile_default_out_dir_is_build_stem(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    shutil.copy(SPEC, tmp_path / "task.tltl")
    compile_ok(["task.tltl"])
    out = tmp_path / "build" / "task"
    assert sorted(p.name for p in out.iterdir()) == sorted(ARTIFACTS)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["build", "task.tltl"]
    # a spec given by absolute path also lands in ./build/<stem>/
    compile_ok([str(LITERAL)])
    assert sorted(p.name for p in (tmp_path / "build" / "literal").iterdir()) == sorted(ARTIFACTS)


def test_compile_default_out_dir_subprocess(tmp_path):
    shutil.copy(SPEC, tmp_path / "task.tltl")
    proc = run_tltlc(["compile", "task.tltl"], cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in (tmp_path / "build" / "task").iterdir()) == sorted(ARTIFACTS)


def test_json_summary_on_stdout(tmp_path):
    out = tmp_path / "out"
    result = compile_ok([str(SPEC), "-o", str(out), "--json"])
    summary = json.loads(result.stdout)  # stdout holds only the JSON; the table is on stderr
    fspa, en, _ = load(out)
    assert summary["states"] == len(fspa["states"]) == 12
    assert summary["edges"] == len(fspa["edges"])
    assert summary["final"] == [s["id"] for s in fspa["states"] if s["final"]]
    assert len(summary["final"]) == 1
    trap = [s["id"] for s in fspa["states"] if s["trap"]]
    assert summary["trap"] == trap[0] and len(trap) == 1
    assert summary["absorbing"] == summary["final"]
    assert summary["predicates"] == fspa["predicates"]
    assert {int(k): v for k, v in summary["J"].items()} == j_table(en)
    assert summary["trap_value"] == en["trap_value"]
    assert set(summary["files"]) == {"fspa", "energy", "dot"}


def test_json_summary_literal_has_no_trap(tmp_path):
    result = compile_ok([str(LITERAL), "-o", str(tmp_path / "o"), "--json"])
    summary = json.loads(result.stdout)
    assert summary["states"] == 90
    assert summary["trap"] is None


def test_json_summary_subprocess_stdout_is_pure_json(tmp_path):
    proc = run_tltlc(["compile", str(SPEC), "-o", "out", "--json"], cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["states"] == 12


def test_without_json_stdout_is_empty(tmp_path):
    result = compile_ok([str(SPEC), "-o", str(tmp_path / "out")])
    assert result.stdout == ""


def test_stdin_input(tmp_path):
    text = SPEC.read_text(encoding="utf-8")
    compile_ok(["-", "-o", str(tmp_path / "stdin")], input=text)
    compile_ok([str(SPEC), "-o", str(tmp_path / "file")])
    f_stdin, e_stdin, dot_stdin = load(tmp_path / "stdin")
    f_file, e_file, dot_file = load(tmp_path / "file")
    assert f_stdin["source"]["path"] == "<stdin>"
    assert f_stdin["source"]["sha256"] == f_file["source"]["sha256"]
    for key in ("formula", "predicates", "initial", "states", "edges"):
        assert f_stdin[key] == f_file[key]
    assert e_stdin["J"] == e_file["J"]
    assert dot_stdin == dot_file


def test_stdin_default_out_dir(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    compile_ok(["-"], input="spec F go(s1)\n")
    assert sorted(p.name for p in (tmp_path / "build" / "stdin").iterdir()) == sorted(ARTIFACTS)


def test_stdin_subprocess(tmp_path):
    proc = run_tltlc(["compile", "-", "-o", "out", "--json"], cwd=tmp_path,
                     stdin=SPEC.read_text(encoding="utf-8"))
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["states"] == 12


# ----------------------------------------------------------------------- --max-states


def test_max_states_limit(tmp_path):
    out = tmp_path / "out"
    result = invoke(["compile", str(LITERAL), "-o", str(out), "--max-states", "5"])
    stderr = check_clean_failure(result)
    headline = stderr.splitlines()[0]
    assert "5" in headline and "state" in headline
    assert "--max-states" in stderr
    body = [ln for ln in stderr.splitlines() if not ln.startswith("hint: ")]
    assert len(body) == 1, f"expected a one-line error (plus a hint):\n{stderr}"
    assert not out.exists()


def test_max_states_limit_subprocess(tmp_path):
    proc = run_tltlc(["compile", str(LITERAL), "-o", "out", "--max-states", "5"], cwd=tmp_path)
    check_clean_failure(proc)
    assert not (tmp_path / "out").exists()


def test_max_states_large_enough_passes(tmp_path):
    # --max-states bounds the states *explored* before minimization (documented in --help
    # and docs/formats.md); spec.tltl explores more than its 12 minimal states
    result = compile_ok([str(SPEC), "-o", str(tmp_path / "o"), "--max-states", "40", "--json"])
    assert json.loads(result.stdout)["states"] == 12


def test_max_states_counts_explored_states(tmp_path):
    result = invoke(["compile", str(SPEC), "-o", str(tmp_path / "o"), "--max-states", "12"])
    assert result.exit_code == 2
    assert "explored before minimization" in result.stderr


# --------------------------------------------------------------------------- --weights


def test_weights_change_j(tmp_path):
    base = tmp_path / "base"
    compile_ok([str(SPEC), "-o", str(base)])
    fspa, en0, _ = load(base)
    (final,) = [s["id"] for s in fspa["states"] if s["final"]]
    into_final = {(e["source"], e["target"]) for e in fspa["edges"]
                  if e["target"] == final and e["source"] != final}
    assert len(into_final) == 1, "spec.tltl has a single way into its final state"
    ((last, _),) = into_final
    j0 = j_table(en0)
    assert j0[fspa["initial"]] == 3 and j0[last] == 1

    wfile = tmp_path / "w.yaml"
    wfile.write_text(f"edges:\n  - {{source: {last}, target: {final}, weight: 5}}\n",
                     encoding="utf-8")
    out = tmp_path / "weighted"
    compile_ok([str(SPEC), "-o", str(out), "--weights", str(wfile)])
    fspa_w, en, dot = load(out)
    assert fspa_w == fspa  # weights touch only the energy table
    j = j_table(en)
    # every run into the final state takes that edge: it now costs 5 instead of 1
    assert j[last] == 5
    assert j[fspa["initial"]] == 7
    assert j == dijkstra(fspa, {(last, final): 5})
    assert en["trap_value"] == 1 + max(v for v in j.values() if v is not None) == 8
    assert en["weights"] == {"default": 1,
                             "edges": [{"source": last, "target": final, "weight": 5}]}
    assert "J=7" in dot


def test_weights_default_and_fraction(tmp_path):
    base = tmp_path / "base"
    compile_ok([str(SPEC), "-o", str(base)])
    fspa, _, _ = load(base)
    first = next(e for e in fspa["edges"]
                 if e["source"] == fspa["initial"] and e["target"] != fspa["initial"])
    wfile = tmp_path / "w.yaml"
    wfile.write_text(
        f"default: 2\nedges:\n  - source: {first['source']}\n    target: {first['target']}\n"
        "    weight: 0.5\n", encoding="utf-8")
    out = tmp_path / "w"
    compile_ok([str(SPEC), "-o", str(out), "--weights", str(wfile)])
    _, en, _ = load(out)
    want = dijkstra(fspa, {(first["source"], first["target"]): 0.5}, default=2)
    assert j_table(en) == want
    assert en["weights"]["default"] == 2


WEIGHT_FILES = {
    "negative": "edges:\n  - {source: 10, target: 11, weight: -1}\n",
    "zero-default": "default: 0\n",
    "unknown-edge": "edges:\n  - {source: 0, target: 11, weight: 2}\n",
    "self-loop": "edges:\n  - {source: 0, target: 0, weight: 2}\n",
    "bad-yaml": "edges: [\n  {source: 0\n",
    "unknown-key": "defaults: 2\n",
    "not-a-mapping": "- 1\n- 2\n",
    "missing-weight": "edges:\n  - {source: 10, target: 11}\n",
    "weight-not-number": "edges:\n  - {source: 10, target: 11, weight: heavy}\n",
    "list-as-source": "edges:\n  - {source: [9], target: 11, weight: 2}\n",
    "edges-not-list": "edges: {source: 10, target: 11, weight: 2}\n",
}


@pytest.mark.parametrize("case", sorted(WEIGHT_FILES))
def test_invalid_weights_file(case, tmp_path):
    wfile = tmp_path / f"{case}.yaml"
    wfile.write_text(WEIGHT_FILES[case], encoding="utf-8")
    out = tmp_path / "out"
    result = invoke(["compile", str(SPEC), "-o", str(out), "--weights", str(wfile)])
    check_clean_failure(result, names=str(wfile))
    assert not out.exists()


def test_missing_weights_file(tmp_path):
    missing = tmp_path / "nope.yaml"
    result = invoke(["compile", str(SPEC), "-o", str(tmp_path / "o"), "--weights", str(missing)])
    check_clean_failure(result, names=str(missing))


def test_invalid_weights_subprocess(tmp_path):
    wfile = tmp_path / "w.yaml"
    wfile.write_text(WEIGHT_FILES["negative"], encoding="utf-8")
    proc = run_tltlc(["compile", str(SPEC), "-o", "out", "--weights", "w.yaml"], cwd=tmp_path)
    check_clean_failure(proc, names="w.yaml")


# ------------------------------------------------------------------------ determinism


@pytest.mark.parametrize("spec", [SPEC, LITERAL], ids=["spec", "literal"])
def test_compile_twice_byte_identical(spec, tmp_path):
    compile_ok([str(spec), "-o", str(tmp_path / "a")])
    compile_ok([str(spec), "-o", str(tmp_path / "b")])
    compile_ok([str(spec), "-o", str(tmp_path / "a")])  # overwrite in place
    for name in ARTIFACTS:
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name


def test_two_processes_byte_identical(tmp_path):
    """Separate interpreters (different hash seeds) write the very same bytes."""
    shutil.copy(LITERAL, tmp_path / "literal.tltl")
    for seed, out in (("1", "a"), ("12345", "b")):
        proc = run_tltlc(["compile", "literal.tltl", "-o", out], cwd=tmp_path,
                         env={"PYTHONHASHSEED": seed})
        assert proc.returncode == 0, proc.stderr
    for name in ARTIFACTS:
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name


# ----------------------------------------------------------------------- atomic writes


def test_atomic_writes_leave_no_temporary_files(tmp_path):
    out = tmp_path / "out"
    for _ in range(2):
        compile_ok([str(SPEC), "-o", str(out)])
        assert sorted(p.name for p in out.iterdir()) == sorted(ARTIFACTS)
    # a failing compile into an existing folder leaves it exactly as it was
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    result = invoke(["compile", str(LITERAL), "-o", str(out), "--max-states", "5"])
    assert result.exit_code == 2
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_artifacts_have_ordinary_permissions(tmp_path):
    """Artifacts are ordinary files (0666 minus the umask), not mkstemp's private 0600."""
    out = tmp_path / "out"
    compile_ok([str(SPEC), "-o", str(out)])
    umask = os.umask(0)
    os.umask(umask)
    for name in ARTIFACTS:
        mode = (out / name).stat().st_mode & 0o777
        assert mode == 0o666 & ~umask, f"{name}: mode {oct(mode)}"


def test_out_dir_is_a_file(tmp_path):
    blocker = tmp_path / "blocker"
    blocker.write_text("not a folder\n", encoding="utf-8")
    result = invoke(["compile", str(SPEC), "-o", str(blocker)])
    check_clean_failure(result, names=str(blocker))
    assert blocker.read_text(encoding="utf-8") == "not a folder\n"


# ----------------------------------------------------------------------- bad arguments


def test_missing_spec_file(tmp_path):
    missing = tmp_path / "nope.tltl"
    result = invoke(["compile", str(missing), "-o", str(tmp_path / "o")])
    check_clean_failure(result, names=str(missing))
    assert not (tmp_path / "o").exists()


def test_missing_spec_file_subprocess(tmp_path):
    proc = run_tltlc(["compile", "nope.tltl"], cwd=tmp_path)
    check_clean_failure(proc, names="nope.tltl")
    assert not (tmp_path / "build").exists()


def test_spec_path_is_a_directory(tmp_path):
    result = invoke(["compile", str(tmp_path), "-o", str(tmp_path / "o")])
    check_clean_failure(result, names=str(tmp_path))


def test_spec_not_utf8(tmp_path):
    bad = tmp_path / "latin1.tltl"
    bad.write_bytes("spec F caf\xe9\n".encode("latin-1"))
    result = invoke(["compile", str(bad), "-o", str(tmp_path / "o")])
    check_clean_failure(result, names=str(bad))


# ----------------------------------------------------------------------- help, version


def test_module_help(tmp_path):
    proc = run_tltlc(["--help"], cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "compile" in proc.stdout
    proc = run_tltlc(["compile", "--help"], cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    for option in ("--out", "--json", "--max-states", "--weights"):
        assert option in proc.stdout


def test_module_version(tmp_path):
    proc = run_tltlc(["--version"], cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == f"tltlc {tltlc.__version__}"


def test_no_arguments_shows_usage():
    result = CliRunner().invoke(app, [])
    assert result.exit_code in (0, 2)
    assert "compile" in result.output


# --------------------------------------------------------------------------- schemas


def _schema(name: str) -> dict:
    ref = resources.files("tltlc") / "schemas" / name
    if not ref.is_file():
        pytest.skip(f"tltlc/schemas/{name} is not written yet")
    return json.loads(ref.read_text(encoding="utf-8"))


@pytest.mark.parametrize("spec", [SPEC, LITERAL], ids=["spec", "literal"])
@pytest.mark.parametrize("weighted", [False, True], ids=["unweighted", "weighted"])
def test_artifacts_match_json_schemas(spec, weighted, tmp_path):
    jsonschema = pytest.importorskip("jsonschema")
    fspa_schema = _schema("fspa.schema.json")
    energy_schema = _schema("energy.schema.json")
    for schema in (fspa_schema, energy_schema):
        jsonschema.validators.validator_for(schema).check_schema(schema)
    args = [str(spec), "-o", str(tmp_path / "out")]
    if weighted:
        w = tmp_path / "w.yaml"
        w.write_text("default: 1.5\nedges:\n  - {source: 0, target: 1, weight: 2.5}\n",
                     encoding="utf-8")
        args += ["--weights", str(w)]
    compile_ok(args)
    fspa, en, _ = load(tmp_path / "out")
    jsonschema.validate(fspa, fspa_schema,
                        cls=jsonschema.validators.validator_for(fspa_schema))
    jsonschema.validate(en, energy_schema,
                        cls=jsonschema.validators.validator_for(energy_schema))


def test_schemas_reject_broken_artifacts(tmp_path):
    """The schemas are not vacuous: a few hand-broken artifacts fail them."""
    jsonschema = pytest.importorskip("jsonschema")
    fspa_schema = _schema("fspa.schema.json")
    energy_schema = _schema("energy.schema.json")
    compile_ok([str(SPEC), "-o", str(tmp_path / "out")])
    fspa, en, _ = load(tmp_path / "out")
    broken_fspa = [
        {**fspa, "format": "tltlc.energy"},
        {**fspa, "version": 3},
        {k: v for k, v in fspa.items() if k != "edges"},
        {k: v for k, v in fspa.items() if k != "diagram"},
        {**fspa, "diagram": {**fspa["diagram"], "nodes": [[0, 1]]}},
        {**fspa, "edges": [{"source": 0, "target": 1}]},      # guards: true needs them
        {**fspa, "states": [{**fspa["states"][0], "final": "yes"}] + fspa["states"][1:]},
    ]
    broken_energy = [
        {**en, "format": "tltlc.fspa"},
        {**en, "J": {**en["J"], "0": "three"}},
        {**en, "fspa_sha256": "xyz"},
        {**en, "weights": {"default": -1, "edges": []}},
    ]
    for obj in broken_fspa:
        with pytest.raises(jsonschema.ValidationError):
            jsonschema.validate(obj, fspa_schema)
    for obj in broken_energy:
        with pytest.raises(jsonschema.ValidationError):
            jsonschema.validate(obj, energy_schema)

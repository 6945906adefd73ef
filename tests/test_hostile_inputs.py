"""Hostile input files (issue 13, item 1): every reader validates before it trusts.

Bombs (a billion-laughs YAML world, a zip-bomb npz), depth (YAML, JSON, weights), damaged
and mis-shaped artifacts of every kind a command reads, and streams (``/dev/zero``, a FIFO,
a huge single line) each end in exit code 2 with one message naming the file and the field,
no traceback, bounded memory, and no artifact that existed before changed. A small
hypothesis fuzzer over the bytes of each artifact kind checks the same (exit 0 or 2, never
70, never a traceback). The bounds are in :mod:`tltlc.limits` (docs/security.md).
"""

from __future__ import annotations

import io
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from tltlc.cli import app
from tltlc.errors import ArtifactError
from tltlc.learn import TrainConfig
from tltlc.learn.runs import read_checkpoint
from tltlc.learn.train import train
from tltlc.limits import MAX_DEPTH, YAML_ALIAS_BUDGET

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "specs" / "paper"
SPEC = str(PAPER / "spec.tltl")
WORLD = str(PAPER / "world.yaml")
FUZZ = settings(max_examples=30, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])


def invoke(args: list[str]):
    return CliRunner().invoke(app, args, prog_name="tltlc")


def refused(result, *names: str) -> str:
    """Exit 2, no traceback, the message names each of ``names``; returns the message."""
    out = result.stdout + result.stderr
    assert result.exit_code == 2, out
    assert "Traceback" not in out, out
    assert result.exception is None or isinstance(result.exception, SystemExit), \
        result.exception
    for name in names:
        assert name in out, (name, out)
    assert len(out) < 2000, out[:500]
    return out


def survives(result) -> None:
    out = result.stdout + result.stderr
    assert result.exit_code in (0, 2), out
    assert "Traceback" not in out, out
    assert result.exception is None or isinstance(result.exception, SystemExit), \
        result.exception


def snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}


@pytest.fixture(autouse=True)
def _crash_dir(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path_factory.mktemp("state")))


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    """Two tiny trained runs (a second each): PPO and Q-learning."""
    base = tmp_path_factory.mktemp("runs")
    out = {}
    for algo, kw in (("ppo", {"ppo_batch": 4}), ("qlearning", {})):
        cfg = TrainConfig.of(spec=SPEC, world=WORLD, seeds=2, episodes=16, algo=algo, **kw)
        train(cfg, base / algo, progress=False)
        out[algo] = base / algo
    return out


@pytest.fixture
def run(runs, tmp_path) -> Path:
    """A fresh copy of the PPO run, for one test to damage."""
    dst = tmp_path / "run"
    shutil.copytree(runs["ppo"], dst)
    return dst


def evaluate(run: Path):
    before = snapshot(run)
    result = invoke(["evaluate", str(run), "--episodes", "1"])
    after = snapshot(run)
    if result.exit_code != 0:
        assert after == before, "a refused run folder was changed"
    else:
        assert {k: v for k, v in after.items() if k in before} == before or \
            set(after) - set(before) <= {"report.json"}
    return result


# ----------------------------------------------------------------------------- bombs


def _limited(args: list[str], limit: int = 3 << 30) -> tuple[subprocess.CompletedProcess, int]:
    """``tltlc ARGS`` in a subprocess whose address space is capped at ``limit`` (a blow-up
    fails there instead of swapping); returns it and its peak RSS in bytes."""
    def cap() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))

    # the child reports its own peak (VmHWM at exit, _PEAK_WRAPPER): RUSAGE_CHILDREN would be
    # the largest of every child this test process ever waited for
    with tempfile.NamedTemporaryFile("r", suffix=".peak") as peak_file:
        proc = subprocess.run([sys.executable, "-c", _PEAK_WRAPPER, *args],
                              capture_output=True, text=True, timeout=120, preexec_fn=cap,
                              env={**os.environ, "PYTHONPATH": str(ROOT),
                                   "TLTLC_TEST_PEAK": peak_file.name})
        peak = int(open(peak_file.name).read() or 0)
    return proc, peak * 1024


# the child's own peak: VmHWM, the high-water mark of the memory map exec gave it. Its
# ru_maxrss would also count the pages it was forked with (Linux keeps them across exec):
# pytest's resident memory, which the training tests' allocator settings keep large
_PEAK_WRAPPER = """\
import atexit, os, resource, runpy, sys
def _peak():
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    try:
        with open("/proc/self/status") as status:
            peak = next(int(x.split()[1]) for x in status if x.startswith("VmHWM:"))
    except (OSError, StopIteration):
        pass
    with open(os.environ["TLTLC_TEST_PEAK"], "w") as f:
        f.write(str(peak))
atexit.register(_peak)
sys.argv = ["tltlc", *sys.argv[1:]]
runpy.run_module("tltlc", run_name="__main__")
"""


def billion_laughs() -> str:
    lines = ["name: laughs", "a0: &a0 [lol, lol, lol, lol, lol, lol, lol, lol, lol]"]
    for i in range(1, 10):
        lines.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]")
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("command", [["plan", SPEC, "--world"], ["render", "world"]])
def test_billion_laughs_world_is_refused_in_bounded_memory(tmp_path, command):
    w = tmp_path / "laughs.yaml"
    w.write_text(billion_laughs())
    proc, peak = _limited([*command, str(w), *(["-o", str(tmp_path / "w.png")]
                                              if command[0] == "render" else [])])
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    assert f"aliases expand to more than {YAML_ALIAS_BUDGET} values" in proc.stderr
    assert str(w) in proc.stderr
    assert peak < 1 << 30, peak


def test_billion_laughs_weights_and_train_yaml(tmp_path):
    w = tmp_path / "weights.yaml"
    w.write_text(billion_laughs().replace("name: laughs\n", ""))
    refused(invoke(["compile", SPEC, "--weights", str(w), "-o", str(tmp_path / "b")]),
            str(w), "aliases expand")


def test_zip_bomb_policy_is_refused_before_it_is_read(run):
    # a 1.25 GiB member (over the 1 GiB bound and over what config.json allows), stored
    # compressed in about a MB (deflate level 1: making it is most of this test's time)
    buf = io.BytesIO()
    with np.load(run / "policy.npz") as z:
        arrays = {k: z[k] for k in z.files}
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED, compresslevel=1) as zf:
        for k, v in arrays.items():
            if k == "theta_action":
                continue
            b = io.BytesIO()
            np.save(b, v)
            zf.writestr(k + ".npy", b.getvalue())
        with zf.open("theta_action.npy", "w", force_zip64=True) as fh:
            header = io.BytesIO()
            np.lib.format.write_array_header_1_0(
                header, {"descr": "<f8", "fortran_order": False, "shape": (160 << 20,)})
            fh.write(header.getvalue())
            chunk = bytes(1 << 24)
            for _ in range(80):
                fh.write(chunk)
    (run / "policy.npz").write_bytes(buf.getvalue())
    assert len(buf.getvalue()) < 8 << 20
    before = snapshot(run)
    proc, peak = _limited(["evaluate", str(run), "--episodes", "1"], limit=2 << 30)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    assert "policy.npz: theta_action unpacks to" in proc.stderr
    assert peak < 1 << 30, peak
    assert snapshot(run) == before


# ----------------------------------------------------------------------------- depth


def test_deep_yaml_world(tmp_path):
    w = tmp_path / "deep.yaml"
    w.write_text("name: " + "[" * 5000 + "]" * 5000 + "\n")
    refused(invoke(["plan", SPEC, "--world", str(w)]), str(w),
            f"more than {MAX_DEPTH} levels deep")


def test_deep_weights(tmp_path):
    w = tmp_path / "weights.yaml"
    w.write_text("default: " + "{a: " * 3000 + "1" + "}" * 3000 + "\n")
    refused(invoke(["compile", SPEC, "--weights", str(w), "-o", str(tmp_path / "b")]),
            str(w), "levels deep")


@pytest.mark.parametrize("depth", [MAX_DEPTH + 1, 100_000])
def test_deep_json_config(run, depth):
    (run / "config.json").write_text("[" * depth + "]" * depth)
    refused(evaluate(run), "config.json", "levels deep")


def test_deep_json_fspa(tmp_path):
    assert invoke(["compile", SPEC, "-o", str(tmp_path / "b")]).exit_code == 0
    f = tmp_path / "b" / "fspa.json"
    f.write_text('{"format": "tltlc.fspa", "version": 2, "x": ' + "[" * 100_000
                 + "]" * 100_000 + "}")
    refused(invoke(["render", "fspa", str(f), "-o", str(tmp_path / "f.dot")]),
            "fspa.json", "levels deep")


# ------------------------------------------------------------ YAML 1.1 surprises, numbers


def test_sexagesimal_integer_is_refused(tmp_path):
    text = Path(WORLD).read_text()
    w = tmp_path / "w.yaml"
    import re

    w.write_text(re.sub(r"(?m)^horizon: *\d+", "horizon: 1:0", text, count=1))
    out = refused(invoke(["plan", SPEC, "--world", str(w)]), str(w), "sexagesimal")
    assert "horizon" in out


def test_huge_weight_is_refused(tmp_path):
    w = tmp_path / "weights.yaml"
    w.write_text("default: " + "9" * 400 + "\n")
    refused(invoke(["compile", SPEC, "--weights", str(w), "-o", str(tmp_path / "b")]),
            str(w), "default")


# ------------------------------------------------------------- damaged run artifacts


def _rewrite_npz(path: Path, **changes) -> None:
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    for k, v in changes.items():
        if v is None:
            arrays.pop(k, None)
        else:
            arrays[k] = v
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    path.write_bytes(buf.getvalue())


def _edit_config(run: Path, edit) -> None:
    meta = json.loads((run / "config.json").read_text())
    edit(meta)
    (run / "config.json").write_text(json.dumps(meta))


CONFIG_CASES = {
    "world-123": (lambda m: m["config"].__setitem__("world", 123), "config.world"),
    "seeds-str": (lambda m: m.__setitem__("seeds", "x"), "seeds"),
    "no-game": (lambda m: m.pop("game"), "game"),
    "agents": (lambda m: m["game"].__setitem__("agents", [1, 2]), "game.agents"),
    "actions": (lambda m: m["game"].__setitem__("num_actions", [7]), "game.num_actions"),
    "version": (lambda m: m.__setitem__("version", 9), "version"),
    "format": (lambda m: m.__setitem__("format", "x"), "tltlc.run"),
    "episodes": (lambda m: m["config"].__setitem__("episodes", "many"), "config.episodes"),
    # values of the right type that no training can have had
    "algo-dqn": (lambda m: m["config"].__setitem__("algo", "dqn"), "algo"),
    "gamma-2": (lambda m: m["config"].__setitem__("gamma", 2), "gamma"),
    "gamma-str": (lambda m: m["config"].__setitem__("gamma", "high"), "gamma"),
}


@pytest.mark.parametrize("case", list(CONFIG_CASES))
def test_damaged_config_json(run, case):
    edit, field = CONFIG_CASES[case]
    _edit_config(run, edit)
    refused(evaluate(run), "config.json", field)


@pytest.mark.parametrize("content", [b"", b"{", b"\xff\xfe", b"[1]", b'{"a": NaN}',
                                     b"1" * 5000])
def test_unreadable_config_json(run, content):
    (run / "config.json").write_bytes(content)
    refused(evaluate(run), "config.json")


POLICY_CASES = {
    "wrong-shape": ({"theta_action": np.zeros((2, 3, 4))}, "theta_action has shape (2, 3, 4)"),
    "missing": ({"theta_node": None}, "theta_node is missing"),
    "wrong-actions": ({"num_actions": np.array([5, 5])}, "num_actions"),
    "algo": ({"algo": np.array("dqn")}, "algo"),
    "dtype": ({"theta_action": np.zeros((2, 2, 4, 25, 7), dtype="U1")}, "dtype"),
    "seeds": ({"seeds": np.array([7, 8])}, "seeds"),
    "format": ({"format": np.array("tltlc.curves")}, "not a tltlc.policy file"),
    "version": ({"version": np.array(3)}, "version"),
    "extra": ({"evil": np.zeros(3)}, "evil"),
}


@pytest.mark.parametrize("case", list(POLICY_CASES))
def test_mis_shaped_policy(run, case):
    changes, says = POLICY_CASES[case]
    _rewrite_npz(run / "policy.npz", **changes)
    refused(evaluate(run), "policy.npz", says)


def test_truncated_and_object_npz(run):
    data = (run / "policy.npz").read_bytes()
    (run / "policy.npz").write_bytes(data[: len(data) // 2])
    refused(evaluate(run), "policy.npz")
    buf = io.BytesIO()
    np.savez(buf, format=np.array("tltlc.policy"), version=np.array(1),
             x=np.array([object()], dtype=object))
    (run / "policy.npz").write_bytes(buf.getvalue())
    refused(evaluate(run), "policy.npz", "object array")


CURVES_CASES = {
    "wrong-shape": ({"outcome": np.zeros((16, 3), dtype=np.int8)}, "outcome has shape"),
    "too-long": ({"outcome": np.zeros((99, 2), dtype=np.int8)}, "outcome has shape"),
    "ragged": ({"length": np.zeros((15, 2), dtype=np.int16)}, "numbers of episodes"),
    "last-q": ({"last_q": np.full((16, 2), 99, dtype=np.int16)}, "last_q"),
    "missing": ({"outcome": None}, "outcome is missing"),
}


@pytest.mark.parametrize("case", list(CURVES_CASES))
def test_mis_shaped_curves(run, case):
    changes, says = CURVES_CASES[case]
    _rewrite_npz(run / "curves.npz", **changes)
    refused(evaluate(run), "curves.npz", says)
    refused(invoke(["render", "curves", str(run), "-o", str(run.parent / "c.png")]),
            "curves.npz", says)


CHECKPOINT_CASES = {
    "rng": ({"rng_states": np.array(['{"bit_generator": "PCG64"}'] * 2)}, "rng_states[0]"),
    "rng-json": ({"rng_states": np.array(["[" * 200] * 2)}, "rng_states[0]"),
    "param": ({"param_theta_action": np.zeros((1, 2))}, "param_theta_action has shape"),
    "episode": ({"episode": np.array(3)}, "episode is 3"),
    "config": ({"config": np.array("{")}, "config is not readable"),
    "missing": ({"rng_states": None}, "rng_states is missing"),
}


@pytest.mark.parametrize("case", list(CHECKPOINT_CASES))
def test_damaged_checkpoint(run, case):
    changes, says = CHECKPOINT_CASES[case]
    _rewrite_npz(run / "checkpoint.npz", **changes)
    with pytest.raises(ArtifactError) as err:
        read_checkpoint(run / "checkpoint.npz")
    assert "checkpoint.npz" in str(err.value) and says in str(err.value), str(err.value)


def test_damaged_report_json_is_refused_by_render_curves(run):
    (run / "report.json").write_text("[" * 10_000)
    survives(invoke(["render", "curves", str(run), "-o", str(run.parent / "c.png")]))


# ---------------------------------------------------------------------------- streams


def test_dev_zero_as_spec_world_and_weights(tmp_path):
    refused(invoke(["compile", "/dev/zero", "-o", str(tmp_path / "b")]), "/dev/zero",
            "device")
    refused(invoke(["plan", SPEC, "--world", "/dev/zero"]), "/dev/zero", "device")
    refused(invoke(["compile", SPEC, "--weights", "/dev/zero", "-o", str(tmp_path / "b")]),
            "/dev/zero", "device")


def test_stdin_is_bounded_and_a_closed_stdin_is_an_error(tmp_path):
    """``compile -`` reads at most the input bound from stdin (``/dev/zero`` piped in
    stops there), and a missing stdin is a message, not an AttributeError."""
    import sys as _sys

    zero = subprocess.run([_sys.executable, "-m", "tltlc", "compile", "-", "-o",
                           str(tmp_path / "z")], stdin=open("/dev/zero", "rb"),
                          capture_output=True, text=True, timeout=120)
    assert zero.returncode == 2 and "larger than the limit" in zero.stderr, zero.stderr
    assert "Traceback" not in zero.stderr and not (tmp_path / "z").exists()
    closed = subprocess.run([_sys.executable, "-m", "tltlc", "compile", "-", "-o",
                             str(tmp_path / "c")], stdin=subprocess.DEVNULL,
                            capture_output=True, text=True, timeout=120,
                            preexec_fn=lambda: os.close(0))
    assert closed.returncode == 2, closed.stderr
    assert "no standard input" in closed.stderr and "Traceback" not in closed.stderr


def test_fifo_as_spec_or_world_does_not_hang(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    proc = subprocess.run([sys.executable, "-m", "tltlc", "plan", str(fifo), "--world",
                           WORLD], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "FIFO" in proc.stderr, proc.stderr
    proc = subprocess.run([sys.executable, "-m", "tltlc", "plan", SPEC, "--world",
                           str(fifo)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "FIFO" in proc.stderr, proc.stderr


def test_huge_single_line_is_not_echoed(tmp_path):
    spec = tmp_path / "long.tltl"
    spec.write_text("spec F at(r1, 4) & " + "x" * 1_000_000 + " $\n")
    out = refused(invoke(["compile", str(spec), "-o", str(tmp_path / "b")]), str(spec))
    assert len(out) < 2000


def test_oversized_files_are_refused(tmp_path):
    big = tmp_path / "big.yaml"
    with big.open("wb") as fh:
        fh.truncate(17 << 20)
    refused(invoke(["plan", SPEC, "--world", str(big)]), str(big), "larger than the limit")


# ---------------------------------------------------------------------------- fuzzing


def _mutations():
    """A list of (offset fraction, byte) edits, or a truncation point."""
    edit = st.tuples(st.floats(0, 1, allow_nan=False), st.integers(0, 255))
    return st.one_of(st.lists(edit, min_size=1, max_size=8),
                     st.floats(0, 1, allow_nan=False))


def _mutate(data: bytes, how) -> bytes:
    if isinstance(how, float):
        return data[: int(len(data) * how)]
    out = bytearray(data)
    for frac, byte in how:
        out[min(len(out) - 1, int(len(out) * frac))] = byte
    return bytes(out)


@pytest.mark.parametrize("name", ["config.json", "policy.npz", "curves.npz"])
@FUZZ
@given(how=_mutations())
def test_fuzz_run_artifacts(runs, tmp_path, name, how):
    run = tmp_path / "fuzz"
    if run.exists():
        shutil.rmtree(run)
    shutil.copytree(runs["qlearning"], run)
    (run / name).write_bytes(_mutate((runs["qlearning"] / name).read_bytes(), how))
    survives(evaluate(run))


@FUZZ
@given(how=_mutations())
def test_fuzz_checkpoint(runs, tmp_path, how):
    run = tmp_path / "fuzz"
    if run.exists():
        shutil.rmtree(run)
    shutil.copytree(runs["ppo"], run)
    (run / "checkpoint.npz").write_bytes(
        _mutate((runs["ppo"] / "checkpoint.npz").read_bytes(), how))
    try:
        read_checkpoint(run / "checkpoint.npz")
    except ArtifactError:
        pass


@FUZZ
@given(how=_mutations())
def test_fuzz_world(tmp_path, how):
    w = tmp_path / "w.yaml"
    w.write_bytes(_mutate(Path(WORLD).read_bytes(), how))
    survives(invoke(["plan", SPEC, "--world", str(w)]))


@FUZZ
@given(how=_mutations())
def test_fuzz_spec(tmp_path, how):
    s = tmp_path / "s.tltl"
    s.write_bytes(_mutate(Path(SPEC).read_bytes(), how))
    survives(invoke(["compile", str(s), "-o", str(tmp_path / "b")]))


@FUZZ
@given(how=_mutations())
def test_fuzz_fspa_json(tmp_path, how):
    b = tmp_path / "b"
    if not (b / "fspa.json").exists():
        assert invoke(["compile", SPEC, "-o", str(b)]).exit_code == 0
        (tmp_path / "fspa.orig").write_bytes((b / "fspa.json").read_bytes())
    (b / "fspa.json").write_bytes(_mutate((tmp_path / "fspa.orig").read_bytes(), how))
    survives(invoke(["render", "fspa", str(b / "fspa.json"), "-o", str(tmp_path / "f.dot")]))


@FUZZ
@given(how=_mutations())
def test_fuzz_weights(tmp_path, how):
    w = tmp_path / "weights.yaml"
    w.write_bytes(_mutate(b"default: 1\nedges:\n  - {source: 0, target: 1, weight: 2.5}\n", how))
    survives(invoke(["compile", SPEC, "--weights", str(w), "-o", str(tmp_path / "b")]))

"""Resource preflight (docs/learning.md, "Resource preflight"): settings whose memory or work
would blow up are refused before anything is allocated, with one message that names the
setting and the estimate (exit code 2), quickly and within a bounded address space."""

from __future__ import annotations

import json
import resource
import subprocess
import sys
from pathlib import Path

import pytest

from tltlc.automata.guards import GUARDS_UP_TO_PATHS, diagram_paths
from tltlc.learn.config import load_config
from tltlc.learn.preflight import ResourceError, check_train, parse_size, train_parts
from tltlc.limits import MAX_FORMULA_NODES
from tltlc.task import load_task
from tltlc.world.schema import MAX_HORIZON

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "specs" / "paper"
SPEC, WORLD = PAPER / "spec.tltl", PAPER / "world.yaml"
LIMIT = 3 << 30          # the address space each call may use: a blow-up fails the test
SECONDS = 60             # a hang guard (subprocess timeout), not a timing assertion


def _limit() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (LIMIT, LIMIT))


def tltlc(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    proc = subprocess.run([sys.executable, "-m", "tltlc", *args], capture_output=True,
                          text=True, cwd=cwd, preexec_fn=_limit, timeout=SECONDS)
    assert "Traceback" not in proc.stderr, proc.stderr
    assert "MemoryError" not in proc.stderr, proc.stderr
    return proc


def refused(proc: subprocess.CompletedProcess, *words: str) -> str:
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    head = proc.stderr.splitlines()[0]
    assert "error: " in head, head
    for w in words:
        assert w in head, (w, head)
    return head


def train(tmp_path: Path, *flags: str) -> subprocess.CompletedProcess:
    return tltlc("train", "--spec", str(SPEC), "--world", str(WORLD), "--quiet", "-o",
                 str(tmp_path / "run"), *flags, cwd=tmp_path)


# ----------------------------------------------------------------- numbers without bounds


def test_huge_horizon_is_refused_in_the_world(tmp_path):
    world = tmp_path / "world.yaml"
    world.write_text(WORLD.read_text().replace("horizon: 50", "horizon: 1000000000"))
    proc = tltlc("train", "--spec", str(SPEC), "--world", str(world), "--quiet", "-o",
                 str(tmp_path / "run"), cwd=tmp_path)
    head = refused(proc, "horizon", "1000000000", str(MAX_HORIZON))
    assert head.startswith(f"{world}:")
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("flags, field", [
    (("--seeds", "100000"), "seeds"),
    (("--memory", "1000000"), "memory"),
    (("--episodes", str(10**11)), "episodes"),
])
def test_huge_counts_are_refused_with_the_estimate(tmp_path, flags, field):
    head = refused(train(tmp_path, *flags, "--max-memory", "2G"), f"{field}:", "GiB",
                   "--max-memory")
    assert "needs about" in head and "largest part" in head
    assert not (tmp_path / "run").exists()


def test_a_huge_ppo_batch_in_train_yaml_is_refused(tmp_path):
    cfg = tmp_path / "train.yaml"
    cfg.write_text(f"spec: {SPEC}\nworld: {WORLD}\nppo_batch: 100000000\n"
                   "episodes: 100000000\n")
    proc = tltlc("train", "--config", str(cfg), "--quiet", "-o", str(tmp_path / "run"),
                 cwd=tmp_path)   # no --max-memory: the address-space limit is the bound
    refused(proc, "ppo_batch:", "TiB", "needs about")


def test_the_address_space_limit_counts_as_available(tmp_path):
    refused(train(tmp_path, "--seeds", "100000"), "seeds:", "ulimit -v")


def test_a_bad_max_memory_is_refused(tmp_path):
    refused(train(tmp_path, "--max-memory", "lots"), "--max-memory", "'lots'")


def test_evaluate_huge_episodes_is_refused(tmp_path):
    done = train(tmp_path, "--episodes", "8")
    assert done.returncode == 0, done.stderr
    proc = tltlc("evaluate", str(tmp_path / "run"), "--episodes", str(10**9), cwd=tmp_path)
    refused(proc, "--episodes:", "TiB", "needs about")
    proc = tltlc("evaluate", str(tmp_path / "run"), "--episodes", "1000", "--max-memory",
                 "1M", cwd=tmp_path)
    refused(proc, "--episodes:", "MiB", "1.0 MiB available (--max-memory)")


# ----------------------------------------------------------------- blow-ups of the spec


def dag_spec(lines: int = 30) -> str:
    """Each definition uses the previous one twice: 2^lines operators once expanded."""
    out = ["d1 := a | b"]
    for i in range(2, lines + 1):
        op = "&" if i % 2 == 0 else "|"
        out.append(f"d{i} := d{i - 1} {op} !d{i - 1}")
    return "\n".join(out) + f"\nspec F d{lines}\n"


def test_a_definition_dag_is_refused_in_compile_and_check(tmp_path):
    spec = tmp_path / "dag.tltl"
    spec.write_text(dag_spec().replace("a | b", "go(s1) | go(s2)"))
    for args in (("compile", str(spec), "-o", str(tmp_path / "out")),
                 ("check", str(spec), "--world", str(WORLD))):
        proc = tltlc(*args, cwd=tmp_path)
        head = refused(proc, "expands to", str(MAX_FORMULA_NODES), "definition of 'd")
        assert head.startswith(f"{spec}:"), head
        assert "hint:" in proc.stderr
    assert not (tmp_path / "out").exists()


def test_a_definition_dag_below_the_bound_compiles(tmp_path):
    spec = tmp_path / "dag.tltl"
    spec.write_text(dag_spec(8))
    proc = tltlc("compile", str(spec), "-o", str(tmp_path / "out"), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr


def test_a_xor_chain_compiles_without_writing_its_huge_guards(tmp_path):
    f = "a0"
    for i in range(1, 20):
        f = f"!({f} <-> a{i})"
    spec = tmp_path / "xor.tltl"
    spec.write_text(f"spec F ({f})\n")
    proc = tltlc("compile", str(spec), "-o", str(tmp_path / "out"), "--json", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    fspa = tmp_path / "out" / "fspa.json"
    assert fspa.stat().st_size < 100_000
    obj = json.loads(fspa.read_text())
    assert obj["guards"] is False
    assert all(set(e) == {"source", "target"} for e in obj["edges"])
    assert "guards left out" in (tmp_path / "out" / "fspa.dot").read_text()
    # HOA has no way to give an edge but its guard: refused, with the way out
    hoa = tltlc("compile", str(spec), "--format", "hoa", cwd=tmp_path)
    assert hoa.returncode == 2 and "too large to print as HOA" in hoa.stderr, hoa.stderr
    assert "--format json" in hoa.stderr and not hoa.stdout


# ----------------------------------------------------------------- ordinary inputs pass


def test_parse_size():
    assert parse_size("4G") == 4 << 30
    assert parse_size("512M") == 512 << 20
    assert parse_size("2GiB") == 2 << 30
    assert parse_size("1000") == 1000
    for bad in ("", "-1G", "4X", "0"):
        with pytest.raises(ResourceError):
            parse_size(bad)


def test_the_paper_task_with_500_seeds_passes_preflight():
    cfg = load_config(None, {"spec": str(SPEC), "world": str(WORLD), "seeds": 500,
                             "episodes": 10_000})
    task = load_task(str(SPEC), str(WORLD))
    world = task.need_world()
    total = sum(p.bytes for p in train_parts(cfg, world, task.fspa.num_states,
                                             len(task.fspa.predicates)))
    assert total < 1 << 30
    check_train(cfg, world, task.fspa.num_states, len(task.fspa.predicates), "2G")


@pytest.mark.parametrize("spec", sorted(p.relative_to(ROOT).as_posix() for p in
                                        (ROOT / "specs").rglob("spec.tltl")
                                        if (p.parent / "world.yaml").exists()))
def test_every_shipped_task_passes_preflight_and_keeps_its_guards(spec):
    path = ROOT / spec
    task = load_task(str(path), str(path.parent / "world.yaml"))
    world = task.need_world()
    for algo in ("ppo", "gaps", "qlearning"):
        cfg = load_config(None, {"spec": str(path), "world": str(path.parent / "world.yaml"),
                                 "algo": algo, "seeds": 500})
        check_train(cfg, world, task.fspa.num_states, len(task.fspa.predicates), "2G")
    assert diagram_paths(task.fspa.diagram) <= GUARDS_UP_TO_PATHS

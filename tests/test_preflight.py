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
from tltlc.automata.product import component_states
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


def _limit(limit: int = LIMIT) -> None:
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))


def tltlc(*args: str, cwd: Path, limit: int = LIMIT) -> subprocess.CompletedProcess:
    proc = subprocess.run([sys.executable, "-m", "tltlc", *args], capture_output=True,
                          text=True, cwd=cwd, preexec_fn=lambda: _limit(limit),
                          timeout=SECONDS)
    assert "Traceback" not in proc.stderr, proc.stderr
    assert "MemoryError" not in proc.stderr, proc.stderr
    return proc


def refused(proc: subprocess.CompletedProcess, *words: str) -> str:
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    # the first line after the world's warnings (a shared request without `serve`)
    head = next(ln for ln in proc.stderr.splitlines() if not ln.startswith("warning: "))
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
    # the default recipe's tables: 5000 observations (25 vertices x 4 own-service masks x
    # 50 steps) per agent and seed
    assert total < 3 << 30
    check_train(cfg, world, task.fspa.num_states, len(task.fspa.predicates), "4G")


@pytest.mark.parametrize("spec", sorted(p.relative_to(ROOT).as_posix() for p in
                                        (ROOT / "specs").rglob("spec.tltl")
                                        if (p.parent / "world.yaml").exists()))
def test_every_shipped_task_passes_preflight_and_keeps_its_guards(spec):
    path = ROOT / spec
    task = load_task(str(path), str(path.parent / "world.yaml"))
    world = task.need_world()
    # 64 seeds, as `make suite` trains them (the default recipe's tables grow with the
    # horizon and the own-service masks: docs/learning.md, "Observations"); the scale
    # suite's 32 seeds within its target of 4 GiB (`make scale`)
    scale = spec.startswith("specs/scale/")
    for algo in ("ppo", "gaps", "qlearning"):
        cfg = load_config(None, {"spec": str(path), "world": str(path.parent / "world.yaml"),
                                 "algo": algo, "seeds": 32 if scale else 64})
        # specs/warehouse (8x8, three robots): 30720 observations per agent and the
        # time-to-go table over 8^6 position tuples
        limit = ("8G" if spec == "specs/warehouse/spec.tltl" else "4G" if scale else "2G")
        check_train(cfg, world, task.fspa.num_states, len(task.fspa.predicates), limit,
                    bound_states=component_states(task.fspa))
    for fspa in getattr(task.fspa, "components", [task.fspa]):   # (a decomposed one: each)
        assert diagram_paths(fspa.diagram) <= GUARDS_UP_TO_PATHS


# ----------------------------------------------------------------- plan, check, compile


SUITE = ROOT / "specs" / "suite"


@pytest.mark.parametrize("args", [   # (check skips its world checks instead:
    ("plan", str(SPEC), "--world", str(WORLD)),   # tests/test_preflight_world.py)
    ("compile", str(SPEC), "-o", "out"),
])
def test_a_tiny_max_memory_refuses_plan_check_and_compile(tmp_path, args):
    proc = tltlc(*args, "--max-memory", "1M", cwd=tmp_path)
    head = refused(proc, "--max-states:", "needs about", "1.0 MiB available (--max-memory)",
                   "largest part")
    lines = [ln for ln in proc.stderr.strip().splitlines() if not ln.startswith("warning: ")]
    assert len(lines) == 2 and lines[1].startswith("hint: lower --max-states"), proc.stderr
    assert "--max-memory" in lines[1], head
    assert not (tmp_path / "out").exists()
    ok = tltlc(*args, "--max-memory", "2G", cwd=tmp_path)
    assert ok.returncode == 0, ok.stderr


@pytest.mark.slow   # about 9 s: the warehouse search grows to 1.5 GiB
def test_a_huge_max_states_alone_is_not_refused_the_search_stops_as_it_grows(tmp_path):
    """The estimate is of what is allocated, not of what a bound allows: a huge --max-states
    passes where the task is small, and a search that does grow is stopped before the level
    that would exceed the address-space limit (its mapped size plus the level)."""
    proc = tltlc("compile", str(SPEC), "-o", "out", "--max-states", str(10**9), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    big = ROOT / "specs" / "warehouse"
    proc = tltlc("plan", str(big / "spec.tltl"), "--world", str(big / "world.yaml"),
                 "--max-states", str(10**8), cwd=tmp_path, limit=3 << 29)
    head = refused(proc, "--max-states:", "the world search", "GiB of address space",
                   "1.5 GiB available (the address-space limit, ulimit -v)",
                   "the transitions of level")
    assert "raise ulimit -v" in proc.stderr, proc.stderr
    assert "going on" not in proc.stderr, head


def test_the_search_is_checked_as_it_grows(monkeypatch):
    """The checks at each level stop the search before it allocates the level that would
    exceed the limit: here 10 MiB over what the process holds now. (The allocator's free
    memory, which the estimate takes from the parts, is set to none: a long test process
    can hold more of it than the search needs.)"""
    from tltlc import resources
    from tltlc.product.plan import plan
    from tltlc.resources import memory_budget, process_memory

    monkeypatch.setattr(resources, "allocator_free", lambda: 0)

    task = load_task(str(SUITE / "three-shared" / "spec.tltl"),
                     str(SUITE / "three-shared" / "world.yaml"))
    now = process_memory()
    assert now is not None            # Linux: /proc/self/status
    with memory_budget(now[0] + (10 << 20)), pytest.raises(ResourceError) as err:
        plan(task.need_world(), task.fspa)
    assert err.value.message.startswith("--max-states: the world search needs about")
    assert " of level " in err.value.message or "world level" in err.value.message
    assert "(--max-memory)" in err.value.message
    assert plan(task.need_world(), task.fspa).realizable    # no budget: no check


def test_the_construction_is_checked_as_it_grows(monkeypatch):
    """Every 64 states the construction checks what it holds and its next 64 states at the
    mean cost so far: with nodes made to cost 1 MiB, the first check stops it."""
    from tltlc import resources
    from tltlc.automata import progression
    from tltlc.compile import compile_text
    from tltlc.resources import memory_budget, process_memory

    monkeypatch.setattr(resources, "allocator_free", lambda: 0)   # (as above)
    text = "spec " + " & ".join(f"F p{i}" for i in range(8)) + "\n"
    now = process_memory()
    assert now is not None
    with memory_budget(now[0] + (100 << 20), automaton=True):
        compile_text(text, "many.tltl", None)    # 257 states: well within
        monkeypatch.setattr(progression, "NODE_BYTES", 1 << 20)
        with pytest.raises(ResourceError) as err:
            compile_text(text, "many.tltl", None)
    head = err.value.message
    assert head.startswith("--max-states: the automaton construction needs about"), head
    assert "its decision diagrams after " in head and "(--max-memory)" in head
    assert err.value.hint.startswith("lower --max-states")


# the estimate within [0.5, 2] of the peak (benchmarks/preflight.py's measurement)
BENCH = ROOT / "benchmarks" / "preflight.py"


def _bench():
    import importlib.util

    spec = importlib.util.spec_from_file_location("preflight_bench", BENCH)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
@pytest.mark.parametrize("task", ["three-shared", "four-robots"])
def test_the_plan_estimate_is_within_2x_of_the_measured_peak(tmp_path, task):
    bench = _bench()
    m = bench.measure(["plan", str(SUITE / task / "spec.tltl"), "--world",
                       str(SUITE / task / "world.yaml")], tmp_path, SECONDS)
    assert m["code"] == 0, m["stderr"]
    assert len(m["estimates"]) > 3, m           # up front and as the search grows
    assert m["peak"] > 100 << 20                 # the search's arrays show in the peak
    assert bench.LOW <= max(m["estimates"]) / m["peak"] <= bench.HIGH, m

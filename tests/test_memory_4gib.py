"""No run ends in a kernel OOM kill (issue 24, item 3): a 6-robot task whose joint product
no search can hold (3 pairs on a 12x12 grid with 16 blocked cells, about 4.4 * 10^12
position tuples) runs every command that searches the world under a 4 GiB address-space
limit (``RLIMIT_AS``, as ``ulimit -v`` sets it). Each ends with exit code 0 or 2, never by a
signal, without a traceback, and a refusal is one message (its error line and its hint);
docs/performance.md, "Memory: every world search behind the preflight"."""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
from pathlib import Path

import pytest

LIMIT = 4 << 30   # the address space of each command
SECONDS = 240     # a hang guard per command (subprocess timeout), not a timing assertion
ROWS = COLS = 12
BLOCKED = [14, 15, 26, 27, 40, 52, 64, 76, 89, 90, 101, 113, 116, 117, 128, 129]


def six_robots(folder: Path) -> tuple[str, str]:
    """Pair i (robots a_i, b_i) works in rows 4i..4i+3: a_i fetches part i, then both serve
    bench i together; bench 1 is not served before bench 0. Every robot may go anywhere."""
    requests, agents = [], []
    for i in range(3):
        row = 4 * i
        requests.append(f"  part{i}: {{at: [{row * COLS + 1}]}}")
        requests.append(f"  bench{i}: {{at: [{(row + 2) * COLS + 10}], serve: all}}")
        agents.append(f"  a{i}: {{start: {row * COLS}, services: [part{i}, bench{i}]}}")
        agents.append(f"  b{i}: {{start: {(row + 3) * COLS + COLS - 1}, "
                      f"services: [bench{i}]}}")
    world = folder / "world.yaml"
    world.write_text("\n".join([
        "format: tltlc.world", "version: 1", "name: six-robots", "graph:",
        f"  grid: {{rows: {ROWS}, cols: {COLS}}}", f"  blocked: {BLOCKED}", "requests:",
        *requests, "agents:", *agents, "horizon: 60", "actions: neighbors",
        "constants: {go: 0.5, do: 1.0}"]) + "\n")
    spec = folder / "spec.tltl"
    spec.write_text("".join(f"pair{i} := go(part{i}) T (do(part{i}) & (go(bench{i}) T "
                            f"do(bench{i})))\n" for i in range(3))
                    + "spec pair0 & pair1 & pair2 & (!do(bench1) U do(bench0))\n")
    return str(spec), str(world)


def _limit() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (LIMIT, LIMIT))


def tltlc(folder: Path, *args: str) -> subprocess.CompletedProcess:
    # one BLAS thread: OpenBLAS reserves address space per core at import, which a 4 GiB
    # limit on a many-core machine would spend before tltlc runs
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    proc = subprocess.run([sys.executable, "-m", "tltlc", *args], capture_output=True,
                          text=True, cwd=folder, preexec_fn=_limit, timeout=SECONDS, env=env)
    shown = f"tltlc {' '.join(args)}: exit {proc.returncode}\n{proc.stderr[-3000:]}"
    assert proc.returncode in (0, 2), shown      # negative: killed by a signal
    for bad in ("Traceback", "MemoryError", "crash report", "internal error"):
        assert bad not in proc.stderr + proc.stdout, shown
    if proc.returncode == 2:                     # one message: its line and its hint
        lines = [ln for ln in proc.stderr.splitlines() if not ln.startswith(
            ("warning: ", "note: "))]
        assert lines and lines[0].startswith("error: "), shown
        assert len(lines) <= 2 and all(ln.startswith("hint: ") for ln in lines[1:]), shown
    return proc


@pytest.fixture(scope="module")
def task(tmp_path_factory) -> tuple[Path, str, str]:
    folder = tmp_path_factory.mktemp("six-robots")
    return (folder, *six_robots(folder))


def test_compile_world_writes_the_automaton_and_skips_energy_world_json(task):
    folder, spec, world = task
    proc = tltlc(folder, "compile", spec, "--world", world, "-o", "out")
    assert proc.returncode == 0, proc.stderr
    assert (folder / "out" / "fspa.json").exists()
    assert not (folder / "out" / "energy.world.json").exists()
    assert "energy.world.json" in proc.stderr    # says why it is not there


def test_check_runs_what_fits(task):
    folder, spec, world = task
    proc = tltlc(folder, "check", spec, "--world", world)
    if proc.returncode == 0:                      # the checks that fit, and which did not
        assert "world-checks-skipped" in proc.stdout, proc.stdout


def test_train_phi_is_refused_by_the_preflight(task):
    folder, spec, world = task
    proc = tltlc(folder, "train", "--spec", spec, "--world", world, "--reward",
                 "original+phi", "--episodes", "200", "--seeds", "2", "--quiet", "-o", "phi")
    assert proc.returncode == 2, proc.stderr
    assert "world energy Jw" in proc.stderr, proc.stderr
    assert not (folder / "phi").exists()          # no run folder left with a lock


def test_plan_ends_in_one_message(task):
    folder, spec, world = task
    tltlc(folder, "plan", spec, "--world", world)


def test_the_default_recipe_trains_and_evaluates(task):
    """The default recipe trains under 4 GiB: the exact time-to-go table would not fit, so
    the bound stands in (no joint search), and config.json and evaluate say so."""
    folder, spec, world = task
    proc = tltlc(folder, "train", "--spec", spec, "--world", world, "--episodes", "200",
                 "--seeds", "2", "--quiet", "-o", "default")
    assert proc.returncode == 0, proc.stderr
    assert "time-to-go: the bound" in proc.stderr, proc.stderr
    cfg = json.loads((folder / "default" / "config.json").read_text())
    assert cfg["config"]["togo"] == "bound" and cfg["config"]["ppo_lambda"] == 0.5
    proc = tltlc(folder, "evaluate", "default", "--episodes", "2")
    assert proc.returncode == 0, proc.stderr
    report = json.loads((folder / "default" / "report.json").read_text())
    assert report["time_to_go"] == "bound" and report["optimal_rate"] is None
    assert report["makespan_lower_bound"] is not None and report["optimal_reason"]

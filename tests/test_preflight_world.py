"""Every world-aware computation behind the preflight (issue 24, item 3; docs/performance.md,
"Memory: every world search behind the preflight"): the world energy's search (Jw, the
``phi`` reward, ``energy.world.json``), ``tltlc check``'s world checks and ``evaluate``'s
optimal makespan estimate their memory before they allocate, and over the limit refuse in
one line or fall back.

The estimates are decided with this process's resident size fixed at 1 MiB (and nothing
kept free by the allocator), so that a ``--max-memory`` decides by the parts alone, the
same on every machine: 64 MiB holds specs/suite/paper's world search (about 1.1 MiB up
front) and not specs/suite/four-robots' (about 197 MiB)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tests.test_preflight_limits import invoke, memory_lines
from tltlc import resources
from tltlc.analysis import check as check_module
from tltlc.analysis.check import WORLD_CHECKS, check
from tltlc.errors import ArtifactError, PlanError
from tltlc.learn.config import load_config
from tltlc.learn.evaluate import evaluate, format_reports, optimum
from tltlc.learn.preflight import check_train, train_parts
from tltlc.learn.reports import REPORT_VERSION, read_report, report_digest
from tltlc.learn.train import train
from tltlc.product.dynamics import num_actions
from tltlc.product.reach import (
    EDGE_BYTES,
    joint_counts,
    world_energy,
    world_graph_part,
    world_search_parts,
)
from tltlc.product.search import STATE_BYTES, world_graph
from tltlc.resources import ResourceError, SearchMemoryError, memory_budget
from tltlc.task import load_task

ROOT = Path(__file__).resolve().parent.parent
SUITE = ROOT / "specs" / "suite"
PAPER = (str(SUITE / "paper" / "spec.tltl"), str(SUITE / "paper" / "world.yaml"))
FOUR = (str(SUITE / "four-robots" / "spec.tltl"), str(SUITE / "four-robots" / "world.yaml"))
MiB = 1 << 20
LIMIT = "64M"
OBSERVATION = "vertex+services+clock"   # (the settings' sizes do not matter here)


@pytest.fixture
def fixed(monkeypatch):
    """This process holds 1 MiB (resident and mapped) and its allocator keeps nothing free;
    the machine has ``fixed["total"]`` bytes (64 GiB unless a test sets it), all available,
    no cgroup limit and no ``ulimit -v``."""
    state = {"total": 64 << 30}
    monkeypatch.setattr(resources, "process_memory", lambda: (MiB, MiB))
    monkeypatch.setattr(resources, "allocator_free", lambda: 0)
    monkeypatch.setattr(resources, "meminfo", lambda: {
        "MemTotal": state["total"], "SwapTotal": 0, "MemAvailable": state["total"]})
    monkeypatch.setattr(resources, "cgroup_memory", lambda: None)
    monkeypatch.setattr(resources, "address_space_limit", lambda: None)
    return state


# ------------------------------------------------------------------ the one estimate


def test_the_estimate_bounds_the_world_graph_and_togo_uses_the_same_function():
    task = load_task(*FOUR)
    world = task.need_world()
    tuples, outcomes = joint_counts(world)
    assert tuples == 9 ** 4     # four 3x3 reaches
    assert outcomes == int(np.prod([num_actions(world, i) for i in range(4)]))
    graph_part, states_part = world_search_parts(world, task.fspa.num_states, "x",
                                                 max_states=1000)
    assert graph_part.bytes == EDGE_BYTES * tuples * outcomes
    assert states_part.bytes == STATE_BYTES * min(1000, tuples * task.fspa.num_states)
    # an upper bound of what the graph holds once every reachable tuple is expanded
    g = world_graph(world, task.fspa, task.predicates)
    level = 0
    while g.level_start[level + 1] > g.level_start[level]:
        g.ensure_level(level)
        level += 1
    held = g.e_next.nbytes + g.e_letter.nbytes + g.e_bits.nbytes
    assert g.num_nodes <= tuples and held <= graph_part.bytes
    # the togo table's world graph is this same part (one function)
    cfg = load_config(None, {"spec": FOUR[0], "world": FOUR[1], "seeds": 2,
                             "observation": OBSERVATION})
    parts = train_parts(cfg, world, task.fspa.num_states, len(task.fspa.predicates))
    togo = [p for p in parts if p.what == "the world graph of the time-to-go table"]
    assert togo == [world_graph_part(world, "the time-to-go table", togo[0].change)]


# ------------------------------------------------------------------ the world energy


def test_the_world_energy_refuses_before_its_search_and_is_a_plan_error(fixed, monkeypatch):
    big, small = load_task(*FOUR), load_task(*PAPER)
    searched = []
    monkeypatch.setattr("tltlc.product.reach.world_graph",
                        lambda *a, **k: searched.append(1) or world_graph(*a, **k))
    with memory_budget(LIMIT), pytest.raises(SearchMemoryError) as err:
        world_energy(big.need_world(), big.fspa, predicates=big.predicates)
    assert searched == []                         # refused before the graph was built
    assert isinstance(err.value, PlanError) and isinstance(err.value, ResourceError)
    line = err.value.message
    assert line.startswith("world: the world search of the world energy Jw needs about ")
    assert "(--max-memory)" in line and "the world graph of the world energy Jw" in line
    assert "lower the world's agents or reaches" in (err.value.hint or "")
    with memory_budget(LIMIT):                    # the same limit holds the paper task's
        en = world_energy(small.need_world(), small.fspa, predicates=small.predicates)
    assert searched == [1] and en.J


def test_without_a_budget_the_world_energy_checks_the_machines_memory(fixed):
    """A library call (a training's set-up) opens no budget: the search is decided against
    the process's hard limits, here a machine of 64 MiB."""
    task = load_task(*FOUR)
    fixed["total"] = 64 * MiB
    with pytest.raises(SearchMemoryError, match="the machine's memory"):
        world_energy(task.need_world(), task.fspa, predicates=task.predicates)
    fixed["total"] = 64 << 30
    assert world_energy(task.need_world(), task.fspa, predicates=task.predicates).J


def test_train_with_phi_is_refused_up_front_in_one_line(fixed, tmp_path):
    done = invoke(["train", "--spec", FOUR[0], "--world", FOUR[1], "--reward",
                   "original+phi", "--seeds", "2", "--episodes", "8", "--quiet",
                   "--max-memory", LIMIT, "-o", str(tmp_path / "run")])
    assert done.exit_code == 2, done.output
    lines = memory_lines(done.stderr)
    assert len(lines) == 2, done.stderr           # the error and its hint
    assert lines[0].startswith("error: world: the training needs about "), lines
    assert "the largest part is the world graph of the world energy Jw" in lines[0]
    assert lines[1].startswith("hint: lower the world's agents or reaches, or a reward "
                               "without Jw or phi"), lines
    assert not (tmp_path / "run").exists()
    # the library: the same refusal from the settings alone
    task = load_task(*FOUR)
    cfg = load_config(None, {"spec": FOUR[0], "world": FOUR[1], "reward": "original+phi",
                             "seeds": 2, "observation": OBSERVATION})
    with pytest.raises(ResourceError, match="world energy Jw"):
        check_train(cfg, task.need_world(), task.fspa.num_states,
                    len(task.fspa.predicates), LIMIT)


def test_a_training_without_phi_goes_on_without_jw(fixed, tmp_path):
    """The set-up's world energy (the end energy of the diagnostics) does not fit a machine
    of 64 MiB: the training goes on, its end energy is J."""
    fixed["total"] = 64 * MiB
    run = tmp_path / "run"
    done = invoke(["train", "--spec", FOUR[0], "--world", FOUR[1], "--reward", "original",
                   "--seeds", "2", "--episodes", "8", "--quiet", "-o", str(run)])
    assert done.exit_code == 0, done.output
    with np.load(run / "curves.npz") as z:
        assert str(z["end_energy_name"]) == "J"
    fixed["total"] = 64 << 30                     # a machine that holds it: Jw
    done = invoke(["train", "--spec", FOUR[0], "--world", FOUR[1], "--reward", "original",
                   "--seeds", "2", "--episodes", "8", "--quiet", "-o", str(tmp_path / "b")])
    assert done.exit_code == 0, done.output
    with np.load(tmp_path / "b" / "curves.npz") as z:
        assert str(z["end_energy_name"]) == "Jw"


# ------------------------------------------------------------------ compile --world


def test_compile_world_skips_energy_world_json_with_one_warning(fixed, tmp_path):
    out = tmp_path / "out"
    done = invoke(["compile", FOUR[0], "--world", FOUR[1], "-o", str(out)])
    assert done.exit_code == 0 and (out / "energy.world.json").exists(), done.output
    done = invoke(["compile", FOUR[0], "--world", FOUR[1], "-o", str(out), "--json",
                   "--max-memory", LIMIT])
    assert done.exit_code == 0, done.output
    assert sorted(p.name for p in out.iterdir()) == ["energy.json", "fspa.dot", "fspa.json"]
    lines = [ln for ln in memory_lines(done.stderr) if "energy.world.json" in ln]
    assert len(lines) == 1, done.stderr
    line = lines[0]
    assert line.startswith(f"warning: {out / 'energy.world.json'} not written (the folder's "
                           "older one is removed): world: the world search of the world "
                           "energy Jw needs about "), line
    assert "(--max-memory)" in line and "set a higher --max-memory" in line
    summary = json.loads(done.stdout)
    assert "energy_world" not in summary["files"] and line in summary["warnings"]
    again = invoke(["compile", FOUR[0], "--world", FOUR[1], "-o", str(out), "--max-memory",
                    LIMIT])                       # nothing older to remove now
    assert "(the folder's older one is removed)" not in again.stderr
    small = invoke(["compile", PAPER[0], "--world", PAPER[1], "-o", str(tmp_path / "p"),
                    "--max-memory", LIMIT])       # the same limit holds the paper task's
    assert small.exit_code == 0 and (tmp_path / "p" / "energy.world.json").exists()


# ------------------------------------------------------------------ check


def codes(findings, severity=None):
    return [f.code for f in findings if severity is None or f.severity == severity]


def test_check_skips_the_world_checks_and_says_which(fixed):
    task = load_task(*FOUR)
    full = check(task.spec, task.need_world(), task.fspa, predicates=task.predicates)
    assert "makespan" in codes(full)
    with memory_budget(LIMIT):
        fs = check(task.spec, task.need_world(), task.fspa, predicates=task.predicates)
    skipped = [f for f in fs if f.code == "world-checks-skipped"]
    assert len(skipped) == 1 and skipped[0].severity == "warning"
    msg = skipped[0].message
    assert msg.startswith("the checks that search the joint product of world 'four-robots' "
                          "and the automaton were skipped: world: the world search of tltlc "
                          "check needs about "), msg
    assert msg.endswith("not checked: " + ", ".join(WORLD_CHECKS)), msg
    assert not set(codes(fs)) & set(WORLD_CHECKS)
    assert "world-vacuity-skipped" not in codes(fs)   # (the warning says it)
    # the checks of the automaton alone still run: what they find is what the full run finds
    alone = {f.code for f in full} - set(WORLD_CHECKS) - {"world-vacuity-skipped"}
    assert {f.code for f in fs} - {"world-checks-skipped"} == alone


def test_check_cli_exit_codes_when_the_world_checks_are_skipped(fixed):
    args = ["check", PAPER[0], "--world", PAPER[1], "--max-memory", "1M"]   # below anything
    done = invoke(args)
    assert done.exit_code == 0, done.output
    assert "[world-checks-skipped]" in done.stdout and "1.0 MiB available" in done.stdout
    assert invoke([*args, "--strict"]).exit_code == 1
    out = json.loads(invoke([*args, "--format", "json"]).stdout)
    assert "world-checks-skipped" in [f["code"] for f in out["findings"]]


def test_check_stopped_as_the_search_grew_keeps_what_it_found(monkeypatch):
    task = load_task(*PAPER)

    def refused(*a, **k):
        raise SearchMemoryError("--max-states: the world search needs about 9.0 GiB",
                                hint="lower --max-states")

    monkeypatch.setattr(check_module, "world_reach", refused)
    fs = check(task.spec, task.need_world(), task.fspa, predicates=task.predicates)
    assert "makespan" in codes(fs, "info")        # found before the refusal
    (skipped,) = [f for f in fs if f.code == "world-checks-skipped"]
    assert "were stopped as it grew: --max-states: the world search needs about 9.0 GiB " \
           "(lower --max-states)" in skipped.message
    left = skipped.message.rpartition("not checked: ")[2].split(", ")
    assert "makespan" not in left and "unreached-states" in left


# ------------------------------------------------------------------ evaluate


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("evaluate") / "run"
    cfg = load_config(None, {"spec": PAPER[0], "world": PAPER[1], "seeds": 2,
                             "episodes": 8})
    train(cfg, out, progress=False)
    return out


def test_evaluate_without_a_known_optimum_reports_null_and_why(run):
    known = evaluate(run, 2, write=False)
    assert known["optimal_makespan"] == 10 and known["optimal_reason"] is None
    assert known["optimal_rate"] is not None
    report = evaluate(run, 2, max_states=10)
    assert report["version"] == REPORT_VERSION == 3
    assert report["optimal_makespan"] is None and report["optimal_rate"] is None
    reason = report["optimal_reason"]
    assert reason is not None and reason.startswith(
        "the planner's search for the optimal makespan did not fit: the world search "
        "explored more than 10 "), reason
    assert [r["optimal"] for r in report["per_seed"]] == [None, None]
    # everything else is evaluated as before
    for key in ("greedy_success_rate", "greedy_mean_steps", "stochastic_success_rate",
                "robustness", "end_states", "best_Jw"):
        assert report[key] == known[key], key
    on_disk = read_report(run / "report.json")
    assert on_disk == report and on_disk["content_sha256"] == report_digest(report)
    table = format_reports([report, known], labels=["unknown", "known"])
    rows = {ln.split("  ")[0].strip(): ln for ln in table.splitlines()}
    assert rows["optimal rate"].split()[2] == "unknown", table
    assert table.splitlines()[-1] == f"unknown: no optimal makespan: {reason}"


def test_the_optimum_over_the_memory_limit_is_unknown(fixed):
    task = load_task(*FOUR)
    with memory_budget(LIMIT):
        best = optimum(task)
    assert best.makespan is None and not best.known
    assert best.reason is not None and "of memory, more than the 64.0 MiB available " \
        "(--max-memory)" in best.reason
    ok = optimum(task)
    assert ok.known and ok.makespan is not None and ok.reason is None


def test_an_unrealizable_task_has_a_reason_and_a_known_rate(tmp_path):
    world = tmp_path / "world.yaml"
    world.write_text(Path(PAPER[1]).read_text().replace("horizon: 50", "horizon: 3"))
    best = optimum(load_task(PAPER[0], str(world)))
    assert best.known and best.makespan is None
    assert best.reason is not None and "horizon (3)" in best.reason


def test_reports_of_version_2_still_read(run, tmp_path):
    report = evaluate(run, 2, write=False)
    old = {k: v for k, v in report.items() if k != "optimal_reason"}
    old["version"] = 2
    path = tmp_path / "report.json"
    path.write_text(json.dumps(old))
    assert read_report(path) == old               # no key missing for its version
    assert "optimal rate" in format_reports([read_report(path)])
    new = dict(report)
    del new["optimal_reason"]
    path.write_text(json.dumps(new))              # version 3 without the key: refused
    with pytest.raises(ArtifactError, match="key optimal_reason is missing"):
        read_report(path)

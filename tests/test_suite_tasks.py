"""The task suite (specs/suite, listed in specs/suite/suite.json): every task has its three
files, compiles, is clean under ``tltlc check --strict``, and its recorded optimum is what the
planner computes now.

Every plan of the suite takes about a second or less and every check at most a few seconds
(one core), so no task is skipped; the module runs in about 20 s. A task whose plan takes more
than ~5 s would be listed in ``SLOW_PLANS`` (with a comment saying how long it takes), which
skips only its optimum test.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from tltlc.analysis.check import check_files
from tltlc.product.plan import plan
from tltlc.task import load_task

ROOT = Path(__file__).resolve().parent.parent
SUITE = ROOT / "specs" / "suite"
ENTRIES = json.loads((SUITE / "suite.json").read_text(encoding="utf-8"))
BY_NAME = {e["name"]: e for e in ENTRIES}
KEYS = {"name", "spec", "world", "optimum", "agents", "horizon"}

# The kinds of task issue 11 asks the suite to hold.
REQUIRED = {"paper", "paper-moved", "sequence-hazard", "detour", "three-shared", "handover",
            "disjunction", "four-robots", "warehouse", "two-vertex-request"}

# name -> reason; skips only the optimum test (none: every plan takes about a second or less).
SLOW_PLANS: dict[str, str] = {}

names = pytest.mark.parametrize("name", [e["name"] for e in ENTRIES])


@pytest.fixture(scope="module")
def tasks():
    cache = {}

    def get(name):
        if name not in cache:
            e = BY_NAME[name]
            cache[name] = load_task(str(ROOT / e["spec"]), str(ROOT / e["world"]))
        return cache[name]

    return get


def planned_optimum(entry) -> int:
    task = load_task(str(ROOT / entry["spec"]), str(ROOT / entry["world"]))
    result = plan(task.need_world(), task.fspa)
    assert result.realizable, f"{entry['name']}: not realizable: {result.reason}"
    return result.makespan


def assert_optimum(entry) -> None:
    got = planned_optimum(entry)
    assert got == entry["optimum"], (
        f"{entry['name']}: suite.json records optimum {entry['optimum']}, the planner finds {got}")


# ------------------------------------------------------------------ the list


def test_suite_json_lists_the_suite():
    assert isinstance(ENTRIES, list) and len(ENTRIES) >= 10
    assert len(BY_NAME) == len(ENTRIES), "duplicate names in suite.json"
    assert REQUIRED <= set(BY_NAME), f"missing tasks: {sorted(REQUIRED - set(BY_NAME))}"
    folders = {p.name for p in SUITE.iterdir() if p.is_dir()}
    assert folders == set(BY_NAME), "every folder of specs/suite is listed in suite.json"
    for e in ENTRIES:
        assert set(e) == KEYS, e
        assert e["spec"] == f"specs/suite/{e['name']}/spec.tltl"
        assert e["world"] == f"specs/suite/{e['name']}/world.yaml"
        for key in ("optimum", "agents", "horizon"):
            assert isinstance(e[key], int) and not isinstance(e[key], bool) and e[key] > 0, e
        assert e["optimum"] <= e["horizon"] <= 70, e


def test_readme_table_matches_suite_json():
    rows = {}
    for line in (SUITE / "README.md").read_text(encoding="utf-8").splitlines():
        m = re.match(r"\| \[([\w-]+)\]\([\w-]+/\) \| (\d+) \| [^|]+ \| (\d+) \| (\d+) \|", line)
        if m:
            rows[m[1]] = {"agents": int(m[2]), "horizon": int(m[3]), "optimum": int(m[4])}
    assert set(rows) == set(BY_NAME)
    for name, row in rows.items():
        assert row == {k: BY_NAME[name][k] for k in row}, name


# ------------------------------------------------------------------ each task


@names
def test_task_folder_has_its_files(name):
    folder = SUITE / name
    for f in ("spec.tltl", "world.yaml", "README.md"):
        assert (folder / f).is_file(), f"{name}: missing {f}"
    assert (folder / "README.md").read_text(encoding="utf-8").strip()


@names
def test_task_compiles_and_matches_its_entry(name, tasks):
    task = tasks(name)
    world = task.need_world()
    assert len(world.agents) == BY_NAME[name]["agents"]
    assert world.horizon == BY_NAME[name]["horizon"]
    assert any(s.final for s in task.fspa.states), f"{name}: the automaton has no final state"


@names
def test_task_check_is_clean(name):
    e = BY_NAME[name]
    report = check_files(str(ROOT / e["spec"]), str(ROOT / e["world"]))
    loud = [f"{f.severity} [{f.code}] {f.message}" for f in report.findings
            if f.severity != "info"]
    assert not loud, f"{name}: " + "; ".join(loud)
    assert report.exit_code(strict=True) == 0
    # check runs the same planner: its makespan info agrees with the recorded optimum
    makespan = [f for f in report.findings if f.code == "makespan"]
    assert len(makespan) == 1 and f" {e['optimum']} steps" in makespan[0].message, makespan


@names
def test_task_optimum_is_the_planners(name):
    if name in SLOW_PLANS:
        pytest.skip(SLOW_PLANS[name])
    assert_optimum(BY_NAME[name])


def test_a_wrong_optimum_fails():
    wrong = dict(BY_NAME["paper"], optimum=BY_NAME["paper"]["optimum"] + 1)
    with pytest.raises(AssertionError, match="records optimum 11, the planner finds 10"):
        assert_optimum(wrong)


# ------------------------------------------------------------------ the kinds of task


def test_the_tasks_are_of_their_kinds(tasks):
    def world(name):
        return tasks(name).need_world()

    def shared(w):
        return [r for r in w.requests if len(r.owners) >= 2]

    paper, moved = world("paper"), world("paper-moved")
    assert (ROOT / "specs/suite/paper/spec.tltl").read_bytes() == \
        (ROOT / "specs/paper/spec.tltl").read_bytes()
    assert (ROOT / "specs/suite/paper/world.yaml").read_bytes() == \
        (ROOT / "specs/paper/world.yaml").read_bytes()
    assert (ROOT / "specs/suite/paper-moved/spec.tltl").read_bytes() == \
        (ROOT / "specs/paper/spec.tltl").read_bytes()
    assert [a.start for a in moved.agents] != [a.start for a in paper.agents]
    assert all(a.at != b.at for a, b in zip(moved.requests, paper.requests, strict=True))

    for name in ("sequence-hazard", "detour"):
        assert "G !" in (SUITE / name / "spec.tltl").read_text(encoding="utf-8")
    three = world("three-shared")
    assert len(three.agents) == 3 and len(shared(three)) == 2
    hand = world("handover")
    assert hand.graph.grid == (8, 8) and hand.horizon >= 60
    four = world("four-robots")
    assert len(four.agents) == 4 and len(shared(four)) == 2
    assert any(len(r.at) == 2 for r in world("two-vertex-request").requests)

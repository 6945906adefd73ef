"""The scale suite (specs/scale, listed in specs/scale/scale.json): 6 to 12 robots on 12x12 to
24x24 grids, joint products of at least 10^12 position tuples, each task's optimum computed
sub-team by sub-team by experiments/scale_optima.py (no search over the whole team, and no
compilation of the whole spec with its world).

What runs where: the files, sizes and split of every task, the whole of bench-pairs (its
sub-team plans take 0.2 to 0.4 s each, its three checks about 3 s) and the reduced instances
that check the combination rule against a monolithic plan run in the fast tier (about 11 s).
The other three tasks' sub-team plans take 0.3 to 4 s each and their ``tltlc check``s 78 to
85 s per task (2 shared cores): ``test_figures_match_scale_json`` and
``test_subworld_check_is_clean`` cover them and are listed in tests/slow_tests.txt.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest

from experiments import scale_optima as so
from tltlc.analysis.check import check_files
from tltlc.logic.parse import parse_spec
from tltlc.product.plan import plan
from tltlc.task import load_task
from tltlc.world.load import load_world
from tltlc.world.predicates import check_spec_against_world

ROOT = Path(__file__).resolve().parent.parent
SCALE = ROOT / "specs" / "scale"
ENTRIES = json.loads((SCALE / "scale.json").read_text(encoding="utf-8"))
BY_NAME = {e["name"]: e for e in ENTRIES}
KEYS = {"name", "spec", "world", "agents", "horizon", "grid", "blocked", "joint_tuples",
        "conjuncts", "subteams", "kind", "how"}
FAST = ["bench-pairs"]                  # the task whose plans and checks run in the fast tier
SLOW = [e["name"] for e in ENTRIES if e["name"] not in FAST]

names = pytest.mark.parametrize("name", [e["name"] for e in ENTRIES])


def value(entry: dict) -> int:
    return entry[entry["kind"]]


@pytest.fixture(scope="module")
def splits():
    cache: dict[str, so.Split] = {}

    def get(name: str) -> so.Split:
        if name not in cache:
            e = BY_NAME[name]
            cache[name] = so.split(ROOT / e["spec"], ROOT / e["world"])
        return cache[name]

    return get


# ------------------------------------------------------------------ the list


def test_scale_json_lists_the_suite():
    assert isinstance(ENTRIES, list) and len(ENTRIES) >= 4
    assert len(BY_NAME) == len(ENTRIES), "duplicate names in scale.json"
    folders = {p.name for p in SCALE.iterdir() if p.is_dir()}
    assert folders == set(BY_NAME), "every folder of specs/scale is listed in scale.json"
    for e in ENTRIES:
        assert set(e) == KEYS | {e["kind"]}, e
        assert e["kind"] in ("optimum", "lower_bound")
        assert e["spec"] == f"specs/scale/{e['name']}/spec.tltl"
        assert e["world"] == f"specs/scale/{e['name']}/world.yaml"
        for key in ("agents", "horizon", "joint_tuples", "conjuncts", e["kind"]):
            assert isinstance(e[key], int) and not isinstance(e[key], bool) and e[key] > 0, e
        # horizons are generous: about 2 to 3 times the optimum
        assert 2 * value(e) <= e["horizon"] <= 3 * value(e), e
        assert value(e) == max(s["optimum"] for s in e["subteams"])


def test_readme_table_matches_scale_json():
    rows = {}
    for line in (SCALE / "README.md").read_text(encoding="utf-8").splitlines():
        m = re.match(r"\| \[([\w-]+)\]\([\w-]+/\) \| (\d+) \| (\d+x\d+) \| (\d+) \| [^|]+ \| "
                     r"(\d+) \| ([\d, ]+) \| (\d+) \((optimum|lower bound)\) \| (\d+) \|", line)
        if m:
            rows[m[1]] = {"agents": int(m[2]), "grid": m[3], "blocked": int(m[4]),
                          "conjuncts": int(m[5]),
                          "subteams": [int(x) for x in m[6].split(",")],
                          "value": int(m[7]), "kind": m[8].replace(" ", "_"),
                          "horizon": int(m[9])}
    assert set(rows) == set(BY_NAME)
    for name, row in rows.items():
        e = BY_NAME[name]
        assert row == {"agents": e["agents"], "grid": e["grid"], "blocked": e["blocked"],
                       "conjuncts": e["conjuncts"],
                       "subteams": [s["optimum"] for s in e["subteams"]],
                       "value": value(e), "kind": e["kind"], "horizon": e["horizon"]}, name


def test_make_scale_trains_every_task_with_the_default_recipe():
    """`make scale` runs experiments/scale.py, which trains each task of scale.json with
    `tltlc train --seeds 32` and no other setting (issue 24, item 5)."""
    make = (ROOT / "Makefile").read_text(encoding="utf-8")
    assert "experiments/scale.py --out build/scale" in make
    import importlib.util

    spec = importlib.util.spec_from_file_location("scale_driver",
                                                  ROOT / "experiments" / "scale.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.SEEDS == 32
    assert mod.TARGETS == {"success": 0.90, "makespan_ratio": 1.25, "memory_gib": 4.0,
                           "minutes": 10.0}
    src = (ROOT / "experiments" / "scale.py").read_text(encoding="utf-8")
    assert '"train", "--spec", task["spec"], "--world", task["world"],' in src


# ------------------------------------------------------------------ each task


@names
def test_task_folder_has_its_files(name):
    folder = SCALE / name
    for f in ("spec.tltl", "world.yaml", "README.md"):
        assert (folder / f).is_file(), f"{name}: missing {f}"
    # the README states the team figure and each sub-team's optimum as scale.json has them
    e = BY_NAME[name]
    text = (folder / "README.md").read_text(encoding="utf-8")
    assert (f"## Optimum: {value(e)} steps (exact)" if e["kind"] == "optimum" else
            f"## Lower bound: {value(e)} steps") in text
    rows = dict(re.findall(r"^\| ([\w+]+) \| [^|]+ \| \d+ \| (\d+) \|", text, re.M))
    assert rows == {"+".join(s["agents"]): str(s["optimum"]) for s in e["subteams"]}


@names
def test_task_is_of_scale_size(name):
    e = BY_NAME[name]
    world = load_world(ROOT / e["world"])
    spec = parse_spec((ROOT / e["spec"]).read_text(encoding="utf-8"), e["spec"])
    check_spec_against_world(spec, world, spec_path=e["spec"])  # every atom binds
    assert 6 <= len(world.agents) <= 12 and len(world.agents) == e["agents"]
    assert world.graph.grid is not None
    rows, cols = world.graph.grid
    assert 12 <= rows <= 24 and 12 <= cols <= 24 and e["grid"] == f"{rows}x{cols}"
    assert e["blocked"] == world.graph.present.count(False)
    tuples = 1
    for a in world.agents:
        tuples *= len(a.reach)
    assert tuples >= 10**12 and tuples == e["joint_tuples"]
    assert world.horizon == e["horizon"]
    assert len(so.conjuncts(spec.formula)) == e["conjuncts"]


@names
def test_split_matches_scale_json(name, splits):
    sp = splits(name)
    got = [{"agents": list(s.agents), "requests": list(s.requests),
            "conjuncts": len(s.conjuncts)} for s in sp.subteams]
    assert got == [{k: s[k] for k in ("agents", "requests", "conjuncts")}
                   for s in BY_NAME[name]["subteams"]]
    agents = [a for s in sp.subteams for a in s.agents]
    assert sorted(agents) == sorted(a.name for a in sp.world.agents)  # a partition
    requests = [r for s in sp.subteams for r in s.requests]
    assert sorted(requests) == sorted(r.name for r in sp.world.requests)
    # every conjunct is some sub-team's or a cross one (a G !in(any, z) is every sub-team's)
    own = {c for s in sp.subteams for c in s.conjuncts}
    assert set(sp.conjuncts) == own | set(sp.cross)
    for c in sp.cross:
        assert so._not_before(c) is not None


def test_the_kinds_of_task_are_covered(splits):
    worlds = {n: splits(n).world for n in BY_NAME}
    texts = {n: (ROOT / e["spec"]).read_text(encoding="utf-8") for n, e in BY_NAME.items()}

    def owners(n):
        return [len(r.owners) for r in worlds[n].requests if r.serve == "all"]

    assert any(2 in owners(n) for n in BY_NAME)                           # pairs at benches
    assert any(3 in owners(n) for n in BY_NAME)                           # triples
    assert any(re.search(r"!do\(meet\d\) U do\(a\d\)", t) for t in texts.values())  # hand-overs
    assert any(splits(n).cross for n in BY_NAME)                         # orders across teams
    assert any("G !in(any, " in t for t in texts.values())               # safety, every robot
    assert any(re.search(r"G !in\(r\d+, ", t) for t in texts.values())   # safety, one robot
    assert any(len(w.agents) >= 10 for w in worlds.values())
    assert any(min(w.graph.grid) >= 20 for w in worlds.values() if w.graph.grid)


# ------------------------------------------------------------------ the optima


def assert_figures(name: str) -> None:
    e = BY_NAME[name]
    got = so.compute(e, verbose=False)
    assert so.mismatches(e, got) == []


@pytest.mark.parametrize("name", FAST)
def test_figures_match_scale_json_fast(name):
    assert_figures(name)


@pytest.mark.parametrize("name", SLOW)
def test_figures_match_scale_json(name):
    assert_figures(name)


def assert_check_clean(name: str, tmp_path: Path, splits) -> None:
    e = BY_NAME[name]
    for st, rec in zip(splits(name).subteams, e["subteams"], strict=True):
        spec, world = tmp_path / f"{st.name}.tltl", tmp_path / f"{st.name}.yaml"
        spec.write_text(st.spec_text, encoding="utf-8")
        world.write_text(st.world_text, encoding="utf-8")
        report = check_files(str(spec), str(world))
        loud = [f"{f.severity} [{f.code}] {f.message}" for f in report.findings
                if f.severity != "info"]
        assert not loud, f"{name}/{st.name}: " + "; ".join(loud)
        assert report.exit_code(strict=True) == 0
        makespan = [f for f in report.findings if f.code == "makespan"]
        assert len(makespan) == 1 and f" {rec['optimum']} steps" in makespan[0].message


@pytest.mark.parametrize("name", FAST)
def test_subworld_check_is_clean_fast(name, tmp_path, splits):
    assert_check_clean(name, tmp_path, splits)


@pytest.mark.parametrize("name", SLOW)
def test_subworld_check_is_clean(name, tmp_path, splits):
    assert_check_clean(name, tmp_path, splits)


def test_a_wrong_optimum_is_a_mismatch(tmp_path, monkeypatch, capsys):
    e = BY_NAME["bench-pairs"]
    wrong = dict(e, optimum=e["optimum"] + 1,
                 subteams=[dict(s) for s in e["subteams"]])
    wrong["subteams"][0]["optimum"] += 1
    listed = tmp_path / "scale.json"
    listed.write_text(json.dumps([wrong]), encoding="utf-8")
    monkeypatch.setattr(so, "LIST", listed)
    assert so.main(["--check", "bench-pairs"]) == 1
    err = capsys.readouterr().err
    assert f"optimum: scale.json has {e['optimum'] + 1}, computed {e['optimum']}" in err
    assert "subteams: scale.json has" in err
    assert so.main(["--check", "no-such-task"]) == 2
    assert "no task no-such-task" in capsys.readouterr().err


# ------------------------------------------------------------------ the combination rule
#
# Reduced instances of the same structures, small enough for the monolithic planner: the
# sub-team figure must be the whole team's optimum where the script says "optimum", and
# below it where it says "lower_bound".

GRID = "graph:\n  grid: {rows: 2, cols: 4}\n"   # 0 1 2 3 / 4 5 6 7

PAIRS_WORLD = GRID + """\
requests:
  pa: {at: [3]}
  ba: {at: [4], serve: all}
  pb: {at: [6]}
  bb: {at: [2], serve: all}
agents:
  a1: {start: 0, services: [pa, ba]}
  a2: {start: 7, services: [ba]}
  b1: {start: 5, services: [pb, bb]}
  b2: {start: 3, services: [bb]}
zones: {hz: [1]}
horizon: 30
"""
PAIRS_SPEC = """\
pairA := (!do(ba) U do(pa)) & (go(ba) T do(ba))
pairB := (!do(bb) U do(pb)) & (go(bb) T do(bb))
spec pairA & pairB & (!do(bb) U do(ba)) & G !in(any, hz)
"""
HANDOVER_WORLD = GRID + """\
requests:
  a1: {at: [4]}
  b1: {at: [7]}
  m1: {at: [5], serve: all}
  d1: {at: [1]}
  a2: {at: [4]}
  b2: {at: [7]}
  m2: {at: [6], serve: all}
  d2: {at: [2]}
agents:
  p1: {start: 0, services: [a1, m1, d1]}
  q1: {start: 3, services: [b1, m1]}
  p2: {start: 4, services: [a2, m2, d2]}
  q2: {start: 7, services: [b2, m2]}
horizon: 30
"""
HANDOVER = """\
h1 := (!do(m1) U do(a1)) & (!do(m1) U do(b1)) & (!do(d1) U do(m1)) & F do(d1)
h2 := (!do(m2) U do(a2)) & (!do(m2) U do(b2)) & (!do(d2) U do(m2)) & F do(d2)
"""

REDUCED = {
    # pair B (4 steps alone) serves its bench at pair A's step 11 or later: 11
    "pairs-order-hazard": (PAIRS_WORLD, PAIRS_SPEC, "optimum", 11, 11),
    # hand-over 2 (6 steps alone) drops at hand-over 1's step 7 or later: 7
    "handover-drop-order": (HANDOVER_WORLD, HANDOVER + "spec h1 & h2 & (!do(d2) U do(d1))\n",
                            "optimum", 7, 7),
    # hand-over 2 may meet only from step 7 on, then it still has to drop: 9 > max(7, 6)
    "handover-meet-order": (HANDOVER_WORLD, HANDOVER + "spec h1 & h2 & (!do(m2) U do(d1))\n",
                            "lower_bound", 7, 9),
}


@pytest.mark.parametrize("case", sorted(REDUCED))
def test_combination_rule_against_the_monolithic_plan(case, tmp_path):
    world_body, spec_text, kind, bound, monolithic = REDUCED[case]
    world = tmp_path / "world.yaml"
    world.write_text(f"format: tltlc.world\nversion: 1\nname: {case}\n" + world_body,
                     encoding="utf-8")
    spec = tmp_path / "spec.tltl"
    spec.write_text(spec_text, encoding="utf-8")
    got = so.compute({"name": case, "spec": str(spec), "world": str(world)}, verbose=False)
    assert (got["kind"], got[got["kind"]]) == (kind, bound)
    task = load_task(spec, world)
    whole = plan(task.need_world(), task.fspa)
    assert whole.realizable and whole.makespan == monolithic
    if kind == "optimum":
        assert whole.makespan == bound
    else:
        assert whole.makespan > bound


def test_split_refuses_what_it_cannot_split(tmp_path):
    world = tmp_path / "world.yaml"
    world.write_text("format: tltlc.world\nversion: 1\n" + PAIRS_WORLD, encoding="utf-8")
    spec = tmp_path / "spec.tltl"
    spec.write_text("spec F do(pa) & F do(pb) & F in(any, hz)\n", encoding="utf-8")
    with pytest.raises(so.SplitError, match=r"reads in\(any, \.\.\.\)"):
        so.split(spec, world)
    spec.write_text("spec F do(pa) & F do(ba)\n", encoding="utf-8")
    with pytest.raises(so.SplitError, match="no conjunct of the spec is about the agents "
                                            "b1, b2"):
        so.split(spec, world)


def test_joint_tuples_is_the_product_of_the_reaches():
    world = load_world(ROOT / BY_NAME["bench-triples"]["world"])
    assert so.joint_tuples(world) == math.prod(len(a.reach) for a in world.agents)
    assert len({len(a.reach) for a in world.agents}) == 1 < len(world.agents)
    assert len(world.agents[0].reach) < world.graph.present.count(True)  # bands, not all

"""``tltlc render``: FSPA drawings (Graphviz), worlds and trajectories, learning curves.

Pictures are checked by structure, not by pixels: SVG parses as XML and holds the expected
elements (Graphviz's ``<g class="node">`` with ``<title>``, matplotlib's ``gid``s), PNG has
its magic bytes and a plausible IHDR size, PDF starts with ``%PDF``. Failures exit 2 with an
``error:`` line and no traceback. CliRunner (click >= 8.2) keeps stdout and stderr apart.
"""

from __future__ import annotations

import json
import os
import shutil
import struct
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from tltlc.cli import app

ROOT = Path(__file__).resolve().parent.parent
SPEC = ROOT / "specs" / "paper" / "spec.tltl"
WORLD = ROOT / "specs" / "paper" / "world.yaml"
WAREHOUSE = ROOT / "specs" / "warehouse" / "world.yaml"
SVG = "{http://www.w3.org/2000/svg}"
HAS_DOT = shutil.which("dot") is not None
needs_dot = pytest.mark.skipif(not HAS_DOT, reason="Graphviz `dot` is not installed")


def invoke(args: list[str]):
    result = CliRunner().invoke(app, [str(a) for a in args])
    assert result.exception is None or isinstance(result.exception, SystemExit), (
        f"uncaught {type(result.exception).__name__}: {result.exception}")
    assert "Traceback" not in result.output
    return result


def ok(args: list[str]):
    result = invoke(args)
    assert result.exit_code == 0, result.output
    return result


def fails(args: list[str], *needles: str) -> str:
    """The command exits 2 with one ``error:`` headline that holds every needle."""
    result = invoke(args)
    assert result.exit_code == 2, result.output
    head = result.stderr.splitlines()[0]
    assert "error:" in head, result.stderr
    for needle in needles:
        assert needle in head, head
    return head


def png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


def svg_ids(path: Path) -> set[str]:
    root = ET.parse(path).getroot()
    assert root.tag == SVG + "svg"
    return {el.get("id") for el in root.iter() if el.get("id")}


def gid_fill(path: Path, gid: str) -> str:
    root = ET.parse(path).getroot()
    group = next(el for el in root.iter() if el.get("id") == gid)
    style = " ".join(el.get("style", "") for el in group.iter())
    return style


# --------------------------------------------------------------------------- fixtures


@pytest.fixture(scope="module")
def paper(tmp_path_factory) -> Path:
    """The paper example compiled with its world: fspa.json, energy.json, energy.world.json."""
    out = tmp_path_factory.mktemp("paper")
    ok(["compile", SPEC, "--world", WORLD, "-o", out])
    assert (out / "energy.world.json").exists()
    return out


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    """A tiny evaluated run: 4 seeds x 48 episodes (the default recipe, batches of 8)."""
    out = tmp_path_factory.mktemp("runs") / "run"
    ok(["train", "--spec", SPEC, "--world", WORLD, "--episodes", "48", "--seeds", "4",
        "--out", out, "--quiet"])
    ok(["evaluate", out, "--episodes", "2"])
    assert (out / "report.json").exists()
    return out


# ------------------------------------------------------------------------------ fspa


@needs_dot
def test_fspa_svg_states_trap_finals_energy_guards(paper: Path, tmp_path: Path) -> None:
    out = tmp_path / "fspa.svg"
    res = ok(["render", "fspa", paper / "fspa.json", "-o", out])
    assert res.stdout.strip() == f"wrote {out}"
    root = ET.parse(out).getroot()
    nodes = {n.find(SVG + "title").text: n for n in root.iter(SVG + "g")
             if n.get("class") == "node"}
    states = json.loads((paper / "fspa.json").read_text())["states"]
    assert sorted(k for k in nodes if k != "__init") == sorted(f"q{s['id']}" for s in states)
    trap = next(s["id"] for s in states if s["trap"])
    final = next(s["id"] for s in states if s["final"])
    assert any(e.get("stroke") == "red" for e in nodes[f"q{trap}"].iter(SVG + "ellipse"))
    assert len(list(nodes[f"q{final}"].iter(SVG + "ellipse"))) == 2      # double circle
    assert len(list(nodes["q1"].iter(SVG + "ellipse"))) == 1
    text = "".join(t.text or "" for t in root.iter(SVG + "text"))
    assert "J=3" in text and "Jw=4" in text and "J=∞" in text and "trap" in text
    assert "go(s1) ∧ do(s1) ∧ go(s2)" in text and "∨ " in text and "¬do(s3)" in text
    edges = [g for g in root.iter(SVG + "g") if g.get("class") == "edge"]
    assert len(edges) == 48 + 1                                            # + initial arrow
    titles = {g.find(SVG + "title").text: g for g in edges}
    assert "__init&#45;&gt;q0" in titles or "__init->q0" in titles
    loop = titles.get("q0&#45;&gt;q0") or titles["q0->q0"]
    assert any(p.get("stroke-dasharray") for p in loop.iter(SVG + "path"))


@needs_dot
def test_fspa_png_pdf_and_default_output(paper: Path, tmp_path: Path) -> None:
    ok(["render", "fspa", paper / "fspa.json", "-o", tmp_path / "f.png"])
    w, h = png_size(tmp_path / "f.png")
    assert 800 < w < 20_000 and 300 < h < 20_000
    ok(["render", "fspa", paper / "fspa.json", "-o", tmp_path / "f.pdf"])
    assert (tmp_path / "f.pdf").read_bytes()[:5] == b"%PDF-"
    d = tmp_path / "copy"
    shutil.copytree(paper, d)
    res = ok(["render", "fspa", d])           # a folder holding fspa.json
    assert res.stdout.strip() == f"wrote {d / 'fspa.svg'}"
    svg_ids(d / "fspa.svg")


@needs_dot
def test_fspa_without_energy_and_with_a_stale_one(paper: Path, tmp_path: Path) -> None:
    d = tmp_path / "bare"
    d.mkdir()
    shutil.copy(paper / "fspa.json", d / "fspa.json")
    ok(["render", "fspa", d / "fspa.json"])
    text = (d / "fspa.svg").read_text()
    assert "J=" not in text and ">trap<" in text
    (d / "energy.json").write_text(
        (paper / "energy.json").read_text().replace('"fspa_sha256": "', '"fspa_sha256": "0'))
    res = ok(["render", "fspa", d / "fspa.json", "-o", d / "b.svg"])
    assert "belongs to another fspa.json" in res.stderr
    assert "J=" not in (d / "b.svg").read_text()


def test_fspa_without_dot_writes_the_source_and_one_hint(paper: Path, tmp_path: Path,
                                                          monkeypatch) -> None:
    import tltlc.render.fspa as rf

    real = shutil.which
    monkeypatch.setattr(rf.shutil, "which", lambda name, *a, **k:
                        None if name == "dot" else real(name, *a, **k))
    out = tmp_path / "pic" / "auto.svg"
    res = ok(["render", "fspa", paper / "fspa.json", "-o", out])
    lines = res.output.strip().splitlines()
    assert len(lines) == 1, res.output
    assert "apt-get install graphviz" in lines[0] and "brew install graphviz" in lines[0]
    assert str(out.with_suffix(".dot")) in lines[0]
    assert not out.exists()
    src = out.with_suffix(".dot").read_text()
    assert src.startswith("digraph fspa {") and "doublecircle" in src and "color=red" in src
    if HAS_DOT:                                   # the source is valid Graphviz input
        done = subprocess.run(["dot", "-Tsvg"], input=src.encode(), capture_output=True,
                              check=False)
        assert done.returncode == 0


def test_fspa_dot_output_is_the_source(paper: Path, tmp_path: Path) -> None:
    ok(["render", "fspa", paper / "fspa.json", "-o", tmp_path / "x.dot"])
    assert "go(s1) ∧ ¬do(s1)" in (tmp_path / "x.dot").read_text()


def test_fspa_bad_inputs_exit_2(paper: Path, tmp_path: Path) -> None:
    fails(["render", "fspa", tmp_path / "nope" / "fspa.json"], "no such file")
    fails(["render", "fspa", paper / "energy.json"], "not a tltlc.fspa artifact")
    (tmp_path / "junk.json").write_text("{not json")
    fails(["render", "fspa", tmp_path / "junk.json"], "not a readable JSON artifact")
    (tmp_path / "partial.json").write_text(json.dumps({"format": "tltlc.fspa", "version": 1,
                                                       "states": []}))
    fails(["render", "fspa", tmp_path / "partial.json"], "malformed tltlc.fspa artifact")
    fails(["render", "fspa", paper / "fspa.json", "-o", tmp_path / "x.gif"],
          "cannot write .gif pictures")


# ----------------------------------------------------------------------------- world


def test_world_png_and_svg_are_deterministic(tmp_path: Path) -> None:
    ok(["render", "world", WORLD, "-o", tmp_path / "w.png"])
    w, h = png_size(tmp_path / "w.png")
    assert 400 < w < 5000 and 300 < h < 5000
    ok(["render", "world", WORLD, "-o", tmp_path / "a.svg"])
    ok(["render", "world", WORLD, "-o", tmp_path / "b.svg"])
    assert (tmp_path / "a.svg").read_bytes() == (tmp_path / "b.svg").read_bytes()
    ids = svg_ids(tmp_path / "a.svg")
    assert {f"cell-{v}" for v in range(25)} <= ids
    assert {"request-21", "request-5", "request-12", "agent-r1", "agent-r2"} <= ids
    assert "#f28b82" in gid_fill(tmp_path / "a.svg", "cell-12")   # s3 is shared: red
    assert "#ffe066" in gid_fill(tmp_path / "a.svg", "cell-21")   # s1 independent: yellow
    assert "Date" not in (tmp_path / "a.svg").read_text()
    ok(["render", "world", WORLD, "-o", tmp_path / "w.pdf"])
    assert (tmp_path / "w.pdf").read_bytes()[:5] == b"%PDF-"


def test_world_walls_blocked_and_general_graphs(tmp_path: Path) -> None:
    ok(["render", "world", WAREHOUSE, "-o", tmp_path / "wh.svg"])
    ids = svg_ids(tmp_path / "wh.svg")
    assert {"wall-48-56", "wall-54-62", "agent-r3", "request-59"} <= ids
    assert "#3b3b3b" in gid_fill(tmp_path / "wh.svg", "cell-18")    # blocked: dark
    graph = tmp_path / "ring.yaml"
    graph.write_text("""format: tltlc.world
version: 1
graph:
  vertices: [dock, a, b, c, hub]
  edges: [[dock, a], [a, b], [b, c], [c, dock], [hub, a], [hub, c]]
requests: {fetch: {at: [c]}, lift: {at: [hub]}}
agents:
  alpha: {start: dock, services: [fetch, lift]}
  r2: {start: b, services: [lift]}
horizon: 10
""")
    ok(["render", "world", graph, "-o", tmp_path / "g.svg"])
    ok(["render", "world", graph, "-o", tmp_path / "g2.svg"])
    assert (tmp_path / "g.svg").read_bytes() == (tmp_path / "g2.svg").read_bytes()
    ids = svg_ids(tmp_path / "g.svg")
    assert {"vertex-dock", "vertex-hub", "request-c", "request-hub", "agent-alpha"} <= ids


def test_world_bad_inputs_exit_2(tmp_path: Path, run: Path) -> None:
    fails(["render", "world", tmp_path / "none.yaml"], "cannot read the world file")
    bad = tmp_path / "bad.yaml"
    bad.write_text("format: tltlc.world\nversion: 1\ngraph: {grid: {rows: 2}}\n")
    fails(["render", "world", bad])
    fails(["render", "world", WORLD, "-o", tmp_path / "w.jpg"], "cannot write .jpg")
    fails(["render", "world", WORLD, "--seed", "1"], "--seed needs --run")
    fails(["render", "world", WAREHOUSE, "--run", run], "not the world the run")
    fails(["render", "world", WORLD, "--run", run, "--seed", "99"], "no seed 99")
    fails(["render", "world", WORLD, "--run", tmp_path], "config.json: no such file")


def test_world_with_a_run_draws_the_greedy_rollout(run: Path, tmp_path: Path) -> None:
    from tltlc.learn.trajectory import greedy_trajectory

    report = json.loads((run / "report.json").read_text())
    for row in report["per_seed"]:
        tr = greedy_trajectory(run, row["seed"])
        assert tr.steps == row["greedy_steps"] and tr.success == row["greedy_success"]
        assert tr.positions.shape == (tr.steps + 1, 2)
        assert tuple(tr.positions[0]) == (4, 18)                    # the starts
        assert np.abs(np.diff(tr.positions, axis=0)).max(initial=0) in (0, 1, 5)
    res = ok(["render", "world", WORLD, "--run", run, "--seed", "1", "-o", tmp_path / "t.svg"])
    assert "seed 1:" in res.stdout
    ids = svg_ids(tmp_path / "t.svg")
    assert {"agent-r1", "agent-r2", "cell-0"} <= ids
    moves = {i for i in ids if i.startswith("move-")}
    tr = greedy_trajectory(run, 1)
    assert len(moves) == int((np.diff(tr.positions, axis=0) != 0).sum())
    assert len({i for i in ids if i.startswith("service-")}) == len(tr.services)
    res = ok(["render", "world", WORLD, "--run", run])                # default output
    png_size(run / "trajectory-seed0.png")
    assert "trajectory-seed0.png" in res.stdout


def test_trajectory_stars_and_paths_on_a_planned_route(tmp_path: Path) -> None:
    """Draw the planner's optimal route as a trajectory: every move an arrow, every
    service a star (the picture a converged run gives, without training one)."""
    from tltlc.artifacts import read_source
    from tltlc.automata.fspa import compile_formula
    from tltlc.learn.trajectory import Trajectory
    from tltlc.logic.parse import parse_spec
    from tltlc.product.plan import plan
    from tltlc.render import save_figure
    from tltlc.render.world import draw_world
    from tltlc.world.load import load_world

    world = load_world(WORLD)
    p = plan(world, compile_formula(parse_spec(*read_source(str(SPEC))).formula))
    P = p.positions()
    services = tuple(sorted((t - 1, i, world.request_index(s.service))
                            for i, a in enumerate(p.agents) for t, s in enumerate(a.steps)
                            if s.service))
    tr = Trajectory("plan", 0, "planner", "-", P, services, p.makespan, True, False, p.makespan)
    save_figure(draw_world(world, tr), tmp_path / "plan.svg")
    ids = svg_ids(tmp_path / "plan.svg")
    assert len({i for i in ids if i.startswith("move-")}) == int((np.diff(P, axis=0) != 0).sum())
    assert {f"service-r1-{p.makespan - 1}", f"service-r2-{p.makespan - 1}"} <= ids


# ---------------------------------------------------------------------------- curves


def test_moving_average_matches_a_loop() -> None:
    from tltlc.render.curves import default_window, moving_average

    x = np.random.default_rng(0).integers(-1, 2, size=(37, 3)).astype(float)
    got = moving_average(x, 5)
    want = np.array([x[max(0, e - 4):e + 1].mean(axis=0) for e in range(37)])
    assert np.allclose(got, want)
    assert default_window(10_000) == 100 and default_window(50) == 2 and default_window(3) == 1


def test_curves_png_svg_and_seed_selection(run: Path, tmp_path: Path) -> None:
    from tltlc.render.curves import run_curve

    res = ok(["render", "curves", run, "-o", tmp_path / "c.png"])
    assert res.stdout.strip() == f"wrote {tmp_path / 'c.png'}"
    w, h = png_size(tmp_path / "c.png")
    assert 500 < w < 3000 and 300 < h < 2000
    c = run_curve(run)
    report = json.loads((run / "report.json").read_text())
    optimal = [r["seed"] for r in report["per_seed"] if r["optimal"]]
    assert c.why == ("optimal" if optimal else "none-converged")
    assert c.mean.shape == (48,) and np.all(np.abs(c.mean) <= 1)
    # a report that marks seeds 0 and 2 optimal: only those are averaged
    other = tmp_path / "other"
    shutil.copytree(run, other)
    for r in report["per_seed"]:
        r["optimal"] = r["seed"] in (0, 2)
    report["optimal_rate"]["count"] = 2
    (other / "report.json").write_text(json.dumps(report))
    c2 = run_curve(other, window=1)
    assert c2.why == "optimal" and c2.used == (0, 2)
    outcome = np.load(other / "curves.npz")["outcome"][:, [0, 2]].astype(float)
    assert np.allclose(c2.mean, outcome.mean(axis=1)) and np.allclose(c2.std, outcome.std(axis=1))
    assert run_curve(other, all_seeds=True).used == (0, 1, 2, 3)
    ok(["render", "curves", run, other, "-o", tmp_path / "two.svg", "--window", "5"])
    ids = svg_ids(tmp_path / "two.svg")
    assert {"curve-0", "curve-1", "band-0", "band-1"} <= ids
    ok(["render", "curves", run, other, "-o", tmp_path / "two2.svg", "--window", "5"])
    assert (tmp_path / "two.svg").read_bytes() == (tmp_path / "two2.svg").read_bytes()


def test_curves_without_a_report_say_so_in_one_line(run: Path, tmp_path: Path) -> None:
    bare = tmp_path / "bare"
    shutil.copytree(run, bare)
    (bare / "report.json").unlink()
    res = ok(["render", "curves", bare, "--all-seeds"])
    assert res.stderr == ""                       # --all-seeds needs no report
    res = ok(["render", "curves", bare])
    assert res.stderr.count("\n") == 1 and "no report.json" in res.stderr
    assert (bare / "curves.png").exists()


def test_curves_bad_inputs_exit_2(run: Path, tmp_path: Path) -> None:
    fails(["render", "curves", tmp_path], "config.json: no such file")
    broken = tmp_path / "broken"
    shutil.copytree(run, broken)
    (broken / "curves.npz").unlink()
    fails(["render", "curves", broken], "curves.npz: no such file")
    (broken / "curves.npz").write_bytes(b"not a zip")
    fails(["render", "curves", broken], "not a readable npz file")
    fails(["render", "curves", run, "-o", tmp_path / "c.txt"], "cannot write .txt")


# ------------------------------------------------------------------------------ misc


def test_importing_tltlc_does_not_import_matplotlib() -> None:
    code = ("import sys, tltlc, tltlc.cli, tltlc.render, tltlc.render.fspa, "
            "tltlc.render.world, tltlc.render.curves; "
            "assert 'matplotlib' not in sys.modules, 'matplotlib imported'")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": str(ROOT)}, check=False)
    assert done.returncode == 0, done.stderr

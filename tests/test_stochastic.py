"""Stochastic worlds (docs/world.md, "Dynamics"): the world format, slips and failures in
the env, the optimum of :mod:`tltlc.product.stochastic` against a hand-worked example and a
naive expectimax, and the PRISM export checked by Storm (a test-only oracle: stormpy; CI
sets ``TLTLC_REQUIRE_STORM=1`` so that these tests never skip there)."""

from __future__ import annotations

import functools
import itertools
import json
import os
import random
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from tltlc.automata.fspa import compile_formula
from tltlc.cli import app
from tltlc.errors import WorldError
from tltlc.logic.parse import parse_spec
from tltlc.product.dynamics import Dynamics
from tltlc.product.plan import plan
from tltlc.product.prism import export_prism
from tltlc.product.stochastic import optimum
from tltlc.task import load_task
from tltlc.world.load import load_world_text
from tltlc.world.predicates import bind_atoms

ROOT = Path(__file__).resolve().parents[1]
SUITE = json.loads((ROOT / "specs/suite/suite.json").read_text())
NOISE = "\ndynamics: {slip: 0.1, fail: 0.05}\n"


class _Result:
    def __init__(self, r):
        self.exit_code, self.stdout, self.stderr = r.exit_code, r.stdout, r.stderr


def run_cli(*args: str) -> _Result:
    r = CliRunner().invoke(app, list(args))
    assert r.exception is None or isinstance(r.exception, SystemExit), repr(r.exception)
    return _Result(r)


def _stormpy():
    try:
        import stormpy
    except ImportError:
        if os.environ.get("TLTLC_REQUIRE_STORM") == "1":
            pytest.fail("stormpy is missing (TLTLC_REQUIRE_STORM=1 forbids skipping)",
                        pytrace=False)
        pytest.skip("stormpy is not installed (pip install -e '.[dev]')")
    return stormpy


def storm_pmax(tmp_path: Path, model: str, props: str, symbolic: bool = False) -> float:
    """Storm's Pmax=? [F<=k "accept"] at the initial state of the exported model."""
    stormpy = _stormpy()
    path = tmp_path / "game.prism"
    path.write_text(model)
    prog = stormpy.parse_prism_program(str(path))
    prop = stormpy.parse_properties(props.strip().splitlines()[-1], prog)
    if symbolic:   # Storm's BDD engine: builds the large products in seconds
        m = stormpy.build_symbolic_model(prog, prop)
        res = stormpy.model_checking(m, prop[0], only_initial_states=True)
        res.filter(stormpy.create_filter_initial_states(m))   # else: the max over all states
        lo, hi = float(res.get_min()), float(res.get_max())
        assert lo == hi   # one initial state
        return hi
    m = stormpy.build_model(prog, prop)
    res = stormpy.model_checking(m, prop[0])
    (s0,) = m.initial_states
    return float(res.get_value(s0))


def world(text: str, path: str = "w.yaml"):
    return load_world_text(text, path)


LINE = """
format: tltlc.world
version: 1
graph: {grid: {rows: 1, cols: 3}}
requests: {s1: {at: [2]}}
agents: {r1: {start: 0, services: [s1]}}
horizon: %d
"""


def task_of(world_text: str, spec: str, path: str = "w.yaml"):
    w = world(world_text, path)
    fspa = compile_formula(parse_spec(spec).formula)
    return w, fspa, bind_atoms(fspa.predicate_nodes, w, fspa.predicates)


# ------------------------------------------------------------------------ the format


def test_dynamics_defaults_and_overrides():
    w = world(LINE % 5)
    assert not w.stochastic and w.agents[0].slip == 0.0 and w.agents[0].fail == 0.0
    assert Dynamics.of(w).chance is None
    w = world(LINE % 5 + "dynamics: {slip: 0.1, fail: 0.05}\n")
    assert w.stochastic and (w.agents[0].slip, w.agents[0].fail) == (0.1, 0.05)
    text = (LINE % 5).replace("services: [s1]}", "services: [s1], slip: 0.25}")
    w = world(text + "dynamics: {fail: 0.2}\n")
    assert (w.agents[0].slip, w.agents[0].fail) == (0.25, 0.2)
    w = world((LINE % 5).replace("services: [s1]}", "services: [s1], fail: 0.3}"))
    assert (w.agents[0].slip, w.agents[0].fail) == (0.0, 0.3) and w.stochastic
    dyn = Dynamics.of(w)
    # moves 0..3 slip 0, stay 0, serve 0.3
    assert dyn.chance is not None and dyn.chance[0].tolist() == [0, 0, 0, 0, 0, 0.3]


@pytest.mark.parametrize("extra, where, message", [
    ("dynamics: {slip: 1}\n", "dynamics.slip", "expected a probability in [0, 1), got 1"),
    ("dynamics: {slip: -0.1}\n", "dynamics.slip", "got -0.1"),
    ("dynamics: {fail: yes}\n", "dynamics.fail", "expected a probability"),
    ("dynamics: {slips: 0.1}\n", "dynamics", "slips"),
    ("dynamics: 0.1\n", "dynamics", "expected"),
])
def test_dynamics_errors(extra, where, message):
    text = LINE % 5 + extra
    with pytest.raises(WorldError) as exc:
        world(text, "bad.yaml")
    full = str(exc.value)
    assert full.startswith(f"bad.yaml:{(LINE % 5).count(chr(10)) + 1}: error: "), full
    assert where in full and message in full, full


def test_agent_probability_error_is_one_line(tmp_path):
    p = tmp_path / "w.yaml"
    p.write_text((LINE % 5).replace("services: [s1]}", "services: [s1], slip: 1.5}"))
    spec = tmp_path / "s.tltl"
    spec.write_text("spec F do(s1)\n")
    r = run_cli("plan", str(spec), "--world", str(p))
    assert r.exit_code == 2
    assert f"{p}:6: error: agents.r1.slip: expected a probability in [0, 1), got 1.5" in \
        r.stderr, r.stderr
    assert "Traceback" not in r.stderr


# --------------------------------------------------------------------------- the env


def test_perturb_fails_actions_below_their_chance():
    w = world((LINE % 5) + "dynamics: {slip: 0.5, fail: 0.25}\n")
    dyn = Dynamics.of(w)
    act = np.array([[1], [1], [5], [5], [4]])           # E, E, serve, serve, stay
    u = np.array([[0.4], [0.6], [0.2], [0.3], [0.0]])
    assert dyn.perturb(act, u).ravel().tolist() == [4, 1, 4, 5, 4]
    det = Dynamics.of(world(LINE % 5))
    assert det.perturb(act, u) is act


def test_env_slips_at_their_rate_from_the_given_noise():
    from tltlc.game.env import VecEnv

    w, fspa, _ = task_of((LINE % 5).replace("cols: 3", "cols: 9").replace("at: [2]", "at: [8]")
                         + "dynamics: {slip: 0.3}\n", "spec F do(s1)")
    from tltlc.automata.energy import energy

    env = VecEnv.of(w, fspa, energy(fspa), "original")
    B = 4000
    rng = np.random.default_rng(7)
    noise = rng.random((w.horizon, B))
    env.noise = noise
    env.reset(B)
    env.step(np.full((B, 1), 1))                         # east
    moved = env.pos[:, 0] == 1
    assert moved.tolist() == (noise[0] >= 0.3).tolist()
    assert abs(moved.mean() - 0.7) < 0.03
    env.step(np.full((B, 1), 1))                         # the rows' own step 1
    expect = (noise[0] >= 0.3).astype(int) + (noise[1] >= 0.3)
    assert env.pos[:, 0].tolist() == expect.tolist()
    # one-shot: the next reset draws from rng, the same for the same seeds
    env.reset(8)
    a = [env.step(np.full((8, 1), 1))[0].copy() for _ in range(3)]
    env.reset(8)
    b = [env.step(np.full((8, 1), 1))[0].copy() for _ in range(3)]
    assert all((x == y).all() for x, y in zip(a, b, strict=True))


# ---------------------------------------------------------------------- the optimum


def _line_probability(H: int, slip: float, fail: float) -> tuple[float, float]:
    """Two moves then one serve, each retried until it succeeds: P(done within H) and
    E[T | done within H], by the distribution of the completion time."""
    dist = {0: 1.0}   # progress -> probability, before step t
    done_at = {}
    ok = [1 - slip, 1 - slip, 1 - fail]
    for t in range(1, H + 1):
        new: dict[int, float] = {}
        for k, p in dist.items():
            new[k + 1] = new.get(k + 1, 0.0) + p * ok[k]
            new[k] = new.get(k, 0.0) + p * (1 - ok[k])
        done_at[t] = new.pop(3, 0.0)
        dist = new
    P = sum(done_at.values())
    return P, sum(t * p for t, p in done_at.items()) / P


@pytest.mark.parametrize("H, slip, fail", [(3, 0.2, 0.1), (5, 0.2, 0.1), (9, 0.5, 0.3),
                                           (4, 0.0, 0.4), (2, 0.1, 0.1)])
def test_optimum_of_a_line_by_hand(H, slip, fail):
    text = (LINE % H) + f"dynamics: {{slip: {slip}, fail: {fail}}}\n"
    w, fspa, pred = task_of(text, "spec F do(s1)")
    o = optimum(w, fspa, predicates=pred)
    if H < 3:
        assert o.probability == 0.0 and o.makespan is None
        return
    P, T = _line_probability(H, slip, fail)
    assert o.probability == pytest.approx(P, abs=1e-12)
    assert o.makespan == pytest.approx(T, abs=1e-9)


def naive_optimum(w, fspa, pred, H: int) -> float:
    """Expectimax over every joint action (all of A_1 x ... x A_n, not the distinct
    choices) and every failure pattern, stepping the automaton by its guards' valuation."""
    dyn = Dynamics.of(w)
    n = len(w.agents)
    names = list(fspa.predicates)
    acts = list(itertools.product(*[range(int(dyn.num_actions[i])) for i in range(n)]))

    def letter(pos, bits):
        fin = dyn.finished_bool(np.array([bits]))
        truth = pred.truth(np.array([pos]), fin.reshape(1, -1))[0]
        return dict(zip(names, map(bool, truth), strict=True))

    @functools.cache
    def value(t, pos, q):
        if fspa.states[q].final:
            return 1.0
        if fspa.states[q].trap or t == H:
            return 0.0
        best = 0.0
        for a in acts:
            total = 0.0
            for mask in itertools.product((False, True), repeat=n):
                p = 1.0
                real = []
                for i in range(n):
                    c = float(dyn.chance[i, a[i]]) if dyn.chance is not None else 0.0
                    p *= c if mask[i] else 1 - c
                    real.append(dyn.base if mask[i] else a[i])
                if p == 0.0:
                    continue
                npos, bits = dyn.step(np.array([pos]), np.array([real]))
                np_t = tuple(int(v) for v in npos[0])
                total += p * value(t + 1, np_t, fspa.step(q, letter(np_t, int(bits[0]))))
            best = max(best, total)
        return best

    start = tuple(a.start for a in w.agents)
    q0 = fspa.step(fspa.initial, letter(start, 0))
    return value(0, start, q0)


def random_world(rng: random.Random) -> tuple[str, str]:
    """A small random stochastic world and a spec over its requests."""
    rows, cols = rng.choice([(1, 3), (2, 2), (2, 3), (3, 3), (1, 4), (2, 4)])
    V = rows * cols
    n = rng.choice([1, 2, 2, 3]) if V <= 6 else rng.choice([1, 2])
    R = rng.choice([1, 2, 3])
    agents = [f"r{i}" for i in range(n)]
    owners: dict[str, list[str]] = {a: [] for a in agents}
    reqs = []
    for k in range(R):
        who = rng.sample(agents, rng.choice([1, 1, 2]) if n > 1 else 1)
        serve = rng.choice(["all", "any"])
        reqs.append(f"  s{k}: {{at: [{rng.randrange(V)}], serve: {serve}}}")
        for a in who:
            owners[a].append(f"s{k}")
    lines = ["format: tltlc.world", "version: 1", f"graph: {{grid: {{rows: {rows}, cols: "
             f"{cols}}}}}", "requests:", *reqs, "agents:"]
    for a in agents:
        slip = rng.choice([0.0, 0.1, 0.3, round(rng.random() * 0.6, 3)])
        fail = rng.choice([0.0, 0.05, 0.2, round(rng.random() * 0.6, 3)])
        lines.append(f"  {a}: {{start: {rng.randrange(V)}, services: [{', '.join(owners[a])}],"
                     f" slip: {slip}, fail: {fail}}}")
    lines.append(f"horizon: {rng.randint(2, 9)}")
    s = [f"s{k}" for k in range(R)]
    a, b = s[0], s[-1]
    spec = rng.choice([
        f"spec F do({a})",
        f"spec F do({a}) & F do({b})",
        f"spec (!do({b}) U do({a})) & F do({b})",
        f"spec go({a}) T do({a})",
        f"spec F (do({b}) & dist(r0, {a}) <= 1)",
        f"spec G !at(r0, {rng.randrange(V)}) & F do({a})",
        f"spec F do({a}) & G !(do({b}) & !go({a}))",
    ])
    return "\n".join(lines) + "\n", spec


@functools.lru_cache(maxsize=4)
def _random_tasks(count: int, seed: int, max_joint: int | None = None):
    """``count`` random tasks; ``max_joint``: only those with at most that many joint
    actions times horizon (the naive expectimax enumerates them all)."""
    rng = random.Random(seed)
    out = []
    while len(out) < count:
        text, spec = random_world(rng)
        try:
            w, fspa, pred = task_of(text, spec)
        except WorldError:       # e.g. a shared request whose owners cannot all get there
            continue
        joint = int(np.prod(Dynamics.of(w).num_actions)) * w.horizon
        if max_joint is not None and joint > max_joint:
            continue
        out.append((text, spec, w, fspa, pred))
    return out


@pytest.mark.parametrize("k", range(12))
def test_optimum_matches_naive_expectimax(k):
    text, spec, w, fspa, pred = _random_tasks(12, 2026, 300)[k]
    got = optimum(w, fspa, predicates=pred).probability
    assert got == pytest.approx(naive_optimum(w, fspa, pred, w.horizon), abs=1e-12), (text, spec)


SMALL = [t for t in SUITE if t["name"] in ("paper", "detour", "disjunction", "handover",
                                           "two-vertex-request")]


@pytest.mark.parametrize("task", SMALL, ids=[t["name"] for t in SMALL])
def test_deterministic_optimum_is_the_plan(task):
    t = load_task(ROOT / task["spec"], ROOT / task["world"])
    o = optimum(t.world, t.fspa, predicates=t.predicates)
    best = plan(t.world, t.fspa, predicates=t.predicates)
    assert best.realizable and o.probability == 1.0
    assert o.makespan == best.makespan == task["optimum"]


# ------------------------------------------------------------ Storm, the oracle


@pytest.mark.parametrize("k", range(50))
def test_storm_agrees_on_random_worlds(k, tmp_path):
    text, spec, w, fspa, pred = _random_tasks(50, 25)[k]
    ours = optimum(w, fspa, predicates=pred).probability
    model, props = export_prism(w, fspa, predicates=pred)
    assert abs(storm_pmax(tmp_path, model, props) - ours) <= 1e-9, (text, spec)


def _noisy_suite_task(task, tmp_path: Path):
    wp = tmp_path / "world.yaml"
    wp.write_text((ROOT / task["world"]).read_text() + NOISE)
    return load_task(ROOT / task["spec"], wp)


# Storm's engine per suite task, for the test's time alone (both are Storm): its BDD
# engine builds four-robots and three-shared in seconds (checked in 38 s and 60 s, against
# 155 s and 97 s explicit, on the 2-core machine); warehouse's BDDs are slow (124 s at
# horizon 14), its explicit model 98 s. The three large tasks are checked at their horizon
# only (their value iteration alone takes 30-40 s).
SYMBOLIC = {"four-robots", "three-shared"}
LARGE = {"four-robots", "three-shared", "warehouse"}


@pytest.mark.parametrize("task", SUITE, ids=[t["name"] for t in SUITE])
def test_storm_agrees_on_the_suite(task, tmp_path):
    """Every suite task with slip 0.1 and fail 0.05, at its horizon and (but the large
    ones) at a horizon two steps past the deterministic optimum, where success is far from
    certain."""
    t = _noisy_suite_task(task, tmp_path)
    horizons = [t.world.horizon] if task["name"] in LARGE else \
        [task["optimum"] + 2, t.world.horizon]
    for H in horizons:
        ours = optimum(t.world, t.fspa, predicates=t.predicates, horizon=H)
        model, props = export_prism(t.world, t.fspa, predicates=t.predicates, horizon=H)
        theirs = storm_pmax(tmp_path, model, props, symbolic=task["name"] in SYMBOLIC)
        assert abs(theirs - ours.probability) <= 1e-9, (task["name"], H, theirs, ours)
        if H == task["optimum"] + 2:
            assert 0.0 < ours.probability < 0.99   # a horizon where slips matter


# ------------------------------------------------------------------- the commands


def test_plan_and_prism_commands(tmp_path):
    wp = tmp_path / "w.yaml"
    wp.write_text((LINE % 4) + "dynamics: {slip: 0.2, fail: 0.1}\n")
    sp = tmp_path / "s.tltl"
    sp.write_text("spec F do(s1)\n")
    r = run_cli("plan", str(sp), "--world", str(wp), "--json")
    assert r.exit_code == 0, r.stderr
    got = json.loads(r.stdout)
    P, T = _line_probability(4, 0.2, 0.1)
    assert got["stochastic"] is True
    assert got["probability"] == pytest.approx(P, abs=1e-12)
    assert got["makespan"] == pytest.approx(T, abs=1e-9)
    r = run_cli("plan", str(sp), "--world", str(wp))
    assert r.exit_code == 0 and f"optimal success probability: {P:.12g}" in r.stdout
    wp.write_text((LINE % 2) + "dynamics: {slip: 0.2}\n")   # too short: probability 0
    r = run_cli("plan", str(sp), "--world", str(wp))
    assert r.exit_code == 1 and "optimal success probability: 0" in r.stdout
    wp.write_text((LINE % 4) + "dynamics: {slip: 0.2, fail: 0.1}\n")
    out = tmp_path / "prism"
    r = run_cli("prism", str(sp), "--world", str(wp), "-o", str(out))
    assert r.exit_code == 0, r.stderr
    model = (out / "game.prism").read_text()
    props = (out / "game.props").read_text()
    assert model.startswith("// tltlc") and "\nmdp\n" in model
    assert 'Pmax=? [ F<=9 "accept" ]' in props
    r2 = run_cli("prism", str(sp), "--world", str(wp), "-o", str(tmp_path / "again"))
    assert r2.exit_code == 0
    assert (tmp_path / "again" / "game.prism").read_bytes() == (out / "game.prism").read_bytes()
    assert abs(storm_pmax(tmp_path, model, props) - P) <= 1e-9


def test_training_in_a_stochastic_world_is_the_same_for_any_worker_count(tmp_path):
    wp = tmp_path / "w.yaml"
    wp.write_text((ROOT / "specs/paper/world.yaml").read_text().replace("horizon: 50",
                                                                        "horizon: 20") + NOISE)
    spec = str(ROOT / "specs/paper/spec.tltl")
    outs = []
    for workers in ("1", "2"):
        out = tmp_path / f"run{workers}"
        r = run_cli("train", "--spec", spec, "--world", str(wp), "--out", str(out),
                    "--seeds", "4", "--episodes", "64", "--workers", workers)
        assert r.exit_code == 0, r.stderr
        outs.append(out)
    for name in ("policy.npz", "curves.npz"):
        assert (outs[0] / name).read_bytes() == (outs[1] / name).read_bytes()


# ------------------------------------------------------------------- evaluation


def test_evaluate_reports_the_deployed_policy_against_the_optimum(tmp_path):
    from tltlc.learn.evaluate import evaluate
    from tltlc.learn.reports import format_reports, wilson
    from tltlc.render.curves import render_curves

    wp = tmp_path / "w.yaml"
    wp.write_text((ROOT / "specs/paper/world.yaml").read_text().replace("horizon: 50",
                                                                        "horizon: 16") + NOISE)
    spec = str(ROOT / "specs/paper/spec.tltl")
    out = tmp_path / "run"
    r = run_cli("train", "--spec", spec, "--world", str(wp), "--out", str(out),
                "--seeds", "3", "--episodes", "96")
    assert r.exit_code == 0, r.stderr
    rep = evaluate(out, episodes=40)
    sw = rep["stochastic_world"]
    t = load_task(spec, wp)
    best = optimum(t.world, t.fspa, predicates=t.predicates)
    assert sw["optimal_probability"] == best.probability
    assert sw["optimal_expected_makespan"] == best.makespan
    assert sw["slip"] == [0.1, 0.1] and sw["fail"] == [0.05, 0.05]
    assert sw["rollouts_per_seed"] == 40 and len(sw["per_seed"]) == 3
    g = sw["greedy_success"]
    assert g["count"] == round(sum(sw["per_seed"]) * 40)
    assert g["wilson95"] == list(wilson(g["count"], 120))
    assert sw["ratio"] == pytest.approx(g["value"] / best.probability)
    # no distributed policy beats the centralized optimum (beyond chance)
    assert g["wilson95"][0] <= best.probability
    if g["count"]:
        hist = sw["makespan"]["histogram"]
        assert sum(c for _, c in hist) == g["count"]
        assert all(1 <= s <= 16 for s, _ in hist)
    assert "optimal probability" in format_reports([rep])
    again = evaluate(out, episodes=40, write=False)
    assert again["stochastic_world"] == sw            # the evaluation stream: the same
    target, _ = render_curves([out], tmp_path / "c.svg")
    assert 'id="optimum-0"' in target.read_text()


def test_a_deterministic_report_has_no_stochastic_part(tmp_path):
    from tltlc.learn.evaluate import evaluate
    from tltlc.learn.reports import format_reports

    out = tmp_path / "run"
    wp = tmp_path / "w.yaml"
    wp.write_text((ROOT / "specs/paper/world.yaml").read_text().replace("horizon: 50",
                                                                        "horizon: 16"))
    r = run_cli("train", "--spec", str(ROOT / "specs/paper/spec.tltl"), "--world", str(wp),
                "--out", str(out), "--seeds", "2", "--episodes", "32")
    assert r.exit_code == 0, r.stderr
    rep = evaluate(out, episodes=5)
    assert "stochastic_world" not in rep
    assert "optimal probability" not in format_reports([rep])


# ------------------------------------------------------------- the plan as a policy


def test_the_plan_replay_is_a_run_that_evaluates_to_the_optimum(tmp_path):
    from tltlc.learn.evaluate import evaluate

    out = tmp_path / "plan"
    spec, wp = ROOT / "specs/paper/spec.tltl", ROOT / "specs/paper/world.yaml"
    r = run_cli("plan", str(spec), "--world", str(wp), "--out", str(out))
    assert r.exit_code == 0, r.stderr
    assert (out / "config.json").exists() and (out / "policy.npz").exists()
    rep = evaluate(out, episodes=4)
    assert rep["algo"] == "replay"
    assert rep["greedy_success_rate"]["value"] == 1.0
    assert rep["optimal_rate"]["value"] == 1.0
    assert rep["greedy_mean_steps"] == rep["optimal_makespan"] == 10
    assert rep["stochastic_success_rate"] == 1.0   # the replay is deterministic
    r = run_cli("render", "world", str(wp), "--run", str(out), "-o", str(tmp_path / "w.svg"))
    assert r.exit_code == 0 and "success in 10 steps" in r.stdout + r.stderr, r.stdout
    r = run_cli("plan", str(spec), "--world", str(wp), "--out", str(out))
    assert r.exit_code == 2 and "already holds a run" in r.stderr


def test_the_open_loop_replay_in_a_stochastic_world(tmp_path):
    """Two moves then a serve, replayed by the clock: it succeeds only if none of the three
    actions fails, (1 - slip)^2 (1 - fail), however long the horizon; the optimum retries."""
    from tltlc.learn.evaluate import evaluate

    slip, fail, H = 0.2, 0.1, 8
    wp = tmp_path / "w.yaml"
    wp.write_text((LINE % H) + f"dynamics: {{slip: {slip}, fail: {fail}}}\n")
    sp = tmp_path / "s.tltl"
    sp.write_text("spec F do(s1)\n")
    out = tmp_path / "plan"
    r = run_cli("plan", str(sp), "--world", str(wp), "--out", str(out))
    assert r.exit_code == 0, r.stderr
    rep = evaluate(out, episodes=2000)
    sw = rep["stochastic_world"]
    p = (1 - slip) ** 2 * (1 - fail)
    got = sw["greedy_success"]["value"]
    assert abs(got - p) < 4 * (p * (1 - p) / 2000) ** 0.5, (got, p)
    assert sw["optimal_probability"] == pytest.approx(_line_probability(H, slip, fail)[0])
    assert sw["ratio"] < 0.7
    assert sw["makespan"]["histogram"] == [[3, sw["greedy_success"]["count"]]]


def test_train_refuses_the_replay_before_writing_anything(tmp_path):
    out = tmp_path / "run"
    r = run_cli("train", "--algo", "replay", "--spec", str(ROOT / "specs/paper/spec.tltl"),
                "--world", str(ROOT / "specs/paper/world.yaml"), "--out", str(out))
    assert r.exit_code == 2 and "the plan replay is not trained" in r.stderr
    assert not out.exists()


@pytest.mark.parametrize("algo", ["gaps", "qlearning", "ppo"])
def test_a_resumed_run_in_a_stochastic_world_is_bit_identical(tmp_path, algo):
    """The slips come from each seed's own stream, whose state the checkpoint keeps."""
    from tltlc.learn import TrainConfig
    from tltlc.learn.train import TrainingInterrupted, train

    wp = tmp_path / "w.yaml"
    wp.write_text((ROOT / "specs/paper/world.yaml").read_text().replace("horizon: 50",
                                                                        "horizon: 20") + NOISE)
    kw = {"ppo_batch": 4} if algo == "ppo" else {}
    cfg = TrainConfig.of(spec=str(ROOT / "specs/paper/spec.tltl"), world=str(wp), algo=algo,
                         seeds=3, episodes=32, checkpoint_every=8, **kw)
    train(cfg, tmp_path / "full", progress=False)

    def stop(e: int) -> None:
        if e >= 16:
            raise KeyboardInterrupt

    with pytest.raises(TrainingInterrupted):
        train(cfg, tmp_path / "cut", progress=False, on_episode=stop)
    train(cfg, tmp_path / "cut", resume=True, progress=False)
    for name in ("policy.npz", "curves.npz"):
        a = np.load(tmp_path / "full" / name, allow_pickle=False)
        b = np.load(tmp_path / "cut" / name, allow_pickle=False)
        assert sorted(a.files) == sorted(b.files)
        for k in a.files:
            assert a[k].tobytes() == b[k].tobytes(), (name, k)
    # and the slips did happen: the same run without them differs
    det = tmp_path / "det.yaml"
    det.write_text(wp.read_text().replace(NOISE, "\n"))
    train(cfg.replace(world=str(det)), tmp_path / "det", progress=False)
    a = np.load(tmp_path / "full" / "policy.npz", allow_pickle=False)
    b = np.load(tmp_path / "det" / "policy.npz", allow_pickle=False)
    assert any(a[k].tobytes() != b[k].tobytes() for k in a.files if a[k].dtype.kind == "f")

"""Diagnostics a user can read (docs/learning.md, "Diagnostics"): where evaluation and
training episodes end (FSPA state histograms with J and Jw), the lowest J reached, the
learners' per-episode numbers in curves.npz, metrics.csv, the stall warning of
``tltlc train``, ``render curves --diagnostics``; every one against a hand-checkable case
or a naive recomputation."""

from __future__ import annotations

import csv
import io
import json
import math
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from tests.test_learn import interrupted_at
from tests.test_run_ties import as_old_run
from tltlc.cli import app
from tltlc.game.env import Episode
from tltlc.learn import TrainConfig
from tltlc.learn.config import resolve
from tltlc.learn.curves import ENTROPY_EVERY, Curves
from tltlc.learn.diagnostics import (
    METRICS_EVERY,
    StallWatch,
    end_states,
    format_end_state,
    share_text,
    state_info,
)
from tltlc.learn.evaluate import evaluate
from tltlc.learn.reports import format_reports
from tltlc.learn.runs import load_game, run_metadata, write_run_files
from tltlc.learn.train import train
from tltlc.product.plan import plan
from tltlc.product.reach import world_energy
from tltlc.world.load import load_world

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "specs" / "paper"
HAZARD = ROOT / "specs" / "suite" / "sequence-hazard"


def paper(**kw) -> TrainConfig:
    """The paper example with the paper's learner (GAPS, M = 10, original+rho+J)."""
    base = dict(spec=str(PAPER / "spec.tltl"), world=str(PAPER / "world.yaml"),
                checkpoint_every=0, algo="gaps", reward="original+rho+J", memory=10,
                observation="vertex")
    if kw.get("algo") == "ppo":     # the default recipe
        del base["reward"], base["memory"], base["observation"]
    base.update(kw)
    return TrainConfig.of(**base)


def npz(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def energy_table(J: dict, Q: int) -> np.ndarray:
    """J as numbers, None as 1 + the largest finite value (the rewards' convention)."""
    finite = [v for v in J.values() if v is not None]
    none = 1.0 + max(finite)
    return np.array([none if J[q] is None else float(J[q]) for q in range(Q)])


def invoke(args: list) -> object:
    result = CliRunner().invoke(app, [str(a) for a in args])
    assert result.exception is None or isinstance(result.exception, SystemExit), result.output
    assert "Traceback" not in result.output
    return result


# --------------------------------------------------------------------- evaluate


def plan_policy(cfg: TrainConfig, stops: list[int]) -> dict[str, np.ndarray]:
    """Policy graphs that follow the planner's optimal plan for the first ``stops[s]``
    steps (seed ``s``), then stay for ever: node t counts the steps (the last node keeps
    itself), node t takes the plan's action t (``stops[s] = 0``: always stay)."""
    world = load_world(cfg.inputs.world)
    game = load_game(cfg)
    p = plan(world, game.fspa)
    n, M, V = len(world.agents), cfg.graph.memory, world.graph.num_vertices
    A = int(game.num_actions.max())
    D = world.graph.max_degree                    # the stay action
    ta = np.zeros((cfg.run.seeds, n, M, V, A))
    tn = np.zeros((cfg.run.seeds, n, M, V, M))
    assert p.makespan is not None and p.makespan < M
    for i, ag in enumerate(p.agents):
        for t in range(M):
            a = D
            if t < p.makespan:
                here, nxt = ag.steps[t], ag.steps[t + 1]
                if nxt.service is not None:
                    a = D + 1 + world.agents[i].services.index(world.request_index(nxt.service))
                elif nxt.vertex != here.vertex:
                    a = world.graph.neighbors[here.vertex].index(nxt.vertex)
            for s, stop in enumerate(stops):
                ta[s, i, t, :, a if t < stop else D] = 20.0
            tn[:, i, t, :, min(t + 1, M - 1)] = 20.0
    return {"theta_action": ta, "theta_node": tn}


def naive_replay(game, policy: dict[str, np.ndarray], s: int) -> list[int]:
    """Seed ``s``'s greedy rollout through the single-episode API: the FSPA state after
    x_0 and after every step."""
    ep = Episode(game.world, game.fspa, game.energy, "original")
    ta, tn = policy["theta_action"][s], policy["theta_node"][s]
    node = [0] * len(game.world.agents)

    def act(i: int, o: int, t: int) -> int:
        if t > 0:
            node[i] = int(tn[i, node[i], o].argmax())
        return int(ta[i, node[i], o].argmax())

    return [q for _, _, q in ep.run(act)]


def test_end_states_and_best_J_of_hand_built_policies(tmp_path: Path):
    """Two seeds follow the optimal plan (the final state 11, J = 0 on the way), one never
    moves (it ends where it starts, state 0 with J = 3 and Jw = 4: docs/learning.md's
    route 0 -> 2 -> 9 -> 10 -> 11), one stops after 7 of the plan's 10 steps; checked
    against a replay of every seed through the single-episode API."""
    cfg = resolve(paper(seeds=4, episodes=1, memory=12))
    game = load_game(cfg)
    policy = plan_policy(cfg, [10, 10, 0, 7])
    run = tmp_path / "run"
    write_run_files(run, run_metadata(cfg, game), policy)
    report = evaluate(run, episodes=0)

    ends = {row["state"]: row for row in report["end_states"]}
    assert ends[11]["count"] == 2 and ends[11]["final"] and ends[11]["J"] == 0
    assert ends[0] == {"state": 0, "count": 1, "share": 0.25, "J": 3, "Jw": 4,
                       "final": False, "trap": False}
    seeds = report["per_seed"]
    assert [r["greedy_end_state"] for r in seeds[:3]] == [11, 11, 0]
    assert [r["greedy_best_J"] for r in seeds[:3]] == [0, 0, 3]
    assert report["best_J"]["start"] == 3 and report["best_J"]["min"] == 0
    assert report["best_Jw"]["start"] == 4 and report["best_Jw"]["min"] == 0
    assert report["trap_share"] == {"greedy": 0.0, "training": None}
    assert report["training_end_states"] is None        # no curves.npz
    assert report["greedy_trap_rate"] == 0.0            # the old fields are still there

    # the naive recomputation: every seed replayed step by step
    Q = game.fspa.num_states
    J = energy_table(game.energy.J, Q)
    Jw = energy_table(world_energy(game.world, game.fspa).J, Q)
    replays = [naive_replay(game, policy, s) for s in range(4)]
    hist = Counter(qs[-1] for qs in replays)
    want = sorted(hist.items(), key=lambda kv: (-kv[1], kv[0]))
    assert [(r["state"], r["count"]) for r in report["end_states"]] == want
    for row in report["end_states"]:
        assert row["share"] == hist[row["state"]] / 4
        assert row["J"] == game.energy.J[row["state"]]
    best = [min(J[q] for q in qs) for qs in replays]
    best_w = [min(Jw[q] for q in qs) for qs in replays]
    assert [r["greedy_best_J"] for r in seeds] == best
    assert report["best_J"]["mean"] == pytest.approx(np.mean(best))
    assert report["best_Jw"]["mean"] == pytest.approx(np.mean(best_w))
    assert 0 < best[3] < 3               # the stopped seed got part of the way
    text = format_reports([report])
    assert "q11 (final) 50%" in text and "q0 J=3 Jw=4 25%" in text
    assert f"{np.mean(best):.2f} (min 0, start 3)" in text


def test_training_end_states_are_the_last_tenth_of_curves(tmp_path: Path):
    run = tmp_path / "run"
    train(paper(seeds=3, episodes=40, alpha=0.3), run, progress=False)
    report = evaluate(run, episodes=0)
    game = load_game(resolve(paper()))
    last_q = npz(run / "curves.npz")["last_q"]
    tail = last_q[-4:].ravel()                     # ceil(0.1 * 40) = 4 episodes x 3 seeds
    hist = Counter(int(q) for q in tail)
    got = report["training_end_states"]
    assert got["episodes"] == [37, 40]
    assert [(r["state"], r["count"]) for r in got["states"]] == \
        sorted(hist.items(), key=lambda kv: (-kv[1], kv[0]))
    assert sum(r["share"] for r in got["states"]) == pytest.approx(1.0)
    assert report["trap_share"]["training"] == pytest.approx(
        float(np.mean([game.trap[q] for q in tail])))
    assert "training ends in" in format_reports([report])


def test_format_of_end_states_and_shares():
    row = {"state": 4, "count": 5, "share": 0.62, "J": None, "Jw": None, "final": False,
           "trap": True}
    assert format_end_state(row) == "q4 (trap) 62%"
    row = {"state": 2, "count": 3, "share": 0.3, "J": 3, "Jw": 4, "final": False,
           "trap": False}
    assert format_end_state(row) == "q2 J=3 Jw=4 30%" and format_end_state(row, False) == \
        "q2 J=3 30%"
    row = {**row, "Jw": None}
    assert format_end_state(row) == "q2 J=3 Jw=- 30%"
    assert [share_text(x) for x in (0.0, 1.0, 0.996875, 0.0025, 0.0004, 0.9999, 0.5)] == \
        ["0%", "100%", "99.7%", "0.2%", "<0.1%", ">99.9%", "50%"]


def test_end_states_histogram_order():
    info = state_info(load_game(resolve(paper())))
    rows = end_states(np.array([[3, 1], [1, 3], [0, 1]]), info)
    assert [(r["state"], r["count"]) for r in rows] == [(1, 3), (3, 2), (0, 1)]
    assert end_states(np.array([], dtype=np.int64), info) == []


# --------------------------------------------------------------------- curves.npz


def test_curve_stats_hand_checkable(tmp_path: Path):
    """With the reward ``original`` alone (GAPS: no step cost, so it pays C = 1 to every
    agent), the shaped return is the outcome itself; the first episode is played with
    uniform policies (parameters 0), so its mean entropy is the mean of log A_i over the
    actions and log M over the node choices, per seed. On sequence-hazard, where most
    random episodes end in the trap."""
    run = tmp_path / "run"
    cfg = paper(seeds=6, episodes=30, alpha=0.5, reward="original",
                spec=str(HAZARD / "spec.tltl"), world=str(HAZARD / "world.yaml"))
    train(cfg, run, progress=False)
    c = npz(run / "curves.npz")
    assert c["shaped_return"].dtype == np.float32
    np.testing.assert_array_equal(c["shaped_return"], c["outcome"].astype(np.float32))
    assert (c["outcome"] == -1).any()
    assert np.isnan(c["loss"]).all()                       # GAPS: no loss
    game = load_game(resolve(cfg))
    A, M = game.num_actions, cfg.graph.memory
    L = c["length"][0].astype(float)                       # [S]
    want = (L * np.log(A).sum() + (L - 1) * len(A) * math.log(M)) / (len(A) * (2 * L - 1))
    np.testing.assert_allclose(c["entropy"][0], want, rtol=1e-5)
    # entropy only every ENTROPY_EVERY-th round; the other rows are NaN
    measured = ~np.isnan(c["entropy"][:, 0])
    assert list(np.flatnonzero(measured)) == list(range(0, 30, ENTROPY_EVERY))


def test_ppo_and_qlearning_curve_stats(tmp_path: Path):
    train(paper(algo="ppo", seeds=3, episodes=32), tmp_path / "ppo", progress=False)
    c = npz(tmp_path / "ppo" / "curves.npz")
    loss = c["loss"]
    assert np.isfinite(loss).all()
    for b in range(0, 32, 8):                  # one update per batch of 8: one loss
        assert (loss[b:b + 8] == loss[b]).all()
    assert np.isfinite(c["entropy"][:8]).all() and np.isnan(c["entropy"][8:]).all()
    assert np.isfinite(c["shaped_return"]).all()
    train(paper(algo="qlearning", seeds=3, episodes=20), tmp_path / "q", progress=False)
    c = npz(tmp_path / "q" / "curves.npz")
    A = load_game(resolve(paper())).num_actions.max()
    assert ((c["loss"] >= 0) & np.isfinite(c["loss"])).all()           # mean squared TD
    assert ((c["entropy"] > 0) & (c["entropy"] <= math.log(A) + 1e-6)).all()


# --------------------------------------------------------------------- metrics.csv


def naive_metrics(c: dict, energy: np.ndarray, algo: str) -> list[list]:
    E = c["outcome"].shape[0]
    rows = []
    for lo in range(0, E, METRICS_EVERY):
        hi = min(E, lo + METRICS_EVERY)

        def mean(x):
            x = np.asarray(x, dtype=float).ravel()
            x = x[~np.isnan(x)]
            return None if len(x) == 0 else float(sum(x) / len(x))

        o = c["outcome"][lo:hi].ravel()
        loss = c["loss"][hi - 1] if algo == "ppo" else c["loss"][lo:hi]
        rows.append([hi, sum(o == 1) / len(o), sum(o == -1) / len(o),
                     float(np.mean([energy[q] for q in c["last_q"][lo:hi].ravel()])),
                     mean(c["shaped_return"][lo:hi]), mean(c["entropy"][lo:hi]),
                     mean(loss)])
    return rows


@pytest.mark.parametrize(("algo", "episodes"), [("gaps", 250), ("ppo", 248),
                                                ("qlearning", 250)])
def test_metrics_csv_against_a_naive_recomputation(tmp_path: Path, algo: str, episodes: int):
    run = tmp_path / "run"
    cfg = paper(algo=algo, seeds=3, episodes=episodes)
    train(cfg, run, progress=False)
    c = npz(run / "curves.npz")
    game = load_game(resolve(cfg))
    Jw = energy_table(world_energy(game.world, game.fspa).J, game.fspa.num_states)
    np.testing.assert_array_equal(c["end_energy"], Jw)
    assert str(c["end_energy_name"]) == "Jw"
    with open(run / "metrics.csv", newline="") as f:
        table = list(csv.reader(f))
    assert table[0] == ["episode", "success_rate", "trap_share", "mean_Jw_end",
                        "mean_shaped_return", "mean_entropy", "loss"]
    want = naive_metrics(c, Jw, algo)
    assert [int(r[0]) for r in table[1:]] == [w[0] for w in want] == \
        [100, 200, episodes]
    for got, exp in zip(table[1:], want, strict=True):
        for cell, x in zip(got[1:], exp[1:], strict=True):
            if x is None:
                assert cell == ""
            else:
                assert float(cell) == pytest.approx(x, rel=1e-5, abs=1e-9)
    if algo == "gaps":
        assert all(r[6] == "" for r in table[1:])              # GAPS has no loss
    else:
        assert all(r[6] != "" for r in table[1:])


def test_metrics_csv_is_the_same_after_a_resume_and_with_workers(tmp_path: Path):
    cfg = paper(seeds=4, episodes=120, checkpoint_every=50)
    train(cfg, tmp_path / "full", progress=False)
    full = (tmp_path / "full" / "metrics.csv").read_bytes()

    run = tmp_path / "resumed"
    interrupted_at(cfg, run, 70)
    partial = (run / "metrics.csv").read_text().splitlines()
    assert [r.split(",")[0] for r in partial[1:]] == ["70"]     # written with the checkpoint
    train(cfg, run, resume=True, progress=False)
    assert (run / "metrics.csv").read_bytes() == full
    train(cfg, tmp_path / "two", progress=False, workers=2)
    assert (tmp_path / "two" / "metrics.csv").read_bytes() == full


def test_an_old_run_without_the_new_keys_still_evaluates_and_renders(tmp_path: Path):
    run = tmp_path / "run"
    train(paper(seeds=3, episodes=30, alpha=0.3), run, progress=False)
    as_old_run(run)   # run format 1, before the files recorded their run
    c = npz(run / "curves.npz")
    old = {k: c[k] for k in ("format", "version", "seeds", "outcome", "length", "last_q")}
    np.savez(run / "curves.npz", **old)
    report = evaluate(run, episodes=0)
    assert report["training_end_states"]["episodes"] == [28, 30]
    from tltlc.learn.diagnostics import metrics_csv

    rows = metrics_csv(old, np.zeros(12), "J", "gaps").decode().splitlines()
    assert rows[1].split(",")[4:] == ["", "", ""]          # return, entropy, loss absent
    res = invoke(["render", "curves", run, "--diagnostics", "-o", tmp_path / "c.svg"])
    assert res.exit_code == 0, res.output
    svg = (tmp_path / "c.svg").read_text()
    assert 'id="trap-0"' in svg and 'id="energy-0"' in svg


def test_render_curves_diagnostics_plots_trap_share_and_energy(tmp_path: Path):
    from tltlc.render.curves import run_curve

    run = tmp_path / "run"
    train(paper(seeds=3, episodes=40, alpha=0.3), run, progress=False)
    c = npz(run / "curves.npz")
    rc = run_curve(run, window=1, diagnostics=True)           # no report: every seed
    assert rc.trap is not None and rc.energy is not None and rc.energy_name == "Jw"
    np.testing.assert_allclose(rc.trap, (c["outcome"] == -1).mean(axis=1))
    np.testing.assert_allclose(rc.energy, c["end_energy"][c["last_q"]].mean(axis=1))
    plain = run_curve(run, window=1)
    assert plain.trap is None and plain.energy is None
    res = invoke(["render", "curves", run, "--diagnostics", "-o", tmp_path / "c.png"])
    assert res.exit_code == 0 and (tmp_path / "c.png").exists()


# --------------------------------------------------------------------- the warning


def synthetic(E: int, S: int, trap_share, success_at: int | None = None) -> Curves:
    """Curves whose episode ``e`` ends in the trap for the first ``trap_share(e) * S``
    seeds (0 otherwise), with one success at ``success_at``."""
    c = Curves.empty(E, S, 50, 12)
    for e in range(E):
        c.outcome[e, :round(trap_share(e) * S)] = -1
    if success_at is not None:
        c.outcome[success_at, -1] = 1
    return c


def watch_run(curves: Curves, step: int = 1) -> list[tuple[int, str]]:
    E, S = curves.outcome.shape
    w = StallWatch(E, S, paper())
    out = []
    for e in range(step, E + 1, step):
        msg = w.check(curves, e)
        if msg is not None:
            out.append((e, msg))
    return out


def test_stall_watch_fires_once_after_a_tenth_when_the_trap_share_rises():
    E, S = 1000, 10
    c = synthetic(E, S, lambda e: 0.5 + 0.4 * e / E)
    got = watch_run(c)
    assert len(got) == 1
    e, msg = got[0]
    assert e >= E // 10
    # naive: the trap shares of the first and the latest 50 episodes (E / 20)
    w = 50
    p1 = float((c.outcome[:w] == -1).mean())
    p2 = float((c.outcome[e - w:e] == -1).mean())
    pooled = (p1 + p2) / 2
    z = (p2 - p1) / math.sqrt(pooled * (1 - pooled) * 2 / (w * S))
    assert p2 - p1 >= 0.05 and z >= 3
    assert msg.startswith(f"warning: no episode of any of the {S} seeds has succeeded in "
                          f"{e} of {E} episodes and the trap share is rising")
    assert f"({100 * p1:.0f}% in episodes 1-{w}, {100 * p2:.0f}% in {e - w + 1}-{e})" in msg
    assert "\n" not in msg and "tltlc evaluate" in msg and "--memory, now 10" in msg
    # a rise so steep that it is significant before a tenth: still not before a tenth
    early = watch_run(synthetic(E, S, lambda e: 0.1 if e < 50 else 0.9))
    assert [e for e, _ in early] == [E // 10]


def test_stall_watch_is_silent_otherwise():
    E, S = 1000, 10
    assert watch_run(synthetic(E, S, lambda e: 0.8)) == []                       # flat
    assert watch_run(synthetic(E, S, lambda e: 0.9 - 0.4 * e / E)) == []         # falling
    assert watch_run(synthetic(E, S, lambda e: 0.5 + 0.4 * e / E, success_at=20)) == []
    assert watch_run(synthetic(E, S, lambda e: 0.5 + 0.4 * e / E), step=50)[0][0] >= 100


def test_train_warns_on_stderr_when_no_success_and_the_trap_share_rises(tmp_path: Path):
    """The paper's ``original+rho`` with GAPS on sequence-hazard: r_rho punishes every
    step, so ending early in the trap pays; no episode succeeds."""
    res = invoke(["train", "--spec", HAZARD / "spec.tltl", "--world", HAZARD / "world.yaml",
                  "--algo", "gaps", "--reward", "original+rho", "--alpha", "0.2",
                  "--memory", "4", "--episodes", "300", "--seeds", "8", "--quiet",
                  "--observation", "vertex", "--out", tmp_path / "run"])
    assert res.exit_code == 0, res.output
    lines = [ln for ln in res.stderr.splitlines() if ln.startswith("warning:")]
    assert len(lines) == 1, res.stderr
    assert "no episode of any of the 8 seeds has succeeded" in lines[0]
    assert "trap share is rising" in lines[0]
    assert "--reward original+togo" in lines[0] and "--algo ppo" in lines[0]
    assert "--observation vertex+services+clock, now vertex" in lines[0]
    assert json.loads(res.stdout)["warnings"] == lines
    assert (tmp_path / "run" / "metrics.csv").exists()


def test_train_does_not_warn_when_the_trap_share_does_not_rise(tmp_path: Path):
    """The paper's setting on sequence-hazard fails too (no success), but its trap share
    does not rise; and a run that succeeds never warns."""
    res = invoke(["train", "--spec", HAZARD / "spec.tltl", "--world", HAZARD / "world.yaml",
                  "--algo", "gaps", "--reward", "original+rho+J", "--memory", "10",
                  "--episodes", "300", "--seeds", "8", "--quiet", "--out", tmp_path / "a"])
    assert res.exit_code == 0, res.output
    assert "warning" not in res.stderr and json.loads(res.stdout)["warnings"] == []
    assert (npz(tmp_path / "a" / "curves.npz")["outcome"] != 1).all()   # it did fail
    corridor = tmp_path / "world.yaml"
    corridor.write_text("format: tltlc.world\nversion: 1\nname: corridor\n"
                        "graph: {grid: {rows: 1, cols: 5}}\nrequests: {s1: {at: [0]}}\n"
                        "agents:\n  r1: {start: 3, services: [s1]}\nhorizon: 12\n")
    (tmp_path / "spec.tltl").write_text("spec F do(s1)\n")
    res = invoke(["train", "--spec", tmp_path / "spec.tltl", "--world", corridor,
                  "--episodes", "64", "--seeds", "4", "--quiet", "--out", tmp_path / "b"])
    assert res.exit_code == 0, res.output
    assert "warning" not in res.stderr


def test_evaluate_shows_where_a_failing_run_stalls(tmp_path: Path):
    """The acceptance case of docs/learning.md's example: the paper's GAPS on
    sequence-hazard ends most episodes in the trap and never gets below J = 3."""
    run = tmp_path / "run"
    cfg = TrainConfig.of(spec=str(HAZARD / "spec.tltl"), world=str(HAZARD / "world.yaml"),
                      algo="gaps", reward="original+rho+J", memory=10, seeds=4,
                      episodes=200, checkpoint_every=0, observation="vertex")
    train(cfg, run, progress=False)
    res = invoke(["evaluate", run, "--episodes", "5"])
    assert res.exit_code == 0, res.output
    report = json.loads((run / "report.json").read_text())
    assert report["greedy_success_rate"]["value"] == 0
    assert report["training_end_states"]["states"][0]["trap"]     # most end in the trap
    assert report["trap_share"]["training"] > 0.5
    assert report["best_J"]["start"] == 4 and report["best_J"]["min"] >= 3
    text = res.stdout
    assert "training ends in" in text and "(trap)" in text and "best J reached" in text
    table = io.StringIO((run / "metrics.csv").read_text())
    assert next(csv.reader(table))[3] == "mean_Jw_end"

"""Training speed: tltlc's vectorized GAPS trainer against a naive per-seed trainer.

Run from the repository root::

    .venv/bin/python benchmarks/train.py [--episodes 10000] [--seeds 500]
        [--reward original+rho+J] [--naive-seeds 2] [--naive-episodes 100]
        [--algo gaps] [--markdown OUT]

On the paper world (specs/paper/world.yaml, specs/paper/spec.tltl) it trains, in the same run,

- ``tltlc.learn.train.train`` with ``--seeds`` seeds × ``--episodes`` episodes (all seeds as
  one batch, into a temporary folder, checkpoints only at the end, i.e. outside the clock);
- ``tests/oracles/naive_gaps.py`` (the tests' GAPS oracle: one seed, one episode, one step,
  one agent at a time, on ``tests/oracles/naive_env.py``) with ``--naive-seeds`` ×
  ``--naive-episodes``,

and reports both, the naive time extrapolated (linearly, per seed-episode) to the vectorized
run's seeds × episodes, and the ratios. The clocks see only the episode loops (RunResult's
``seconds``; the whole naive call, whose environment takes ~2 ms to build). Learned policies end
episodes early, and the naive trainer only sees the first, long episodes of training, so the
per-seed-episode ratio overstates the gain; the per-agent-step ratio does not. This script
makes no timing assertions; the machine is noisy, compare ratios from one run.

With ``--baseline REV`` it instead trains the same configuration with ``tltlc train`` (a
subprocess each, ``--reps`` times, alternating) from this tree and from revision ``REV``
(checked out in a temporary git worktree, on the same interpreter and packages), and reports
the episode loops' wall times side by side, their ratio, and whether the two trees wrote
the same ``policy.npz`` and ``curves.npz``, byte for byte. With ``--own-defaults`` as well,
each tree trains its own default recipe (``tltlc train`` given only the spec, the world, the
seeds and the episodes) and the agent-steps per second of the two are compared: the
throughput of today's default against that of an earlier one.
"""

from __future__ import annotations

import argparse
import os
import platform
import shlex
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))

from machine import baseline_worktree, cpu_name  # noqa: E402

from tests.oracles.naive_gaps import naive_gaps  # noqa: E402
from tltlc.learn.config import TrainConfig, load_config  # noqa: E402
from tltlc.learn.runs import load_game  # noqa: E402
from tltlc.learn.train import train  # noqa: E402

SPEC = REPO / "specs" / "paper" / "spec.tltl"
WORLD = REPO / "specs" / "paper" / "world.yaml"


def config(args: argparse.Namespace) -> TrainConfig:
    # the paper's GAPS settings (Section 5), not tltlc's default recipe
    return load_config(None, {"spec": str(SPEC), "world": str(WORLD), "reward": args.reward,
                              "algo": args.algo, "seeds": args.seeds, "memory": 10,
                              "alpha": 0.01, "gamma": 0.995, "tau": 1.0,
                              "episodes": args.episodes, "checkpoint_every": 0})


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--episodes", type=int, default=10_000, help="vectorized: episodes per seed")
    ap.add_argument("--seeds", type=int, default=500, help="vectorized: seeds (one batch)")
    ap.add_argument("--reward", default="original+rho+J")
    ap.add_argument("--naive-seeds", type=int, default=2, help="naive: seeds")
    ap.add_argument("--naive-episodes", type=int, default=100, help="naive: episodes per seed")
    ap.add_argument("--algo", default="gaps",
                    help="the vectorized trainer's learner (the naive one is always GAPS)")
    ap.add_argument("--markdown", type=Path, help="also write the table to this file")
    ap.add_argument("--workers", type=int, default=None,
                    help="vectorized: worker processes (default: tltlc's, one per 100 seeds "
                         "up to the CPUs)")
    ap.add_argument("--baseline", default=None,
                    help="compare `tltlc train` of this tree with this git revision instead")
    ap.add_argument("--reps", type=int, default=2, help="with --baseline: runs per tree")
    ap.add_argument("--own-defaults", action="store_true",
                    help="with --baseline: each tree trains its own default recipe (`tltlc "
                         "train` with only spec, world, seeds and episodes) instead of the "
                         "paper's GAPS settings, and the throughputs are compared")
    ap.add_argument("--recipes", action="store_true",
                    help="compare the default recipe with the former one (this tree, "
                         "in process, --reps times each, alternating)")
    args = ap.parse_args(argv)
    if args.baseline:
        return side_by_side(args)
    if args.recipes:
        return recipes(args)

    cfg = config(args)
    game = load_game(cfg)
    world, n = game.world, len(game.world.agents)

    lines = [
        "# GAPS training: vectorized tltlc.learn.train against a naive per-seed trainer",
        "",
        f"- command: `{' '.join(shlex.quote(a) for a in [sys.executable, *sys.argv])}`",
        f"- machine: {cpu_name()} ({os.cpu_count()} CPUs), Python {platform.python_version()}, "
        f"numpy {np.__version__}",
        f"- game: specs/paper ({n} agents, {world.graph.num_vertices} vertices, horizon "
        f"{world.horizon}, {game.fspa.num_states} FSPA states); reward `{cfg.reward.terms}`",
        f"- learner: `{cfg.algo}` (naive: gaps); M = {cfg.graph.memory}, "
        f"tau = {cfg.graph.tau:g}, alpha = {cfg.learner.alpha:g}, "
        f"gamma = {cfg.learner.gamma:g}; no checkpoints inside the clock",
    ]
    if cfg.algo != "gaps":
        lines.append(f"- NOTE: the vectorized trainer runs `{cfg.algo}`, the naive one GAPS: "
                     "the ratios compare different learners")
    print("\n".join(lines), flush=True)

    with tempfile.TemporaryDirectory(prefix="tltlc-bench-train-") as tmp:
        res = train(cfg, Path(tmp), progress=False, workers=args.workers)
    vec_se = args.seeds * res.episodes_run            # seed-episodes
    vec_rate = res.agent_steps / res.seconds

    t0, c0 = time.perf_counter(), time.process_time()
    _, naive_steps = naive_gaps(world, game.fspa, game.energy, game.energy_world, cfg.reward.terms,
                                seeds=args.naive_seeds, episodes=args.naive_episodes,
                                memory=cfg.graph.memory, tau=cfg.graph.tau,
                                alpha=cfg.learner.alpha, gamma=cfg.learner.gamma,
                                C=cfg.reward.C, kappa=cfg.reward.kappa,
                                phi_g=cfg.reward.phi_g, phi_end=cfg.reward.phi_end)
    naive_s, naive_cpu = time.perf_counter() - t0, time.process_time() - c0
    naive_se = args.naive_seeds * args.naive_episodes
    per_se, per_se_cpu = naive_s / naive_se, naive_cpu / naive_se
    naive_rate = naive_steps / naive_s
    extra_s, extra_cpu = per_se * vec_se, per_se_cpu * vec_se

    def length(steps: int, se: int) -> str:
        return f"{steps / (n * se):.1f}"

    def ratio(x: float) -> str:
        return f"{x:,.0f}×" if x >= 100 else f"{x:.1f}×"

    table = [
        "",
        "| trainer | seeds × episodes | wall s | CPU s | agent-steps | mean episode length "
        "| agent-steps/s | wall s per seed-episode |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
        f"| vectorized (tltlc.learn.train, {res.workers} worker process"
        f"{'es' if res.workers > 1 else ''}) | {args.seeds} × {res.episodes_run} | "
        f"{res.seconds:,.2f} | {res.cpu_seconds:,.2f} | {res.agent_steps:,} | "
        f"{length(res.agent_steps, vec_se)} | {vec_rate:,.0f} | {res.seconds / vec_se:.3g} |",
        f"| naive (tests/oracles/naive_gaps.py), measured | {args.naive_seeds} × "
        f"{args.naive_episodes} | {naive_s:,.2f} | {naive_cpu:,.2f} | {naive_steps:,} | "
        f"{length(naive_steps, naive_se)} | {naive_rate:,.0f} | {per_se:.3g} |",
        f"| naive, EXTRAPOLATED to {args.seeds} × {res.episodes_run} (× s per seed-episode) | "
        f"{args.seeds} × {res.episodes_run} | {extra_s:,.0f} | {extra_cpu:,.0f} | – | – | – | "
        f"{per_se:.3g} |",
        "",
        f"- ratio per seed-episode (naive extrapolated wall / vectorized wall): "
        f"**{ratio(extra_s / res.seconds)}** (CPU: {ratio(extra_cpu / res.cpu_seconds)})",
        f"- ratio per agent-step (vectorized agent-steps/s / naive agent-steps/s): "
        f"**{ratio(vec_rate / naive_rate)}**, the fairer figure: trained policies end episodes "
        f"early (mean episode length {length(res.agent_steps, vec_se)} in the vectorized run, "
        f"{length(naive_steps, naive_se)} in the naive trainer's first episodes)",
        f"- vectorized success rate, last 100 episodes: {res.success_rate:.1%}",
    ]
    print("\n".join(table), flush=True)
    lines += table
    if args.markdown:
        args.markdown.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return 0


def recipes(args: argparse.Namespace) -> int:
    """The default recipe against the former one (``FORMER_RECIPE`` of
    experiments/recipes.py: the ``ppo-former`` configuration of
    experiments/table1.sweep.yaml), on the paper task, ``--seeds`` x ``--episodes``, in
    this tree:
    training throughput in agent-steps per second (the episode loops' clocks) and seed-
    episodes per second, side by side in one run."""
    sys.path.insert(0, str(REPO / "experiments"))
    from recipes import FORMER_RECIPE

    base = {"spec": str(SPEC), "world": str(WORLD), "seeds": args.seeds,
            "episodes": args.episodes, "checkpoint_every": 0}
    confs = {"default recipe": load_config(None, base),
             "former recipe": load_config(None, {**base, **FORMER_RECIPE})}
    rows: dict[str, list] = {k: [] for k in confs}
    for _ in range(args.reps):
        for name, cfg in confs.items():
            with tempfile.TemporaryDirectory(prefix="tltlc-bench-recipes-") as tmp:
                res = train(cfg, Path(tmp), progress=False, workers=args.workers)
            rows[name].append(res)
            print(f"{name}: {res.seconds:.1f} s, {res.agent_steps:,} agent-steps, "
                  f"{res.agent_steps / res.seconds:,.0f} agent-steps/s", flush=True)
    lines = ["# Training throughput: the default recipe against the former one", "",
             f"- command: `{' '.join(shlex.quote(a) for a in [sys.executable, *sys.argv])}`",
             f"- machine: {cpu_name()} ({os.cpu_count()} CPUs), Python "
             f"{platform.python_version()}, numpy {np.__version__}",
             f"- task: specs/paper, {args.seeds} seeds × {args.episodes} episodes, "
             f"{args.reps} runs each, alternating; the episode loops' wall clock", "",
             "| recipe | wall s (each run) | agent-steps | mean episode length "
             "| agent-steps/s | seed-episodes/s |", "|---|---|---:|---:|---:|---:|"]
    best = {}
    n = len(load_game(confs["default recipe"]).world.agents)
    for name, results in rows.items():
        r = min(results, key=lambda x: x.seconds)
        best[name] = r
        se = args.seeds * r.episodes_run
        lines.append(f"| {name} | {', '.join(f'{x.seconds:.1f}' for x in results)} | "
                     f"{r.agent_steps:,} | {r.agent_steps / (n * se):.1f} | "
                     f"{r.agent_steps / r.seconds:,.0f} | {se / r.seconds:,.0f} |")
    d, f = best["default recipe"], best["former recipe"]
    lines += ["", f"- agent-steps/s, default / former (fastest runs): "
              f"**{(d.agent_steps / d.seconds) / (f.agent_steps / f.seconds):.2f}×**; "
              f"wall time, default / former: {d.seconds / f.seconds:.2f}× (the default "
              "recipe's policies end episodes sooner, so it plays fewer steps)"]
    text = "\n".join(lines)
    print(text)
    if args.markdown:
        args.markdown.write_text(text + "\n", encoding="utf-8")
    return 0


def _train_cli(tree: Path, scratch: Path, cfg_file: Path, out: Path,
               workers: int | None) -> dict:
    import json
    import subprocess  # nosec B404 - list argv, no shell

    argv = [sys.executable, "-m", "tltlc", "train", "--config", str(cfg_file), "--out",
            str(out), "--quiet"] + ([] if workers is None else ["--workers", str(workers)])
    # run from the scratch folder: `python -m` puts the current folder first on sys.path
    env = dict(os.environ, PYTHONPATH=str(tree))
    done = subprocess.run(argv, env=env, cwd=scratch, check=True, capture_output=True,
                          text=True)
    return json.loads(done.stdout)


def side_by_side(args: argparse.Namespace) -> int:
    import hashlib
    import statistics

    import yaml

    with tempfile.TemporaryDirectory(prefix="tltlc-bench-train-") as tmp:
        scratch = Path(tmp)
        with baseline_worktree(REPO, args.baseline, scratch) as base:
            cfg_file = scratch / "train.yaml"
            settings = {"spec": str(SPEC), "world": str(WORLD), "seeds": args.seeds,
                        "episodes": args.episodes}
            if not args.own_defaults:
                settings.update({"algo": args.algo, "reward": args.reward, "memory": 10,
                                 "alpha": 0.01, "gamma": 0.995, "tau": 1.0,
                                 "checkpoint_every": 0})
            cfg_file.write_text(yaml.safe_dump(settings), encoding="utf-8")
            times: dict[str, list[float]] = {"baseline": [], "tree": []}
            rates: dict[str, list[float]] = {"baseline": [], "tree": []}
            workers: dict[str, int] = {}
            digests: dict[str, set[tuple[str, str]]] = {"baseline": set(), "tree": set()}
            for rep in range(args.reps):
                for name, tree in (("baseline", base), ("tree", REPO)):
                    out = scratch / f"{name}-{rep}"
                    summary = _train_cli(tree, scratch, cfg_file, out, args.workers)
                    times[name].append(summary["seconds"])
                    rates[name].append(summary["agent_steps_per_second"])
                    workers[name] = summary["workers"]
                    digests[name].add(tuple(
                        hashlib.sha256((out / f).read_bytes()).hexdigest()
                        for f in ("policy.npz", "curves.npz")))
                    print(f"{name} run {rep + 1}: {summary['seconds']:.2f} s, "
                          f"{summary['agent_steps_per_second']:,} agent-steps/s", flush=True)
    bm, tm = statistics.median(times["baseline"]), statistics.median(times["tree"])
    br, tr = statistics.median(rates["baseline"]), statistics.median(rates["tree"])
    same = digests["baseline"] == digests["tree"] and len(digests["tree"]) == 1
    what = ("each tree's own default recipe (`tltlc train` with spec, world, seeds and "
            "episodes only)" if args.own_defaults else
            f"{args.algo}, {args.reward}, M = 10, no checkpoints")
    lines = [
        "",
        f"- machine: {cpu_name()} ({os.cpu_count()} CPUs), Python {platform.python_version()}, "
        f"numpy {np.__version__}",
        f"- `tltlc train` on specs/paper: {what}; {args.seeds} seeds x {args.episodes} "
        f"episodes; {args.reps} runs per tree, alternating",
        "",
        "| tree | workers | episode loop s (each run) | median s | agent-steps/s (median) |",
        "|---|---:|---|---:|---:|",
        f"| baseline {args.baseline} | {workers['baseline']} | "
        f"{', '.join(f'{t:.2f}' for t in times['baseline'])} | {bm:.2f} | {br:,.0f} |",
        f"| this tree | {workers['tree']} | {', '.join(f'{t:.2f}' for t in times['tree'])} "
        f"| {tm:.2f} | {tr:,.0f} |",
        "",
        f"- wall time, this tree / baseline (median): **{tm / bm:.3f}**",
        f"- agent-steps/s, this tree / baseline (median): **{tr / br:.3f}**",
    ]
    if not args.own_defaults:
        lines.append(f"- policy.npz and curves.npz byte-identical across trees and runs: "
                     f"**{same}**")
    print("\n".join(lines), flush=True)
    if args.markdown:
        args.markdown.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

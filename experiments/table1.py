"""The paper's Table 1 on specs/paper/, with our numbers beside the paper's (``make reproduce``).

Run from the repository root::

    .venv/bin/python experiments/table1.py [--seeds 500] [--episodes 10000] [--workers N]
                                           [--runs build/table1] [--out results]

Trains the five configurations (the four columns of Table 1 with the paper's settings, and
our default recipe, ``tltlc train`` without ``--algo``/``--reward``), and GAPS with the
default recipe's reward, one after the other,
each with ``--workers`` processes (default: tltlc's, one per 100 seeds up to the CPUs),
evaluates each in deployment mode, and writes
``results/table1.md`` (the table, wall times, the shaping effect with its interval),
``results/table1.json`` (the figures) and ``results/curves.png``. A run folder that is
complete is reused, one with a checkpoint is resumed: an interrupted ``make reproduce``
continues where it stopped.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))

from machine import cpu_name  # noqa: E402

SPEC = REPO / "specs" / "paper" / "spec.tltl"
WORLD = REPO / "specs" / "paper" / "world.yaml"

# The default recipe before the time-to-go potential and the services + clock observation
# (docs/learning.md, "The former recipe"): PPO, original+phi, M = 4, Monte-Carlo advantages
FORMER_RECIPE = {"algo": "ppo", "reward": "original+phi", "observation": "vertex", "memory": 4,
                 "ppo_advantage": "mc", "ppo_lazy": False, "ppo_lr": 0.01}
# The paper's settings (Section 5): GAPS with M = 10, alpha = 0.01, gamma = 0.995, tau = 1.
PAPER_GAPS = {"algo": "gaps", "memory": 10, "alpha": 0.01, "gamma": 0.995, "tau": 1.0,
              "observation": "vertex"}
CONFIGS = [
    # name, settings, the paper's Table 1 figure (rate of convergence to the optimal policy)
    ("gaps-original+rho", {**PAPER_GAPS, "reward": "original+rho"}, 0.684),
    ("gaps-original+rho+J", {**PAPER_GAPS, "reward": "original+rho+J"}, 0.830),
    ("gaps-original", {**PAPER_GAPS, "reward": "original"}, 0.702),
    ("qlearning-original+rho+J", {"algo": "qlearning", "reward": "original+rho+J",
                                  "observation": "vertex"}, 0.0),
    ("ppo-default", {}, None),      # tltlc train's defaults: our recipe
    ("ppo-former", FORMER_RECIPE, None),   # the default recipe before this one
    # GAPS (the paper's alpha, gamma, tau) with our recipe's reward and memory size:
    # "does the recipe's learner matter, or only its reward?"
    ("gaps-default-reward", {"algo": "gaps"}, None),
]


def relevant(config: dict) -> dict:
    """The settings a run's learner reads: a finished run is reused only if these are the
    same (PPO's fields mean nothing to GAPS, Q-learning's nothing to the others)."""
    algo = config["algo"]
    return {k: v for k, v in config.items()
            if not ((k.startswith("ppo_") or k == "step_cost") and algo != "ppo")
            and not (k.startswith("q_") and algo != "qlearning")}


def train_one(name: str, settings: dict, seeds: int, episodes: int, runs: str,
              workers: int | None, spec: Path = SPEC, world: Path = WORLD) -> dict:
    """Train (or resume, or reuse) one configuration; returns its timing."""
    from tltlc.learn.config import load_config
    from tltlc.learn.train import train

    run = Path(runs) / name
    cfg = load_config(None, {"spec": str(spec), "world": str(world), "seeds": seeds,
                             "episodes": episodes, **settings})
    timing_file = run / "timing.json"
    if (run / "policy.npz").exists() and timing_file.exists():
        from tltlc.learn.config import config_from_json

        # config.json keeps its paths relative to the run folder: compare them resolved
        done = config_from_json(json.loads((run / "config.json").read_text())["config"],
                                str(run / "config.json"))
        if relevant(done.to_json()) == relevant(cfg.to_json()):
            return json.loads(timing_file.read_text())
    resume = (run / "checkpoint.npz").exists()
    if not resume and run.exists():
        import shutil

        shutil.rmtree(run)  # an aborted start without a checkpoint
    t0 = time.perf_counter()
    result = train(cfg, run, resume=resume, progress=False, workers=workers)
    timing = {"name": name, "wall_seconds": time.perf_counter() - t0,
              "loop_seconds": result.seconds, "cpu_seconds": result.cpu_seconds,
              "agent_steps": result.agent_steps, "resumed_from": result.resumed_from,
              "workers": result.workers}
    from tltlc.artifacts import json_bytes, write_atomic

    write_atomic(timing_file, json_bytes(timing))
    return timing


def newcombe(k1: int, n1: int, k2: int, n2: int) -> tuple[float, float]:
    """Newcombe's hybrid score interval (method 10) of p1 - p2, from Wilson intervals."""
    from tltlc.learn.reports import wilson

    p1, p2 = k1 / n1, k2 / n2
    l1, u1 = wilson(k1, n1)
    l2, u2 = wilson(k2, n2)
    d = p1 - p2
    lo = d - math.sqrt((p1 - l1) ** 2 + (u2 - p2) ** 2)
    hi = d + math.sqrt((u1 - p1) ** 2 + (p2 - l2) ** 2)
    return lo, hi


def shown(path: Path) -> str:
    """``path`` relative to the repository when it lies inside it."""
    try:
        return str(Path(path).resolve().relative_to(REPO))
    except ValueError:
        return str(path)


def pct(x: float | None, digits: int = 1) -> str:
    return "–" if x is None else f"{100 * x:.{digits}f} %"


def write_table(reports: dict, timings: dict, args, out: Path, total_wall: float) -> str:
    workers = ", ".join(sorted({str(t.get("workers", "?")) for t in timings.values()}))
    lines = ["# Table 1 of Zhang, Liu and Belta (L4DC 2022), reproduced with tltlc", ""]
    argv = [shown(Path(a)) if Path(a).exists() else a for a in sys.argv]
    lines += [f"Generated by `{' '.join(['python'] + argv)}` (`make reproduce`) on "
              f"{cpu_name()} ({os.cpu_count()} cores), Python {platform.python_version()}; "
              f"{args.seeds} seeds × {args.episodes} episodes per configuration, one "
              f"configuration at a time, each in {workers} worker processes; whole run "
              f"{total_wall / 60:.1f} min (training and evaluation).", ""]
    lines += ["The figure is the rate of convergence to the optimal policy: the share of seeds "
              "whose greedy deployment rollout (each agent acting from its own vertex and "
              "memory node, argmax node and action) reaches the final state in the planner's "
              "optimal makespan. Intervals are Wilson 95 %.", ""]
    head = ("| configuration | paper | ours: optimal | Wilson 95 % | greedy success "
            "| greedy steps (success) | stochastic success | wall time | CPU time |")
    lines += [head, "|---|---:|---:|---|---:|---:|---:|---:|---:|"]
    for name, _, paper in CONFIGS:
        r, t = reports[name], timings[name]
        o = r["optimal_rate"]
        lo, hi = o["wilson95"]
        steps = r["greedy_mean_steps_success"]
        lines.append(
            f"| {name} | {pct(paper)} | {pct(o['value'])} ({o['count']}/{r['seeds']}) "
            f"| {pct(lo)} – {pct(hi)} | {pct(r['greedy_success_rate']['value'])} "
            f"| {'–' if steps is None else f'{steps:.2f}'} "
            f"| {pct(r['stochastic_success_rate'])} | {t['wall_seconds']:.0f} s "
            f"| {t['cpu_seconds']:.0f} s |")
    lines.append("")
    a, b = reports["gaps-original+rho+J"]["optimal_rate"], reports["gaps-original"]["optimal_rate"]
    n = reports["gaps-original"]["seeds"]
    lo, hi = newcombe(a["count"], n, b["count"], n)
    lines += [f"Effect of shaping, `original+rho+J` − `original` (GAPS): "
              f"{100 * (a['value'] - b['value']):+.1f} points, Newcombe 95 % interval "
              f"[{100 * lo:+.1f}, {100 * hi:+.1f}] (the paper: +12.8 points).", ""]
    p = reports["ppo-default"]["optimal_rate"]

    def against(what: str, q: dict) -> list[str]:
        lo, hi = newcombe(p["count"], n, q["count"], n)
        return [f"{what}: {100 * (p['value'] - q['value']):+.1f} points, Newcombe 95 % "
                f"interval [{100 * lo:+.1f}, {100 * hi:+.1f}].", ""]

    lines += against("Our default recipe against the paper's best column", a)
    lines += against("The default recipe against the former one (`ppo-former`: "
                     "`original+phi`, the vertex alone observed, M = 4, Monte-Carlo "
                     "advantages)", reports["ppo-former"]["optimal_rate"])
    lines += against("PPO against GAPS with the same reward (`gaps-default-reward`: the "
                     "default recipe's reward, potential and memory, GAPS with the paper's "
                     "alpha, gamma and tau)", reports["gaps-default-reward"]["optimal_rate"])
    lines += ["What the training episodes did (all seeds): successes over all episodes, "
              "and where the episodes ended (FSPA state: share) in the first and the last "
              "1000 episodes; on this world the optimal route is 0 → 2 (r2 on s2) → 9 "
              "(s2 served) → 10 (both on s3) → 11 (final); 5: r1 on s1, 7: both on their "
              "first requests, 4: the trap, 0: the start (no request reached).", "",
              "| configuration | training successes | trap | first 1000: end states "
              "| last 1000: end states |", "|---|---:|---:|---|---|"]
    for name, _, _ in CONFIGS:
        c = np.load(Path(args.runs) / name / "curves.npz")
        oc, lq = c["outcome"], c["last_q"]

        def share(x: np.ndarray) -> str:
            h = np.bincount(x.ravel(), minlength=int(x.max()) + 1) / x.size
            return ", ".join(f"{q}: {v:.2f}" for q, v in enumerate(h) if v >= 0.01)

        lines.append(f"| {name} | {int((oc == 1).sum()):,} / {oc.size:,} "
                     f"| {int((oc == -1).sum()):,} | {share(lq[:1000])} | {share(lq[-1000:])} |")
    lines.append("")
    lines += ["Settings: the paper's columns use GAPS with M = 10 memory nodes, alpha = 0.01, "
              "gamma = 0.995, tau = 1, C = 1, horizon 50 (specs/paper/world.yaml, unchanged); "
              "Q-learning epsilon = 0.1, alpha = 0.1, gamma = 0.995. `ppo-default` is "
              "`tltlc train` without `--algo`/`--reward` (docs/learning.md, \"The default "
              "recipe\"): its full configuration is in "
              f"`{shown(Path(args.runs) / 'ppo-default' / 'config.json')}`.", ""]
    lines += ["Why the first four columns differ from the paper, and what the default recipe "
              "changes: docs/learning.md, \"Table 1\". Learning curves: "
              "`results/curves.png`.", ""]
    text = "\n".join(lines)
    return text


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=500)
    ap.add_argument("--episodes", type=int, default=10_000)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--runs", default=str(REPO / "build" / "table1"))
    ap.add_argument("--out", default=str(REPO / "results"))
    ap.add_argument("--eval-episodes", type=int, default=100)
    args = ap.parse_args(argv)

    from tltlc.artifacts import json_bytes, write_atomic
    from tltlc.learn.evaluate import evaluate

    settings = {name: s for name, s, _ in CONFIGS}
    t0 = time.perf_counter()
    timings: dict[str, dict] = {}
    for name, _, _ in CONFIGS:
        timings[name] = train_one(name, settings[name], args.seeds, args.episodes, args.runs,
                                  args.workers)
        print(f"table1: trained {name} in {timings[name]['wall_seconds']:.0f} s", flush=True)
    reports = {name: evaluate(Path(args.runs) / name, args.eval_episodes)
               for name, _, _ in CONFIGS}
    total = time.perf_counter() - t0
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    text = write_table(reports, timings, args, out, total)
    write_atomic(out / "table1.md", text.encode("utf-8"))
    summary = {name: {"paper": paper, "timing": timings[name],
                      **{k: v for k, v in reports[name].items() if k != "per_seed"}}
               for name, _, paper in CONFIGS}
    write_atomic(out / "table1.json", json_bytes(summary))
    from tltlc.render.curves import render_curves

    render_curves([Path(args.runs) / name for name, _, _ in CONFIGS], out / "curves.png")
    print(text)
    print(f"table1: wrote {out / 'table1.md'}, {out / 'table1.json'}, {out / 'curves.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

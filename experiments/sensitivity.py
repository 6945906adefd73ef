"""Sensitivity of the default recipe (``tltlc train`` defaults) on specs/paper/.

Run from the repository root::

    .venv/bin/python experiments/sensitivity.py [--seeds 100] [--episodes 10000]
                                                [--runs build/sensitivity] [--out results]

Changes one setting at a time — the horizon and the constants C1 = C3 (``go``) and C2
(``do``) of the world, the Adam step size, the memory size and the step cost — trains
``--seeds`` fresh seeds (seed 1000 on, not the seeds of Table 1) for ``--episodes``
episodes each and evaluates them in deployment mode. Writes ``results/sensitivity.md`` and
``results/sensitivity.json``. The world variants are copies of specs/paper/world.yaml in
the run folder; specs/paper/ itself is never changed.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

SPEC = REPO / "specs" / "paper" / "spec.tltl"
WORLD = REPO / "specs" / "paper" / "world.yaml"
FIRST_SEED = 1000

sys.path.insert(0, str(REPO / "experiments"))
from recipes import FORMER_RECIPE  # noqa: E402  (the recipe these rows vary)

# (row label, training settings, world edits); kappa and the batch: docs/learning.md
VARIANTS: list[tuple[str, dict, dict]] = [
    ("default", {}, {}),
    ("horizon 30", {}, {"horizon": 30}),
    ("horizon 100", {}, {"horizon": 100}),
    ("C1 = C3 = 0.25", {}, {"go": 0.25}),
    ("C1 = C3 = 1", {}, {"go": 1.0}),
    ("C2 = 0.5", {}, {"do": 0.5}),
    ("C2 = 2", {}, {"do": 2.0}),
    ("Adam step 0.02", {"ppo_lr": 0.02}, {}),
    ("Adam step 0.1", {"ppo_lr": 0.1}, {}),
    ("memory 2", {"memory": 2}, {}),
    ("memory 3", {"memory": 3}, {}),
    ("memory 6", {"memory": 6}, {}),
    ("memory 10", {"memory": 10}, {}),
    ("step cost 0.05", {"step_cost": 0.05}, {}),
    ("step cost 0.1", {"step_cost": 0.1}, {}),
    ("step cost 0.3", {"step_cost": 0.3}, {}),
]


def world_variant(edits: dict, folder: Path) -> Path:
    """A copy of the paper's world with ``horizon`` and the constants changed."""
    import yaml

    if not edits:
        return WORLD
    doc = yaml.safe_load(WORLD.read_text(encoding="utf-8"))
    if "horizon" in edits:
        doc["horizon"] = edits["horizon"]
    for k in ("go", "do"):
        if k in edits:
            doc.setdefault("constants", {})[k] = edits[k]
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "world.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
    return path


def slug(label: str) -> str:
    return "".join(c if c.isalnum() else "-" for c in label).strip("-")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=100)
    ap.add_argument("--episodes", type=int, default=10_000)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--runs", default=str(REPO / "build" / "sensitivity"))
    ap.add_argument("--out", default=str(REPO / "results"))
    ap.add_argument("--only", nargs="*", help="row labels to run (default: all)")
    args = ap.parse_args(argv)

    from tltlc.artifacts import json_bytes, write_atomic
    from tltlc.learn.config import load_config
    from tltlc.learn.evaluate import evaluate
    from tltlc.learn.train import train

    rows = []
    for label, settings, edits in VARIANTS:
        if args.only and label not in args.only:
            continue
        run = Path(args.runs) / slug(label)
        world = world_variant(edits, run.parent / (slug(label) + "-world"))
        cfg = load_config(None, {"spec": str(SPEC), "world": str(world), "seeds": args.seeds,
                                 "seed": FIRST_SEED, "episodes": args.episodes,
                                 **FORMER_RECIPE, **settings})
        timing = run / "timing.json"
        if not ((run / "policy.npz").exists() and timing.exists()):
            if run.exists():
                import shutil

                shutil.rmtree(run)
            t0 = time.perf_counter()
            train(cfg, run, progress=False, workers=args.workers)
            write_atomic(timing, json_bytes({"seconds": time.perf_counter() - t0}))
        seconds = json.loads(timing.read_text())["seconds"]
        rep = evaluate(run, 0)
        o = rep["optimal_rate"]
        same = None
        default_policy = Path(args.runs) / slug(VARIANTS[0][0]) / "policy.npz"
        if label != VARIANTS[0][0] and default_policy.exists():
            import numpy as np

            with np.load(default_policy) as a, np.load(run / "policy.npz") as b:
                same = all(np.array_equal(a[k], b[k]) for k in ("theta_action", "theta_node")
                           if k in a.files and k in b.files and a[k].shape == b[k].shape) \
                    and a["theta_action"].shape == b["theta_action"].shape
        rows.append({"label": label, "settings": settings, "world": edits,
                     "optimal": o["value"], "count": o["count"], "seeds": rep["seeds"],
                     "wilson95": o["wilson95"],
                     "success": rep["greedy_success_rate"]["value"],
                     "steps": rep["greedy_mean_steps_success"],
                     "makespan": rep["optimal_makespan"], "seconds": seconds,
                     "same_policy_as_default": same})
        print(f"sensitivity: {label}: optimal {o['count']}/{rep['seeds']} "
              f"({seconds:.0f} s)", flush=True)
    lines = ["# Sensitivity of the default recipe on specs/paper/", "",
             f"Generated by `{' '.join(['python'] + sys.argv)}` on {platform.node() or 'host'} "
             f"({os.cpu_count()} cores), {args.seeds} fresh seeds (from {FIRST_SEED}) × "
             f"{args.episodes} episodes per row, one setting changed per row; "
             f"{sum(r['seconds'] for r in rows) / 60:.1f} min of training in all. Figures: greedy "
             "deployment rollouts (Wilson 95 % intervals).", "",
             "| change | optimal | Wilson 95 % | greedy success | steps (success) "
             "| optimal makespan | train time | policies |",
             "|---|---:|---|---:|---:|---:|---:|---|"]
    for r in rows:
        lo, hi = r["wilson95"]
        steps = "–" if r["steps"] is None else f"{r['steps']:.2f}"
        lines.append(f"| {r['label']} | {100 * r['optimal']:.1f} % ({r['count']}/{r['seeds']}) "
                     f"| {100 * lo:.1f} – {100 * hi:.1f} % | {100 * r['success']:.1f} % "
                     f"| {steps} | {r['makespan']} | {r['seconds']:.0f} s "
                     f"| {'bit-identical to the default' if r['same_policy_as_default'] else ''} |")
    lines += ["", "The recipe's reward (`original+phi`, `phi_g = go-mean`) reads the predicates "
              "only through their truth values and the agents' distances (`g` uses "
              "`d = C1 - go`). With integer distances, any C1 = C3 in (0, 1] makes `go(s)` "
              "true exactly on the request's vertices, and C2 only scales `do`: the "
              "constants change nothing, and those runs are bit-identical to the default. "
              "(They matter for `rho` and `robustness`, docs/rewards.md.)"]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_atomic(out / "sensitivity.md", ("\n".join(lines) + "\n").encode("utf-8"))
    write_atomic(out / "sensitivity.json", json_bytes(rows))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""The stochastic planner (tltlc/product/stochastic.py) against the same value iteration
with the failure patterns enumerated, measured in the same run (docs/performance.md,
"Stochastic planner").

The baseline values each joint choice by the sum over its 2^n failure patterns (each
pattern's successor row precomputed, as the planner's ε rows are), the planner by its n
one-agent steps. Both start from the same rows and compute V alone; the check is that they
agree (to 1e-12) and the figure is the ratio of their value-iteration times. The last
column is the planner with its second objective (the makespan), as `tltlc plan` runs it. Run:

    .venv/bin/python benchmarks/stochastic.py [--tasks paper,three-shared,four-robots]
"""

from __future__ import annotations

import argparse
import itertools
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tltlc.product.search import DeltaTable  # noqa: E402
from tltlc.product.stochastic import backward, choice_rows, reachable_graph  # noqa: E402
from tltlc.task import load_task  # noqa: E402

NOISE = "\ndynamics: {slip: 0.1, fail: 0.05}\n"


def enumerated(rows, delta, final, trap, P, H):
    """The value iteration with every failure pattern of every joint choice: V only."""
    n = rows.act.shape[1]
    Q = delta.shape[0]
    live = np.flatnonzero(~(final | trap))
    V = np.where(final, 1.0, 0.0)[None, :].repeat(P, axis=0)
    nq = delta[live][:, rows.letter].T
    patterns = []
    for mask in itertools.product((False, True), repeat=n):
        r = np.arange(rows.rows)
        p = np.ones(rows.rows)
        for i in range(n):
            c = rows.chance[:, i]
            if mask[i]:
                p = p * c
                r = rows.eps[i][r]
            else:
                p = p * (1.0 - c)
        if p.any():
            patterns.append((p[:, None], rows.nid[r][:, None] * Q + nq[r]))
    for _ in range(H):
        W = np.zeros((rows.rows, len(live)))
        for p, flat in patterns:
            W += p * V.take(flat)
        V[:, live] = np.maximum.reduceat(W, rows.start[:-1], axis=0)
    return V


def measure(name: str, tmp: Path) -> dict:
    wp = tmp / f"{name}.yaml"
    wp.write_text((ROOT / "specs/suite" / name / "world.yaml").read_text() + NOISE)
    t = load_task(ROOT / "specs/suite" / name / "spec.tltl", wp)
    g = reachable_graph(t.world, t.fspa, t.predicates)
    d = DeltaTable(t.fspa, g.predicates)
    rows = choice_rows(g)
    d.extend(g.letter_truth)
    final, trap = d.final.astype(bool), d.trap.astype(bool)
    P, H = g.num_nodes, t.world.horizon
    t0 = time.perf_counter()
    V, _ = backward(rows, d.table, final, trap, P, H, makespan=False)
    ours = time.perf_counter() - t0
    t0 = time.perf_counter()
    backward(rows, d.table, final, trap, P, H)
    full = time.perf_counter() - t0
    t0 = time.perf_counter()
    V2 = enumerated(rows, d.table, final, trap, P, H)
    base = time.perf_counter() - t0
    diff = float(np.abs(V - V2).max())
    assert diff <= 1e-12, (name, diff)
    return {"task": name, "agents": len(t.world.agents), "rows": rows.rows, "states": P * d.Q,
            "horizon": H, "ours": ours, "baseline": base, "max_diff": diff, "full": full}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--tasks", default="paper,handover,three-shared,four-robots")
    args = ap.parse_args()
    print(f"# {platform.processor() or platform.machine()}, Python {platform.python_version()}"
          f", numpy {np.__version__}")
    print("| task | agents | joint choices | states | H | factorized V (s) | patterns "
          "enumerated V (s) | ratio | max diff | V and makespan (s) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.tasks.split(","):
            r = measure(name, Path(tmp))
            print(f"| {r['task']} | {r['agents']} | {r['rows']} | {r['states']} | "
                  f"{r['horizon']} | {r['ours']:.2f} | {r['baseline']:.2f} | "
                  f"{r['baseline'] / r['ours']:.2f}x | {r['max_diff']:.1e} | {r['full']:.2f} |",
                  flush=True)


if __name__ == "__main__":
    main()

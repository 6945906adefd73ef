"""Environment throughput: tltlc.game.VecEnv against the naive per-agent implementation.

Run from the repository root::

    .venv/bin/python benchmarks/env.py [--seconds S] [--reward original+rho+J] [--markdown OUT]

On the paper world (specs/paper/world.yaml, specs/paper/spec.tltl) with uniformly random
actions, it measures agent-steps per second (episodes × agents × steps / wall time) of

- ``VecEnv`` for B = 1, 64, 500, with ``auto_reset`` so that every episode keeps running,
  in both table modes (``joint``, the default here, and ``direct``);
- ``tests/oracles/naive_env.py`` (the tests' oracle of the game) stepping B episodes one by
  one in Python, in the same run.

Actions are drawn before timing (a pool of 64 batches, cycled), so the clock sees only the
environments. Each figure is the best of ``--repeats`` runs of ``--seconds`` each. This script
makes no timing assertions; the machine is noisy, compare ratios from one run.
"""

from __future__ import annotations

import argparse
import os
import platform
import random
import shlex
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))

from machine import cpu_name  # noqa: E402

import tltlc  # noqa: E402
from tests.oracles.naive_env import NaiveEnv  # noqa: E402
from tltlc.automata.energy import energy  # noqa: E402
from tltlc.game.env import VecEnv  # noqa: E402
from tltlc.world.load import load_world  # noqa: E402

BATCHES = (1, 64, 500)
POOL = 64


def time_vec(env: VecEnv, B: int, seconds: float, repeats: int) -> float:
    env.reset(list(range(B)))
    pool = [env.sample_actions() for _ in range(POOL)]
    for a in pool[:8]:  # warm up
        env.step(a)
    best = 0.0
    for _ in range(repeats):
        steps, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            for a in pool:
                env.step(a)
            steps += POOL
        best = max(best, steps * B * env.n / (time.perf_counter() - t0))
    return best


def time_naive(make, B: int, seconds: float, repeats: int) -> float:
    envs = [make() for _ in range(B)]
    for e in envs:
        e.reset()
    rng = random.Random(0)
    n = envs[0].n
    pool = [[[e.random_action(rng, i) for i in range(n)] for e in envs] for _ in range(POOL)]
    best = 0.0
    for _ in range(repeats):
        steps, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            for acts in pool:
                for e, a in zip(envs, acts, strict=True):
                    if e.step(a)[2]:
                        e.reset()
                steps += 1
        best = max(best, steps * B * n / (time.perf_counter() - t0))
    return best


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=1.0, help="length of one timed run")
    ap.add_argument("--repeats", type=int, default=3, help="timed runs per point (best kept)")
    ap.add_argument("--reward", default="original+rho+J")
    ap.add_argument("--markdown", type=Path, help="also write the table to this file")
    args = ap.parse_args(argv)

    world = load_world(REPO / "specs" / "paper" / "world.yaml")
    fspa = tltlc.compile_formula(
        tltlc.parse_spec((REPO / "specs" / "paper" / "spec.tltl").read_text()).formula)
    en = energy(fspa)

    lines = [
        "# VecEnv throughput (agent-steps/s), paper world, random actions",
        "",
        f"- command: `{' '.join(shlex.quote(a) for a in [sys.executable, *sys.argv])}`",
        f"- machine: {cpu_name()} ({os.cpu_count()} CPUs), Python {platform.python_version()}, "
        f"numpy {np.__version__}",
        f"- reward: `{args.reward}`; {args.repeats} × {args.seconds:g} s per point, best kept",
        "",
        "| B | VecEnv joint | VecEnv direct | naive | joint / naive | direct / naive |",
        "|---:|---:|---:|---:|---:|---:|",
    ]
    print("\n".join(lines), flush=True)
    for B in BATCHES:
        joint = time_vec(VecEnv.of(world, fspa, en, args.reward, tables="joint",
                                   auto_reset=True), B, args.seconds, args.repeats)
        direct = time_vec(VecEnv.of(world, fspa, en, args.reward, tables="direct",
                                    auto_reset=True), B, args.seconds, args.repeats)
        naive = time_naive(lambda: NaiveEnv(world, fspa, en, args.reward), B, args.seconds,
                           args.repeats)
        row = (f"| {B} | {joint:,.0f} | {direct:,.0f} | {naive:,.0f} | "
               f"{joint / naive:,.0f}× | {direct / naive:,.1f}× |")
        print(row, flush=True)
        lines.append(row)
    # the larger example: 8x8 warehouse, 3 agents, 5 requests (2 shared), 11 predicates
    wh = load_world(REPO / "specs" / "warehouse" / "world.yaml")
    wh_fspa = tltlc.compile_formula(
        tltlc.parse_spec((REPO / "specs" / "warehouse" / "spec.tltl").read_text()).formula)
    wh_en = energy(wh_fspa)
    head = ["", f"# Warehouse ({wh_fspa.num_states} FSPA states, 3 agents), random actions",
            "", "| B | VecEnv (auto tables) | naive | ratio |", "|---:|---:|---:|---:|"]
    print("\n".join(head), flush=True)
    lines += head
    for B in BATCHES:
        vec = time_vec(VecEnv.of(wh, wh_fspa, wh_en, args.reward, auto_reset=True), B,
                       args.seconds, args.repeats)
        naive = time_naive(lambda: NaiveEnv(wh, wh_fspa, wh_en, args.reward), B, args.seconds,
                           args.repeats)
        row = f"| {B} | {vec:,.0f} | {naive:,.0f} | {vec / naive:,.0f}× |"
        print(row, flush=True)
        lines.append(row)
    if args.markdown:
        args.markdown.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Sweep overhead: the Ray executor against the local executor on the same small sweep.

Run from the repository root (needs the Ray extra: ``pip install -e '.[ray]'``)::

    .venv/bin/python benchmarks/sweep.py [--tasks paper,detour] [--seeds 16]
        [--episodes 2000] [--shards 2] [--reps 1] [--cpus 2] [--address ADDR]
        [--chunk-episodes 500]

It trains every task of ``--tasks`` (names from specs/suite/suite.json; tltlc's default
recipe) with ``--seeds`` seeds x ``--episodes`` episodes, the seeds in ``--shards`` ranges,
once through the local executor (one forked process per range,
:func:`tltlc.learn.shards.local_executor`) and once through Ray
(:func:`tltlc.learn.ray_executor.ray_executors`: a local cluster of ``--cpus`` CPUs that
this script starts and stops, or the cluster at ``--address``), alternating which goes
first, ``--reps`` times. The clock sees each whole ``train`` call (workers' start, chunks,
the run folder's writes), as a sweep would; the Ray cluster's start-up is reported apart
(a sweep pays it once). It prints both totals, the ratio, and whether every run folder's
files are byte-identical. No timing assertion: the machine is noisy, compare the ratio of
one run.

With ``--sweep FILE`` (e.g. ``experiments/suite.sweep.yaml``) it runs that whole sweep file
instead, through ``tltlc.sweep.driver.sweep`` (training, evaluation and summary, as
``tltlc sweep`` does) once with ``--executor local`` and once with ``--executor ray`` on
the same Ray cluster, ``--reps`` times alternating; ``--seeds`` and ``--episodes``, where
given, replace the file's (the same tasks and configurations, smaller). The clock sees each
whole sweep call. With ``--interleave`` each task of the file is a sweep of its own, run
through both executors one after the other (which goes first alternates from task to task),
and the times are added up per executor: a machine whose load changes over the hour then
weighs on both executors alike; each executor pays the sweep's own start (reading the file,
compiling, the summary) once per task. A last, untimed ``--resume`` pass of the whole file
over each executor's runs writes its summary. ``--keep DIR`` keeps the local
executor's output (run folders, ``summary.md``, ``summary.json``, ``timing.json``) in DIR,
e.g. ``build/suite``, which ``make suite`` then reuses; the Ray output is then written
beside DIR (removed at the end), at the same depth, because a run's config.json holds its
spec and world relative to the run folder. Every file that differs is printed.
"""

from __future__ import annotations

import argparse
import filecmp
import json
import os
import platform
import shutil
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))

import numpy as np  # noqa: E402
import yaml  # noqa: E402
from machine import cpu_name  # noqa: E402

from tltlc.learn.config import TrainConfig  # noqa: E402
from tltlc.learn.shards import local_executor  # noqa: E402
from tltlc.learn.train import train  # noqa: E402

FILES = ("policy.npz", "curves.npz", "checkpoint.npz", "config.json", "metrics.csv")


def suite_tasks(names: list[str]) -> list[dict]:
    tasks = {t["name"]: t for t in json.loads((REPO / "specs/suite/suite.json").read_text())}
    missing = [n for n in names if n not in tasks]
    if missing:
        raise SystemExit(f"unknown task {missing[0]!r}; the suite has {', '.join(tasks)}")
    return [tasks[n] for n in names]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--tasks", default="paper,detour", help="suite task names, comma-separated")
    ap.add_argument("--seeds", type=int, default=None,
                    help="seeds per run (default 16; with --sweep: the file's)")
    ap.add_argument("--episodes", type=int, default=None,
                    help="episodes per seed (default 2000; with --sweep: the file's)")
    ap.add_argument("--shards", type=int, default=2, help="seed ranges of each run")
    ap.add_argument("--reps", type=int, default=1)
    ap.add_argument("--cpus", type=int, default=2, help="CPUs of the local Ray cluster")
    ap.add_argument("--address", default=None, help="an existing Ray cluster instead")
    ap.add_argument("--chunk-episodes", type=int, default=None,
                    help="episodes per Ray task (default: the Ray executor's)")
    ap.add_argument("--sweep", type=Path, default=None,
                    help="run this sweep file through both executors instead")
    ap.add_argument("--interleave", action="store_true",
                    help="with --sweep: task by task, alternating the executors")
    ap.add_argument("--keep", type=Path, default=None,
                    help="with --sweep: keep the local executor's output in this folder")
    args = ap.parse_args(argv)
    if args.sweep is not None:
        return whole_sweep(args, argv)
    try:
        from tltlc.learn.ray_executor import ray_executors
    except ImportError:
        raise SystemExit("needs Ray: pip install -e '.[ray]'") from None

    args.seeds = 16 if args.seeds is None else args.seeds
    args.episodes = 2000 if args.episodes is None else args.episodes
    tasks = suite_tasks(args.tasks.split(","))
    cfgs = [TrainConfig.of(spec=str(REPO / t["spec"]), world=str(REPO / t["world"]),
                        seeds=args.seeds, episodes=args.episodes, checkpoint_every=0)
            for t in tasks]
    extra = {} if args.chunk_episodes is None else {"chunk_episodes": args.chunk_episodes}
    t0 = time.perf_counter()
    cluster = ray_executors(args.address, num_cpus=None if args.address else args.cpus,
                            **extra)
    start = time.perf_counter() - t0
    walls = {"local": 0.0, "ray": 0.0}
    same = True
    try:
        with tempfile.TemporaryDirectory(prefix="tltlc-bench-sweep-") as tmp:
            for rep in range(args.reps):
                order = ["local", "ray"] if rep % 2 == 0 else ["ray", "local"]
                for name in order:
                    for t, cfg in zip(tasks, cfgs, strict=True):
                        out = Path(tmp) / f"{rep}-{name}-{t['name']}"
                        factory = cluster if name == "ray" else \
                            (lambda k: [local_executor() for _ in range(k)])
                        t1 = time.perf_counter()
                        train(cfg, out, progress=False, workers=args.shards, executors=factory)
                        walls[name] += time.perf_counter() - t1
                for t in tasks:
                    a, b = (Path(tmp) / f"{rep}-{n}-{t['name']}" for n in ("local", "ray"))
                    same &= all(filecmp.cmp(a / f, b / f, shallow=False) for f in FILES)
    finally:
        cluster.close()
    import ray

    chunk = args.chunk_episodes or cluster.chunk_episodes
    print(f"- machine: {cpu_name()} ({os.cpu_count()} CPUs), Python "
          f"{platform.python_version()}, numpy {np.__version__}, Ray {ray.__version__}")
    print(f"- sweep: {len(tasks)} tasks ({args.tasks}) x {args.seeds} seeds x "
          f"{args.episodes} episodes, {args.shards} shards, {args.reps} rep(s); Ray: "
          f"{'cluster at ' + args.address if args.address else f'local head, {args.cpus} CPUs'}"
          f", {chunk} episodes per task")
    print(f"- Ray cluster start-up (once per sweep): {start:.1f} s")
    print(f"| executor | wall time (s) |\n| --- | --- |\n| local | {walls['local']:.1f} |\n"
          f"| Ray | {walls['ray']:.1f} |")
    print(f"- Ray / local: {walls['ray'] / walls['local']:.3f}; run folders byte-identical: "
          f"{'yes' if same else 'NO'}")
    return 0 if same else 1


def whole_sweep(args: argparse.Namespace, argv: list[str] | None) -> int:
    """``--sweep FILE``: the whole sweep through the local executor and through Ray."""
    import re
    import shlex

    from tltlc.learn.ray_executor import ray_executors
    from tltlc.sweep.driver import sweep
    from tltlc.sweep.executors import local_executors

    text = args.sweep.read_text(encoding="utf-8")
    if args.seeds is not None:
        text, k = re.subn(r"(?m)^seeds: .*$", f"seeds: {{count: {args.seeds}, first: 0}}", text)
        assert k == 1, "the sweep file has no top-level `seeds:` line"
    if args.episodes is not None:
        text, k = re.subn(r"(?m)^episodes: .*$", f"episodes: {args.episodes}", text)
        assert k == 1, "the sweep file has no top-level `episodes:` line"
    extra = {} if args.chunk_episodes is None else {"chunk_episodes": args.chunk_episodes}
    t0 = time.perf_counter()
    cluster = ray_executors(args.address, num_cpus=None if args.address else args.cpus,
                            **extra)
    start = time.perf_counter() - t0
    walls: dict[str, list[float]] = {"local": [], "ray": []}
    same = True
    written: list[Path] = []
    # a kept local output's Ray twin sits beside it, at the same depth: config.json (and
    # the checkpoint's copy of it) holds the task's paths relative to the run folder
    twin = None if args.keep is None else args.keep.parent / f".{args.keep.name}-ray-{os.getpid()}"

    def write(name: str, body: str) -> Path:
        # beside the original, so that its relative paths hold
        path = args.sweep.resolve().parent / f".bench-{os.getpid()}{name}.sweep.yaml"
        path.write_text(body, encoding="utf-8")
        written.append(path)
        return path

    def compare(a: Path, b: Path) -> bool:
        """The same files with the same bytes, but for report.json's ``run`` (it names its
        folder) and the times (summary.md, timing.json); prints every file that differs."""
        names = {f.relative_to(d) for d in (a, b) for f in d.rglob("*") if f.is_file()}
        differ = []
        for rel in sorted(names):
            fa, fb = a / rel, b / rel
            if rel.name in ("timing.json", "summary.md"):
                continue
            if not (fa.is_file() and fb.is_file()):
                differ.append(f"{rel} (only in {'the local' if fa.is_file() else 'the Ray'} "
                              "output)")
            elif rel.name == "report.json":
                ra, rb = (json.loads(f.read_text(encoding="utf-8")) for f in (fa, fb))
                ra.pop("run", None), rb.pop("run", None)
                if ra != rb:
                    differ.append(str(rel))
            elif not filecmp.cmp(fa, fb, shallow=False):
                differ.append(str(rel))
        for rel in differ:
            print(f"  differs: {rel}", flush=True)
        return not differ

    try:
        with tempfile.TemporaryDirectory(prefix="tltlc-bench-sweep-") as tmp:
            whole = args.sweep if text == args.sweep.read_text(encoding="utf-8") \
                else write("", text)
            if args.interleave:
                obj = yaml.safe_load(text)
                parts = [write(f"-{t['name']}", yaml.safe_dump({**obj, "tasks": [t]},
                                                               sort_keys=False))
                         for t in obj["tasks"]]
            else:
                parts = [whole]
            try:
                for rep in range(args.reps):
                    kept = rep == 0 and args.keep is not None
                    outs = {"local": args.keep if kept else Path(tmp) / f"{rep}-local",
                            "ray": twin if kept else Path(tmp) / f"{rep}-ray"}
                    spent = {"local": 0.0, "ray": 0.0}
                    for i, part in enumerate(parts):
                        order = ["local", "ray"] if (rep + i) % 2 == 0 else ["ray", "local"]
                        for name in order:
                            factory = cluster if name == "ray" else local_executors
                            t1 = time.perf_counter()
                            sweep(part, outs[name], progress=False, executors=factory,
                                  warn=lambda _m: None, resume=args.interleave)
                            took = time.perf_counter() - t1
                            spent[name] += took
                            print(f"{name} run {rep + 1}"
                                  f"{' (' + part.name + ')' if args.interleave else ''}: "
                                  f"{took:.1f} s", flush=True)
                    for name in ("local", "ray"):
                        walls[name].append(spent[name])
                    if args.interleave:      # the whole file's summary over the runs
                        for name in ("local", "ray"):
                            sweep(whole, outs[name], progress=False, executors=local_executors,
                                  warn=lambda _m: None, resume=True)
                    same &= compare(outs["local"], outs["ray"])
            finally:
                for path in written:
                    path.unlink()
                if twin is not None:
                    shutil.rmtree(twin, ignore_errors=True)
    finally:
        cluster.close()
    import ray

    lw, rw = sum(walls["local"]), sum(walls["ray"])
    cmd = " ".join(shlex.quote(a) for a in [sys.executable, *(sys.argv if argv is None
                                                               else ["benchmarks/sweep.py",
                                                                     *argv])])
    print(f"- command: `{cmd}`")
    print(f"- machine: {cpu_name()} ({os.cpu_count()} CPUs), Python "
          f"{platform.python_version()}, numpy {np.__version__}, Ray {ray.__version__}")
    print(f"- sweep: {args.sweep} (seeds {args.seeds or 'as in the file'}, episodes "
          f"{args.episodes or 'as in the file'}), {args.reps} rep(s), alternating; Ray: "
          f"{'cluster at ' + args.address if args.address else f'local head, {args.cpus} CPUs'}")
    print(f"- Ray cluster start-up (once per sweep): {start:.1f} s")
    print("| executor | wall time per sweep (s) |\n| --- | --- |\n"
          f"| local | {', '.join(f'{w:.1f}' for w in walls['local'])} |\n"
          f"| Ray | {', '.join(f'{w:.1f}' for w in walls['ray'])} |")
    print(f"- Ray / local (sums): {rw / lw:.3f}; run folders and summary.json byte-identical "
          f"(report.json names its folder, summary.md and timing.json hold times): "
          f"{'yes' if same else 'NO'}")
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())

"""CLI start-up benchmark: this tree against a baseline git revision, in the same run.

Run from the repository root::

    .venv/bin/python benchmarks/startup.py [--baseline REV] [--reps N]

The baseline revision (default ``51ee09a``, the last one with Lark's pickle cache) is
checked out into a temporary git worktree and imported through ``PYTHONPATH``, so both
trees run on the same interpreter and packages. For each tree it times, as whole
subprocesses (interpreter start included):

- ``python -c pass``: the interpreter's own start-up, for scale;
- ``tltlc --version`` (imports only);
- ``tltlc compile specs/paper/spec.tltl -o TMP`` **cold**: a fresh, empty temp folder
  (``TMPDIR``) every call, so a parser cache kept there is never found;
- the same **warm**: one temp folder for every call, after one untimed call, so a cache
  kept there is found;
- the parser's first use (``tltlc.logic.parse._lark()``) in a fresh interpreter, cold and
  warm as above, timed inside the process: the part of a call that the cache is about,
  without the ~250 ms of interpreter start and imports and their noise.

The two trees' calls alternate. Each figure is the median and the best of ``--reps``
calls; the ratios are this tree over
the baseline. Bytecode caches (``__pycache__``) are warm in both cases (the calls run without
``PYTHONDONTWRITEBYTECODE``). Both trees use this venv's packages (typer included). No
assertions.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess  # nosec B404 - list argv, no shell
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "benchmarks"))

from machine import baseline_worktree, cpu_name  # noqa: E402

SPEC = REPO / "specs" / "paper" / "spec.tltl"


_PARSER = ("import time; from tltlc.logic.parse import _lark; t = time.perf_counter(); "
           "_lark(); print(time.perf_counter() - t)")


def _parser_time(env: dict[str, str], cwd: Path) -> float:
    """Seconds of the parser's first use in a fresh interpreter (what a CLI call pays)."""
    done = subprocess.run([sys.executable, "-c", _PARSER], env=env, check=True,
                          capture_output=True, text=True, cwd=cwd)
    return float(done.stdout.strip())


def _time(argv: list[str], env: dict[str, str], cwd: Path) -> float:
    t0 = time.perf_counter()
    subprocess.run(argv, env=env, check=True, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL, cwd=cwd)
    return time.perf_counter() - t0


def measure(trees: dict[str, Path], reps: int, scratch: Path
            ) -> dict[str, dict[str, tuple[float, float]]]:
    """Median and best seconds per tree and call; the trees' calls are interleaved (one of
    each in turn), so a slow spell of the machine costs both alike."""
    # every call runs from the scratch folder: `python -m`/`-c` put the current folder first
    # on sys.path, which from the repository root would import this tree every time
    cli = [sys.executable, "-m", "tltlc"]
    compile_argv = cli + ["compile", str(SPEC), "-o", str(scratch / "out")]
    envs: dict[str, dict[str, str]] = {}
    for name, tree in trees.items():
        # bytecode caches on, as on a user's machine (some sandboxes set
        # PYTHONDONTWRITEBYTECODE, which makes every call compile tltlc from source)
        base_env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
        env = dict(base_env, PYTHONPATH=str(tree), PYTHONHASHSEED="0")
        (scratch / f"warm-{name}").mkdir()
        envs[name] = env
        # fill the bytecode caches and (warm) the parser cache, untimed
        subprocess.run(compile_argv, env=dict(env, TMPDIR=str(scratch / f"warm-{name}")),
                       check=True, capture_output=True, cwd=scratch)
    times: dict[str, dict[str, list[float]]] = {
        name: {"python": [], "version": [], "cold": [], "warm": [], "pcold": [], "pwarm": []}
        for name in trees}
    for i in range(reps):
        for name, env in envs.items():
            warm_env = dict(env, TMPDIR=str(scratch / f"warm-{name}"))
            cold_tmp = scratch / f"cold-{name}-{i}"
            cold_tmp.mkdir()
            times[name]["python"].append(_time([sys.executable, "-c", "pass"], warm_env,
                                               scratch))
            times[name]["version"].append(_time(cli + ["--version"], warm_env, scratch))
            cold_env = dict(env, TMPDIR=str(cold_tmp))
            times[name]["cold"].append(_time(compile_argv, cold_env, scratch))
            times[name]["warm"].append(_time(compile_argv, warm_env, scratch))
            cold_tmp = scratch / f"pcold-{name}-{i}"
            cold_tmp.mkdir()
            times[name]["pcold"].append(_parser_time(dict(env, TMPDIR=str(cold_tmp)), scratch))
            times[name]["pwarm"].append(_parser_time(warm_env, scratch))
    return {name: {k: (statistics.median(v), min(v)) for k, v in t.items()}
            for name, t in times.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", default="51ee09a")
    ap.add_argument("--reps", type=int, default=15)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="tltlc-startup-") as tmp:
        scratch = Path(tmp)
        with baseline_worktree(REPO, args.baseline, scratch) as base:
            got = measure({"baseline": base, "tree": REPO}, args.reps, scratch)
            before, after = got["baseline"], got["tree"]
    print(f"machine: {cpu_name()}, {os.cpu_count()} CPUs, Python {sys.version.split()[0]}")
    print(f"baseline {args.baseline} vs this tree, {args.reps} calls each (median / best)")
    print()
    print("| call | baseline median ms | baseline best ms | this tree median ms "
          "| this tree best ms | ratio (median) |")
    print("|---|---:|---:|---:|---:|---:|")
    names = {"python": "Python start-up alone (`python -c pass`)",
             "version": "`tltlc --version`", "cold": "`tltlc compile` paper spec, cold",
             "warm": "`tltlc compile` paper spec, warm",
             "pcold": "the parser's first use in a process, cold",
             "pwarm": "the parser's first use in a process, warm"}
    for key, label in names.items():
        (bm, bb), (am, ab) = before[key], after[key]
        print(f"| {label} | {bm * 1e3:.0f} | {bb * 1e3:.0f} | {am * 1e3:.0f} | {ab * 1e3:.0f} "
              f"| {am / bm:.2f} |")


if __name__ == "__main__":
    main()

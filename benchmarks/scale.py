"""Speed at scale (issue 24, item 6): the default recipe's agent-steps per second on the
biggest scale task against the paper task, in the same run, and where the time goes.

Run from the repository root::

    .venv/bin/python benchmarks/scale.py [--task twelve-robots] [--seeds 32]
        [--episodes 1000] [--baseline-episodes 2000] [--top 18] [--markdown OUT]

Both trainings are ``tltlc.learn.train.train`` with the default recipe (``--seeds`` seeds,
one process, checkpoints only at the end), the scale task's under cProfile; the table gives
each run's episode-loop seconds, agent-steps and agent-steps/s and their ratio, then the
profile's functions by cumulative time. No timing assertion anywhere: compare the ratio of
one run, the machine is noisy.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import os
import platform
import pstats
import shlex
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))

from machine import cpu_name  # noqa: E402

from tltlc.learn.config import load_config  # noqa: E402
from tltlc.learn.train import train  # noqa: E402


def _train(spec: Path, world: Path, seeds: int, episodes: int, profile: bool
           ) -> tuple[object, float, str]:
    cfg = load_config(None, {"spec": str(spec), "world": str(world), "seeds": seeds,
                             "episodes": episodes, "checkpoint_every": 0})
    prof = cProfile.Profile() if profile else None
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="tltlc-bench-scale-") as tmp:
        if prof is not None:
            prof.enable()
        res = train(cfg, Path(tmp) / "run", progress=False, workers=1)
        if prof is not None:
            prof.disable()
    total = time.perf_counter() - t0
    text = ""
    if prof is not None:
        out = io.StringIO()
        pstats.Stats(prof, stream=out).sort_stats("cumulative").print_stats(40)
        text = out.getvalue()
    return res, total, text


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--task", default="twelve-robots", help="a task of specs/scale/")
    ap.add_argument("--seeds", type=int, default=32)
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--baseline-episodes", type=int, default=2000)
    ap.add_argument("--top", type=int, default=18, help="profile lines shown")
    ap.add_argument("--markdown", type=Path)
    a = ap.parse_args(argv)
    scale = REPO / "specs" / "scale" / a.task
    paper = REPO / "specs" / "paper"
    base, base_total, _ = _train(paper / "spec.tltl", paper / "world.yaml", a.seeds,
                                 a.baseline_episodes, False)
    res, total, prof = _train(scale / "spec.tltl", scale / "world.yaml", a.seeds, a.episodes,
                              True)
    rb = base.agent_steps / base.seconds        # type: ignore[attr-defined]
    rs = res.agent_steps / res.seconds          # type: ignore[attr-defined]
    lines = [
        f"# The default recipe's speed on specs/scale/{a.task} against specs/paper",
        "",
        f"- command: `{' '.join(shlex.quote(x) for x in [sys.executable, *sys.argv])}`",
        f"- machine: {cpu_name()} ({os.cpu_count()} CPUs), Python "
        f"{platform.python_version()}, numpy {np.__version__}; one process",
        "",
        "| task | seeds × episodes | set-up + loop s | loop s | agent-steps | agent-steps/s |",
        "|---|---:|---:|---:|---:|---:|",
        f"| specs/paper (baseline) | {a.seeds} × {a.baseline_episodes} | {base_total:.1f} | "
        f"{base.seconds:.1f} | {base.agent_steps:,} | {rb:,.0f} |",   # type: ignore[attr-defined]
        f"| specs/scale/{a.task} (profiled) | {a.seeds} × {a.episodes} | {total:.1f} | "
        f"{res.seconds:.1f} | {res.agent_steps:,} | {rs:,.0f} |",     # type: ignore[attr-defined]
        "",
        f"- ratio of agent-steps/s, scale task / paper: {rs / rb:.2f} (the profiler slows "
        "the scale run: the ratio is a lower bound)",
        "",
        "Where the time goes (cProfile, cumulative):",
        "",
        "```",
        *prof.splitlines()[:a.top + 8],
        "```",
    ]
    text = "\n".join(lines) + "\n"
    print(text)
    if a.markdown:
        a.markdown.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())

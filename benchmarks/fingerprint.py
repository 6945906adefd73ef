"""sha256 of the artifacts a refactor must not change (run before and after, compare).

Run from the repository root::

    .venv/bin/python benchmarks/fingerprint.py [--out DIR]

It compiles specs/paper/spec.tltl and specs/paper/literal.tltl (both against the paper
world) and specs/warehouse/spec.tltl (alone: its world search exceeds the default bound).
It trains a fixed small run of each learner on the paper example (8 seeds x 200 episodes,
with one worker and with two). Then it prints one line per file: its sha256 and its path
relative to DIR. config.json and fspa.json hold paths, so run it from the same folder
before and after.
"""

from __future__ import annotations

import argparse
import hashlib
import subprocess  # nosec B404 - list argv, no shell
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
TASKS = {
    "paper": ("specs/paper/spec.tltl", "specs/paper/world.yaml"),
    "literal": ("specs/paper/literal.tltl", "specs/paper/world.yaml"),
    "warehouse": ("specs/warehouse/spec.tltl", "specs/warehouse/world.yaml"),
}
LEARNERS = ["ppo", "gaps", "qlearning"]


def tltlc(*args: str) -> None:
    subprocess.run([sys.executable, "-m", "tltlc", *args], check=True, cwd=REPO,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=None, help="keep the artifacts here (default: a temp dir)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="tltlc-fp-") as tmp:
        out = Path(args.out or tmp).resolve()
        for name, (spec, world) in TASKS.items():
            # the warehouse's world search exceeds compile's default bound: no --world there
            extra = ["--world", world] if name != "warehouse" else []
            tltlc("compile", spec, *extra, "-o", str(out / "compile" / name))
        for algo in LEARNERS:
            for workers in ("1", "2"):
                tltlc("train", "--spec", TASKS["paper"][0], "--world", TASKS["paper"][1],
                      "--algo", algo, "--episodes", "200", "--seeds", "8", "--quiet",
                      "--workers", workers, "--out", str(out / "train" / f"{algo}-w{workers}"))
        for path in sorted(p for p in out.rglob("*") if p.is_file()):
            digest = hashlib.sha256(path.read_bytes()).hexdigest()
            print(f"{digest}  {path.relative_to(out)}")


if __name__ == "__main__":
    main()

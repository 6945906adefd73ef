"""Bit-identity harness: train fixed configurations and hash what they write.

Run with whatever ``tltlc`` is importable (e.g. an older tree first on ``PYTHONPATH``)::

    .venv/bin/python benchmarks/identity.py [--out DIR] [--json FILE] [--compare FILE]

Eight small configurations (``CONFIGS``) cover the learners and the settings whose code paths
differ: PPO's default recipe, PPO with explicit clocked observation and lazy Adam (row-packed
checkpoint tables, greedy selection mid-run), PPO with ``td`` advantages, a step cost and
``order``, PPO over two worker processes (shards), GAPS with ``original+rho+J`` and M = 3,
GAPS with ``original+phi``, a weights file and non-default ``kappa`` / ``phi_g`` /
``phi_end``, Q-learning, and PPO on a suite task with three agents. Each is trained once
uninterrupted and once as a *twin*: interrupted by a ``KeyboardInterrupt`` from
``on_episode`` once half its episodes are done, then resumed; the twin's files must equal
the uninterrupted run's. Only stable API is used: a ``train.yaml`` per configuration,
``tltlc.learn.config.load_config`` and ``tltlc.learn.train.train``.

Per configuration the JSON holds the sha256 of the bytes of ``policy.npz`` and
``curves.npz`` (``policy``, ``curves``, ``twin_policy``, ``twin_curves``) and, for a
stricter check, of the final ``metrics.csv`` (``metrics``) and of the final
``checkpoint.npz``'s members (``checkpoint``: not of its bytes, which hold the input paths
relative to the run folder and so depend on ``--out``; :func:`checkpoint_digest`), the
run's ``run_id`` and the episode the twin was interrupted at. The npz
files embed the writing tltlc's version (``tltlc_version``), so a version bump changes
every hash. ``--compare FILE`` compares every key the two files share and exits 1 on any
difference (and on a twin that differs from its run); a key in only one of them is
reported, not failed.

The inputs are read from this script's repository (``specs/``), never from the imported
tltlc's tree, so two trees are compared on the same files.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import shutil
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np

import tltlc
from tltlc.learn.config import load_config
from tltlc.learn.train import TrainingInterrupted, train

ROOT = Path(__file__).resolve().parents[1]
PAPER = {"spec": str(ROOT / "specs/paper/spec.tltl"),
         "world": str(ROOT / "specs/paper/world.yaml")}
THREE = {"spec": str(ROOT / "specs/suite/three-shared/spec.tltl"),
         "world": str(ROOT / "specs/suite/three-shared/world.yaml")}

# name -> (settings of train.yaml, workers). "weights: WEIGHTS" is replaced by a weights
# file written next to train.yaml (the repository has no weights example).
CONFIGS: dict[str, tuple[dict, int]] = {
    # 1. the default recipe: ppo, original+togo, vertex+services+clock, M = 1, auto -> td
    "ppo_default": ({**PAPER, "episodes": 400, "seeds": 3, "checkpoint_every": 120}, 1),
    # 2. explicit clocked observation (packed tables incl. the shared part) and lazy Adam,
    #    M = 2, a non-zero first seed, greedy selection every 2 updates, schedule that ends
    "ppo_clock_lazy": ({**PAPER, "observation": "vertex+services+clock", "ppo_lazy": True,
                        "memory": 2, "seed": 11, "episodes": 160, "seeds": 3,
                        "ppo_select_every": 2, "ppo_anneal": 80,
                        "checkpoint_every": 56}, 1),
    # 3. td advantages (lambda 0.5) with a step cost and order, on phi; dense Adam; vertex
    "ppo_td_cost_order": ({**PAPER, "reward": "original+phi", "observation": "vertex",
                           "ppo_advantage": "td", "ppo_lambda": 0.5, "step_cost": 0.3,
                           "order": True, "ppo_lazy": False, "memory": 2, "seed": 5,
                           "episodes": 200, "seeds": 2, "checkpoint_every": 72}, 1),
    # 4. two worker processes (two shards of 2 seeds each), chunks of 50 episodes
    "ppo_shards": ({**PAPER, "episodes": 400, "seeds": 4, "seed": 3,
                    "checkpoint_every": 120}, 2),
    # 5. the paper's GAPS column with M = 3
    "gaps_rhoJ_m3": ({**PAPER, "algo": "gaps", "reward": "original+rho+J", "memory": 3,
                      "observation": "vertex", "episodes": 200, "seeds": 3,
                      "checkpoint_every": 70}, 1),
    # 6. GAPS on phi with a weights file and non-default kappa, phi_g, phi_end
    "gaps_phi_weights": ({**PAPER, "algo": "gaps", "reward": "original+phi",
                          "weights": "WEIGHTS", "kappa": 1.5, "phi_g": "go",
                          "phi_end": "zero", "memory": 2, "alpha": 0.05,
                          "observation": "vertex+services", "seed": 2, "episodes": 200,
                          "seeds": 2, "checkpoint_every": 70}, 1),
    # 7. memoryless Q-learning (dense Q table in the checkpoint)
    "qlearning": ({**PAPER, "algo": "qlearning", "reward": "original+rho+J",
                   "observation": "vertex", "q_epsilon": 0.2, "seed": 7, "episodes": 200,
                   "seeds": 3, "checkpoint_every": 70}, 1),
    # 8. another task: three agents, two shared requests (specs/suite/three-shared)
    "ppo_three_shared": ({**THREE, "observation": "vertex+clock", "memory": 2, "seed": 1,
                          "episodes": 96, "seeds": 2, "checkpoint_every": 40}, 1),
}

WEIGHTS_YAML = "default: 2\n"   # every FSPA edge weighs 2 (no edge ids: any spec)
FILES = {"policy": "policy.npz", "curves": "curves.npz", "checkpoint": "checkpoint.npz",
         "metrics": "metrics.csv"}


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def write_yaml(folder: Path, settings: dict) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    lines = []
    for key, value in settings.items():
        if value == "WEIGHTS":
            (folder / "weights.yaml").write_text(WEIGHTS_YAML, encoding="utf-8")
            value = "weights.yaml"
        lines.append(f"{key}: {json.dumps(value)}")
    path = folder / "train.yaml"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def checkpoint_digest(path: Path) -> str:
    """The sha256 of ``checkpoint.npz``'s members (name and bytes, in zip order), its
    ``config`` member's input paths reduced to their file names: that member holds the
    paths relative to the run folder, so the file's own bytes depend on where --out is."""
    h = hashlib.sha256()
    with zipfile.ZipFile(path) as zf:
        for info in zf.infolist():
            data = zf.read(info)
            if info.filename == "config.npy":
                with zf.open(info) as fh:
                    cfg = json.loads(str(np.lib.format.read_array(fh)))
                for key in ("spec", "world", "weights"):
                    if cfg.get(key) is not None:
                        cfg[key] = Path(cfg[key]).name
                data = json.dumps(cfg, sort_keys=True).encode()
            h.update(info.filename.encode() + b"\0" + str(len(data)).encode() + b"\0" + data)
    return h.hexdigest()


def hashes(run: Path) -> dict[str, str]:
    return {k: checkpoint_digest(run / f) if k == "checkpoint" else sha256(run / f)
            for k, f in FILES.items()}


def run_config(name: str, settings: dict, workers: int, work: Path) -> dict:
    folder = work / name
    if folder.exists():
        shutil.rmtree(folder)
    cfg = load_config(write_yaml(folder, settings))
    E = settings["episodes"]   # not cfg.episodes: the config object's shape may change
    t0 = time.perf_counter()
    train(cfg, folder / "run", progress=False, workers=workers)
    out: dict = hashes(folder / "run")
    out["run_id"] = json.loads((folder / "run/config.json").read_text())["run_id"]

    stopped: list[int] = []

    def on_episode(e: int) -> None:
        if e >= E // 2 and not stopped:
            stopped.append(e)
            raise KeyboardInterrupt

    twin = folder / "twin"
    interrupted_at = None
    try:
        train(cfg, twin, progress=False, workers=workers, on_episode=on_episode)
    except TrainingInterrupted as exc:
        interrupted_at = exc.episode
    if interrupted_at is None or (twin / "policy.npz").exists():
        raise SystemExit(f"{name}: the twin was not interrupted")
    train(cfg, twin, resume=True, progress=False, workers=workers)
    for k, v in hashes(twin).items():
        out["twin_" + k] = v
    out["twin_interrupted_at"] = interrupted_at
    out["seconds"] = round(time.perf_counter() - t0, 2)
    return out


def twin_problems(name: str, rec: dict) -> list[str]:
    return [f"{name}: twin {k} differs from the uninterrupted run"
            for k in FILES if rec.get(k) != rec.get("twin_" + k)]


def compare(old: dict, new: dict) -> list[str]:
    problems = []
    for name in sorted(set(old) | set(new)):
        if name.startswith("_"):
            continue
        if name not in old or name not in new:
            problems.append(f"{name}: only in the {'new' if name in new else 'old'} hashes")
            continue
        a, b = old[name], new[name]
        for key in sorted(set(a) | set(b)):
            if key == "seconds":
                continue
            if key not in a or key not in b:
                print(f"note: {name}.{key} is only in the {'new' if key in b else 'old'} "
                      "hashes (not compared)")
            elif a[key] != b[key]:
                problems.append(f"{name}.{key}: {a[key]} (old) != {b[key]} (new)")
    return problems


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", help="work folder (default: a temporary one, removed after)")
    ap.add_argument("--json", help="write the hashes to this file")
    ap.add_argument("--compare", help="a previous --json file: exit 1 on any difference")
    ap.add_argument("--only", help="comma-separated configuration names (default: all)")
    args = ap.parse_args(argv)
    names = args.only.split(",") if args.only else list(CONFIGS)
    unknown = [n for n in names if n not in CONFIGS]
    if unknown:
        ap.error(f"unknown configuration(s) {', '.join(unknown)}; known: {', '.join(CONFIGS)}")
    print(f"tltlc {tltlc.__version__} from {Path(tltlc.__file__).parent}", flush=True)
    tmp = None
    if args.out:
        work = Path(args.out).resolve()
        work.mkdir(parents=True, exist_ok=True)
    else:
        tmp = tempfile.TemporaryDirectory(prefix="tltlc-identity-")
        work = Path(tmp.name)
    t0 = time.perf_counter()
    result: dict = {}
    problems: list[str] = []
    try:
        for name in names:
            settings, workers = CONFIGS[name]
            rec = run_config(name, settings, workers, work)
            result[name] = rec
            same = not twin_problems(name, rec)
            problems += twin_problems(name, rec)
            print(f"{name:18s} policy {rec['policy'][:16]} curves {rec['curves'][:16]} "
                  f"twin (stopped at {rec['twin_interrupted_at']}) "
                  f"{'equal' if same else 'DIFFERS'}  {rec['seconds']:.1f} s", flush=True)
    finally:
        if tmp is not None:
            tmp.cleanup()
    total = time.perf_counter() - t0
    print(f"total {total:.1f} s; twins {'all equal' if not problems else 'DIFFER'}")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(result, indent=2, sort_keys=True) + "\n",
                                   encoding="utf-8")
        print(f"wrote {args.json}")
    else:
        print(json.dumps(result, indent=2, sort_keys=True))
    if args.compare:
        old = json.loads(Path(args.compare).read_text(encoding="utf-8"))
        if args.only:
            old = {k: v for k, v in old.items() if k in names}
        diff = compare(old, result)
        for line in diff:
            print("DIFFERENT: " + line)
        print(f"compare with {args.compare}: "
              + ("identical" if not diff else f"{len(diff)} difference(s)"))
        problems += diff
    for line in problems:
        print("FAIL: " + line, file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())

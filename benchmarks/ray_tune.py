"""Ray core tasks against a Ray Tune ``Trainable`` on the chunk model (issue 14, item 3).

Needs ``pip install 'ray[tune]'`` (not a tltlc extra: Tune lost, see
tltlc/learn/ray_executor.py). Run from the repository root::

    .venv/bin/python benchmarks/ray_tune.py [--task paper] [--seeds 16] [--episodes 2000]
        [--reps 3]

On a local Ray cluster of 2 CPUs it trains one suite task (tltlc's default recipe) with its
seeds in 2 shards, ``--reps`` times each way, and prints the wall times of

- the local executor (``train(..., workers=2)``),
- core tasks (``train(..., workers=2, executors=ray_executors(...))``, what tltlc uses),
- a Tune ``Trainable`` per shard (``setup`` builds the shard, ``step`` runs one local-size
  chunk keeping the live shard in the trial's actor, ``save_checkpoint`` writes the full
  state), run by ``tune.Tuner`` until every trial has done the episodes. It writes no run
  folder and gathers no curves: the least Tune would have to do.
"""

from __future__ import annotations

import argparse
import json
import os
import pickle
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
# Tune's trial actors import tltlc on the workers: the driver's sys.path does not reach them
os.environ["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO),
                                                         os.environ.get("PYTHONPATH")]))

from tltlc.learn.config import TrainConfig  # noqa: E402
from tltlc.learn.learner import episodes_per_round  # noqa: E402
from tltlc.learn.shards import WORKER_CHUNK, ShardState, run_unit, state_unit  # noqa: E402
from tltlc.learn.train import resolve, train  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--task", default="paper")
    ap.add_argument("--seeds", type=int, default=16)
    ap.add_argument("--episodes", type=int, default=2000)
    ap.add_argument("--reps", type=int, default=3)
    args = ap.parse_args(argv)
    try:
        from ray import tune
    except ImportError:
        raise SystemExit("needs Ray Tune: pip install 'ray[tune]'") from None
    from tltlc.learn.ray_executor import ray_executors

    task = {t["name"]: t for t in json.loads((REPO / "specs/suite/suite.json").read_text())
            }[args.task]
    S, E = args.seeds, args.episodes
    cfg = resolve(TrainConfig.of(spec=str(REPO / task["spec"]), world=str(REPO / task["world"]),
                              seeds=S, episodes=E, checkpoint_every=0))
    rounds = episodes_per_round(cfg)
    chunk = rounds * max(1, WORKER_CHUNK // rounds)
    settings = cfg.to_json()

    class ShardTrainable(tune.Trainable):
        def setup(self, config: dict) -> None:
            self.lo, self.hi = config["range"]
            self.state = ShardState(0)

        def step(self) -> dict:
            res = run_unit(settings, self.lo, self.hi, self.state, chunk, full=False)
            self.state = res.state
            return {"episode": res.state.episode, "steps": res.steps}

        def save_checkpoint(self, checkpoint_dir: str) -> None:
            full = state_unit(settings, self.lo, self.hi, self.state)
            with open(os.path.join(checkpoint_dir, "state.pkl"), "wb") as f:
                pickle.dump(full, f)

        def load_checkpoint(self, checkpoint_dir: str) -> None:
            with open(os.path.join(checkpoint_dir, "state.pkl"), "rb") as f:
                self.state = pickle.load(f)

    walls: dict[str, list[float]] = {"local executor": [], "core tasks": [], "Tune": []}
    cluster = ray_executors(None, num_cpus=2)
    try:
        with tempfile.TemporaryDirectory(prefix="tltlc-bench-tune-") as tmp:
            for rep in range(args.reps):
                t = time.perf_counter()
                train(cfg, Path(tmp) / f"local{rep}", progress=False, workers=2)
                walls["local executor"].append(time.perf_counter() - t)
                t = time.perf_counter()
                train(cfg, Path(tmp) / f"ray{rep}", progress=False, workers=2,
                      executors=cluster)
                walls["core tasks"].append(time.perf_counter() - t)
                t = time.perf_counter()
                tune.Tuner(
                    tune.with_resources(ShardTrainable, {"cpu": 1}),
                    param_space={"range": tune.grid_search([(0, S // 2), (S // 2, S)])},
                    run_config=tune.RunConfig(
                        stop={"training_iteration": -(-E // chunk)}, verbose=0,
                        storage_path=str(Path(tmp) / f"tune{rep}"),
                        checkpoint_config=tune.CheckpointConfig(checkpoint_at_end=True)),
                ).fit()
                walls["Tune"].append(time.perf_counter() - t)
    finally:
        cluster.close()
    print(f"{args.task}: {S} seeds x {E} episodes, 2 shards, local Ray head of 2 CPUs")
    for name, ts in walls.items():
        print(f"- {name}: " + ", ".join(f"{x:.2f}" for x in ts) + " s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

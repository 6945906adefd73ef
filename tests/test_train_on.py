"""`train --resume --episodes N` trains a finished run on (issue 26, item 5): the result is
the run of N episodes from the start, byte for byte, for every learner."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tltlc.errors import ArtifactError
from tltlc.learn.config import TrainConfig
from tltlc.learn.evaluate import evaluate
from tltlc.learn.train import TrainingInterrupted, train, train_main

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "specs" / "paper"
FILES = ("policy.npz", "curves.npz", "metrics.csv")


def _cfg(algo: str, episodes: int) -> TrainConfig:
    extra = {} if algo == "ppo" else {"reward": "original+rho+J", "observation": "vertex",
                                      "memory": 2} if algo == "gaps" else \
        {"reward": "original", "observation": "vertex"}
    return TrainConfig.of(spec=str(PAPER / "spec.tltl"), world=str(PAPER / "world.yaml"),
                          algo=algo, seeds=3, seed=4, episodes=episodes, checkpoint_every=8,
                          **extra)


@pytest.mark.parametrize("algo", ["ppo", "gaps", "qlearning"])
def test_a_finished_run_trains_on_to_the_longer_run(tmp_path: Path, algo: str):
    train(_cfg(algo, 32), tmp_path / "long", progress=False)
    train(_cfg(algo, 16), tmp_path / "short", progress=False)
    # the command line's way: the run folder and the new length, nothing else
    result = train_main(None, str(tmp_path / "short"), resume=True, progress=False,
                        episodes=32)
    assert result.resumed_from == 16 and result.episodes == 32 and result.episodes_run == 16
    for name in FILES:
        assert (tmp_path / "short" / name).read_bytes() == \
            (tmp_path / "long" / name).read_bytes(), name
    short = json.loads((tmp_path / "short" / "config.json").read_text())
    long = json.loads((tmp_path / "long" / "config.json").read_text())
    assert short["run_id"] == long["run_id"] and short["config"]["episodes"] == 32
    # and a finished run resumed at its own length changes nothing
    again = train_main(None, str(tmp_path / "short"), resume=True, progress=False)
    assert again.already_finished


def test_training_on_an_interrupted_extension_gives_the_same_bytes(tmp_path: Path):
    train(_cfg("ppo", 48), tmp_path / "long", progress=False)
    train(_cfg("ppo", 16), tmp_path / "run", progress=False)

    def stop(e: int) -> None:
        if e >= 32:
            raise KeyboardInterrupt

    with pytest.raises(TrainingInterrupted):
        train(_cfg("ppo", 48), tmp_path / "run", resume=True, progress=False, on_episode=stop)
    # meanwhile the folder's policy.npz is the 16-episode run's: refused as another run's
    with pytest.raises(ArtifactError, match="belongs to another run"):
        evaluate(tmp_path / "run", episodes=1)
    train(_cfg("ppo", 48), tmp_path / "run", resume=True, progress=False)
    for name in FILES:
        assert (tmp_path / "run" / name).read_bytes() == \
            (tmp_path / "long" / name).read_bytes(), name


def test_a_run_cannot_be_shortened_or_changed_while_training_on(tmp_path: Path):
    train(_cfg("gaps", 16), tmp_path / "run", progress=False)
    with pytest.raises(ArtifactError, match="cannot be shortened to 8"):
        train(_cfg("gaps", 8), tmp_path / "run", resume=True, progress=False)
    with pytest.raises(ArtifactError, match=r"another configuration \(seed differ"):
        train(_cfg("gaps", 32).replace(seed=5), tmp_path / "run", resume=True,
              progress=False)
    # nothing was written by the refusals: the run is still the 16-episode one
    meta = json.loads((tmp_path / "run" / "config.json").read_text())
    assert meta["config"]["episodes"] == 16


# ------------------------------------ a task the planner proves unrealizable (item 2)


def _short_horizon(tmp_path: Path, horizon: int) -> Path:
    text = (PAPER / "world.yaml").read_text()
    assert "horizon: 50" in text
    path = tmp_path / "world.yaml"
    path.write_text(text.replace("horizon: 50", f"horizon: {horizon}"))
    return path


def test_train_refuses_a_task_the_planner_proves_unrealizable(tmp_path: Path):
    import subprocess
    import sys

    from tltlc.errors import TaskError

    world = _short_horizon(tmp_path, 9)   # the optimal makespan is 10
    cfg = TrainConfig.of(spec=str(PAPER / "spec.tltl"), world=str(world), episodes=8)
    with pytest.raises(TaskError, match="unrealizable in world .*needs 10 steps, more than "
                       r"the horizon \(9\)"):
        train(cfg, tmp_path / "run", progress=False)
    assert not (tmp_path / "run").exists()   # refused before anything is written
    done = subprocess.run([sys.executable, "-m", "tltlc", "train", "--spec",
                           str(PAPER / "spec.tltl"), "--world", str(world), "--episodes", "8",
                           "-o", str(tmp_path / "cli"), "--quiet"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and done.stdout == ""
    lines = done.stderr.splitlines()
    assert lines[0].startswith("error: ") and "unrealizable" in lines[0], done.stderr
    assert lines[1].startswith("hint: `tltlc plan ") and len(lines) == 2, done.stderr
    # at the horizon of the optimal plan it trains
    ok = TrainConfig.of(spec=str(PAPER / "spec.tltl"), world=str(_short_horizon(tmp_path, 10)),
                        episodes=8)
    assert train(ok, tmp_path / "ok", progress=False).warnings == ()


def test_train_says_when_the_planner_cannot_know(tmp_path: Path, monkeypatch):
    from tltlc.errors import PlanError
    from tltlc.learn import train as train_module

    def too_big(*args, **kwargs):
        raise PlanError("the search needs more than 1000000 states")

    monkeypatch.setattr(train_module, "plan", too_big)
    cfg = TrainConfig.of(spec=str(PAPER / "spec.tltl"), world=str(PAPER / "world.yaml"),
                         episodes=8)
    result = train(cfg, tmp_path / "run", progress=False)
    assert result.episodes == 8
    assert len(result.warnings) == 1 and "is not known (the search needs more than" in \
        result.warnings[0] and result.warnings[0].endswith("training anyway")

"""Learning distributed policies on the FSPA-POSG (paper, Sec. 4.3 and Sec. 5).

- :mod:`tltlc.learn.config`: :class:`TrainConfig`, from YAML and flags;
- :mod:`tltlc.learn.learner`: the learner protocol and :func:`make_learner`;
- :mod:`tltlc.learn.policy_graph`: policy graphs as arrays, sampling tables, the rollout;
- :mod:`tltlc.learn.algos`: the learners, one module each, and their registry:
  :mod:`~tltlc.learn.algos.gaps` and :mod:`~tltlc.learn.algos.ppo` (GAPS, the paper's
  learner, and PPO, the default recipe, on policy graphs),
  :mod:`~tltlc.learn.algos.qlearning` (the paper's baseline);
- :mod:`tltlc.learn.rng`, :mod:`tltlc.learn.curves`, :mod:`tltlc.learn.runs`: random
  streams, learning curves, run folders;
- :mod:`tltlc.learn.shards`: seed ranges as pure units of work, and their executors;
- :mod:`tltlc.learn.train`: the training loop, checkpoints, Ctrl-C and resume;
- :mod:`tltlc.learn.evaluate`, :mod:`tltlc.learn.reports`, :mod:`tltlc.learn.trajectory`:
  deployment-mode evaluation, reports side by side, a seed's greedy trajectory.

docs/learning.md is the contract. The functions ``train`` and ``evaluate`` live in their
modules (``from tltlc.learn.train import train``); the package does not re-export them, so
that ``tltlc.learn.train`` stays the module.
"""

from __future__ import annotations

from .config import ConfigError, TrainConfig, load_config
from .evaluate import evaluate_main
from .reports import format_reports
from .train import RunResult, TrainingInterrupted, train_main

__all__ = ["ConfigError", "RunResult", "TrainConfig", "TrainingInterrupted", "evaluate_main",
           "format_reports", "load_config", "train_main"]

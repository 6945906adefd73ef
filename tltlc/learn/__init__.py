"""Learning distributed policies on the FSPA-POSG (paper, Sec. 4.3 and Sec. 5).

- :mod:`tltlc.learn.config`: :class:`TrainConfig`, from YAML and flags;
- :mod:`tltlc.learn.policy_graph`: policy graphs as arrays, inverse-CDF sampling tables;
- :mod:`tltlc.learn.gaps`: GAPS (REINFORCE on policy graphs), the paper's learner;
- :mod:`tltlc.learn.qlearning`: independent memoryless Q-learning, the paper's baseline;
- :mod:`tltlc.learn.train`: runs of many seeds at once, checkpoints, resume;
- :mod:`tltlc.learn.evaluate`: deployment-mode evaluation and reports.

docs/learning.md is the contract. The functions ``train`` and ``evaluate`` live in their
modules (``from tltlc.learn.train import train``); the package does not re-export them, so
that ``tltlc.learn.train`` stays the module.
"""

from __future__ import annotations

from .config import ConfigError, TrainConfig, load_config
from .evaluate import evaluate_main, format_reports
from .train import RunResult, TrainingInterrupted, train_main

__all__ = ["ConfigError", "RunResult", "TrainConfig", "TrainingInterrupted", "evaluate_main",
           "format_reports", "load_config", "train_main"]

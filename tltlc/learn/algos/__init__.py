"""The learners, one module each, and their registry (:mod:`tltlc.learn.algos.base`).

- :mod:`~tltlc.learn.algos.ppo`: PPO on policy graphs (the default recipe; the default
  learner);
- :mod:`~tltlc.learn.algos.gaps`: GAPS on policy graphs (the paper's learner);
- :mod:`~tltlc.learn.algos.qlearning`: independent memoryless Q-learning (the paper's
  baseline);
- :mod:`~tltlc.learn.algos.replay`: the plan replayed by the clock (written by ``tltlc plan
  --out RUN``, never trained).

Importing this package registers the four.
"""

from . import gaps, ppo, qlearning, replay  # noqa: F401  (each registers its algorithm)
from .base import Algorithm, algorithm, algorithms, register, unregister

__all__ = ["Algorithm", "algorithm", "algorithms", "register", "unregister"]
